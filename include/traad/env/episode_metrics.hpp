#pragma once
/// \file
/// `run_episode(env, seed, controller)`: one episode of a `TrafficEnv` driven by a
/// controller, summarised in the traffic terms the paper and FLOW report. Over every step of
/// the horizon (the warm-up excluded) and every vehicle i:
///
///     mean speed     v̄ = mean_{t,i} v_i                                    m/s
///     speed std      √(mean_{t,i} v_i² − v̄²)  (all vehicle-steps pooled; Stern et al.'s spread)  m/s
///     fuel economy   Σ v_i dt / Σ g_i dt / 1609                            miles per gallon
///     fuel per km    Σ g_i dt / (Σ v_i dt / 1000)                          gallons per vehicle-km
///     jerk           mean_t |u_t − u_{t−1}| of the controlled vehicle       m/s² per step
///     min headway    min over t of gap_c / v_c with v_c > 0.1 m/s          s (the controlled vehicle)
///     return         Σ_t r_t, and whether a collision ended the episode
///
/// `g_i` is the environment's fuel model (`StepInfo::fuel`), the gap the road's spacing minus
/// the vehicle length. The controller is called as `controller(const StepResult&) -> double`
/// with the result of the previous reset or step.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>

#include "traad/env/environment.hpp"
#include "traad/objectives/rewards.hpp"

namespace traad {

/// What `run_episode` measures (file comment).
struct EpisodeMetrics {
    double mean_speed = 0.0;           ///< m/s
    double speed_std = 0.0;            ///< m/s
    double mpg = 0.0;                  ///< miles per gallon of the whole fleet
    double gallons_per_km = 0.0;       ///< gallons per vehicle-km
    double mean_jerk = 0.0;            ///< mean |u_t − u_{t−1}|, m/s²
    double min_time_headway = std::numeric_limits<double>::infinity();  ///< s
    double episode_return = 0.0;       ///< Σ r_t
    std::size_t steps = 0;             ///< steps after the warm-up
    bool collision = false;
};

/// Runs one episode of `env` from `seed` with `controller`; `on_step(result)` sees every step.
template <Environment Env, class Controller, class OnStep>
EpisodeMetrics run_episode(Env& env, std::uint64_t seed, Controller&& controller, OnStep&& on_step) {
    const StepResult* r = &env.reset(seed);
    const double dt = env.settings().dt;
    const double length = env.settings().idm.length;
    const std::size_t c = env.settings().controlled;
    double sum_v = 0.0, sum_v2 = 0.0, distance = 0.0, fuel = 0.0, jerk = 0.0, samples = 0.0;
    double previous = r->info.applied_action;
    EpisodeMetrics m;
    while (env.running()) {
        r = &env.step(controller(*r));
        on_step(*r);
        for (std::size_t i = 0; i < r->info.state.size(); ++i) {
            const double v = r->info.state.v[i];
            sum_v += v;
            sum_v2 += v * v;
            distance += v * dt;
            fuel += r->info.fuel[i] * dt;
            samples += 1.0;
        }
        m.episode_return += r->reward;
        jerk += std::abs(r->info.applied_action - previous);
        previous = r->info.applied_action;
        ++m.steps;
        m.collision = m.collision || r->info.collision;
        const double v_c = r->info.state.v[c];
        if (v_c > 0.1 && !r->info.collision) {
            // The environment already holds the leaders of the state after this step.
            m.min_time_headway = std::min(m.min_time_headway, (env.leaders().spacing[c] - length) / v_c);
        }
    }
    m.mean_speed = sum_v / samples;
    m.speed_std = std::sqrt(std::max(0.0, sum_v2 / samples - m.mean_speed * m.mean_speed));
    m.mpg = fuel > 0.0 ? distance / fuel / metres_per_mile : std::numeric_limits<double>::infinity();
    m.gallons_per_km = distance > 0.0 ? fuel / (distance / 1000.0) : 0.0;
    m.mean_jerk = jerk / static_cast<double>(m.steps);
    return m;
}

/// `run_episode` without a per-step observer.
template <Environment Env, class Controller>
EpisodeMetrics run_episode(Env& env, std::uint64_t seed, Controller&& controller) {
    return run_episode(env, seed, std::forward<Controller>(controller), [](const StepResult&) {});
}

}  // namespace traad
