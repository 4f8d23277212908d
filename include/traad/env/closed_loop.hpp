#pragma once
/// \file
/// `ClosedLoop<Env>`: the gradient of a closed-loop return with respect to the policy's
/// parameters, by reverse mode through the simulator itself (backpropagation through time).
///
/// From the environment's current state s_0 (after `reset`, or later in an episode), T steps of
///
///     o_k = obs(s_k),   a_k = π_θ(o_k) + ε_k,
///     (s_{k+1}, u_k, r_k, o_{k+1}) = F(s_k, a_k, u_{k−1}; ξ_k)          one `TrafficEnv` step
///     J = Σ_{k<T} γ^k r_k
///
/// where u is the applied command (clip, gate, cap: the reward may see u_{k−1}), ξ_k the humans'
/// noise of step k and ε_k an optional exploration offset: both are inputs, not differentiated
/// (the reparameterisation), so J is a deterministic function of θ for a fixed episode seed.
/// The run stops early when a step terminates or truncates the episode.
///
/// Backward (λ = ∂J/∂s_{k+1}, μ = ∂J/∂u_k, g = ∂J/∂o_{k+1}, all 0 after the last step):
///
///     (∂J/∂s_k, ∂J/∂a_k, ∂J/∂u_{k−1}) = (λ, μ, γ^k, g) · ∂F/∂(s_k, a_k, u_{k−1})
///     ∂J/∂θ += ∂J/∂a_k · ∂π/∂θ (o_k),    g ← ∂J/∂a_k · ∂π/∂o (o_k),   λ ← ∂J/∂s_k,  μ ← ∂J/∂u_{k−1}
///
/// The row vector (λ, μ, γ^k, g) · ∂F/∂(·) of each step is `TransitionAdjoint`
/// (env/transition_adjoint.hpp): the double step recomputed, the reward's hand-derived gradient
/// and the scenario's `observe_vjp` folded into ∂J/∂s', the humans' IDM partials, one 5-direction
/// dual pass of the controlled vehicle's step (gate, cap, clips), and the road's leaders
/// transposed by their contract (the ring's seam, the figure-eight's changing leader graph) —
/// O(N) per step, exact to round-off, no allocation once warm.
///
/// Memory (`ClosedLoopMemory`). `store_states` (the default) keeps each step's record: the state
/// s_k (2N doubles), the noise ξ_k (N), the observation o_k (O) and k, u_{k−1}, a_k — about
/// 8 (3N + O) + 120 bytes a step (24·10⁴ bytes at N = 10⁴ on the ring: 2.4 GB for T = 10⁴).
/// `checkpoints` keeps every c-th record, c = ⌈√T⌉, with a copy of the environment's generator
/// (`EnvRandom`, 2.5 KB) and all T actions; `gradient` recomputes each segment of c steps from
/// its checkpoint (`transition_from`, which is `step` bit for bit, and `draw_noise`, which
/// replays the noise) into a buffer of c records and runs the backward over it: about 2 √T
/// records plus 8 T bytes (48.4 MB at N = T = 10⁴), one extra double step per step, and the same
/// gradient bit for bit (docs/environments.md has the measured numbers).
///
/// A policy is a `DifferentiablePolicy` (below); `LinearPolicy` is a = wᵀo + b.
///
///     traad::ClosedLoop loop{env};
///     env.reset(seed);
///     const double J = loop.run(policy, /*steps=*/300, /*gamma=*/0.99);
///     Eigen::VectorXd g = Eigen::VectorXd::Zero(policy.parameter_count());
///     loop.gradient(policy, g);                 // g += ∂J/∂θ
///
/// `run` steps the environment (it is left after the T-th step); `gradient` only reads the
/// recording and the environment's current episode (its road), so the environment must not be
/// reset in between. The tests check each backward step against dense forward-mode duals of
/// `transition_from`, and ∂J/∂θ against forward-mode duals through the same closed loop and
/// central differences of J, on the ring (gate, safe-speed cap, the seam crossed), the
/// figure-eight (leader changes) and the lane, with a linear and an MLP policy, in both memory
/// modes.
#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/core/random.hpp"
#include "traad/env/transition_adjoint.hpp"

namespace traad {

/// A deterministic policy a = π_θ(o) with its vector-Jacobian products: `action(o)`;
/// `vjp(o, g, g_o, g_theta)` sets g_o = g ∂π/∂o (O values) and adds g ∂π/∂θ into g_theta.
template <class P>
concept DifferentiablePolicy = requires(const P& p, std::span<const double> o, double g, std::span<double> g_o,
                                        Eigen::Ref<Eigen::VectorXd> g_theta) {
    { p.action(o) } -> std::convertible_to<double>;
    { p.parameter_count() } -> std::convertible_to<std::size_t>;
    p.vjp(o, g, g_o, g_theta);
};

/// a = wᵀo + b: a linear state feedback, θ = (w_1 … w_O, b).
class LinearPolicy {
public:
    /// O observation weights, then the bias; throws InvalidArgument for fewer than 2 values.
    explicit LinearPolicy(Eigen::VectorXd theta) : theta_(std::move(theta)) {
        if (theta_.size() < 2)
            detail::throw_invalid("LinearPolicy", "theta.size()", static_cast<double>(theta_.size()),
                                  ">= 2 (observation weights, then the bias)");
    }
    std::size_t parameter_count() const noexcept { return static_cast<std::size_t>(theta_.size()); }
    std::size_t observation_size() const noexcept { return parameter_count() - 1; }
    const Eigen::VectorXd& parameters() const noexcept { return theta_; }

    /// wᵀo + b for any scalar (a dual observation or dual weights give its derivatives).
    template <class S, class W = double>
    S action_of(std::span<const S> o, std::span<const W> theta) const {
        S a = S(theta.back());
        for (std::size_t j = 0; j < o.size(); ++j) a += theta[j] * o[j];
        return a;
    }
    double action(std::span<const double> o) const {
        check(o.size(), "LinearPolicy::action");
        return action_of<double>(o, {theta_.data(), parameter_count()});
    }
    void vjp(std::span<const double> o, double g, std::span<double> g_o, Eigen::Ref<Eigen::VectorXd> g_theta) const {
        check(o.size(), "LinearPolicy::vjp");
        for (std::size_t j = 0; j < o.size(); ++j) {
            g_o[j] = g * theta_[static_cast<Eigen::Index>(j)];
            g_theta[static_cast<Eigen::Index>(j)] += g * o[j];
        }
        g_theta[static_cast<Eigen::Index>(o.size())] += g;
    }

private:
    void check(std::size_t size, const char* who) const {
        if (size != observation_size())
            detail::throw_invalid(who, "observation size", static_cast<double>(size),
                                  std::to_string(observation_size()) + " (the policy's)");
    }
    Eigen::VectorXd theta_;
};

/// What `ClosedLoop` keeps of a run for its backward pass (file comment).
enum class ClosedLoopMemory {
    store_states,  ///< every step's state, noise and observation
    checkpoints,   ///< every c-th step's, c = ⌈√T⌉, with the generator; the steps between recomputed
};

/// Records a closed-loop segment of one `TrafficEnv` and back-propagates its return (file comment).
template <class Env>
class ClosedLoop {
public:
    /// The loop drives `env`, which must outlive it and must not be reset between `run` and
    /// `gradient`. Throws InvalidArgument for a `memory` that is not one of the enumerators.
    explicit ClosedLoop(Env& env, ClosedLoopMemory memory = ClosedLoopMemory::store_states)
        : env_(&env), memory_(memory) {
        if (memory != ClosedLoopMemory::store_states && memory != ClosedLoopMemory::checkpoints)
            detail::throw_invalid("ClosedLoop", "memory", static_cast<double>(static_cast<int>(memory)),
                                  "ClosedLoopMemory::store_states or ClosedLoopMemory::checkpoints");
    }

    /// Runs up to `steps` steps from the environment's current state with a_k = π(o_k) + ε_k
    /// (`exploration`: empty, or at least `steps` offsets, m/s²) and returns J = Σ γ^k r_k.
    /// Throws InvalidArgument for steps = 0, γ outside [0, 1] or too few offsets, and
    /// std::logic_error when no episode is running, before the environment changes.
    template <DifferentiablePolicy Policy>
    double run(const Policy& policy, std::size_t steps, double gamma, std::span<const double> exploration = {}) {
        constexpr const char* who = "ClosedLoop::run";
        if (steps == 0) detail::throw_invalid(who, "steps", 0.0, ">= 1");
        if (!(gamma >= 0.0 && gamma <= 1.0)) detail::throw_invalid(who, "gamma", gamma, "in [0, 1]");
        if (!exploration.empty() && exploration.size() < steps)
            detail::throw_invalid(who, "exploration.size()", static_cast<double>(exploration.size()),
                                  "0 or at least steps = " + std::to_string(steps));
        if (!env_->running()) throw std::logic_error("traad: ClosedLoop::run: no episode is running (reset first)");
        gamma_ = gamma;
        recorded_ = 0;
        rewards_.clear();  // keeps its capacity
        interval_ = memory_ == ClosedLoopMemory::store_states ? steps : ceil_sqrt(steps);
        checkpoints_used_ = 0;
        if (memory_ == ClosedLoopMemory::checkpoints) actions_.resize(steps);
        double J = 0.0, discount = 1.0;
        for (std::size_t k = 0; k < steps && env_->running(); ++k) {
            const double a = policy.action(env_->last().observation) + (exploration.empty() ? 0.0 : exploration[k]);
            if (memory_ == ClosedLoopMemory::store_states) {
                // Records are reused from run to run: their vectors keep their capacity.
                if (k == records_.size()) records_.emplace_back();
                record_current(records_[k], a);
            } else {
                actions_[k] = a;
                if (k % interval_ == 0) {
                    if (checkpoints_used_ == checkpoints_.size()) checkpoints_.emplace_back();
                    Checkpoint& cp = checkpoints_[checkpoints_used_++];
                    record_current(cp.record, a);
                    cp.random = env_->random();  // positioned after this step's noise
                }
            }
            ++recorded_;
            rewards_.push_back(env_->step(a).reward);
            J += discount * rewards_.back();
            discount *= gamma;
        }
        return J;
    }

    /// Steps recorded by the last `run` (fewer than asked when the episode ended).
    std::size_t steps() const noexcept { return recorded_; }
    /// r_k of the last run's step k < steps().
    double reward(std::size_t k) const { return rewards_.at(k); }
    /// o_k of the last run's step k < steps() (o_T is the environment's `last()`); only with
    /// `store_states` (std::logic_error with checkpoints, which keep every c-th only).
    std::span<const double> observation(std::size_t k) const {
        if (memory_ != ClosedLoopMemory::store_states)
            throw std::logic_error("traad: ClosedLoop::observation: needs ClosedLoopMemory::store_states");
        return records_.at(k).observation;
    }
    ClosedLoopMemory memory() const noexcept { return memory_; }
    /// Steps between checkpoints in the last run (⌈√T⌉ with checkpoints; T when every state is stored).
    std::size_t checkpoint_interval() const noexcept { return interval_; }
    /// Bytes the recording holds (records, checkpoints, actions; their capacity).
    std::size_t recording_bytes() const noexcept {
        std::size_t bytes = records_.capacity() * sizeof(Record) + segment_.capacity() * sizeof(Record) +
                            checkpoints_.capacity() * sizeof(Checkpoint) + actions_.capacity() * sizeof(double);
        for (const Record& r : records_) bytes += heap_bytes(r);
        for (const Record& r : segment_) bytes += heap_bytes(r);
        for (const Checkpoint& cp : checkpoints_) bytes += heap_bytes(cp.record);
        return bytes;
    }

    /// Adds ∂J/∂θ of the last `run` into `gradient` (policy.parameter_count() values). The
    /// policy must be the one `run` used. With `terminal_observation_gradient` (empty, or one
    /// value per observation entry) the objective is J + gᵀo_T, o_T the observation after the
    /// last step: a term c(o_T) of the caller (e.g. γ^T V(o_T), a critic's bootstrap) enters
    /// through its gradient g = ∂c/∂o_T. Throws InvalidArgument for a wrong size,
    /// std::logic_error before any run.
    template <DifferentiablePolicy Policy>
    void gradient(const Policy& policy, Eigen::Ref<Eigen::VectorXd> gradient,
                  std::span<const double> terminal_observation_gradient = {}) {
        if (recorded_ == 0) throw std::logic_error("traad: ClosedLoop::gradient: no run recorded");
        if (static_cast<std::size_t>(gradient.size()) != policy.parameter_count())
            detail::throw_invalid("ClosedLoop::gradient", "gradient.size()", static_cast<double>(gradient.size()),
                                  std::to_string(policy.parameter_count()) + " (the policy's parameters)");
        if (!terminal_observation_gradient.empty() && terminal_observation_gradient.size() != env_->observation_size())
            detail::throw_invalid("ClosedLoop::gradient", "terminal_observation_gradient.size()",
                                  static_cast<double>(terminal_observation_gradient.size()),
                                  "0 or the observation size " + std::to_string(env_->observation_size()));
        const std::size_t n = env_->settings().vehicles;
        lambda_.resize(n);  // ∂J/∂s_{k+1}
        std::fill(lambda_.x.begin(), lambda_.x.end(), 0.0);
        std::fill(lambda_.v.begin(), lambda_.v.end(), 0.0);
        double mu = 0.0;                                 // ∂J/∂u_k
        g_obs_.assign(env_->observation_size(), 0.0);    // ∂J/∂o_{k+1}; ∂J/∂o_T = the caller's terminal gradient
        std::copy(terminal_observation_gradient.begin(), terminal_observation_gradient.end(), g_obs_.begin());
        g_policy_obs_.assign(g_obs_.size(), 0.0);
        const auto backward = [&](const Record& rec, std::size_t k) {
            adjoint_.apply(*env_, rec.state, rec.action, rec.previous_command, rec.noise, rec.k,
                           std::pow(gamma_, static_cast<double>(k)), lambda_, mu, g_obs_);
            policy.vjp(rec.observation, adjoint_.d_action(), g_policy_obs_, gradient);
            lambda_ = adjoint_.d_state();
            mu = adjoint_.d_previous_command();
            std::swap(g_obs_, g_policy_obs_);
        };
        if (memory_ == ClosedLoopMemory::store_states) {
            for (std::size_t k = recorded_; k-- > 0;) backward(records_[k], k);
            return;
        }
        for (std::size_t j = checkpoints_used_; j-- > 0;) {
            const std::size_t first = j * interval_;
            const std::size_t count = std::min(interval_, recorded_ - first);
            recompute_segment(checkpoints_[j], first, count);
            for (std::size_t m = count; m-- > 0;) backward(segment_[m], first + m);
        }
    }

private:
    struct Record {
        TrafficState<double> state;
        std::vector<double> noise;
        std::vector<double> observation;
        std::size_t k = 0;
        double previous_command = 0.0;
        double action = 0.0;
    };
    struct Checkpoint {
        Record record;
        EnvRandom random;  // the environment's generator after the record's noise was drawn
    };

    static std::size_t ceil_sqrt(std::size_t t) {
        auto c = static_cast<std::size_t>(std::sqrt(static_cast<double>(t)));
        while (c * c < t) ++c;
        while (c > 1 && (c - 1) * (c - 1) >= t) --c;
        return c;
    }
    static std::size_t heap_bytes(const Record& r) {
        return (r.state.x.capacity() + r.state.v.capacity() + r.noise.capacity() + r.observation.capacity()) *
               sizeof(double);
    }

    // The environment's current step (before it is taken) with action a.
    void record_current(Record& rec, double a) const {
        rec.state = env_->state();
        rec.noise = env_->noise();
        rec.k = env_->total_steps();
        rec.previous_command = env_->previous_command();
        rec.observation = env_->last().observation;  // o_k
        rec.action = a;
    }

    // segment_[0 … count) = the records of steps first … first + count − 1 of the run, from the
    // checkpoint at `first`: the same transitions (`transition_from` = `step`, bit for bit) and
    // the same noise (`draw_noise` from the generator the checkpoint copied) as the run's.
    void recompute_segment(const Checkpoint& cp, std::size_t first, std::size_t count) {
        if (segment_.size() < count) segment_.resize(count);
        segment_[0] = cp.record;
        random_ = cp.random;
        for (std::size_t m = 1; m < count; ++m) {
            const Record& from = segment_[m - 1];
            Record& rec = segment_[m];
            env_->transition_from(from.state, from.action, from.previous_command, from.noise, from.k, transition_);
            rec.state = transition_.state;
            env_->draw_noise(random_, rec.noise);
            rec.k = from.k + 1;
            rec.previous_command = transition_.command;
            rec.observation = transition_.observation;
            rec.action = actions_[first + m];
        }
    }

    Env* env_;
    ClosedLoopMemory memory_;
    double gamma_ = 1.0;
    std::size_t recorded_ = 0;
    std::size_t interval_ = 1;
    std::vector<Record> records_;          // store_states: every step of the last run
    std::vector<Checkpoint> checkpoints_;  // checkpoints: steps 0, c, 2c, … (checkpoints_used_ of them)
    std::size_t checkpoints_used_ = 0;
    std::vector<double> actions_;          // checkpoints: a_k of every step
    std::vector<double> rewards_;          // r_k of every step
    std::vector<Record> segment_;          // checkpoints: the recomputed steps of one segment
    EnvRandom random_;
    typename Env::template Transition<double> transition_;
    TransitionAdjoint<Env> adjoint_;
    TrafficState<double> lambda_;
    std::vector<double> g_obs_, g_policy_obs_;
};

}  // namespace traad
