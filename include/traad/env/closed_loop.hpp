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
/// The row vector (λ, μ, γ^k, g) · ∂F/∂(·) of each step comes from forward-mode duals through
/// `TrafficEnv::transition_from` — the environment's own step, gate, cap, clip, road (the
/// figure-eight's changing leader graph, the ring's seam), reward and observation — seeded in
/// chunks of K = 8 of the 2N + 2 inputs: (2N + 2)/8 dual passes of one step per step, exact to
/// round-off. That is O(N²) per step (each pass is O(N)); fine for FLOW's scenarios (N ≤ 22:
/// 6 passes), not yet for N in the thousands. Memory: the states, noise, observations and
/// actions of the T steps, O(T (N + O)) doubles.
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
/// recording. The tests check ∂J/∂θ against forward-mode duals through the same closed loop and
/// against central differences of J, on the ring (gate active, the seam crossed) and the
/// figure-eight.
#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"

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

/// Records a closed-loop segment of one `TrafficEnv` and back-propagates its return (file comment).
template <class Env>
class ClosedLoop {
public:
    static constexpr int chunk = 8;  ///< dual directions per pass of the backward step
    using D = Dual<double, chunk>;

    /// The loop drives `env`, which must outlive it.
    explicit ClosedLoop(Env& env) : env_(&env) {}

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
        double J = 0.0, discount = 1.0;
        for (std::size_t k = 0; k < steps && env_->running(); ++k) {
            // Records are reused from run to run: their vectors keep their capacity.
            if (recorded_ == records_.size()) records_.emplace_back();
            Record& rec = records_[recorded_++];
            rec.state = env_->state();
            rec.noise = env_->noise();
            rec.k = env_->total_steps();
            rec.previous_command = env_->previous_command();
            rec.observation = env_->last().observation;  // o_k
            rec.action = policy.action(rec.observation) + (exploration.empty() ? 0.0 : exploration[k]);
            J += discount * env_->step(rec.action).reward;
            discount *= gamma;
        }
        return J;
    }

    /// Steps recorded by the last `run` (fewer than asked when the episode ended).
    std::size_t steps() const noexcept { return recorded_; }

    /// Adds ∂J/∂θ of the last `run` into `gradient` (policy.parameter_count() values). The
    /// policy must be the one `run` used. Throws InvalidArgument for a wrong size,
    /// std::logic_error before any run.
    template <DifferentiablePolicy Policy>
    void gradient(const Policy& policy, Eigen::Ref<Eigen::VectorXd> gradient) {
        if (recorded_ == 0) throw std::logic_error("traad: ClosedLoop::gradient: no run recorded");
        if (static_cast<std::size_t>(gradient.size()) != policy.parameter_count())
            detail::throw_invalid("ClosedLoop::gradient", "gradient.size()", static_cast<double>(gradient.size()),
                                  std::to_string(policy.parameter_count()) + " (the policy's parameters)");
        const std::size_t n = records_.front().state.size();
        const std::size_t o = records_.front().observation.size();
        lambda_.assign(2 * n, 0.0);  // ∂J/∂s_{k+1}: x then v
        double mu = 0.0;             // ∂J/∂u_k
        g_obs_.assign(o, 0.0);       // ∂J/∂o_{k+1}
        g_inputs_.assign(2 * n + 2, 0.0);
        g_policy_obs_.assign(o, 0.0);
        for (std::size_t k = recorded_; k-- > 0;) {
            step_vjp(records_[k], std::pow(gamma_, static_cast<double>(k)), mu);
            const double g_action = g_inputs_[2 * n];
            policy.vjp(records_[k].observation, g_action, g_policy_obs_, gradient);
            std::copy(g_inputs_.begin(), g_inputs_.begin() + static_cast<std::ptrdiff_t>(2 * n), lambda_.begin());
            mu = g_inputs_[2 * n + 1];
            g_obs_ = g_policy_obs_;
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

    // g_inputs_ = (λ, μ, w, g_obs_) · ∂F/∂(x, v, a, u_prev) at `rec`, w = γ^k, by dual passes.
    void step_vjp(const Record& rec, double w, double mu) {
        const std::size_t n = rec.state.size();
        const std::size_t inputs = 2 * n + 2;
        dual_state_.resize(n);
        for (std::size_t first = 0; first < inputs; first += chunk) {
            const auto seeded = [&](std::size_t j, double value) {
                D d(value);
                if (j >= first && j < first + chunk) d.d[j - first] = 1.0;
                return d;
            };
            for (std::size_t i = 0; i < n; ++i) {
                dual_state_.x[i] = seeded(i, rec.state.x[i]);
                dual_state_.v[i] = seeded(n + i, rec.state.v[i]);
            }
            const D a = seeded(2 * n, rec.action);
            const D previous = seeded(2 * n + 1, rec.previous_command);
            env_->transition_from(dual_state_, a, previous, rec.noise, rec.k, transition_);
            for (int d = 0; d < chunk && first + static_cast<std::size_t>(d) < inputs; ++d) {
                double sum = w * transition_.reward.d[d] + mu * transition_.command.d[d];
                for (std::size_t i = 0; i < n; ++i)
                    sum += lambda_[i] * transition_.state.x[i].d[d] + lambda_[n + i] * transition_.state.v[i].d[d];
                for (std::size_t m = 0; m < g_obs_.size(); ++m) sum += g_obs_[m] * transition_.observation[m].d[d];
                g_inputs_[first + static_cast<std::size_t>(d)] = sum;
            }
        }
    }

    Env* env_;
    double gamma_ = 1.0;
    std::vector<Record> records_;  // records_[0 … recorded_) are the last run's
    std::size_t recorded_ = 0;
    TrafficState<D> dual_state_;
    typename Env::template Transition<D> transition_;
    std::vector<double> lambda_, g_obs_, g_inputs_, g_policy_obs_;
};

}  // namespace traad
