#pragma once
/// \file
/// `FigureEightEnv<Road>`: FLOW's figure-eight environment (`AccelEnv` on its `FigureEightNetwork`,
/// settings of its `singleagent_figure_eight` example), templated over the road:
///
///     road      a closed single-lane loop of length ℓ that crosses itself (FLOW: ring radius 30 m,
///               ℓ ≈ 417 m); at the crossing the road supplies a virtual leader
///     reset     N = 14 vehicles (13 humans, vehicle 0 controlled), standing: on a road with
///               `flow_start` (`FigureEight`) FLOW's own start by default (`FigureEightStart::flow`:
///               ℓ/N apart from the foot of straight A, the controlled vehicle placed last); with
///               `FigureEightStart::half_spacing`, and on every other road, evenly spaced,
///               x_i = (N − 1 − i) ℓ / N, or placed by a road with `evenly_spaced(N, speed)`
///               (`FigureEight`: half a spacing off the crossing, x_i = (N − 1 − i + ½) ℓ / N)
///     episode   1500 steps of 0.1 s, no warm-up; action in [−3, 3] m/s²; human noise σ = 0.2 m/s²
///     observe   o = [v_0 / 30, …, v_{N−1} / 30, x̂_0 / ℓ, …, x̂_{N−1} / ℓ]  (2N = 28 values;
///               x̂ = x − ℓ ⌊x / ℓ⌋, the position along the loop, ∂x̂/∂x = 1)
///     reward    FLOW's desired_velocity with target 20 m/s (`DesiredVelocity`), or any objective
///
/// The road is a template argument so that the environment works with any closed loop that
/// keeps the road contract (road/leaders.hpp: `leaders`, `validate`) and has `length()` (m):
/// `FigureEightEnv<FigureEight>` (road/figure_eight.hpp) is FLOW's figure-eight with its
/// crossing and virtual leaders; a `RingRoad` of the same length is the same scenario without
/// the crossing. FLOW orders its observation by vehicle id;
/// traad orders it by vehicle index (0 = front-most at reset).

#include <cmath>
#include <concepts>
#include <cstddef>
#include <span>
#include <string>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"
#include "traad/env/traffic_env.hpp"
#include "traad/objectives/fuel.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// Where a figure-eight episode starts (file comment, "reset").
enum class FigureEightStart {
    half_spacing,  ///< evenly spaced, half a spacing off the crossing (`evenly_spaced`)
    flow           ///< FLOW's uniform start from the foot of straight A (`FigureEight::flow_start`)
};

/// The figure-eight scenario over a closed-loop road of fixed geometry (file comment).
template <class RoadType>
struct FigureEightScenario {
    using Road = RoadType;

    Road road;                          ///< the loop (the same for every episode)
    EnvSettings env = flow_settings();  ///< vehicles, time step, horizon, bounds, noise, IDM, gating
    double speed_scale = 30.0;          ///< the observation's speed scale: FLOW's speed limit, m/s
    /// The vehicles' places at reset: FLOW's start wherever the road can place it.
    FigureEightStart start = has_flow_start ? FigureEightStart::flow : FigureEightStart::half_spacing;

    /// FLOW's figure-eight settings: 14 vehicles, vehicle 0 controlled, dt = 0.1 s, no warm-up,
    /// horizon 1500, action in [−3, 3] m/s², noise 0.2 m/s².
    static EnvSettings flow_settings() {
        EnvSettings s;
        s.vehicles = 14;
        s.controlled = 0;
        s.dt = 0.1;
        s.warmup_steps = 0;
        s.horizon = 1500;
        s.action = {-3.0, 3.0};
        s.noise = 0.2;
        return s;
    }

    const EnvSettings& settings() const noexcept { return env; }

    /// Throws InvalidArgument unless the settings are valid, the speed scale is > 0, the N
    /// vehicles fit the loop with positive gaps and, for FLOW's start, the road has `flow_start`.
    void validate() const {
        constexpr const char* ctx = "FigureEightScenario";
        traad::validate(env, ctx);
        detail::require_positive(ctx, "speed_scale", speed_scale);
        if (start == FigureEightStart::flow && !has_flow_start)
            throw InvalidArgument(std::string(ctx) +
                                  ": start = FigureEightStart::flow, expected FigureEightStart::half_spacing "
                                  "(this road has no flow_start; FigureEight has)");
        const double gap = road.length() / static_cast<double>(env.vehicles) - env.idm.length;
        if (!(gap > 0.0))
            detail::throw_invalid(ctx, "initial gap (road.length() / vehicles - length)", gap,
                                  "> 0 (the vehicles must fit)");
    }

    Road make_road(EnvRandom&) const { return road; }

    /// Whether the road can place FLOW's start (`FigureEight::flow_start`).
    static constexpr bool has_flow_start = requires(const Road& r, std::size_t n) {
        { r.flow_start(n, 0.0) } -> std::convertible_to<TrafficState<double>>;
    };

    /// N vehicles evenly spaced around the loop, standing. A road with a crossing places them
    /// itself (`r.evenly_spaced(N, 0)`; `FigureEight` puts them half a spacing off the
    /// crossing, since x_i = (N − 1 − i) ℓ / N with N even would put two vehicles inside it).
    TrafficState<double> initial_state(const Road& r, EnvRandom&) const {
        const std::size_t n = env.vehicles;
        if constexpr (has_flow_start)
            if (start == FigureEightStart::flow) return r.flow_start(n, 0.0);
        if constexpr (requires { { r.evenly_spaced(n, 0.0) } -> std::convertible_to<TrafficState<double>>; })
            return r.evenly_spaced(n, 0.0);
        TrafficState<double> s(n);
        for (std::size_t i = 0; i < n; ++i)
            s.x[i] = static_cast<double>(n - 1 - i) * r.length() / static_cast<double>(n);
        return s;
    }

    std::size_t observation_size() const noexcept { return 2 * env.vehicles; }

    /// FLOW's [v_i / 30 …, x̂_i / ℓ …], any scalar S.
    template <class S>
    void observe(const Road& r, const TrafficState<S>& s, double, const Leaders<S>&, std::size_t,
                 std::span<S> out) const {
        const std::size_t n = s.size();
        const double length = r.length();
        for (std::size_t i = 0; i < n; ++i) {
            out[i] = s.v[i] / speed_scale;
            const S along = s.x[i] - length * std::floor(value_of(s.x[i]) / length);  // ∂x̂/∂x = 1
            out[n + i] = along / length;
        }
    }

    /// g · ∂o/∂s of `observe`: ∂o_i/∂v_i = 1/30, ∂o_{N+i}/∂x_i = 1/ℓ (∂x̂/∂x = 1), added into
    /// g_state; the observation does not read the leaders.
    void observe_vjp(const Road& r, const TrafficState<double>& s, double, const Leaders<double>&, std::size_t,
                     std::span<const double> g, TrafficState<double>& g_state, LeadersAdjoint&) const {
        const std::size_t n = s.size();
        const double length = r.length();
        for (std::size_t i = 0; i < n; ++i) {
            g_state.v[i] += g[i] / speed_scale;
            g_state.x[i] += g[n + i] / length;
        }
    }
};

/// FLOW's figure-eight environment over `Road`; the reward and the fuel model are choices.
template <class Road, Objective Reward = DesiredVelocity, FuelModel Fuel = PowerDemandFuel>
using FigureEightEnv = TrafficEnv<FigureEightScenario<Road>, Reward, Fuel>;

}  // namespace traad
