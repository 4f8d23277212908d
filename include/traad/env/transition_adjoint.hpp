#pragma once
/// \file
/// `TransitionAdjoint<Env>`: the backward step of one `TrafficEnv` transition in O(N) — the row
/// vector (λ, μ, w, g) · ∂F/∂(s, a, u_prev) of
///
///     (s', u, r, o') = F(s, a, u_prev; ξ, k)        (`TrafficEnv::transition_from`)
///
/// for adjoints λ = ∂J/∂s', μ = ∂J/∂u, the reward's weight w (γ^k in a return) and g = ∂J/∂o',
/// exact to round-off, the humans' noise ξ an input (not differentiated). `ClosedLoop`
/// (env/closed_loop.hpp) runs it once per step, backwards in time.
///
/// Every output of the step reaches the state through a few local inputs per vehicle: vehicle i's
/// update sees (x_i, v_i, spacing_i, v_lead_i) of the road's leaders of s (the controlled vehicle
/// also a), and the road's leaders are x_leader − x_i + offset and v_leader (road/leaders.hpp).
/// So the backward is, with the double step recomputed first (s', ā, u, ã, the leaders of s and s'):
///
///  1. ∂J/∂s' in full:  λ̃_v'_i = λ_v'_i + w (∂R/∂v'_i + ∂R/∂ā_i / dt),  plus g · ∂o'/∂s' (the
///     scenario's `observe_vjp`, its leaders' part by `add_leaders_adjoint` on the leaders of s');
///     μ̃ = μ + w ∂R/∂u,  ∂J/∂ã = w ∂R/∂ã,  ∂J/∂u_prev = w ∂R/∂u_prev (the objective's
///     hand-derived gradient, objectives/rewards.hpp; all 0 after a collision, where r = 0).
///  2. Humans (explicit Euler, x' = x + v dt, v' = max(0, v + (a + ξ) dt), a the humans' model):
///     the local adjoints
///
///         ∂J/∂x_i = λ̃_x'_i,   ∂J/∂v_i = λ̃_x'_i dt + λ̃_v'_i (1 + dt ∂a/∂v) − w ∂R/∂ā_i / dt,
///         ∂J/∂spacing_i = λ̃_v'_i dt ∂a/∂s,   ∂J/∂v_lead_i = λ̃_v'_i dt ∂a/∂v_l
///
///     with the model's partials (models/derivatives.hpp: IDM's hand-derived ones, duals for a
///     model without them); the speed terms are 0 where the clip is
///     active (v'_i = 0, ties included), as explicit_euler.hpp's step Jacobian.
///  3. The controlled vehicle: one forward-mode pass of `TrafficEnv::controlled_step` with 5
///     directions (x_c, v_c, spacing_c, v_lead_c, a) gives ∂(x'_c, v'_c, u, ã)/∂(·) — the expert's
///     command and the safe speed recomputed from them, the gate (∂u/∂a = 0 where the expert's
///     command wins, ∂u/∂s ≠ 0), the cap, the clips — contracted with (λ̃_x'_c, λ̃_v'_c, μ̃, ∂J/∂ã).
///  4. `add_leaders_adjoint` on the leaders of s turns the spacing and leader-speed adjoints into
///     ∂J/∂s: the ring's seam, the figure-eight's leader of this step (projection, stop line),
///     the lane's prescribed leader all follow from the contract.
///
/// The scenario must provide `observe_vjp` (concept `ObservationAdjoint`, env/environment.hpp).
/// Buffers are reused: once warm, `apply` does not allocate.
#include <cmath>
#include <cstddef>
#include <span>
#include <string>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/models/derivatives.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// The O(N) backward step of a `TrafficEnv` transition (file comment).
template <class Env>
class TransitionAdjoint {
public:
    static_assert(ObservationAdjoint<typename Env::ScenarioType>,
                  "TransitionAdjoint needs the scenario's observe_vjp (ObservationAdjoint, env/environment.hpp)");

    /// The step from (s, a, u_prev = `previous`; `noise`, k) of `env`'s current episode, given
    /// λ = ∂J/∂s', μ = ∂J/∂u, the reward's weight w and g = ∂J/∂o': sets `d_state()` = ∂J/∂s,
    /// `d_action()` = ∂J/∂a and `d_previous_command()` = ∂J/∂u_prev. Throws as `transition_from`
    /// does, and InvalidArgument for λ or g of the wrong size.
    void apply(const Env& env, const TrafficState<double>& s, double a, double previous, std::span<const double> noise,
               std::size_t k, double weight, const TrafficState<double>& lambda, double mu,
               std::span<const double> g_observation) {
        constexpr const char* who = "TransitionAdjoint::apply";
        const EnvSettings& set = env.settings();
        const std::size_t n = set.vehicles;
        if (lambda.x.size() != n || lambda.v.size() != n)
            detail::throw_invalid(who, "lambda.size()", static_cast<double>(lambda.x.size()),
                                  std::to_string(n) + " vehicles (x and v)");
        if (g_observation.size() != env.observation_size())
            detail::throw_invalid(who, "g_observation.size()", static_cast<double>(g_observation.size()),
                                  std::to_string(env.observation_size()) + " (the observation's)");
        env.transition_from(s, a, previous, noise, k, tr_);
        const double dt = set.dt;
        const std::size_t c = set.controlled;

        // 1. ∂J/∂s' with the reward's and the observation's terms; μ̃, ∂J/∂ã, ∂J/∂u_prev.
        lambda_ = lambda;
        reward_.reset(n);
        if (!tr_.collision)
            env.reward().add_gradient(
                RewardInput<double>{tr_.state.v, tr_.acceleration, tr_.command, previous, tr_.action}, weight, reward_);
        for (std::size_t i = 0; i < n; ++i) lambda_.v[i] += reward_.d_speed[i] + reward_.d_acceleration[i] / dt;
        const double mu_total = mu + reward_.d_command;
        d_previous_ = reward_.d_previous_command;
        leaders_.reset(n);
        env.scenario().observe_vjp(env.road(), tr_.state, static_cast<double>(k + 1) * dt, tr_.leaders, c,
                                   g_observation, lambda_, leaders_);
        add_leaders_adjoint(tr_.leaders, leaders_, lambda_);

        // 2. The humans' local adjoints (the controlled vehicle's entries are overwritten in 3).
        d_state_.resize(n);
        const double* x_bar = lambda_.x.data();
        const double* v_bar = lambda_.v.data();
        const double* v = s.v.data();
        const double* v_next = tr_.state.v.data();
        const double* spacing = tr_.start_leaders.spacing.data();
        const double* v_lead = tr_.start_leaders.v_lead.data();
        const double* d_acc = reward_.d_acceleration.data();
        double* gx = d_state_.x.data();
        double* gv = d_state_.v.data();
        double* g_spacing = leaders_.spacing.data();
        double* g_v_lead = leaders_.v_lead.data();
        env.human_model().with_kernel([&](const auto kernel) {
            const double len = kernel.length;
            for (std::size_t i = 0; i < n; ++i) {
                const auto p = acceleration_partials(kernel, v[i], v_lead[i], spacing[i] - len);
                // The clip (v' = 0, ties included) selects 0, never multiplies by it: 0·∞ is NaN.
                const bool live = v_next[i] > 0.0;
                const double w = v_bar[i] * dt;
                gx[i] = x_bar[i];
                gv[i] = x_bar[i] * dt + (live ? v_bar[i] + w * p.d_speed : 0.0) - d_acc[i] / dt;
                g_spacing[i] = live ? w * p.d_gap : 0.0;
                g_v_lead[i] = live ? w * p.d_leader_speed : 0.0;
            }
        });

        // 3. The controlled vehicle: one dual pass of its step in (x_c, v_c, spacing_c, v_lead_c, a).
        using D = Dual<double, 5>;
        const double spacing_c = tr_.start_leaders.spacing[c];
        // A free road's spacing (+∞) is a constant: no direction.
        const D spacing_dual = std::isfinite(spacing_c) ? seed<5>(spacing_c, 2) : D(spacing_c);
        const auto u = env.controlled_step(seed<5>(s.x[c], 0), seed<5>(s.v[c], 1), spacing_dual,
                                           seed<5>(tr_.start_leaders.v_lead[c], 3), seed<5>(a, 4));
        double local[5];
        for (int d = 0; d < 5; ++d)
            local[d] = x_bar[c] * u.x.d[d] + v_bar[c] * u.v.d[d] + mu_total * u.command.d[d] +
                       reward_.d_action * u.action.d[d];
        gx[c] = local[0];
        gv[c] = local[1] - d_acc[c] / dt;
        g_spacing[c] = local[2];
        g_v_lead[c] = local[3];
        d_action_ = local[4];

        // 4. The leaders of s: spacing and leader-speed adjoints into ∂J/∂s.
        add_leaders_adjoint(tr_.start_leaders, leaders_, d_state_);
    }

    /// ∂J/∂s of the last `apply` (x part, v part).
    const TrafficState<double>& d_state() const noexcept { return d_state_; }
    /// ∂J/∂a of the last `apply`.
    double d_action() const noexcept { return d_action_; }
    /// ∂J/∂u_prev of the last `apply`.
    double d_previous_command() const noexcept { return d_previous_; }
    /// The double step the last `apply` recomputed (s', ā, u, ã, r, o', the leaders of s and s').
    const typename Env::template Transition<double>& transition() const noexcept { return tr_; }

private:
    typename Env::template Transition<double> tr_;
    RewardGradient reward_;
    TrafficState<double> lambda_;   // ∂J/∂s' with the reward's and the observation's terms
    LeadersAdjoint leaders_;        // of s' (the observation), then of s (the step)
    TrafficState<double> d_state_;  // ∂J/∂s
    double d_action_ = 0.0;
    double d_previous_ = 0.0;
};

}  // namespace traad
