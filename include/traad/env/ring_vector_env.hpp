#pragma once
/// \file
/// `VectorEnv<RingEnv<Reward, Fuel>>`: FLOW's ring, B environments stepped in lockstep with
/// their states in structure-of-arrays form across the environments — x, v, the spacing and the
/// leader speed of all the vehicles of a thread's slice of environments in one array each, the
/// slice's environment l's vehicles at l·N … l·N + N − 1 — so that one vehicle loop updates every
/// human of the slice at once. Each slice's storage is its own, allocated by its own thread.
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
#include <memory>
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
          work_(pool_.parts()) {
        make_workspaces();
    }

    ActionBounds action_bounds() const noexcept { return settings_.action; }
    /// The environment every one of the B copies is (never stepped itself).
    const Env& prototype() const noexcept { return prototype_; }

    /// Environment b's current traffic state (a copy of its row).
    TrafficState<double> state(std::size_t b) const {
        const Workspace& w = part_of(b);
        TrafficState<double> s(n_);
        for (std::size_t i = 0; i < n_; ++i) {
            s.x[i] = w.x[(b - w.first) * n_ + i];
            s.v[i] = w.v[(b - w.first) * n_ + i];
        }
        return s;
    }
    /// Environment b's simulated time, s (t = 0 at the start of its episode's warm-up).
    double time(std::size_t b) const {
        const Workspace& w = part_of(b);
        return time_of(w.total_steps[b - w.first]);
    }
    /// The length of environment b's current ring, m.
    double ring_length(std::size_t b) const {
        const Workspace& w = part_of(b);
        return w.roads[b - w.first].length();
    }

    void reset() {
        reset_slices([this](std::size_t part, std::size_t first, std::size_t last) {
            start_episodes(*work_[part], first, last);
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

    // One part of the pool: the environments of its slice [first, first + count) and its
    // thread's buffers. Each part is made on its own thread (`make_workspaces`), from that
    // thread's allocator arena: no two threads' data lie next to each other in memory, where
    // stores of one thread and the other's reads (or its prefetcher's) of the neighbouring lines
    // made 2 threads step the ring no faster than 1.
    struct Workspace {
        std::size_t first;  // the index of its first environment
        // Its environments' vehicles, environment first + l's at l·N … l·N + N − 1.
        std::vector<double> x, v, spacing, v_lead, noise, acceleration;
        // Per environment of the slice.
        std::vector<RingRoad> roads;
        std::vector<EnvRandom> rngs;
        std::vector<Reward> objectives;
        std::vector<double> previous_command;
        std::vector<std::size_t> total_steps, episode_steps;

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

        Workspace(std::size_t first_env, std::size_t count, std::size_t n, const Env& prototype)
            : first(first_env), x(count * n, 0.0), v(count * n, 0.0), spacing(count * n, 0.0), v_lead(count * n, 0.0),
              noise(count * n, 0.0), acceleration(count * n, 0.0),
              roads(count, RingRoad{prototype.scenario().length_max}), rngs(count),
              objectives(count, prototype.reward()), previous_command(count, 0.0), total_steps(count, 0),
              episode_steps(count, 0) {
            view_leaders.resize(1);
            dual_view_leaders.resize(1);
        }
    };

    // The part (thread) that owns environment b; throws std::out_of_range for b >= B.
    const Workspace& part_of(std::size_t b) const {
        if (b >= count_)
            throw std::out_of_range("traad: VectorEnv: environment " + std::to_string(b) + " of " + std::to_string(count_));
        std::size_t part = 0;
        while (slice(part).second <= b) ++part;
        return *work_[part];
    }
    double time_of(std::size_t k) const noexcept { return static_cast<double>(k) * settings_.dt; }
    // Environment b's row of one of its part's per-vehicle arrays.
    double* row(std::vector<double>& a, const Workspace& w, std::size_t b) noexcept {
        return a.data() + (b - w.first) * n_;
    }

    // The humans' noise of the coming step of environments [first, last) (TrafficEnv::draw_noise).
    void draw_noise(Workspace& w, std::size_t first, std::size_t last) {
        const std::size_t c = settings_.controlled;
        for (std::size_t b = first; b < last; ++b) {
            double* noise = row(w.noise, w, b);
            EnvRandom& rng = w.rngs[b - w.first];
            for (std::size_t i = 0; i < n_; ++i) noise[i] = 0.0;
            if (noise_scale_ > 0.0) {
                rng.normals(noise, c, noise_scale_);
                rng.normals(noise + c + 1, n_ - c - 1, noise_scale_);
            }
        }
    }

    // The spacings and leader speeds of environments [first, last) at their current state.
    void update_leaders(Workspace& w, std::size_t first, std::size_t last) {
        for (std::size_t b = first; b < last; ++b)
            w.roads[b - w.first].spacings(n_, row(w.x, w, b), row(w.v, w, b), row(w.spacing, w, b), row(w.v_lead, w, b));
    }

    // Every vehicle of environments [first, last) by the humans' rule (IDM + noise, explicit
    // Euler), in place; the accelerations ā_j = (v'_j − v_j)/dt. Vehicle c's values are
    // overwritten by the caller.
    void advance_humans(Workspace& w, std::size_t first, std::size_t last) {
        const double dt = settings_.dt;
        const double length = settings_.idm.length;
        const ExplicitEuler euler(dt);
        double* const x = w.x.data();
        double* const v = w.v.data();
        double* const acc = w.acceleration.data();
        const double* const spacing = w.spacing.data();
        const double* const v_lead = w.v_lead.data();
        const double* const noise = w.noise.data();
        const std::size_t begin = (first - w.first) * n_, end = (last - w.first) * n_;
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

    // Environment b's collision and finiteness check on its new leaders (`update_leaders` of
    // the whole slice first, so that this pass does not load spacings its own stores are still
    // writing: a 512-bit load across them waits for the stores to retire, and that stall was a
    // quarter of the step on 2 threads): the first vehicle whose gap is <= 0, or n_ for none.
    // Throws NumericalError for a non-finite state.
    std::size_t check_row(Workspace& w, std::size_t b) {
        const double* const x = row(w.x, w, b);
        const double* const v = row(w.v, w, b);
        const double* const spacing = row(w.spacing, w, b);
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
                                     detail::format_number(time_of(w.total_steps[b - w.first] + 1)) + " s");
            if (collision == n_ && !(spacing[i] - length > 0.0)) collision = i;
        }
        return collision;
    }

    // Starts the next episode of environments [first, last): the scenario's road and initial
    // state from each one's seed, the reward's episode hook, the warm-up in lockstep and the
    // first observation (TrafficEnv::reset, step for step).
    void start_episodes(Workspace& w, std::size_t first, std::size_t last) {
        const RingScenario& scenario = prototype_.scenario();
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t l = b - w.first;
            EnvRandom& rng = w.rngs[l];
            rng.seed(next_episode_seed(b));
            RingRoad road = scenario.make_road(rng);
            const TrafficState<double> initial = scenario.initial_state(road, rng);
            if (initial.size() != n_)
                detail::throw_invalid("VectorEnv::reset", "initial_state().size()", static_cast<double>(initial.size()),
                                      "settings().vehicles = " + std::to_string(n_));
            road.validate(initial, settings_.idm.length, 0.0, "VectorEnv::reset: initial state");
            if constexpr (EpisodeAware<Reward>) w.objectives[l].begin_episode(prototype_.episode_start(road));
            w.roads[l] = road;
            for (std::size_t i = 0; i < n_; ++i) {
                w.x[l * n_ + i] = initial.x[i];
                w.v[l * n_ + i] = initial.v[i];
            }
            w.total_steps[l] = 0;
            w.episode_steps[l] = 0;
            w.previous_command[l] = 0.0;
        }
        update_leaders(w, first, last);
        for (std::size_t k = 0; k < settings_.warmup_steps; ++k) {
            draw_noise(w, first, last);
            advance(w, first, last, /*expert_drives=*/true);
            update_leaders(w, first, last);
            for (std::size_t b = first; b < last; ++b) {
                const std::size_t l = b - w.first;
                const std::size_t collision = check_row(w, b);
                if (collision != n_)
                    throw CollisionError("TrafficEnv::reset: collision during the warm-up: gap of vehicle " +
                                             std::to_string(collision) + " <= 0 at t = " +
                                             detail::format_number(time_of(w.total_steps[l] + 1)) + " s",
                                         collision, time_of(w.total_steps[l] + 1));
                w.previous_command[l] = w.controlled[4 * (b - first) + 2];
                ++w.total_steps[l];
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
            const std::size_t j = (b - w.first) * n_ + c;
            double* out = w.controlled.data() + 4 * (b - first);
            w.start_speed[b - first] = w.v[j];
            if (expert_drives) {
                const auto d = prototype_.controlled_step(w.x[j], w.v[j], w.spacing[j], w.v_lead[j], 0.0, true);
                out[0] = d.x;
                out[1] = d.v;
                out[2] = d.command;
                out[3] = d.action;
            } else {
                const auto d = prototype_.controlled_step(D(w.x[j]), D(w.v[j]), D(w.spacing[j]), D(w.v_lead[j]),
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
        advance_humans(w, first, last);
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t j = (b - w.first) * n_ + c;
            const double* out = w.controlled.data() + 4 * (b - first);
            w.x[j] = out[0];
            w.v[j] = out[1];
            w.acceleration[j] = (out[1] - w.start_speed[b - first]) / settings_.dt;
        }
    }

    // o of environment b's current state into w.observation and, `with_derivative`, ∂o/∂a
    // (along w.tangents' ∂x'_c, ∂v'_c) into row b of d_observation_d_action_. RingScenario's
    // observe reads only the controlled vehicle and its leader, so a one-vehicle view carries
    // them; the leader's tangent is 0 (TrafficEnv: every other vehicle's ∂s'/∂a is 0), or c's
    // own when c follows itself (N = 1), as `leaders_along` gives it.
    void observe(Workspace& w, std::size_t b, bool with_derivative, std::size_t first = 0) {
        const std::size_t l = b - w.first, j = l * n_ + settings_.controlled;
        const RingScenario& scenario = prototype_.scenario();
        const double t = time_of(w.total_steps[l]);
        if (!with_derivative) {
            w.view.x[0] = w.x[j];
            w.view.v[0] = w.v[j];
            w.view_leaders.spacing[0] = w.spacing[j];
            w.view_leaders.v_lead[0] = w.v_lead[j];
            scenario.observe(w.roads[l], w.view, t, w.view_leaders, 0, std::span<double>(w.observation));
            return;
        }
        const bool self = n_ == 1;
        const double dx = w.tangents[4 * (b - first) + 2], dv = w.tangents[4 * (b - first) + 3];
        w.dual_view.x[0] = D(w.x[j], {dx});
        w.dual_view.v[0] = D(w.v[j], {dv});
        w.dual_view_leaders.spacing[0] = D(w.spacing[j], {(self ? dx : 0.0) - dx});
        w.dual_view_leaders.v_lead[0] = D(w.v_lead[j], {self ? dv : 0.0});
        scenario.observe(w.roads[l], w.dual_view, t, w.dual_view_leaders, 0, std::span<D>(w.dual_observation));
        for (std::size_t k = 0; k < observation_size(); ++k) {
            w.observation[k] = w.dual_observation[k].v;
            d_observation_d_action_(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(k)) = w.dual_observation[k].d[0];
        }
    }

    // One step of environments [first, last) with their actions (actions_): the dynamics, then
    // each environment's reward, gradients, observation and bookkeeping (TrafficEnv::step and
    // the generic VectorEnv's step_one); the environments whose episode ended start their next.
    void step_slice(std::size_t part, std::size_t first, std::size_t last) {
        Workspace& w = *work_[part];
        const std::size_t c = settings_.controlled;
        const double dt = settings_.dt;
        draw_noise(w, first, last);
        advance(w, first, last, /*expert_drives=*/false);
        update_leaders(w, first, last);
        for (std::size_t b = first; b < last; ++b) {
            const std::size_t l = b - w.first;
            const std::size_t collision = check_row(w, b);
            ++w.total_steps[l];
            ++w.episode_steps[l];
            const double* out = w.controlled.data() + 4 * (b - first);
            const double* t = w.tangents.data() + 4 * (b - first);
            const double command = out[2], action = out[3];
            const double dclip = t[0], du = t[1], dx = t[2], dv = t[3];
            const RewardInput<double> in{std::span<const double>(row(w.v, w, b), n_),
                                         std::span<const double>(row(w.acceleration, w, b), n_), command,
                                         w.previous_command[l], action};
            const auto e = static_cast<Eigen::Index>(b);
            const bool collided = collision != n_;
            double reward = 0.0;
            if (collided) {
                d_reward_d_action_(e) = 0.0;
            } else {
                reward = w.objectives[l].value(in);
                const RewardGradient& g = w.gradient;
                value_and_gradient(w.objectives[l], in, w.gradient);
                d_reward_d_action_(e) = g.d_speed[c] * dv + g.d_acceleration[c] * (dv / dt) + g.d_command * du +
                                        g.d_action * dclip;
            }
            state_gradient_norms_(e) = std::sqrt(dx * dx + dv * dv);
            observe(w, b, true, first);
            w.previous_command[l] = command;
            const bool ended = record_step(b, reward, collided, w.episode_steps[l] >= settings_.horizon);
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

    std::vector<std::unique_ptr<Workspace>> work_;  // one per part, made on the part's thread

    void make_workspaces() {
        auto make = [this](std::size_t part) {
            const auto [first, last] = slice(part);
            work_[part] = std::make_unique<Workspace>(first, last - first, n_, prototype_);
        };
        guarded(make);
    }
};

}  // namespace traad
