#pragma once
/// \file
/// `RingEnv`: FLOW's "stabilizing the ring" (`WaveAttenuationPOEnv` with the settings of its
/// `singleagent_ring` example): 21 noisy IDM humans and 1 controlled vehicle on a single-lane
/// ring whose length is drawn for every episode.
///
///     length    ℓ ~ U{220, …, 270} m (FLOW: random.randint, whole metres) or U[220, 270)
///     reset     N = 22 vehicles, x_i = (N − 1 − i)(ℓ − 50)/N, v_i = 0: FLOW's bunching of 50 m
///               leaves the gap in front of vehicle 0, the controlled one (FLOW's rl_0)
///     warm-up   750 steps of 0.1 s, the controlled vehicle driven by its expert
///     episode   3000 steps; action in [−1, 1] m/s²; human noise σ = 0.2 m/s² (a += √dt σ ξ)
///     observe   o = [v_c / 15, (v_L − v_c) / 15, d_c / ℓ_max]   (m/s, m; ℓ_max = 270 m)
///     reward    FLOW's 4 mean(v)/20 − 4 |ã| (`WaveAttenuationReward`; ã the policy's action clipped
///               to the bounds, not the command a safety layer applied), or any objective, e.g.
///               `DesiredVelocity::ring_equilibrium()`: FLOW's desired_velocity with the target
///               set at every reset to the IDM equilibrium speed at gap ℓ/N − l of that episode's ring
///     safety    none by default; `env.gating` is the paper's gate, `env.safe_speed` FLOW's: its RL
///               vehicle obeys SUMO's safe speed (speed mode right_of_way, FLOW's default)
///
/// d_c is the controlled vehicle's front-to-front spacing to its leader (FLOW's headway
/// (x_L − x_c) mod ℓ). The observation's gradient: ∂o/∂x_c = [0, 0, −1/ℓ_max],
/// ∂o/∂v_c = [1/15, −1/15, 0] (computed by `TrafficEnv` with a dual pass of `observe`).
/// FLOW's example does not clip actions (`clip_actions=False`); traad clips to the bounds.

#include <cmath>
#include <cstddef>
#include <span>
#include <string>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"
#include "traad/env/traffic_env.hpp"
#include "traad/objectives/fuel.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"
#include "traad/road/ring_road.hpp"

namespace traad {

/// The ring scenario; defaults are FLOW's (file comment).
struct RingScenario {
    using Road = RingRoad;

    EnvSettings env = flow_settings();  ///< vehicles, time step, horizon, bounds, noise, IDM, gating
    double length_min = 220.0;          ///< ℓ_min, m
    double length_max = 270.0;          ///< ℓ_max, m (also the observation's spacing scale)
    bool whole_metres = true;           ///< draw ℓ in whole metres (FLOW), else uniformly in [ℓ_min, ℓ_max)
    double bunching = 50.0;             ///< free road left in front of vehicle 0 at reset, m
    double speed_scale = 15.0;          ///< the observation's speed scale, m/s

    /// FLOW's stabilizing-the-ring settings: 22 vehicles, vehicle 0 controlled, dt = 0.1 s,
    /// 750 warm-up steps, horizon 3000, action in [−1, 1] m/s², noise 0.2 m/s².
    static EnvSettings flow_settings() {
        EnvSettings s;
        s.vehicles = 22;
        s.controlled = 0;
        s.dt = 0.1;
        s.warmup_steps = 750;
        s.horizon = 3000;
        s.action = {-1.0, 1.0};
        s.noise = 0.2;
        return s;
    }

    const EnvSettings& settings() const noexcept { return env; }

    /// Throws InvalidArgument unless 0 < ℓ_min <= ℓ_max (finite; with whole metres, a whole metre
    /// between them), bunching >= 0, the speed scale > 0, the settings are valid and the N
    /// vehicles fit the shortest ring with positive gaps.
    void validate() const {
        constexpr const char* ctx = "RingScenario";
        traad::validate(env, ctx);
        detail::require_positive(ctx, "length_min", length_min);
        detail::require_positive(ctx, "length_max", length_max);
        if (!(length_max >= length_min))
            detail::throw_invalid(ctx, "length_max", length_max, ">= length_min = " + detail::format_number(length_min));
        if (whole_metres && !(std::floor(length_max) >= std::ceil(length_min)))
            detail::throw_invalid(ctx, "length_max", length_max, "a whole metre in [length_min, length_max]");
        detail::require_non_negative(ctx, "bunching", bunching);
        detail::require_positive(ctx, "speed_scale", speed_scale);
        const double gap = (length_min - bunching) / static_cast<double>(env.vehicles) - env.idm.length;
        if (!(gap > 0.0))
            detail::throw_invalid(ctx, "initial gap on the shortest ring ((length_min - bunching) / vehicles - length)",
                                  gap, "> 0 (the vehicles must fit)");
    }

    /// The ring of a new episode: ℓ drawn as in the file comment.
    RingRoad make_road(EnvRandom& rng) const {
        if (!whole_metres) return RingRoad{rng.uniform(length_min, length_max)};
        const double lo = std::ceil(length_min);
        const double count = std::floor(length_max) - lo + 1.0;
        return RingRoad{lo + std::floor(rng.uniform() * count)};
    }

    /// N vehicles evenly spaced over ℓ − bunching, standing (FLOW's InitialConfig(bunching=50)).
    TrafficState<double> initial_state(const RingRoad& road, EnvRandom&) const {
        const std::size_t n = env.vehicles;
        const double increment = (road.length() - bunching) / static_cast<double>(n);
        TrafficState<double> s(n);
        for (std::size_t i = 0; i < n; ++i) s.x[i] = static_cast<double>(n - 1 - i) * increment;
        return s;
    }

    static constexpr std::size_t observation_size() noexcept { return 3; }

    /// FLOW's partial observation [v_c / 15, (v_L − v_c) / 15, d_c / ℓ_max], any scalar S.
    template <class S>
    void observe(const RingRoad&, const TrafficState<S>& s, double, const Leaders<S>& leaders, std::size_t c,
                 std::span<S> out) const {
        const S v = s.v[c];
        out[0] = v / speed_scale;
        out[1] = (leaders.v_lead[c] - v) / speed_scale;
        out[2] = leaders.spacing[c] / length_max;
    }

    /// g · ∂o/∂(s, leaders) of `observe`: ∂o/∂v_c = [1, −1, 0]/v_s, ∂o/∂v_lead = [0, 1, 0]/v_s,
    /// ∂o/∂spacing = [0, 0, 1/ℓ_max] (v_s the speed scale), added into g_state and g_leaders.
    void observe_vjp(const Road&, const TrafficState<double>&, double, const Leaders<double>&, std::size_t c,
                     std::span<const double> g, TrafficState<double>& g_state, LeadersAdjoint& g_leaders) const {
        g_state.v[c] += (g[0] - g[1]) / speed_scale;
        g_leaders.v_lead[c] += g[1] / speed_scale;
        g_leaders.spacing[c] += g[2] / length_max;
    }
};

/// FLOW's ring environment; the reward and the fuel model (for `StepInfo::fuel`) are choices.
template <Objective Reward = WaveAttenuationReward, FuelModel Fuel = PowerDemandFuel>
using RingEnv = TrafficEnv<RingScenario, Reward, Fuel>;

}  // namespace traad
