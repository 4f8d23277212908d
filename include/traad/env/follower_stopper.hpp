#pragma once
/// \file
/// `FollowerStopper<Env>`: the hand-designed wave-dampening controller of Stern et al. 2018
/// ("Dissipation of stop-and-go waves via control of autonomous vehicles", Transp. Res. C 89),
/// as a `run_episode` controller (env/episode_metrics.hpp) for any `TrafficEnv`.
///
/// With the controlled vehicle's gap Δx (its road spacing minus the vehicle length, m), its
/// speed v and its leader's speed v_L (m/s), Δv₋ = min(v_L − v, 0) and the desired speed U:
///
///     Δx_k  = Δx⁰_k + Δv₋² / (2 d_k),   (Δx⁰_k, d_k) = (4.5, 1.5), (5.25, 1.0), (6.0, 0.5)   m, m/s²
///     w     = min(max(v_L, 0), U)
///     v_cmd = 0                                     Δx <= Δx_1
///             w (Δx − Δx_1) / (Δx_2 − Δx_1)          Δx_1 < Δx <= Δx_2
///             w + (U − w)(Δx − Δx_2) / (Δx_3 − Δx_2)  Δx_2 < Δx <= Δx_3
///             U                                     Δx_3 < Δx
///     a     = (v_cmd − v) / dt                      m/s²; the environment clips it to its bounds
///
/// The commanded speed is continuous in Δx (it ramps from 0 to w to U). The controller reads
/// Δx, v and v_L from the environment itself — `env.state()`, `env.leaders()` and
/// `env.settings()` (controlled index, vehicle length, dt) — not from the observation, so it
/// drives the ring, the lane and the figure-eight (whose crossing supplies virtual leaders) alike.

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// The FollowerStopper's commanded speed v_cmd (m/s, file comment) for gap Δx (m), own speed
/// v, leader speed v_L and desired speed U (m/s). U is not checked here (the class checks it).
inline double follower_stopper_speed(double gap, double v, double v_lead, double desired) noexcept {
    const double dv = std::min(v_lead - v, 0.0);
    const double dx1 = 4.5 + dv * dv / (2.0 * 1.5);
    const double dx2 = 5.25 + dv * dv / (2.0 * 1.0);
    const double dx3 = 6.0 + dv * dv / (2.0 * 0.5);
    const double w = std::min(std::max(v_lead, 0.0), desired);
    if (gap <= dx1) return 0.0;
    if (gap <= dx2) return w * (gap - dx1) / (dx2 - dx1);
    if (gap <= dx3) return w + (desired - w) * (gap - dx2) / (dx3 - dx2);
    return desired;
}

/// What the FollowerStopper needs of an environment: a running `TrafficEnv`'s state, leaders
/// and settings (env/traffic_env.hpp).
template <class E>
concept SensedTrafficEnvironment = Environment<E> && requires(const E& e) {
    { e.state() } -> std::convertible_to<const TrafficState<double>&>;
    { e.leaders() } -> std::convertible_to<const Leaders<double>&>;
    { e.settings() } -> std::convertible_to<const EnvSettings&>;
};

/// The FollowerStopper driving the controlled vehicle of `env` (file comment). Holds a pointer
/// to the environment, which must outlive it; call it as `run_episode`'s controller of that
/// same environment. Copyable; one controller per environment.
template <SensedTrafficEnvironment Env>
class FollowerStopper {
public:
    /// Throws InvalidArgument unless the desired speed U (m/s) is finite and >= 0.
    FollowerStopper(const Env& env, double desired_speed) : env_(&env), desired_(desired_speed) {
        detail::require_non_negative("FollowerStopper", "desired_speed (U, m/s)", desired_speed);
    }

    /// The commanded speed at the environment's current state (after the last reset or step), m/s.
    double commanded_speed() const {
        const EnvSettings& s = env_->settings();
        const std::size_t c = s.controlled;
        const Leaders<double>& leaders = env_->leaders();
        return follower_stopper_speed(leaders.spacing[c] - s.idm.length, env_->state().v[c], leaders.v_lead[c],
                                      desired_);
    }

    /// a = (v_cmd − v) / dt at the environment's current state, m/s² (unclipped).
    double acceleration() const {
        const EnvSettings& s = env_->settings();
        return (commanded_speed() - env_->state().v[s.controlled]) / s.dt;
    }

    /// `acceleration()`: the controller `run_episode` calls. The result of the last reset or
    /// step is not read; the state comes from the environment.
    double operator()(const StepResult&) const { return acceleration(); }

    /// U, m/s.
    double desired_speed() const noexcept { return desired_; }

private:
    const Env* env_;
    double desired_;
};

}  // namespace traad
