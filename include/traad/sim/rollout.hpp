#pragma once
/// \file
/// `Rollout`: T steps of a trajectory and the gradient of a scalar objective of it with respect
/// to the initial state and the model parameters, by chaining VJPs of the step Jacobians J_k
/// and the parameter Jacobians P_k = ∂s_{k+1}/∂θ:
///
///     Φ = Σ_k φ_k(s_k),   λ_T = ∂φ_T/∂s_T,   λ_k = J_kᵀ λ_{k+1} + ∂φ_k/∂s_k,
///     ∂Φ/∂s_0 = λ_0,      ∂Φ/∂θ = Σ_k P_kᵀ λ_{k+1}
///
/// By default only the states are stored and J_k, P_k are recomputed from s_k during the
/// backward pass (16 bytes per vehicle and step instead of 52 or more, and faster once the
/// stored Jacobians would not fit in cache); `RolloutOptions::store_jacobians` keeps them
/// instead. Both give bit-identical gradients. Cost O(N T); no 2N×2N matrix is formed.
///
/// **Checkpoints** (`RolloutOptions::checkpoint_interval` = c > 0): the run keeps only
/// s_0, s_c, s_2c, … and s_T; the backward pass recomputes each segment s_{jc} … s_{jc+c−1}
/// from its checkpoint before it back-propagates through it (last segment first). Memory is
/// 16 N (⌈T/c⌉ + c) bytes instead of 16 N T, least at c = ⌈√T⌉ (`square_root_interval`), for
/// one more forward pass; the steps are deterministic (stochastic models key their draws on
/// time and vehicle), so the gradients are bit-identical to the stored-states run's.
///
/// J_k is what the integrator produces: a `StepJacobian` from `advance_with_jacobian` for a
/// single-stage integrator, or the integrator's own `StepLinearisation` (from
/// `advance_with_linearisation`, e.g. Rk4's chain of stage Jacobians) when it has one; both
/// offer `apply_transpose`. A single-stage integrator on a chain road recomputes and applies
/// J_k in one vehicle loop instead (`transpose_step`), J_k never written out, in the same bits
/// (with the analytic policy, without parameter gradients).

#include <algorithm>
#include <concepts>
#include <cstddef>
#include <exception>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/jacobian/policies.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/objectives/trajectory.hpp"
#include "traad/road/leaders.hpp"
#include "traad/sim/concepts.hpp"
#include "traad/sim/step.hpp"

namespace traad {

namespace detail {

/// An integrator that records its step as its own linear operator (`advance_with_linearisation`).
template <class Integrator>
concept records_linearisation = requires { typename Integrator::StepLinearisation; };

/// What a rollout records per step: the integrator's `StepLinearisation` if it has one,
/// else a `StepJacobian`.
template <class Integrator>
struct step_record {
    using type = StepJacobian<double>;
};
template <records_linearisation Integrator>
struct step_record<Integrator> {
    using type = typename Integrator::StepLinearisation;
};

}  // namespace detail

/// Gradient of a scalar objective: with respect to the initial state and to the parameters
/// (in the model's parameter order, e.g. `IdmParameter`).
struct RolloutGradient {
    TrafficState<double> initial_state;  ///< ∂Φ/∂x_i(0), ∂Φ/∂v_i(0)
    Eigen::VectorXd parameters;          ///< ∂Φ/∂θ_p (zeros without `parameter_gradient`)
};

/// How a `Rollout` records and what its gradients include.
struct RolloutOptions {
    /// Include ∂Φ/∂θ in gradients; else zeros, and much cheaper: the IDM ring's gradient through
    /// 100 steps at N = 512 takes 0.77 ms with it and 0.07 ms without (docs/benchmarks.md, "Reverse
    /// mode through a rollout"), mostly the scalar parameter partials and ∂a/∂δ's logarithm.
    bool parameter_gradient = true;
    bool check_collisions = true;    ///< after each step: NumericalError for a non-finite state, CollisionError for a gap <= 0
    bool store_jacobians = false;    ///< keep every J_k (and P_k) instead of recomputing them
    /// c > 0: keep every c-th state only and recompute the rest during the backward pass (file
    /// comment); 0 keeps every state. Not with `store_jacobians`.
    std::size_t checkpoint_interval = 0;

    /// ⌈√T⌉, the interval that needs the least memory for T steps (at least 1).
    static std::size_t square_root_interval(std::size_t steps) noexcept {
        std::size_t c = 1;
        while (c * c < steps) ++c;
        return c;
    }
};

/// Records a trajectory and back-propagates objectives through it. `Policy` computes each step's
/// Jacobian J_k: `jacobian::Analytic` (the default: the integrator's hand-derived blocks, or
/// its `StepLinearisation`, with the parameter Jacobians P_k), or any policy of
/// jacobian/policies.hpp for a single-stage integrator (`Dual`, `ColouredDual`, `DenseDual`,
/// `FiniteDifference`), which give J_k only: their rollouts need `parameter_gradient = false`.
template <class Model, class Road, class Integrator, class Policy = jacobian::Analytic>
    requires IntegratorFor<Integrator, Model, Road> &&
             (std::same_as<Policy, jacobian::Analytic> || JacobianPolicyFor<Policy, Model, Road, Integrator>)
class Rollout {
public:
    /// The J_k of one step: `StepJacobian<double>`, or `Integrator::StepLinearisation`.
    using StepRecord = typename detail::step_record<Integrator>::type;

    /// Throws InvalidArgument for `parameter_gradient` with a policy other than `Analytic`, and
    /// for checkpoints together with `store_jacobians`.
    Rollout(Model model, Road road, Integrator integrator, RolloutOptions options = {}, Policy policy = {})
        : model_(std::move(model)),
          road_(std::move(road)),
          integrator_(std::move(integrator)),
          options_(options),
          policy_(std::move(policy)) {
        if (!analytic && options_.parameter_gradient)
            detail::throw_invalid("Rollout", "options.parameter_gradient", 1.0,
                                  "false with a Jacobian policy other than Analytic (it gives J_k, not the "
                                  "parameter Jacobians)");
        if (options_.checkpoint_interval > 0 && options_.store_jacobians)
            detail::throw_invalid("Rollout", "options.checkpoint_interval", static_cast<double>(options_.checkpoint_interval),
                                  "0 with store_jacobians (checkpoints recompute the states, stored Jacobians keep them all)");
    }

    /// Runs `steps` steps from `initial` at time t0 (s). Throws InvalidArgument for a bad
    /// initial state or t0, before anything changes (an earlier recording stays as it was and
    /// usable). After the first step the recording is replaced: if a step then throws
    /// (CollisionError, NumericalError from the step checks, or anything a model throws), the
    /// exception propagates and the rollout is marked failed: `failed()` is true, `states()`
    /// holds s_0 … s_{k+1} of the trajectory up to the state that failed at step k (for
    /// inspection; `steps()` is k + 1), and the gradients throw std::logic_error naming the
    /// failure instead of differentiating an incomplete or spliced trajectory, until a run
    /// succeeds. Buffers are reused between runs of the same size.
    void run(const TrafficState<double>& initial, std::size_t steps, double t0 = 0.0) {
        detail::require_finite("Rollout::run", "t0", t0);
        road_.validate(initial, value_of(model_.length()), t0, "Rollout::run: initial state");
        const bool store = options_.store_jacobians;
        const std::size_t c = options_.checkpoint_interval;
        std::size_t k = 0;
        failure_ = "run() did not finish";  // until the loop completes
        try {
            t0_ = t0;
            steps_ = steps;
            states_.resize(c > 0 ? (steps + c - 1) / c + (steps == 0 ? 1 : 0) : steps + 1);
            jacobians_.resize(store ? steps : 0);
            parameter_jacobians_.resize(store && options_.parameter_gradient ? steps : 0);
            states_[0] = initial;
            if (c > 0) {
                segment_.resize(std::max<std::size_t>(2, std::min(c, steps)));
                final_state_ = initial;
            }
            for (; k < steps; ++k) {
                const TrafficState<double>& from = c > 0 ? stored_or_segment(k) : states_[k];
                TrafficState<double>& to = c > 0 ? (k + 1 == steps ? final_state_ : checkpoint_slot(k + 1)) : states_[k + 1];
                if (store)
                    linearise(from, time(k), to, jacobians_[k], options_.parameter_gradient ? &parameter_jacobians_[k] : nullptr);
                else
                    integrator_.advance(model_, road_, from, time(k), to, leaders_);
                if (options_.check_collisions) check_no_collision(road_, to, value_of(model_.length()), time(k + 1), leaders_);
            }
        } catch (const std::exception& e) {
            mark_failed(k, e.what());
            throw;
        } catch (...) {
            mark_failed(k, "an exception not derived from std::exception");
            throw;
        }
        failure_.clear();
    }

    /// True after a run() that threw past its validation (see `run`); false after a run that
    /// completed, and before the first run.
    bool failed() const noexcept { return !failure_.empty(); }

    /// Number of recorded steps T (after a failed run: the steps taken, the failing one included).
    std::size_t steps() const noexcept { return steps_; }
    /// s_0 … s_T; with checkpoints (interval c) the checkpoints s_0, s_c, s_2c, … below T only
    /// (`final_state()` is s_T, `state(k)` any one).
    const std::vector<TrafficState<double>>& states() const noexcept { return states_; }
    /// s_T (after a failed run: the state that failed).
    const TrafficState<double>& final_state() const noexcept {
        return options_.checkpoint_interval > 0 ? final_state_ : states_.back();
    }
    /// s_k for k <= steps(), recomputed from its checkpoint when there are checkpoints.
    TrafficState<double> state(std::size_t k) const {
        require_recording("Rollout::state");
        if (k > steps())
            detail::throw_invalid("Rollout::state", "k", static_cast<double>(k), "at most steps() = " + std::to_string(steps()));
        const std::size_t c = options_.checkpoint_interval;
        if (c == 0) return states_[k];
        if (k == steps()) return final_state_;
        const std::size_t first = k / c * c;
        recompute_segment(first);
        return segment_[k - first];
    }
    /// Bytes of the states the recording holds: every state, or the checkpoints with s_T and the
    /// segment buffer (each vector's capacity; stored Jacobians not counted).
    std::size_t state_bytes() const noexcept {
        const auto of = [](const TrafficState<double>& s) { return (s.x.capacity() + s.v.capacity()) * sizeof(double); };
        std::size_t b = of(final_state_);
        for (const auto& s : states_) b += of(s);
        for (const auto& s : segment_) b += of(s);
        return b;
    }

    /// J_0 … J_{T−1}: filled only with `RolloutOptions::store_jacobians` (empty otherwise).
    const std::vector<StepRecord>& jacobians() const noexcept { return jacobians_; }
    /// Time of state k, t0 + k·dt (s).
    double time(std::size_t k) const noexcept { return t0_ + static_cast<double>(k) * integrator_.dt(); }

    /// Gradient of Φ = φ(s_T) given g = ∂φ/∂s_T (same layout as the state). Throws
    /// std::logic_error after a failed run (`failed()`), InvalidArgument before any run or for
    /// a g of the wrong size.
    RolloutGradient gradient_of_final(const TrafficState<double>& g) const {
        check_size(g, "Rollout::gradient_of_final");
        if constexpr (transposes_in_one_pass) {
            if (transposes_fused()) return backward_in_parts(g);
        }
        return backward([&](std::size_t k, const TrafficState<double>&, TrafficState<double>& lambda) {
            if (k == steps()) lambda = g;
        });
    }

    /// Gradient of Φ = Σ_{k=0..T} φ_k(s_k). `add_gradient(k, s_k, lambda)` must add ∂φ_k/∂s_k
    /// into `lambda` (it is called for k = T, T−1, …, 0). Throws as `gradient_of_final`.
    template <class AddGradient>
    RolloutGradient gradient_of_sum(AddGradient&& add_gradient) const {
        require_recording("Rollout::gradient_of_sum");
        return backward([&](std::size_t k, const TrafficState<double>& s, TrafficState<double>& lambda) {
            add_gradient(k, s, lambda);
        });
    }

    /// Φ_dt = φ(s_T) + Σ_{k<T} g(s_k, t_k) dt of a trajectory objective on the recorded states:
    /// the discrete counterpart of the integral `Cvodes::adjoint_gradient` differentiates
    /// (objectives/trajectory.hpp). Throws as `gradient_of_final`.
    template <TrajectoryObjective Objective>
    double objective_value(const Objective& objective) const {
        require_recording("Rollout::objective_value");
        const std::size_t T = steps();
        double sum = 0.0;
        if (options_.checkpoint_interval == 0) {
            for (std::size_t k = 0; k < T; ++k) sum += objective.integrand(states_[k], time(k));
        } else {  // the states again, segment by segment
            for (std::size_t first = 0; first < T; first += options_.checkpoint_interval) {
                const std::size_t last = recompute_segment(first);
                for (std::size_t k = first; k < last; ++k) sum += objective.integrand(segment_[k - first], time(k));
            }
        }
        return objective.terminal(final_state()) + sum * integrator_.dt();
    }

    /// The gradient of `objective_value(objective)`. Throws as `gradient_of_final`.
    template <TrajectoryObjective Objective>
    RolloutGradient gradient_of(const Objective& objective) const {
        require_recording("Rollout::gradient_of");
        const std::size_t T = steps();
        const double dt = integrator_.dt();
        return backward([&](std::size_t k, const TrafficState<double>& s, TrafficState<double>& lambda) {
            if (k == T) {
                objective.add_terminal_gradient(s, lambda);
                return;
            }
            // λ += dt ∂g/∂s_k, through a zeroed scratch state so that dt scales only g's part.
            objective_scratch_.resize(s.size());
            std::fill(objective_scratch_.x.begin(), objective_scratch_.x.end(), 0.0);
            std::fill(objective_scratch_.v.begin(), objective_scratch_.v.end(), 0.0);
            objective.add_integrand_gradient(s, time(k), objective_scratch_);
            for (std::size_t i = 0; i < s.size(); ++i) {
                lambda.x[i] += dt * objective_scratch_.x[i];
                lambda.v[i] += dt * objective_scratch_.v[i];
            }
        });
    }

private:
    // A failed run, or none: the gradients would differentiate something other than a trajectory.
    void require_recording(const char* context) const {
        if (failed())
            throw std::logic_error(std::string("traad: ") + context + ": the last Rollout::run() failed (" + failure_ +
                                   "); the recording is incomplete, so there is no gradient until run() succeeds");
        if (states_.empty()) detail::throw_invalid(context, "recorded steps", 0.0, "a call to run() first");
    }

    // After a step k threw: keep s_0 … s_{k+1} (the state that failed last) for inspection.
    void mark_failed(std::size_t k, const char* what) noexcept {
        try {
            failure_ = "in step " + std::to_string(k) + " of " + std::to_string(steps_) + ", t = " +
                       detail::format_number(time(k)) + " s to " + detail::format_number(time(k + 1)) + " s: " + what;
        } catch (...) {
            failure_ = "out of memory";
        }
        const std::size_t c = options_.checkpoint_interval;
        if (c > 0) {
            // The checkpoints of steps 0 … k, and the state that failed as the final one.
            if (k + 1 < steps_) final_state_ = checkpoint_slot(k + 1);
            states_.resize(std::min(states_.size(), k / c + 1));
            steps_ = k + 1;
            return;
        }
        if (states_.size() > k + 2) states_.resize(k + 2);
        if (jacobians_.size() > k + 1) jacobians_.resize(k + 1);
        if (parameter_jacobians_.size() > k + 1) parameter_jacobians_.resize(k + 1);
        steps_ = states_.empty() ? 0 : states_.size() - 1;
    }

    template <class Seed>
    RolloutGradient backward(Seed&& seed) const {
        lambda_ = TrafficState<double>(states_.front().size());
        seed(steps(), final_state(), lambda_);
        Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(Model::num_parameters));
        each_step_backward([&](std::size_t k, const TrafficState<double>& s) { backward_step(k, s, seed, dtheta); });
        return RolloutGradient{lambda_, dtheta};
    }

    // Calls step(k, s_k) for k = T − 1, …, 0, recomputing each checkpointed segment first.
    template <class Step>
    void each_step_backward(Step&& step) const {
        const std::size_t T = steps();
        const std::size_t c = options_.checkpoint_interval;
        if (c == 0) {
            for (std::size_t k = T; k-- > 0;) step(k, states_[k]);
            return;
        }
        for (std::size_t first = T == 0 ? 0 : (T - 1) / c * c;; first -= c) {  // the last segment first
            const std::size_t last = recompute_segment(first);
            for (std::size_t k = last; k-- > first;) step(k, segment_[k - first]);
            if (first == 0) break;
        }
    }

    // `gradient_of_final` without parameters or stored Jacobians: λ carried in two parts from
    // step to step (SingleStage::transpose_step_in_parts), joined once at s_0. The same bits as
    // `backward` (up to the sign of a zero).
    RolloutGradient backward_in_parts(const TrafficState<double>& g) const {
        const std::size_t n = states_.front().size();
        lambda_ = g;
        lead_scratch_.resize(n + 1);
        std::fill(lead_scratch_.x.begin(), lead_scratch_.x.end(), 0.0);
        std::fill(lead_scratch_.v.begin(), lead_scratch_.v.end(), 0.0);
        each_step_backward([&](std::size_t k, const TrafficState<double>& s) {
            integrator_.transpose_step_in_parts(model_, road_, s, time(k), lambda_, lead_scratch_, scratch_,
                                                lead_next_);
            std::swap(lambda_, scratch_);
            std::swap(lead_scratch_, lead_next_);
        });
        Integrator::join_transposed_parts(lambda_, lead_scratch_);
        return RolloutGradient{lambda_, Eigen::VectorXd::Zero(static_cast<Eigen::Index>(Model::num_parameters))};
    }

    // λ ← J_kᵀ λ (and ∂Φ/∂θ += P_kᵀ λ), then the seed of s_k.
    template <class Seed>
    void backward_step(std::size_t k, const TrafficState<double>& s, Seed& seed, Eigen::VectorXd& dtheta) const {
        transpose_into_scratch(k, s, dtheta);
        std::swap(lambda_, scratch_);
        seed(k, s, lambda_);
    }

    // scratch_ = J_kᵀ λ, and ∂Φ/∂θ += P_kᵀ λ with parameter gradients.
    void transpose_into_scratch(std::size_t k, const TrafficState<double>& s, Eigen::VectorXd& dtheta) const {
        if constexpr (transposes_in_one_pass) {
            if (transposes_fused()) {
                // J_k recomputed and applied in one vehicle loop, never stored: the bits of the
                // path below (SingleStage::transpose_step).
                integrator_.transpose_step(model_, road_, s, time(k), lambda_, scratch_, lead_scratch_);
                return;
            }
        }
        const bool with_parameters = options_.parameter_gradient;
        const StepRecord* J = nullptr;
        const ParameterJacobian<double>* P = nullptr;
        if (options_.store_jacobians) {
            J = &jacobians_[k];
            if (with_parameters) P = &parameter_jacobians_[k];
        } else {  // recompute J_k (and P_k) from s_k: the same code as a storing run
            linearise(s, time(k), next_scratch_, jacobian_scratch_, with_parameters ? &parameter_scratch_ : nullptr);
            J = &jacobian_scratch_;
            if (with_parameters) P = &parameter_scratch_;
        }
        if (P) {
            const auto n = static_cast<Eigen::Index>(s.size());
            const Eigen::Map<const Eigen::RowVectorXd> lx(lambda_.x.data(), n);
            const Eigen::Map<const Eigen::RowVectorXd> lv(lambda_.v.data(), n);
            dtheta += (lx * P->dx + lv * P->dv).transpose();
        }
        J->apply_transpose(lambda_, scratch_);
    }

    // With checkpoints: s_first … s_{last−1} of the segment starting at checkpoint `first` into
    // segment_[0 …), recomputed; returns last = min(first + c, T).
    std::size_t recompute_segment(std::size_t first) const {
        const std::size_t last = std::min(first + options_.checkpoint_interval, steps());
        segment_[0] = states_[first / options_.checkpoint_interval];
        for (std::size_t k = first; k + 1 < last; ++k)
            integrator_.advance(model_, road_, segment_[k - first], time(k), segment_[k + 1 - first], leaders_);
        return last;
    }

    // During a checkpointed run: where s_k is (k < T), and where s_k goes (0 < k < T): its
    // checkpoint if k is a multiple of c, else one of two alternating work states.
    const TrafficState<double>& stored_or_segment(std::size_t k) const {
        const std::size_t c = options_.checkpoint_interval;
        return k % c == 0 ? states_[k / c] : segment_[k % 2];
    }
    TrafficState<double>& checkpoint_slot(std::size_t k) {
        const std::size_t c = options_.checkpoint_interval;
        return k % c == 0 ? states_[k / c] : segment_[k % 2];
    }

    // One step from s at time t into `next`, with its J (and P when asked for).
    void linearise(const TrafficState<double>& s, double t, TrafficState<double>& next, StepRecord& J,
                   ParameterJacobian<double>* P) const {
        if constexpr (!analytic)
            policy_(model_, road_, integrator_, s, t, next, J);
        else if constexpr (detail::records_linearisation<Integrator>)
            integrator_.advance_with_linearisation(model_, road_, s, t, next, leaders_, J, P);
        else
            integrator_.advance_with_jacobian(model_, road_, s, t, next, leaders_, J, P);
    }

    // With `transposes_in_one_pass`: whether this run applies J_kᵀ without forming J_k
    // (neither stored Jacobians nor parameter gradients asked for).
    bool transposes_fused() const noexcept { return !options_.store_jacobians && !options_.parameter_gradient; }

    static constexpr bool analytic = std::is_same_v<Policy, jacobian::Analytic>;
    // The integrator applies its analytic J_kᵀ without forming J_k (a single-stage scheme on a
    // chain road).
    static constexpr bool transposes_in_one_pass =
        analytic && requires(const Integrator& g, const Model& m, const Road& r, const TrafficState<double>& s,
                             TrafficState<double>& out) { g.transpose_step(m, r, s, 0.0, s, out, out); };

    void check_size(const TrafficState<double>& g, const char* context) const {
        require_recording(context);
        if (g.x.size() != states_.front().size() || g.v.size() != states_.front().size())
            detail::throw_invalid(context, "gradient size", static_cast<double>(g.x.size()),
                                  "the number of vehicles (" + std::to_string(states_.front().size()) + ")");
    }

    Model model_;
    Road road_;
    Integrator integrator_;
    RolloutOptions options_;
    mutable Policy policy_;  // its buffers are scratch of const queries too
    double t0_ = 0.0;
    std::size_t steps_ = 0;
    std::string failure_;  // empty unless the last run failed (what, where)
    std::vector<TrafficState<double>> states_;  // every state, or the checkpoints
    TrafficState<double> final_state_;          // s_T with checkpoints
    mutable std::vector<TrafficState<double>> segment_;  // with checkpoints: a segment's states
    std::vector<StepRecord> jacobians_;
    std::vector<ParameterJacobian<double>> parameter_jacobians_;
    // Scratch of the backward pass (mutable: gradients are const queries of the recording).
    mutable Leaders<double> leaders_;
    mutable TrafficState<double> lambda_, scratch_, next_scratch_, objective_scratch_, lead_scratch_, lead_next_;
    mutable StepRecord jacobian_scratch_;
    mutable ParameterJacobian<double> parameter_scratch_;
};

}  // namespace traad
