#pragma once
/// \file
/// The contract of traad's differentiable RL environments (the tables are in
/// docs/environments.md) and the types they exchange.
///
/// `Environment`: one controlled vehicle among simulated traffic, one scalar action (its
/// acceleration, m/s²) per step.
///
/// | expression          | result               | semantics                                                      |
/// |---------------------|----------------------|----------------------------------------------------------------|
/// | `e.reset(seed)`     | `const StepResult&`  | new episode from `seed` (warm-up included); observation, info  |
/// | `e.step(a)`         | `const StepResult&`  | one step with action a; throws unless an episode is running    |
/// | `e.last()`          | `const StepResult&`  | the result of the last reset or step                           |
/// | `e.running()`       | `bool`               | an episode is running (reset, neither terminated nor truncated)|
/// | `e.observation_size()` | `std::size_t`     | length of `StepResult::observation`                            |
/// | `e.action_bounds()` | `ActionBounds`       | the action is clipped to [low, high] (m/s²)                    |
///
/// A `StepResult` reference stays valid (and its buffers keep their capacity) until the next
/// call of `reset` or `step` on the same environment.
///
/// `Scenario`: what a road-specific scenario gives `TrafficEnv` (env/traffic_env.hpp).
///
/// | expression                               | semantics                                                  |
/// |------------------------------------------|------------------------------------------------------------|
/// | `Sc::Road`                               | the road type (RingRoad, OpenLane, a figure-eight, …)       |
/// | `sc.settings()`                          | `const EnvSettings&`: vehicles, time step, horizon, bounds… |
/// | `sc.validate()`                          | throws InvalidArgument naming a bad field                  |
/// | `sc.make_road(rng)`                      | the road of a new episode (may draw from `EnvRandom& rng`) |
/// | `sc.initial_state(road, rng)`            | `TrafficState<double>` of `settings().vehicles` vehicles   |
/// | `sc.observation_size()`                  | length of the observation                                  |
/// | `sc.observe(road, s, t, leaders, c, out)`| writes the observation of state s (leaders of s at time t, |
/// |                                          | controlled vehicle c) into `std::span<S> out`, any scalar S|
///
/// `ObservationAdjoint` (optional; `ClosedLoop`'s backward step needs it): the scenario's
/// hand-derived vector-Jacobian product of `observe`,
/// `sc.observe_vjp(road, s, t, leaders, c, g, g_state, g_leaders)` adds g · ∂o/∂s into the
/// `TrafficState<double>` g_state and g · ∂o/∂(spacing, v_lead) into the `LeadersAdjoint`
/// g_leaders (O values of g; the leaders' part reaches the state by `add_leaders_adjoint`).

#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/core/random.hpp"
#include "traad/models/idm.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// The closed interval the action is clipped to, m/s².
struct ActionBounds {
    double low;   ///< m/s²
    double high;  ///< m/s²
};

/// The paper's gating: the learned acceleration is used only while the safety expert (IDM with
/// the same leader, no noise) does not brake; otherwise the expert's command is applied as is.
struct Gating {
    bool enabled = false;    ///< apply the expert's command when it brakes
    double threshold = 0.0;  ///< m/s²: the expert brakes when a_expert < threshold (+inf: it always drives)
};

/// FLOW's safety layer: SUMO's speed mode "obey safe speed" (FLOW's default speed mode,
/// right_of_way, includes it). The controlled vehicle's command is capped so that its next speed
/// does not exceed SUMO's Krauss safe speed behind its leader (models/krauss.hpp,
/// `Krauss::safe_speed`): the speed from which braking at `decel` after the reaction time `tau`
/// stops `min_gap` behind a leader that itself brakes at `decel`. Defaults are FLOW's
/// `SumoCarFollowingParams` (flow/core/params.py): decel = 4.5 m/s², tau = 1 s, min_gap = 2.5 m.
struct SafeSpeed {
    bool enabled = false;   ///< cap the command at the safe speed
    double decel = 4.5;     ///< b, m/s²: the braking rate the rule assumes (for both vehicles)
    double tau = 1.0;       ///< τ, s: the reaction time
    double min_gap = 2.5;   ///< s0, m: the gap the safe speed keeps to a standing leader
};

/// Settings every `TrafficEnv` shares; each scenario sets its own defaults.
struct EnvSettings {
    std::size_t vehicles = 22;    ///< N: the humans plus the one controlled vehicle
    std::size_t controlled = 0;   ///< index of the controlled vehicle (0 = front-most)
    double dt = 0.1;              ///< time step, s
    std::size_t warmup_steps = 0;  ///< steps run in `reset` with the expert driving the controlled vehicle
    std::size_t horizon = 1000;   ///< steps per episode after the warm-up (then `truncated`)
    ActionBounds action{-1.0, 1.0};  ///< m/s²
    double noise = 0.2;           ///< σ of the humans' acceleration noise, m/s²: a += √dt · σ · ξ, ξ ~ N(0, 1)
    IdmParameters<double> idm = flow_controller_idm();  ///< the humans' model and the safety expert
    Gating gating{};
    SafeSpeed safe_speed{};  ///< FLOW's safe-speed cap, applied after the clip and the gate

    /// FLOW's IDMController: the highway set with s* floored at s0 (the speed term max(0, ·)).
    static IdmParameters<double> flow_controller_idm() {
        auto p = IdmParameters<double>::flow_highway();
        p.floor_interaction = true;
        return p;
    }
};

/// Throws InvalidArgument (naming the field, its value and what was expected) unless the
/// settings are usable: N >= 1, controlled < N, dt finite > 0, horizon >= 1, finite bounds with
/// low <= high, noise finite >= 0, a threshold that is not NaN, valid IDM parameters, and a
/// safe-speed layer with decel and tau finite > 0 and min_gap finite >= 0 (checked whether
/// enabled or not).
inline void validate(const EnvSettings& s, std::string_view context) {
    if (s.vehicles == 0) detail::throw_invalid(context, "vehicles", 0.0, "at least 1");
    if (s.controlled >= s.vehicles)
        detail::throw_invalid(context, "controlled", static_cast<double>(s.controlled),
                              "an index below vehicles = " + std::to_string(s.vehicles));
    detail::require_positive(context, "dt", s.dt);
    if (s.horizon == 0) detail::throw_invalid(context, "horizon", 0.0, "at least 1 step");
    detail::require_finite(context, "action.low", s.action.low);
    detail::require_finite(context, "action.high", s.action.high);
    if (!(s.action.low <= s.action.high))
        detail::throw_invalid(context, "action.high", s.action.high,
                              ">= action.low = " + detail::format_number(s.action.low));
    detail::require_non_negative(context, "noise", s.noise);
    if (std::isnan(s.gating.threshold))
        detail::throw_invalid(context, "gating.threshold", s.gating.threshold, "a number (+inf: the expert drives)");
    detail::require_positive(context, "safe_speed.decel", s.safe_speed.decel);
    detail::require_positive(context, "safe_speed.tau", s.safe_speed.tau);
    detail::require_non_negative(context, "safe_speed.min_gap", s.safe_speed.min_gap);
    [[maybe_unused]] const Idm<double> check{s.idm};  // throws naming the IDM field
}

/// What a step reports besides the observation and reward.
struct StepInfo {
    bool collision = false;             ///< a gap became <= 0 in this step (the episode terminates)
    std::size_t collision_vehicle = 0;  ///< the follower whose gap became <= 0 (when `collision`)
    std::vector<double> fuel;           ///< g_i of every vehicle over the step, gal/s (the env's fuel model)
    TrafficState<double> state;         ///< the lane's traffic state after the step: x_i (m), v_i (m/s)
    double time = 0.0;                  ///< simulated time after the step, s (the warm-up included)
    double action = 0.0;                ///< the action as given, m/s²
    double applied_action = 0.0;        ///< u_t: the action clipped to the bounds, or the expert's command, then capped, m/s²
    double expert_action = 0.0;         ///< the safety expert's command before the step, m/s²
    bool gated = false;                 ///< the expert's command was chosen (the paper's gate)
    bool capped = false;                ///< the safe-speed layer lowered the command (v'_c = the safe speed)
};

/// The outcome of `reset` or `step`, with the exact one-step gradients w.r.t. the action a.
struct StepResult {
    std::vector<double> observation;             ///< o'
    double reward = 0.0;                         ///< r (0 on a collision, as FLOW)
    bool terminated = false;                     ///< a collision ended the episode
    bool truncated = false;                      ///< the horizon was reached
    StepInfo info;
    double d_reward_d_action = 0.0;              ///< ∂r/∂a, reward units per m/s²
    TrafficState<double> d_state_d_action;       ///< ∂x'_i/∂a (s²) and ∂v'_i/∂a (s)
    std::vector<double> d_observation_d_action;  ///< ∂o'_k/∂a
};

/// An RL environment with one scalar action (table in the file comment).
template <class E>
concept Environment = requires(E& e, const E& ce, std::uint64_t seed, double a) {
    { e.reset(seed) } -> std::same_as<const StepResult&>;
    { e.step(a) } -> std::same_as<const StepResult&>;
    { ce.last() } -> std::same_as<const StepResult&>;
    { ce.running() } -> std::same_as<bool>;
    { ce.observation_size() } -> std::convertible_to<std::size_t>;
    { ce.action_bounds() } -> std::same_as<ActionBounds>;
};

/// A road-specific scenario for `TrafficEnv` (table in the file comment).
template <class Sc>
concept Scenario = requires(const Sc& sc, EnvRandom& rng, const typename Sc::Road& road,
                            const TrafficState<double>& s, const Leaders<double>& leaders, std::span<double> out) {
    typename Sc::Road;
    { sc.settings() } -> std::convertible_to<const EnvSettings&>;
    sc.validate();
    { sc.make_road(rng) } -> std::same_as<typename Sc::Road>;
    { sc.initial_state(road, rng) } -> std::same_as<TrafficState<double>>;
    { sc.observation_size() } -> std::convertible_to<std::size_t>;
    sc.observe(road, s, 0.0, leaders, std::size_t{0}, out);
};

/// A scenario with the observation's VJP `observe_vjp` (file comment).
template <class Sc>
concept ObservationAdjoint =
    Scenario<Sc> && requires(const Sc& sc, const typename Sc::Road& road, const TrafficState<double>& s,
                             const Leaders<double>& leaders, std::span<const double> g, TrafficState<double>& g_state,
                             LeadersAdjoint& g_leaders) {
        sc.observe_vjp(road, s, 0.0, leaders, std::size_t{0}, g, g_state, g_leaders);
    };

}  // namespace traad
