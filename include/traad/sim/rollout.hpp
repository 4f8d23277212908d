#pragma once
/// \file
/// `Rollout`: T steps that record what reverse mode needs (each step's `StepJacobian` J_k and
/// parameter Jacobian P_k = ∂s_{k+1}/∂θ), and the gradient of a scalar objective of the
/// trajectory with respect to the initial state and the model parameters by chaining VJPs:
///
///     Φ = Σ_k φ_k(s_k),   λ_T = ∂φ_T/∂s_T,   λ_k = J_kᵀ λ_{k+1} + ∂φ_k/∂s_k,
///     ∂Φ/∂s_0 = λ_0,      ∂Φ/∂θ = Σ_k P_kᵀ λ_{k+1}
///
/// Cost O(N T) time and memory; no 2N×2N matrix is formed.
///
/// J_k is what the integrator records: a `StepJacobian` from `advance_with_jacobian` for a
/// single-stage integrator, or the integrator's own `StepLinearisation` (from
/// `advance_with_linearisation`, e.g. Rk4's chain of stage Jacobians) when it has one; both
/// offer `apply_transpose`.

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/road/leaders.hpp"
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
    Eigen::VectorXd parameters;          ///< ∂Φ/∂θ_p
};

/// Records a trajectory and back-propagates objectives through it.
template <class Model, class Road, class Integrator>
class Rollout {
public:
    /// The recorded J_k: `StepJacobian<double>`, or `Integrator::StepLinearisation`.
    using StepRecord = typename detail::step_record<Integrator>::type;

    Rollout(Model model, Road road, Integrator integrator)
        : model_(std::move(model)), road_(std::move(road)), integrator_(std::move(integrator)) {}

    /// Runs `steps` steps from `initial` at time t0 (s), recording J_k and P_k. Throws
    /// InvalidArgument for a bad initial state (nothing recorded) and CollisionError if two
    /// vehicles overlap. Buffers are reused between runs of the same size.
    void run(const TrafficState<double>& initial, std::size_t steps, double t0 = 0.0) {
        detail::require_finite("Rollout::run", "t0", t0);
        road_.validate(initial, value_of(model_.length()), t0, "Rollout::run: initial state");
        states_.resize(steps + 1);
        jacobians_.resize(steps);
        parameter_jacobians_.resize(steps);
        states_[0] = initial;
        t0_ = t0;
        for (std::size_t k = 0; k < steps; ++k) {
            const double t = time(k);
            if constexpr (detail::records_linearisation<Integrator>)
                integrator_.advance_with_linearisation(model_, road_, states_[k], t, states_[k + 1], leaders_,
                                                       jacobians_[k], &parameter_jacobians_[k]);
            else
                integrator_.advance_with_jacobian(model_, road_, states_[k], t, states_[k + 1], leaders_,
                                                  jacobians_[k], &parameter_jacobians_[k]);
            check_no_collision(road_, states_[k + 1], value_of(model_.length()), time(k + 1), leaders_);
        }
    }

    /// Number of recorded steps T.
    std::size_t steps() const noexcept { return jacobians_.size(); }
    /// s_0 … s_T.
    const std::vector<TrafficState<double>>& states() const noexcept { return states_; }
    /// J_k = ∂s_{k+1}/∂s_k.
    const std::vector<StepRecord>& jacobians() const noexcept { return jacobians_; }
    /// Time of state k, t0 + k·dt (s).
    double time(std::size_t k) const noexcept { return t0_ + static_cast<double>(k) * integrator_.dt(); }

    /// Gradient of Φ = φ(s_T) given g = ∂φ/∂s_T (same layout as the state).
    RolloutGradient gradient_of_final(const TrafficState<double>& g) const {
        check_size(g, "Rollout::gradient_of_final");
        return backward([&](std::size_t k, const TrafficState<double>&, TrafficState<double>& lambda) {
            if (k == steps()) lambda = g;
        });
    }

    /// Gradient of Φ = Σ_{k=0..T} φ_k(s_k). `add_gradient(k, s_k, lambda)` must add ∂φ_k/∂s_k
    /// into `lambda` (it is called for k = T, T−1, …, 0).
    template <class AddGradient>
    RolloutGradient gradient_of_sum(AddGradient&& add_gradient) const {
        return backward([&](std::size_t k, const TrafficState<double>& s, TrafficState<double>& lambda) {
            add_gradient(k, s, lambda);
        });
    }

private:
    template <class Seed>
    RolloutGradient backward(Seed&& seed) const {
        if (states_.empty()) detail::throw_invalid("Rollout", "recorded steps", 0.0, "a call to run() first");
        const std::size_t n = states_.front().size();
        const std::size_t T = steps();
        lambda_ = TrafficState<double>(n);
        seed(T, states_[T], lambda_);
        Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(Model::num_parameters));
        for (std::size_t k = T; k-- > 0;) {
            const auto& P = parameter_jacobians_[k];
            const Eigen::Map<const Eigen::RowVectorXd> lx(lambda_.x.data(), static_cast<Eigen::Index>(n));
            const Eigen::Map<const Eigen::RowVectorXd> lv(lambda_.v.data(), static_cast<Eigen::Index>(n));
            dtheta += (lx * P.dx + lv * P.dv).transpose();
            jacobians_[k].apply_transpose(lambda_, scratch_);
            std::swap(lambda_, scratch_);
            seed(k, states_[k], lambda_);
        }
        return RolloutGradient{lambda_, dtheta};
    }

    void check_size(const TrafficState<double>& g, const char* context) const {
        if (states_.empty()) detail::throw_invalid(context, "recorded steps", 0.0, "a call to run() first");
        if (g.x.size() != states_.front().size() || g.v.size() != states_.front().size())
            detail::throw_invalid(context, "gradient size", static_cast<double>(g.x.size()),
                                  "the number of vehicles (" + std::to_string(states_.front().size()) + ")");
    }

    Model model_;
    Road road_;
    Integrator integrator_;
    double t0_ = 0.0;
    Leaders<double> leaders_;
    std::vector<TrafficState<double>> states_;
    std::vector<StepRecord> jacobians_;
    std::vector<ParameterJacobian<double>> parameter_jacobians_;
    mutable TrafficState<double> lambda_, scratch_;
};

}  // namespace traad
