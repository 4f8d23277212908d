#pragma once
/// \file
/// `VectorEnv<RingEnv<Reward, Fuel>>`: FLOW's ring, B environments stepped in lockstep with
/// their states in structure-of-arrays form across the environments — x, v, the spacing and the
/// leader speed of all B·N vehicles in one array each, environment b's vehicles at b·N … b·N + N − 1
/// — so that one vehicle loop updates every human of a slice of environments at once.
///
/// It is a specialisation of `VectorEnv` (env/vector_env.hpp), chosen whenever the environment
/// is a `RingEnv`, with the same interface (less `env(b)`, whose state lives here: `state(b)`,
/// `time(b)`, `ring_length(b)`) and the same outputs bit for bit: environment b's rows are
/// those of a `RingEnv` reset with `episode_seed(b, k)` and given the same actions (the test
/// checks every output of every step against the environments stepped one by one). One step of
/// a slice of environments [first, last):
///
///     noise      n_j = √dt σ Z_j for every human j, drawn from environment b's generator in
///                vehicle order (as `TrafficEnv::draw_noise`)
///     controlled per environment: `TrafficEnv::controlled_step` with a one-direction dual
///                action — ã, u, x'_c, v'_c and their derivatives ∂/∂a in one pass (clip, gate, cap)
///     humans     one loop over every vehicle j of the slice: the IDM kernel plus n_j and the
///                explicit Euler update, in place (the spacings and leader speeds of the step's
///                start are already stored); vehicle c's result is then replaced by the controlled one
///     leaders    `RingRoad::spacings` on each environment's row; the collision and finiteness check
///     outputs    r = R(v', ā, u, u_prev, ã) on the row's spans, ∂r/∂a from the objective's gradient,
///                o' = observe(s') and ∂o'/∂a by a dual pass of `RingScenario::observe` (which reads
///                only the controlled vehicle and its leader) on a one-vehicle view
///
/// An environment whose episode ended is reset inside the step, its 750-step warm-up run by the
/// same loop over the environments that ended together (all of them, at the horizon).
/// `StepResult::info` (every vehicle's fuel, the state's copy) is not computed: `VectorEnv`
/// never exposed it. Threads, slices, seeds and exceptions are those of `VectorEnv`.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "traad/autodiff/dual.hpp"
#include "traad/core/config.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"
#include "traad/env/ring_env.hpp"
#include "traad/env/vector_env.hpp"
#include "traad/env/vector_env_base.hpp"
#include "traad/objectives/rewards.hpp"
#include "traad/road/leaders.hpp"
#include "traad/road/ring_road.hpp"

namespace traad {

/// FLOW's ring, B environments in lockstep in structure-of-arrays form (file comment).
template <Objective Reward, FuelModel Fuel>
class VectorEnv<TrafficEnv<RingScenario, Reward, Fuel>> : public detail::VectorEnvBase {
public:
    using Env = TrafficEnv<RingScenario, Reward, Fuel>;

    /// As `VectorEnv`'s constructor: `count` environments like `prototype`, episodes seeded from
    /// `seed`, on `threads` threads; `first` makes the vector a slice of a larger one.
    VectorEnv(const Env& prototype, std::size_t count, std::uint64_t seed, std::size_t threads = 1, std::size_t first = 0)
        : VectorEnvBase(count, seed, threads, first, RingScenario::observation_size()),
          prototype_(prototype),
          settings_(prototype.settings()),
          n_(settings_.vehicles),
          noise_scale_(settings_.noise * std::sqrt(settings_.dt)),
          x_(count * n_, 0.0),
          v_(count * n_, 0.0),
          spacing_(count * n_, 0.0),
          v_lead_(count * n_, 0.0),
          noise_(count * n_, 0.0),
          acceleration_(count * n_, 0.0),
          roads_(count, RingRoad{prototype.scenario().length_max}),
          rngs_(count),
          objectives_(count, prototype.reward()),
          previous_command_(count, 0.0),
          total_steps_(count, 0),
          episode_steps_(count, 0),
          work_(pool_.parts()) {}

    ActionBounds action_bounds() const noexcept { return settings_.action; }
    /// The environment every one of the B copies is (never stepped itself).
    const Env& prototype() const noexcept { return prototype_; }

    /// Environment b's current traffic state (a copy of its row).
    TrafficState<double> state(std::size_t b) const {
        check_index(b);
        TrafficState<double> s(n_);
        for (std::size_t i = 0; i < n_; ++i) {
            s.x[i] = x_[b * n_ + i];
            s.v[i] = v_[b * n_ + i];
        }
        return s;
    }
    /// Environment b's simulated time, s (t = 0 at the start of its episode's warm-up).
    double time(std::size_t b) const { return time_of(total_steps_.at(b)); }
    /// The length of environment b's current ring, m.
    double ring_length(std::size_t b) const { return roads_.at(b).length(); }

    void reset() {
        reset_slices([this](std::size_t part, std::size_t first, std::size_t last) {
            start_episodes(work_[part], first, last);
        });
    }

    void restart(const std::vector<std::uint64_t>& episodes) {
        set_episodes(episodes);
        reset();
    }

    /// One step of every environment (as `VectorEnv::step`; throws before anything changes for
    /// a wrong size, a non-finite action, or no `reset` yet).
    void step(const Eigen::Ref<const Eigen::VectorXd>& actions) {
        step_slices(actions, [this](std::size_t part, std::size_t first, std::size_t last) {
            step_slice(part, first, last);
        });
    }

    /// `steps` steps of every environment, each slice on its own thread (as `VectorEnv::run_segment`;
    /// a non-finite action from `actor` throws InvalidArgument).
    template <class Actor, class Record>
    void run_segment(std::size_t steps, Actor&& actor, Record&& record) {
        run_segment_slices(
            steps, actor,
            [this](std::size_t part, std::size_t first, std::size_t last) {
                for (std::size_t b = first; b < last; ++b)
                    if (!std::isfinite(actions_(static_cast<Eigen::Index>(b))))
                        detail::throw_invalid("VectorEnv::run_segment", "actions[" + std::to_string(b) + "]",
                                              actions_(static_cast<Eigen::Index>(b)), "a finite acceleration in m/s^2");
                step_slice(part, first, last);
            },
            record);
    }

private:
    using D = Dual<double, 1>;

    void check_index(std::size_t b) const {
        if (b >= count_)
            throw std::out_of_range("traad: VectorEnv: environment " + std::to_string(b) + " of " + std::to_string(count_));
    }
    double time_of(std::size_t k) const noexcept { return static_cast<double>(k) * settings_.dt; }
    double* row(std::vector<double>& a, std::size_t b) noexcept { return a.data() + b * n_; }

    // The humans' noise of the coming step of environments [first, last) (TrafficEnv::draw_noise).
    void draw_noise(std::size_t first, std::size_t last) {
        const std::size_t c = settings_.controlled;
        for (std::size_t b = first; b < last; ++b) {
            double* noise = row(noise_, b);
            for (std::size_t i = 0; i < n_; ++i) noise[i] = 0.0;
            if (noise_scale_ > 0.0) {
                rngs_[b].normals(noise, c, noise_scale_);
                rngs_[b].normals(noise + c + 1, n_ - c - 1, noise_scale_);
            }
        }
    }

    // The spacings and leader speeds of environments [first, last) at their current state.
    void update_leaders(std::size_t first, std::size_t last) {
        for (std::size_t b = first; b < last; ++b)
            roads_[b].spacings(n_, row(x_, b), row(v_, b), row(spacing_, b), row(v_lead_, b));
    }

    // Every vehicle of environments [first, last) by the humans' rule (IDM + noise, explicit
    // Euler), in place; the accelerations ā_j = (v'_j − v_j)/dt. Vehicle c's values are
    // overwritten by the caller.
    void advance_humans(std::size_t first, std::size_t last) {
        const double dt = settings_.dt;
        const double length = settings_.idm.length;
        const ExplicitEuler euler(dt);
        double* const x = x_.data();
        double* const v = v_.data();
        double* const acc = acceleration_.data();
        const double* const spacing = spacing_.data();
        const double* const v_lead = v_lead_.data();
        const double* const noise = noise_.data();
        const std::size_t begin = first * n_, end = last * n_;
        // Captured by value, so that the loop reads its pointers once; the six arrays are
        // distinct, and element j of each is read before it is written: the loop vectorises.
        prototype_.human_model().with_kernel([=](const auto kernel) {
            using Kernel = std::remove_cvref_t<decltype(kernel)>;
            TRAAD_NO_LOOP_CARRIED_DEPENDENCE
            for (std::size_t j = begin; j < end; ++j) {
                const detail::NoisyKernel<Kernel> human{kernel, length, noise[j]};
                const auto next = euler.vehicle_step(human, x[j], v[j], spacing[j], v_lead[j]);
                acc[j] = (next.v - v[j]) / dt;
                x[j] = next.x;
                v[j] = next.v;
            }
        });
    }

    // Environment b's new leaders and its collision and finiteness check: the first vehicle
    // whose gap is <= 0, or n_ for none. Throws NumericalError for a non-finite state.
    std::size_t check_row(std::size_t b) {
        const double* const x = row(x_, b);
        const double* const v = row(v_, b);
        const double* const spacing = row(spacing_, b);
        roads_[b].spacings(n_, x, v, row(spacing_, b), row(v_lead_, b));
        const double length = settings_.idm.length;
        // One branch-free pass over the row (|x| <= max is false for ±∞ and NaN, and vectorises
        // where std::isfinite does not); the vehicle is looked for only when one fails.
        constexpr double largest = std::numeric_limits<double>::max();
        std::uint64_t fault = 0;  // an integer flag (a bool's |= keeps GCC's loop scalar)
        for (std::size_t i = 0; i < n_; ++i) {
            const bool ok = (spacing[i] - length > 0.0) & (std::abs(x[i]) <= largest) & (std::abs(v[i]) <= largest);
            fault |= ok ? 0U : 1U;
        }
        if (fault == 0) [[likely]]
            return n_;
        std::size_t collision = n_;
        for (std::size_t i = 0; i < n_; ++i) {
            if (!(std::isfinite(x[i]) && std::isfinite(v[i])))
                throw NumericalError("traad: TrafficEnv: non-finite state of vehicle " + std::to_string(i) + " at t = " +
                                     detail::format_number(time_of(total_steps_[b] + 1)) + " s");
            if (collision == n_ && !(spacing[i] - length > 0.0)) collision = i;
        }
        return collision;
    }

    // Each thread's buffers (one per part of the pool).
    struct Workspace {
        std::vector<double> controlled;  // x'_c, v'_c, u, ã of each environment of the slice
        std::vector<double> tangents;    // ∂ã, ∂u, ∂x'_c, ∂v'_c per ∂a, each environment
        std::vector<double> start_speed;  // v_c at the step's start, each environment
        TrafficState<double> view{1};     // one-vehicle views for RingScenario::observe
        Leaders<double> view_leaders;
        TrafficState<D> dual_view{1};
        Leaders<D> dual_view_leaders;
        std::vector<D> dual_observation = std::vector<D>(RingScenario::observation_size());
        std::vector<double> observation = std::vector<double>(RingScenario::observation_size());
        RewardGradient gradient;
        Workspace() {
            view_leaders.resize(1);
            dual_view_leaders.resize(1);
        }
    };

    // Starts the next episode of environments [first, last): the scenario's road and initial
    // state from each one's seed, the reward's episode hook, the warm-up in lockstep and the
    // first observation (TrafficEnv::reset, step for step).
    void start_episodes(Workspace& w, std::size_t first, std::size_t last) {
        const RingScenario& scenario = prototype_.scenario();
        for (std::size_t b = first; b < last; ++b) {
            EnvRandom& rng = rngs_[b];
            rng.seed(next_episode_seed(b));
            RingRoad road = scenario.make_road(rng);
            const TrafficState<double> initial = scenario.initial_state(road, rng);
            if (initial.size() != n_)
                detail::throw_invalid("VectorEnv::reset", "initial_state().size()", static_cast<double>(initial.size()),
                                      "settings().vehicles = " + std::to_string(n_));
            road.validate(initial, settings_.idm.length, 0.0, "VectorEnv::reset: initial state");
            if constexpr (EpisodeAware<Reward>) objectives_[b].begin_episode(prototype_.episode_start(road));
            roads_[b] = road;
            for (std::size_t i = 0; i < n_; ++i) {
                x_[b * n_ + i] = initial.x[i];
                v_[b * n_ + i] = initial.v[i];
            }
            total_steps_[b] = 0;
            episode_steps_[b] = 0;
            previous_command_[b] = 0.0;
        }
        update_leaders(first, last);
        for (std::size_t k = 0; k < settings_.warmup_steps; ++k) {
            draw_noise(first, last);
            advance(w, first, last, /*expert_drives=*/true);
            for (std::size_t b = first; b < last; ++b) {
                const std::size_t collision = check_row(b);
                if (collision != n_)
                    throw CollisionError("TrafficEnv::reset: collision during the warm-up: gap of vehicle " +
                                             std::to_string(collision) + " <= 0 at t = " +
                                             detail::format_number(time_of(total_steps_[b] + 1)) + " s",
                                         collision, time_of(total_steps_[b] + 1));
                previous_command_[b] = w.controlled[4 * (b - first) + 2];
                ++total_steps_[b];
            }
        }
        for (std::size_t b = first; b < last; ++b) {
            observe(w, b, false);
            for (std::size_t k = 0; k < observation_size(); ++k)
                observations_(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(k)) = w.observation[k];
        }
    }

    // The dynamics of one step of environments [first, last): each controlled vehicle by its
    // action (actions_; by its expert with `expert_drives`, as in the warm-up, and then without
    // derivatives), every human by the humans' rule. Leaves x'_c, v'_c, u, ã of environment b
    // in w.controlled[4(b − first) …] and, for the actions, (∂ã, ∂u, ∂x'_c, ∂v'_c)/∂a in
    // w.tangents.
    void advance(Workspace& w, std::size_t first, std::size_t last, bool expert_drives) {
        const std::size_t c = settings_.controlled;
        const std::size_t count = last - first;
        w.controlled.resize(4 * count);
        w.tangents.resize(4 * count);
        w.start_speed.resize(count);
        // The controlled vehicles first: their update reads the step's start state, which the
        // humans' loop then overwrites in place.
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t j = b * n_ + c;
            double* out = w.controlled.data() + 4 * (b - first);
            w.start_speed[b - first] = v_[j];
            if (expert_drives) {
                const auto d = prototype_.controlled_step(x_[j], v_[j], spacing_[j], v_lead_[j], 0.0, true);
                out[0] = d.x;
                out[1] = d.v;
                out[2] = d.command;
                out[3] = d.action;
            } else {
                const auto d = prototype_.controlled_step(D(x_[j]), D(v_[j]), D(spacing_[j]), D(v_lead_[j]),
                                                          traad::seed<1>(actions_(static_cast<Eigen::Index>(b)), 0));
                out[0] = d.x.v;
                out[1] = d.v.v;
                out[2] = d.command.v;
                out[3] = d.action.v;
                double* t = w.tangents.data() + 4 * (b - first);
                t[0] = d.action.d[0];
                t[1] = d.command.d[0];
                t[2] = d.x.d[0];
                t[3] = d.v.d[0];
            }
        }
        advance_humans(first, last);
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t j = b * n_ + c;
            const double* out = w.controlled.data() + 4 * (b - first);
            x_[j] = out[0];
            v_[j] = out[1];
            acceleration_[j] = (out[1] - w.start_speed[b - first]) / settings_.dt;
        }
    }

    // o of environment b's current state into w.observation and, `with_derivative`, ∂o/∂a
    // (along w.tangents' ∂x'_c, ∂v'_c) into row b of d_observation_d_action_. RingScenario's
    // observe reads only the controlled vehicle and its leader, so a one-vehicle view carries
    // them; the leader's tangent is 0 (TrafficEnv: every other vehicle's ∂s'/∂a is 0), or c's
    // own when c follows itself (N = 1), as `leaders_along` gives it.
    void observe(Workspace& w, std::size_t b, bool with_derivative, std::size_t first = 0) {
        const std::size_t j = b * n_ + settings_.controlled;
        const RingScenario& scenario = prototype_.scenario();
        const double t = time_of(total_steps_[b]);
        if (!with_derivative) {
            w.view.x[0] = x_[j];
            w.view.v[0] = v_[j];
            w.view_leaders.spacing[0] = spacing_[j];
            w.view_leaders.v_lead[0] = v_lead_[j];
            scenario.observe(roads_[b], w.view, t, w.view_leaders, 0, std::span<double>(w.observation));
            return;
        }
        const bool self = n_ == 1;
        const double dx = w.tangents[4 * (b - first) + 2], dv = w.tangents[4 * (b - first) + 3];
        w.dual_view.x[0] = D(x_[j], {dx});
        w.dual_view.v[0] = D(v_[j], {dv});
        w.dual_view_leaders.spacing[0] = D(spacing_[j], {(self ? dx : 0.0) - dx});
        w.dual_view_leaders.v_lead[0] = D(v_lead_[j], {self ? dv : 0.0});
        scenario.observe(roads_[b], w.dual_view, t, w.dual_view_leaders, 0, std::span<D>(w.dual_observation));
        for (std::size_t k = 0; k < observation_size(); ++k) {
            w.observation[k] = w.dual_observation[k].v;
            d_observation_d_action_(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(k)) = w.dual_observation[k].d[0];
        }
    }

    // One step of environments [first, last) with their actions (actions_): the dynamics, then
    // each environment's reward, gradients, observation and bookkeeping (TrafficEnv::step and
    // the generic VectorEnv's step_one); the environments whose episode ended start their next.
    void step_slice(std::size_t part, std::size_t first, std::size_t last) {
        Workspace& w = work_[part];
        const std::size_t c = settings_.controlled;
        const double dt = settings_.dt;
        draw_noise(first, last);
        advance(w, first, last, /*expert_drives=*/false);
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t collision = check_row(b);
            ++total_steps_[b];
            ++episode_steps_[b];
            const double* out = w.controlled.data() + 4 * (b - first);
            const double* t = w.tangents.data() + 4 * (b - first);
            const double command = out[2], action = out[3];
            const double dclip = t[0], du = t[1], dx = t[2], dv = t[3];
            const RewardInput<double> in{std::span<const double>(row(v_, b), n_),
                                         std::span<const double>(row(acceleration_, b), n_), command,
                                         previous_command_[b], action};
            const auto e = static_cast<Eigen::Index>(b);
            const bool collided = collision != n_;
            double reward = 0.0;
            if (collided) {
                d_reward_d_action_(e) = 0.0;
            } else {
                reward = objectives_[b].value(in);
                const RewardGradient& g = w.gradient;
                value_and_gradient(objectives_[b], in, w.gradient);
                d_reward_d_action_(e) = g.d_speed[c] * dv + g.d_acceleration[c] * (dv / dt) + g.d_command * du +
                                        g.d_action * dclip;
            }
            state_gradient_norms_(e) = std::sqrt(dx * dx + dv * dv);
            observe(w, b, true, first);
            previous_command_[b] = command;
            const bool ended = record_step(b, reward, collided, episode_steps_[b] >= settings_.horizon);
            RowMatrix& target = ended ? final_observations_ : observations_;
            for (std::size_t k = 0; k < observation_size(); ++k) target(e, static_cast<Eigen::Index>(k)) = w.observation[k];
        }
        // The ended environments start their next episode, runs of neighbours in lockstep.
        for (std::size_t b = first; b < last;) {
            if (!episode_ended(b)) {
                ++b;
                continue;
            }
            std::size_t end = b + 1;
            while (end < last && episode_ended(end)) ++end;
            start_episodes(w, b, end);
            b = end;
        }
    }

    Env prototype_;
    EnvSettings settings_;
    std::size_t n_;       // vehicles per environment
    double noise_scale_;  // √dt σ, m/s²

    // The B·N vehicles: environment b's at b·N … b·N + N − 1.
    std::vector<double> x_, v_, spacing_, v_lead_, noise_, acceleration_;
    // Per environment.
    std::vector<RingRoad> roads_;
    std::vector<EnvRandom> rngs_;
    std::vector<Reward> objectives_;
    std::vector<double> previous_command_;
    std::vector<std::size_t> total_steps_, episode_steps_;
    std::vector<Workspace> work_;  // one per part
};

}  // namespace traad
