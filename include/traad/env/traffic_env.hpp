#pragma once
/// \file
/// `TrafficEnv<Scenario, Reward, Fuel>`: a differentiable RL environment — one controlled vehicle
/// among noisy IDM humans on the scenario's road — whose `step(a)` returns, besides observation
/// and reward, the exact one-step gradients ∂r/∂a, ∂s'/∂a and ∂o'/∂a.
///
/// One step from state s at time t (vehicle c controlled, leader L(i) and spacing d_i from the road):
///
///     a_i  = IDM(v_i, v_L(i), d_i − l) + √dt σ ξ_i,  ξ_i ~ N(0, 1)      humans i ≠ c (FLOW's noise)
///     a_e  = IDM(v_c, v_L(c), d_c − l)                                  the safety expert (no noise)
///     ã    = clip(a, low, high)                                         the policy's action, as the reward sees it
///     ũ    = a_e   if gating is on and a_e < threshold                  (the paper's gate: the expert brakes)
///            ã     otherwise
///     u    = min(ũ, (v_safe − v_c) / dt)   with the safe-speed layer    (FLOW's "obey safe speed"),
///            ũ                              without it
///              v_safe = Krauss::safe_speed(d_c − l, v_L(c), dt) with the layer's b, τ, s0
///     x'_i = x_i + v_i dt,   v'_i = max(0, v_i + a_i dt)                the paper's explicit Euler (u for c)
///     ā_i  = (v'_i − v_i) / dt                                          the realised acceleration
///     r    = R(v', ā, u, u_prev, ã)   (0 when a gap of s' is <= 0: a collision, which terminates)
///     o'   = observe(s')
///
/// The cap makes v'_c = v_c + u dt <= v_safe: the controlled vehicle's next speed never exceeds
/// the safe speed behind its leader (v_safe = 0 where there is no room to brake, +∞ on a free
/// road). It acts on every command of the controlled vehicle, the warm-up's included.
///
/// Gradients. The action enters through ã (the reward may see it) and u (the controlled
/// vehicle's update):
///
///     ∂ã/∂a  = 1 inside [low, high] (the bounds included: a tie keeps the action), 0 outside it
///     ∂u/∂a  = ∂ã/∂a, but 0 whenever the expert's command is applied or the cap is active
///              (a tie of the cap keeps the action)
///     ∂(x'_c, v'_c)/∂a   by a forward-mode dual through the integrator's own `vehicle_step`
///              (explicit Euler: (0, dt ∂u/∂a), and (0, 0) where the speed clip is active); every
///              other vehicle's entry of ∂s'/∂a is 0 (its update does not see u within the step)
///     ∂r/∂a  = ∂R/∂v'_c ∂v'_c/∂a + ∂R/∂ā_c ∂v'_c/∂a / dt + ∂R/∂u ∂u/∂a + ∂R/∂ã ∂ã/∂a
///              (the objective's hand-derived gradient, objectives/rewards.hpp; 0 on a collision)
///     ∂o'/∂a = (∂o/∂s') (∂s'/∂a)   by one forward-mode dual pass of the scenario's `observe`, its
///              leaders of s' along ∂s'/∂a by the road contract (`leaders_along`, road/leaders.hpp)
///
/// No finite differences are involved. `transition<S>` evaluates the whole step for any scalar,
/// so a dual action gives every derivative of the step at once; the tests check the gradients
/// of `step` against it and against central differences of `step` on copies of the environment.
///
/// Randomness. `reset(seed)` seeds the environment's own `EnvRandom`; the scenario draws its road
/// and initial state from it, then every human's noise is drawn before each step in vehicle
/// order, whatever the action. An episode is therefore a function of the seed and the actions
/// only, and a copy of an environment steps exactly like the original.
///
/// Warm-up. `reset` runs `warmup_steps` steps with the expert driving the controlled vehicle
/// (FLOW lets its simulator drive the RL vehicle then); u_prev of the first step is the last
/// warm-up command (0 without a warm-up). A collision during the warm-up throws CollisionError.
///
/// Episode hook. Before the warm-up, `reset` calls `reward.begin_episode(start)` when the reward
/// is `EpisodeAware` (objectives/rewards.hpp), with start.equilibrium_speed = the humans'
/// equilibrium speed at gap ℓ/N − l of the new road (`Idm::equilibrium_speed`; NaN for a road
/// without `length()` or a model without `equilibrium_speed`). `DesiredVelocity::ring_equilibrium()`
/// takes its target from it.
///
/// Humans. The humans (and the safety expert that gates the controlled vehicle) follow the IDM of
/// the settings (`settings().idm`), unless the scenario has a `human_model()`: any ODE model with
/// double parameters (`Ovm<>`, a model of your own), stepped by the same explicit Euler, its
/// partials in the closed-loop gradients from models/derivatives.hpp. The vehicle length is the
/// model's. `VectorEnv` of a ring with IDM humans is the structure-of-arrays specialisation; any
/// other model runs through the generic vector.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"
#include "traad/integrators/explicit_euler.hpp"
#include "traad/models/idm.hpp"
#include "traad/models/krauss.hpp"
#include "traad/objectives/fuel.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

namespace detail {

// A kernel whose acceleration is a given command: the controlled vehicle's u.
template <class S>
struct CommandKernel {
    double length;
    S command;

    template <class U>
    S acceleration(const U&, const U&, const U&) const {
        return command;
    }
};

// A model's kernel plus a constant acceleration offset: a human driver's noise for one step.
template <class Kernel>
struct NoisyKernel {
    Kernel base;
    double length;
    double noise;

    template <class U>
    auto acceleration(const U& v, const U& v_lead, const U& gap) const {
        return base.acceleration(v, v_lead, gap) + noise;
    }
};

// clip(a, low, high); a tie keeps a, its derivative included (the library's max/min rule).
template <class S>
S clip_action(const S& a, double low, double high) {
    if (a < low) return S(low);
    if (a > high) return S(high);
    return a;
}

// The Krauss model whose safe speed is the safe-speed layer's (only b, τ and s0 enter it; b_e = b,
// σ = 0). The settings were validated, so the constructor does not throw.
inline Krauss<double> safe_speed_model(const SafeSpeed& layer, double length) {
    KraussParameters<double> p = KraussParameters<double>::deterministic();
    p.deceleration = layer.decel;
    p.emergency_deceleration = layer.decel;
    p.tau = layer.tau;
    p.min_gap = layer.min_gap;
    p.length = length;
    return Krauss<double>{p};
}

/// The humans' model of a scenario: its `human_model()` when it has one (any ODE model: the OVM,
/// a model of your own), else the IDM with its settings' parameters.
template <class Sc>
auto human_model_of(const Sc& scenario) {
    if constexpr (requires { scenario.human_model(); })
        return scenario.human_model();
    else
        return Idm<double>(scenario.settings().idm);
}

}  // namespace detail

/// One controlled vehicle among human drivers (the IDM unless the scenario says otherwise) on the
/// road of a `Scenario` (file comment).
template <Scenario Sc, Objective Reward, FuelModel Fuel = PowerDemandFuel>
class TrafficEnv {
public:
    using ScenarioType = Sc;
    using Road = typename Sc::Road;
    /// The humans' (and the safety expert's) car-following model: the scenario's `human_model()`,
    /// by default the IDM of its settings (file comment).
    using Human = decltype(detail::human_model_of(std::declval<const Sc&>()));
    static_assert(OdeModel<Human> && std::is_same_v<typename Human::Scalar, double>,
                  "TrafficEnv: the humans' model must be an ODE model with double parameters (explicit Euler "
                  "steps it; its partials come from models/derivatives.hpp)");

    /// Everything one step produces, for a scalar S: double, or a dual whose derivatives are
    /// those with respect to the action (the state before the step is a constant).
    template <class S>
    struct Transition {
        TrafficState<S> state;             ///< s'
        std::vector<S> acceleration;       ///< ā_i = (v'_i − v_i)/dt, m/s²
        std::vector<S> observation;        ///< o'
        Leaders<S> leaders;                ///< the road's leaders in s'
        Leaders<S> start_leaders;          ///< the road's leaders of the state it started from (`transition_from`)
        S command{};                       ///< u, m/s²
        S action{};                        ///< ã = clip(a, low, high), m/s²
        S reward{};                        ///< r (0 after a collision)
        double expert = 0.0;               ///< a_e, m/s²
        bool gated = false;                ///< ũ = a_e (the gate)
        bool capped = false;               ///< u = (v_safe − v_c)/dt < ũ (the safe-speed layer)
        bool collision = false;            ///< some gap of s' is <= 0
        std::size_t collision_vehicle = 0;  ///< the first such follower
    };

    /// Throws InvalidArgument (from the scenario's `validate` or `validate(EnvSettings)`, naming
    /// the field) before anything is built. `reset` must be called before the first `step`.
    explicit TrafficEnv(Sc scenario = Sc{}, Reward reward = Reward{}, Fuel fuel = Fuel{})
        : scenario_(validated(std::move(scenario))),
          settings_(scenario_.settings()),
          reward_(std::move(reward)),
          fuel_(std::move(fuel)),
          human_(detail::human_model_of(scenario_)),
          safe_model_(detail::safe_speed_model(settings_.safe_speed, human_.length())),
          euler_(settings_.dt),
          noise_scale_(settings_.noise * std::sqrt(settings_.dt)) {}

    /// Starts an episode from `seed`: the scenario's road and initial state, the reward's episode
    /// hook (file comment), then the warm-up.
    /// Throws CollisionError if the warm-up collides (no episode is running then).
    const StepResult& reset(std::uint64_t seed) {
        running_ = false;
        rng_.seed(seed);
        Road road = scenario_.make_road(rng_);
        TrafficState<double> initial = scenario_.initial_state(road, rng_);
        if (initial.size() != settings_.vehicles)
            detail::throw_invalid("TrafficEnv::reset", "initial_state().size()", static_cast<double>(initial.size()),
                                  "settings().vehicles = " + std::to_string(settings_.vehicles));
        road.validate(initial, length(), 0.0, "TrafficEnv::reset: initial state");
        if constexpr (EpisodeAware<Reward>) reward_.begin_episode(episode_start(road));
        road_.emplace(std::move(road));
        state_ = std::move(initial);
        total_steps_ = 0;
        episode_steps_ = 0;
        previous_command_ = 0.0;
        road_->leaders(state_, time(), leaders_);
        begin_step();
        for (std::size_t k = 0; k < settings_.warmup_steps; ++k) {
            advance(current(), 0.0, /*expert_drives=*/true, now_);
            if (now_.collision)
                throw CollisionError("TrafficEnv::reset: collision during the warm-up: gap of vehicle " +
                                         std::to_string(now_.collision_vehicle) + " <= 0 at t = " +
                                         detail::format_number(time_of(total_steps_ + 1)) + " s",
                                     now_.collision_vehicle, time_of(total_steps_ + 1));
            commit(now_);
        }
        write_reset_result();
        running_ = true;
        return result_;
    }

    /// One step with action `a` (m/s², clipped to `action_bounds()`). Throws InvalidArgument for
    /// a non-finite action and std::logic_error when no episode is running, before anything
    /// changes; NumericalError if the step produced a non-finite state (nothing changes then).
    const StepResult& step(double a) {
        require_running("step");
        if (!std::isfinite(a))
            detail::throw_invalid("TrafficEnv::step", "action", a,
                                  "a finite acceleration in m/s^2 (out-of-bounds values are clipped)");
        transition(a, now_);
        const std::size_t n = state_.size();
        const std::size_t c = settings_.controlled;
        const double dt = settings_.dt;

        // ∂ã/∂a, ∂u/∂a and ∂(x'_c, v'_c)/∂a: one dual pass through the controlled vehicle's update.
        const auto d = controlled_update(current(), seed<1>(a, 0), false);
        const double du = d.command.d[0];
        const double dclip = d.action.d[0];
        const double dv = d.v.d[0];
        StepResult& r = result_;
        r.d_state_d_action.resize(n);
        std::fill(r.d_state_d_action.x.begin(), r.d_state_d_action.x.end(), 0.0);
        std::fill(r.d_state_d_action.v.begin(), r.d_state_d_action.v.end(), 0.0);
        r.d_state_d_action.x[c] = d.x.d[0];
        r.d_state_d_action.v[c] = dv;

        if (now_.collision) {
            r.d_reward_d_action = 0.0;
        } else {
            const RewardInput<double> in{now_.state.v, now_.acceleration, now_.command, previous_command_,
                                         now_.action};
            value_and_gradient(reward_, in, reward_gradient_);
            r.d_reward_d_action = reward_gradient_.d_speed[c] * dv + reward_gradient_.d_acceleration[c] * (dv / dt) +
                                  reward_gradient_.d_command * du + reward_gradient_.d_action * dclip;
        }
        observation_jvp(r.d_state_d_action, r.d_observation_d_action);

        r.observation = now_.observation;
        r.reward = now_.reward;
        StepInfo& info = r.info;
        info.collision = now_.collision;
        info.collision_vehicle = now_.collision_vehicle;
        info.fuel.resize(n);
        for (std::size_t i = 0; i < n; ++i) info.fuel[i] = fuel_.gallons_per_second(now_.state.v[i], now_.acceleration[i]);
        info.state = now_.state;
        info.time = time_of(total_steps_ + 1);
        info.action = a;
        info.applied_action = now_.command;
        info.expert_action = now_.expert;
        info.gated = now_.gated;
        info.capped = now_.capped;

        commit(now_);
        ++episode_steps_;
        r.terminated = info.collision;
        r.truncated = episode_steps_ >= settings_.horizon;
        running_ = !(r.terminated || r.truncated);
        return r;
    }

    /// The step from the current state with action `a` for any scalar S (a dual action gives the
    /// derivatives of every output with respect to it), without changing the environment. Uses
    /// the noise `step` will use. Throws as `step` does.
    template <class S>
    void transition(const S& a, Transition<S>& out) const {
        require_running("transition");
        if (!std::isfinite(value_of(a)))
            detail::throw_invalid("TrafficEnv::transition", "action", value_of(a), "a finite acceleration in m/s^2");
        advance(current(), a, /*expert_drives=*/false, out);
        finish_transition(S(previous_command_), total_steps_ + 1, out);
    }

    /// One step from any state `s` — the k-th of the environment's steps (warm-up included, so
    /// at time k·dt; `total_steps()` is the current one), with action `a`, previous command
    /// `previous` (u_{t−1}, which the reward may see) and `noise` (the humans' accelerations'
    /// noise of that step, N values in m/s²; `noise()` is the coming step's) — on the current
    /// episode's road, for any scalar S. With duals in s, a and `previous`, `out` carries the
    /// derivatives of s', ā, u, ã, r and o' with respect to them: the closed loop's step
    /// (env/closed_loop.hpp). The road's leaders of s, the expert's command a_e(s) and the safe
    /// speed v_safe(s) are recomputed from s (`out.start_leaders`); the gate, the cap and the
    /// clips are decided on values. `transition(a)` is this at the current state. Does not
    /// change the environment. Throws std::logic_error before the first `reset`, InvalidArgument
    /// for sizes other than N or a non-finite action, CollisionError's cases as `step` reports
    /// them (in `out.collision`), NumericalError for a non-finite result.
    template <class S>
    void transition_from(const TrafficState<S>& s, const S& a, const S& previous, std::span<const double> noise,
                         std::size_t k, Transition<S>& out) const {
        constexpr const char* who = "TrafficEnv::transition_from";
        if (!road_) throw std::logic_error("traad: TrafficEnv::transition_from: no episode yet (call reset first)");
        const std::size_t n = settings_.vehicles;
        if (s.x.size() != n || s.v.size() != n)
            detail::throw_invalid(who, "s.size()", static_cast<double>(std::min(s.x.size(), s.v.size())),
                                  std::to_string(n) + " vehicles (x and v)");
        if (noise.size() != n)
            detail::throw_invalid(who, "noise.size()", static_cast<double>(noise.size()), std::to_string(n));
        if (!std::isfinite(value_of(a))) detail::throw_invalid(who, "action", value_of(a), "a finite acceleration in m/s^2");
        const std::size_t c = settings_.controlled;
        road_->leaders(s, time_of(k), out.start_leaders);
        const auto [expert, safe] = expert_and_safe_speed(s.v[c], out.start_leaders.spacing[c], out.start_leaders.v_lead[c]);
        advance(StepStart<S>{s, out.start_leaders, expert, safe, noise, k}, a, /*expert_drives=*/false, out);
        finish_transition(previous, k + 1, out);
    }

    /// The controlled vehicle's part of a step, for a scalar S (`controlled_step`).
    template <class S>
    struct ControlledStep {
        S action;     ///< ã = clip(a, low, high), m/s²
        S command;    ///< u (clip, gate, cap), m/s²
        S x;          ///< x'_c, m
        S v;          ///< v'_c, m/s
        bool gated;   ///< ũ = a_e
        bool capped;  ///< u = (v_safe − v_c)/dt
    };

    /// The controlled vehicle's step from its position x and speed v, the spacing to its leader
    /// and the leader's speed (the road's leaders of the state the step starts from) and the
    /// action a, for any scalar S: a_e and v_safe are recomputed from (v, spacing, v_lead), then
    /// the clip, the gate, the cap and the integrator's update — the code `transition_from` runs
    /// for vehicle c. With duals it gives ∂(ã, u, x'_c, v'_c)/∂(x, v, spacing, v_lead, a): the
    /// controlled vehicle's row of the closed loop's backward step (env/transition_adjoint.hpp).
    /// With `expert_drives` the expert's command replaces the action, as in the warm-up.
    template <class S>
    ControlledStep<S> controlled_step(const S& x, const S& v, const S& spacing, const S& v_lead, const S& a,
                                      bool expert_drives = false) const {
        const auto [expert, safe] = expert_and_safe_speed(v, spacing, v_lead);
        return controlled_update(x, v, spacing, v_lead, expert, safe, a, expert_drives);
    }

    /// What the reward's episode hook is told about a new road (file comment): the humans'
    /// equilibrium speed at gap ℓ/N − l for a road with a `length()` and a model with an
    /// `equilibrium_speed(gap)`, else NaN.
    EpisodeStart episode_start(const Road& road) const {
        EpisodeStart start;
        if constexpr (requires { road.length(); human_.equilibrium_speed(1.0); }) {
            const double gap = road.length() / static_cast<double>(settings_.vehicles) - length();
            start.equilibrium_speed = human_.equilibrium_speed(gap);
        }
        return start;
    }

    /// The humans' (and the safety expert's) car-following model.
    const Human& human_model() const noexcept { return human_; }
    /// The former name of `human_model()` for IDM humans, kept for one release.
    [[deprecated("use human_model()")]] const Human& idm() const noexcept
        requires std::is_same_v<Human, Idm<double>>
    {
        return human_;
    }

    /// The environment's generator as it stands: `noise()` was drawn from it, the next step's
    /// noise will be (`draw_noise`). A copy replays the noise of the steps that follow.
    const EnvRandom& random() const noexcept { return rng_; }
    /// One step's humans' noise drawn from `rng` as the environment draws it before every step
    /// (N values, m/s²: √dt σ Z for each human in vehicle order, 0 for the controlled vehicle).
    void draw_noise(EnvRandom& rng, std::vector<double>& out) const {
        const std::size_t n = settings_.vehicles;
        const std::size_t c = settings_.controlled;
        out.assign(n, 0.0);
        if (noise_scale_ > 0.0) {  // c < n (validated settings)
            rng.normals(out.data(), c, noise_scale_);
            rng.normals(out.data() + c + 1, n - c - 1, noise_scale_);
        }
    }

    /// The humans' noise of the coming step (N values, m/s²; 0 for the controlled vehicle).
    const std::vector<double>& noise() const noexcept { return noise_; }
    /// The environment's steps so far, the warm-up included: the current state is at
    /// `total_steps()`·dt (`transition_from`'s k).
    std::size_t total_steps() const noexcept { return total_steps_; }

    /// The result of the last `reset` or `step`.
    const StepResult& last() const noexcept { return result_; }
    /// True from `reset` until a step terminates or truncates the episode.
    bool running() const noexcept { return running_; }
    std::size_t observation_size() const { return scenario_.observation_size(); }
    ActionBounds action_bounds() const noexcept { return settings_.action; }

    /// The current traffic state (after the last step), x (m) and v (m/s).
    const TrafficState<double>& state() const noexcept { return state_; }
    /// The current episode's road; throws std::logic_error before the first `reset`.
    const Road& road() const {
        if (!road_) throw std::logic_error("traad: TrafficEnv::road: no episode yet (call reset first)");
        return *road_;
    }
    /// The road's leaders of the current state (`state()`), as the next step will use them.
    const Leaders<double>& leaders() const noexcept { return leaders_; }
    /// Simulated time of the current state, s (t = 0 at the start of the warm-up).
    double time() const noexcept { return time_of(total_steps_); }
    /// Steps taken in this episode after the warm-up.
    std::size_t steps() const noexcept { return episode_steps_; }
    /// The safety expert's command a_e (m/s²) at the current state.
    double expert_action() const noexcept { return expert_; }
    /// The controlled vehicle's safe speed v_safe behind its leader at the current state (m/s;
    /// +∞ without the safe-speed layer or on a free road): the next speed's cap.
    double safe_speed() const noexcept { return safe_speed_; }
    /// u_{t−1}: the command applied in the last step, m/s².
    double previous_command() const noexcept { return previous_command_; }
    const EnvSettings& settings() const noexcept { return settings_; }
    const Sc& scenario() const noexcept { return scenario_; }
    const Reward& reward() const noexcept { return reward_; }
    const Fuel& fuel() const noexcept { return fuel_; }

private:
    static Sc validated(Sc scenario) {
        scenario.validate();
        validate(scenario.settings(), "TrafficEnv: scenario settings");
        return scenario;
    }

    double length() const { return human_.length(); }
    double time_of(std::size_t k) const noexcept { return static_cast<double>(k) * settings_.dt; }

    void require_running(const char* who) const {
        if (!running_)
            throw std::logic_error(std::string("traad: TrafficEnv::") + who +
                                   ": no episode is running (call reset first, and again after terminated or truncated)");
    }

    // What a step starts from, in the state's scalar Sx: the state, its leaders, the expert's
    // command a_e and the safe speed v_safe there, the humans' noise and the step's index k
    // (the state is at k·dt). `step` starts from `current()`, `transition_from` from any state.
    template <class Sx>
    struct StepStart {
        const TrafficState<Sx>& state;
        const Leaders<Sx>& leaders;
        Sx expert;
        Sx safe_speed;
        std::span<const double> noise;
        std::size_t k;
    };

    StepStart<double> current() const { return {state_, leaders_, expert_, safe_speed_, noise_, total_steps_}; }

    // a_e and v_safe (+∞ without the safe-speed layer) of the controlled vehicle, any scalar.
    template <class Sx>
    std::pair<Sx, Sx> expert_and_safe_speed(const Sx& v, const Sx& spacing, const Sx& v_lead) const {
        const Sx gap = spacing - length();
        const Sx expert =
            human_.with_kernel([&](const auto& kernel) { return Sx(kernel.acceleration(v, v_lead, gap)); });
        const Sx safe = settings_.safe_speed.enabled ? Sx(safe_model_.safe_speed(gap, v_lead, settings_.dt))
                                                     : Sx(std::numeric_limits<double>::infinity());
        return {expert, safe};
    }

    // ã, the command u (clip, gate, cap) and the controlled vehicle's update, for any scalars
    // (S: the result's, Sx: the starting state's, double or S).
    template <class S, class Sx>
    ControlledStep<S> controlled_update(const StepStart<Sx>& from, const S& a, bool expert_drives) const {
        const std::size_t c = settings_.controlled;
        return controlled_update(from.state.x[c], from.state.v[c], from.leaders.spacing[c], from.leaders.v_lead[c],
                                 from.expert, from.safe_speed, a, expert_drives);
    }
    template <class S, class Sx>
    ControlledStep<S> controlled_update(const Sx& x, const Sx& v, const Sx& spacing, const Sx& v_lead,
                                        const Sx& expert, const Sx& safe_speed, const S& a, bool expert_drives) const {
        const bool gated = expert_drives || (settings_.gating.enabled && value_of(expert) < settings_.gating.threshold);
        const S clipped = detail::clip_action(a, settings_.action.low, settings_.action.high);
        const S chosen = gated ? S(expert) : clipped;
        // The cap (v_safe − v_c)/dt is +∞ without the layer; a tie keeps the chosen command.
        const S cap = (S(safe_speed) - S(v)) / settings_.dt;
        const bool capped = value_of(cap) < value_of(chosen);
        const S u = capped ? cap : chosen;
        const detail::CommandKernel<S> kernel{length(), u};
        const auto next = euler_.vehicle_step(kernel, S(x), S(v), S(spacing), S(v_lead));
        return {clipped, u, next.x, next.v, gated, capped};
    }

    // The reward and the observation of a transition whose state is at step k_next.
    template <class S>
    void finish_transition(const S& previous, std::size_t k_next, Transition<S>& out) const {
        out.reward = out.collision
                         ? S(0.0)
                         : S(reward_.value(RewardInput<S>{out.state.v, out.acceleration, out.command, previous, out.action}));
        out.observation.resize(scenario_.observation_size());
        scenario_.observe(*road_, out.state, time_of(k_next), out.leaders, settings_.controlled,
                          std::span<S>(out.observation));
    }

    // s', ā, u and the collision check of one step from `from` (no reward, no observation).
    template <class Sx, class S>
    void advance(const StepStart<Sx>& from, const S& a, bool expert_drives, Transition<S>& out) const {
        const std::size_t n = from.state.size();
        const std::size_t c = settings_.controlled;
        const double dt = settings_.dt;
        const double len = length();
        out.state.resize(n);
        out.acceleration.resize(n);
        const Sx* x = from.state.x.data();
        const Sx* v = from.state.v.data();
        const Sx* spacing = from.leaders.spacing.data();
        const Sx* v_lead = from.leaders.v_lead.data();
        const double* noise = from.noise.data();
        human_.with_kernel([&](const auto kernel) {
            using Kernel = std::remove_cvref_t<decltype(kernel)>;
            for (std::size_t i = 0; i < n; ++i) {
                if (i == c) continue;
                const detail::NoisyKernel<Kernel> human{kernel, len, noise[i]};
                const auto next = euler_.vehicle_step(human, x[i], v[i], spacing[i], v_lead[i]);
                out.state.x[i] = S(next.x);
                out.state.v[i] = S(next.v);
            }
        });
        const auto ctl = controlled_update(from, a, expert_drives);
        out.state.x[c] = ctl.x;
        out.state.v[c] = ctl.v;
        out.command = ctl.command;
        out.action = ctl.action;
        out.gated = ctl.gated;
        out.capped = ctl.capped;
        out.expert = value_of(from.expert);
        for (std::size_t i = 0; i < n; ++i) out.acceleration[i] = (out.state.v[i] - v[i]) / dt;

        const double t_next = time_of(from.k + 1);
        road_->leaders(out.state, t_next, out.leaders);
        out.collision = false;
        out.collision_vehicle = 0;
        for (std::size_t i = 0; i < n; ++i) {
            if (!(std::isfinite(value_of(out.state.x[i])) && std::isfinite(value_of(out.state.v[i]))))
                throw NumericalError("traad: TrafficEnv: non-finite state of vehicle " + std::to_string(i) +
                                     " at t = " + detail::format_number(t_next) + " s");
            if (!out.collision && !(value_of(out.leaders.spacing[i]) - len > 0.0)) {
                out.collision = true;
                out.collision_vehicle = i;
            }
        }
    }

    // ∂o'/∂a = (∂o/∂s') tangent, by one dual pass of the observation at s' (= now_.state). The
    // leaders of s' along the tangent follow from its double leaders (now_.leaders) by the road
    // contract (`leaders_along`): the same leaders a dual pass of the road would choose, with the
    // same derivatives, without running the road's leader logic a second time.
    void observation_jvp(const TrafficState<double>& tangent, std::vector<double>& out) {
        using D = Dual<double, 1>;
        const std::size_t n = now_.state.size();
        dual_state_.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            dual_state_.x[i] = D(now_.state.x[i], {tangent.x[i]});
            dual_state_.v[i] = D(now_.state.v[i], {tangent.v[i]});
        }
        const double t_next = time_of(total_steps_ + 1);
        leaders_along(now_.leaders, tangent, dual_leaders_);
        dual_observation_.resize(scenario_.observation_size());
        scenario_.observe(*road_, dual_state_, t_next, dual_leaders_, settings_.controlled,
                          std::span<D>(dual_observation_));
        out.resize(dual_observation_.size());
        for (std::size_t k = 0; k < out.size(); ++k) out[k] = dual_observation_[k].d[0];
    }

    // Makes `tr` the current state (its buffers take the old ones) and prepares the next step.
    void commit(Transition<double>& tr) {
        std::swap(state_, tr.state);
        std::swap(leaders_, tr.leaders);
        previous_command_ = tr.command;
        ++total_steps_;
        begin_step();
    }

    // Draws the humans' noise for the coming step and evaluates the expert and the safe speed at
    // the current state.
    void begin_step() {
        const std::size_t c = settings_.controlled;
        draw_noise(rng_, noise_);
        std::tie(expert_, safe_speed_) = expert_and_safe_speed(state_.v[c], leaders_.spacing[c], leaders_.v_lead[c]);
    }

    void write_reset_result() {
        const std::size_t n = state_.size();
        StepResult& r = result_;
        r.observation.resize(scenario_.observation_size());
        scenario_.observe(*road_, state_, time(), leaders_, settings_.controlled, std::span<double>(r.observation));
        r.reward = 0.0;
        r.terminated = false;
        r.truncated = false;
        r.d_reward_d_action = 0.0;
        r.d_state_d_action.resize(n);
        std::fill(r.d_state_d_action.x.begin(), r.d_state_d_action.x.end(), 0.0);
        std::fill(r.d_state_d_action.v.begin(), r.d_state_d_action.v.end(), 0.0);
        r.d_observation_d_action.assign(r.observation.size(), 0.0);
        StepInfo& info = r.info;
        info.collision = false;
        info.collision_vehicle = 0;
        info.fuel.resize(n);
        for (std::size_t i = 0; i < n; ++i) info.fuel[i] = fuel_.gallons_per_second(state_.v[i], 0.0);  // cruising
        info.state = state_;
        info.time = time();
        info.action = 0.0;
        info.applied_action = previous_command_;
        info.expert_action = expert_;
        info.gated = false;
        info.capped = false;
    }

    Sc scenario_;
    EnvSettings settings_;
    Reward reward_;
    Fuel fuel_;
    Human human_;
    Krauss<double> safe_model_;  // its safe speed is the safe-speed layer's
    ExplicitEuler euler_;
    double noise_scale_;  // √dt σ, m/s²

    EnvRandom rng_;
    std::optional<Road> road_;
    TrafficState<double> state_;
    Leaders<double> leaders_;    // of state_ at time()
    std::vector<double> noise_;  // the humans' noise for the coming step, m/s²
    double expert_ = 0.0;        // a_e at state_
    double safe_speed_ = std::numeric_limits<double>::infinity();  // v_safe at state_, m/s
    double previous_command_ = 0.0;
    std::size_t total_steps_ = 0;  // warm-up included
    std::size_t episode_steps_ = 0;
    bool running_ = false;

    // Buffers reused by every step.
    Transition<double> now_;
    StepResult result_;
    RewardGradient reward_gradient_;
    TrafficState<Dual<double, 1>> dual_state_;
    Leaders<Dual<double, 1>> dual_leaders_;
    std::vector<Dual<double, 1>> dual_observation_;
};

}  // namespace traad
