#pragma once
/// \file
/// `LaneEnv`: a platoon on an open single lane behind a prescribed lead vehicle whose speed
/// changes every few seconds — the controlled vehicle sits inside the platoon, as the paper's
/// car in its local lane, and can damp (or amplify) the leader's speed changes for the
/// vehicles behind it. The settings are traad's (FLOW has no such environment).
///
///     leader    speeds u_k ~ U[5, 20) m/s drawn per episode every 10 s, linearly interpolated
///               (`LeaderProfile`); it is not part of the state
///     reset     N = 10 vehicles at the leader's initial speed u_0, each at the IDM equilibrium
///               gap s_e(u_0) behind the one in front; vehicle 2 is controlled
///     episode   1000 steps of 0.1 s, no warm-up; action in [−3, 3] m/s²; human noise σ = 0.2 m/s²
///     observe   o = [v_c / 30, (v_L − v_c) / 30, d_c / 100]   (m/s, m; the leader of the
///               front vehicle is the prescribed one)
///     reward    the paper's R_comb (`CombinedReward`, α = β = 0.5, λ = 0.1), or any objective
///
/// The objectives see every vehicle of the platoon (the prescribed leader is not one of them).

#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"
#include "traad/env/traffic_env.hpp"
#include "traad/models/idm.hpp"
#include "traad/objectives/fuel.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"
#include "traad/road/open_lane.hpp"

namespace traad {

/// The open-lane platoon scenario (file comment).
struct LaneScenario {
    using Road = OpenLane;

    EnvSettings env = default_settings();  ///< vehicles, time step, horizon, bounds, noise, IDM, gating
    double leader_speed_min = 5.0;         ///< the prescribed leader's slowest drawn speed, m/s
    double leader_speed_max = 20.0;        ///< its fastest, m/s (below the IDM's v0)
    double leader_sample_dt = 10.0;        ///< s between the leader's drawn speeds
    double speed_scale = 30.0;             ///< the observation's speed scale, m/s
    double spacing_scale = 100.0;          ///< the observation's spacing scale, m

    /// 10 vehicles, vehicle 2 controlled, dt = 0.1 s, no warm-up, horizon 1000, action in
    /// [−3, 3] m/s², noise 0.2 m/s², FLOW's IDM.
    static EnvSettings default_settings() {
        EnvSettings s;
        s.vehicles = 10;
        s.controlled = 2;
        s.dt = 0.1;
        s.warmup_steps = 0;
        s.horizon = 1000;
        s.action = {-3.0, 3.0};
        s.noise = 0.2;
        return s;
    }

    const EnvSettings& settings() const noexcept { return env; }

    /// Throws InvalidArgument unless 0 < leader_speed_min <= leader_speed_max < v0, the sample
    /// interval and both scales are > 0 (all finite) and the settings are valid.
    void validate() const {
        constexpr const char* ctx = "LaneScenario";
        traad::validate(env, ctx);
        detail::require_positive(ctx, "leader_speed_min", leader_speed_min);
        detail::require_positive(ctx, "leader_speed_max", leader_speed_max);
        if (!(leader_speed_max >= leader_speed_min))
            detail::throw_invalid(ctx, "leader_speed_max", leader_speed_max,
                                  ">= leader_speed_min = " + detail::format_number(leader_speed_min));
        if (!(leader_speed_max < env.idm.desired_speed))
            detail::throw_invalid(ctx, "leader_speed_max", leader_speed_max,
                                  "< the IDM's desired_speed = " + detail::format_number(env.idm.desired_speed));
        detail::require_positive(ctx, "leader_sample_dt", leader_sample_dt);
        detail::require_positive(ctx, "speed_scale", speed_scale);
        detail::require_positive(ctx, "spacing_scale", spacing_scale);
    }

    /// The lane of a new episode: a prescribed leader whose speeds cover warm-up and horizon,
    /// starting one equilibrium spacing ahead of x = 0 (where vehicle 0 starts).
    OpenLane make_road(EnvRandom& rng) const {
        const double duration = static_cast<double>(env.warmup_steps + env.horizon) * env.dt;
        const auto samples = static_cast<std::size_t>(std::ceil(duration / leader_sample_dt)) + 1;
        std::vector<double> speeds(samples);
        for (double& u : speeds) u = rng.uniform(leader_speed_min, leader_speed_max);
        const double spacing = Idm<double>{env.idm}.equilibrium_gap(speeds.front()) + env.idm.length;
        return OpenLane{LeaderProfile{spacing, leader_sample_dt, std::move(speeds)}};
    }

    /// The platoon in equilibrium behind the leader at its initial speed (file comment).
    TrafficState<double> initial_state(const OpenLane& road, EnvRandom&) const {
        const std::size_t n = env.vehicles;
        const double u0 = road.leader().speed(0.0);
        const double spacing = Idm<double>{env.idm}.equilibrium_gap(u0) + env.idm.length;
        TrafficState<double> s(n);
        double x = road.leader().position(0.0);
        for (std::size_t i = 0; i < n; ++i) {
            x -= spacing;
            s.x[i] = x;
            s.v[i] = u0;
        }
        return s;
    }

    static constexpr std::size_t observation_size() noexcept { return 3; }

    /// [v_c / 30, (v_L − v_c) / 30, d_c / 100], any scalar S.
    template <class S>
    void observe(const OpenLane&, const TrafficState<S>& s, double, const Leaders<S>& leaders, std::size_t c,
                 std::span<S> out) const {
        const S v = s.v[c];
        out[0] = v / speed_scale;
        out[1] = (leaders.v_lead[c] - v) / speed_scale;
        out[2] = leaders.spacing[c] / spacing_scale;
    }

    /// g · ∂o/∂(s, leaders) of `observe`: ∂o/∂v_c = [1, −1, 0]/v_s, ∂o/∂v_lead = [0, 1, 0]/v_s,
    /// ∂o/∂spacing = [0, 0, 1/100 m] (v_s the speed scale), added into g_state and g_leaders.
    void observe_vjp(const Road&, const TrafficState<double>&, double, const Leaders<double>&, std::size_t c,
                     std::span<const double> g, TrafficState<double>& g_state, LeadersAdjoint& g_leaders) const {
        g_state.v[c] += (g[0] - g[1]) / speed_scale;
        g_leaders.v_lead[c] += g[1] / speed_scale;
        g_leaders.spacing[c] += g[2] / spacing_scale;
    }
};

/// The open-lane platoon environment; the reward and the fuel model (for `StepInfo::fuel`) are choices.
template <Objective Reward = CombinedReward<>, FuelModel Fuel = PowerDemandFuel>
using LaneEnv = TrafficEnv<LaneScenario, Reward, Fuel>;

}  // namespace traad
