// VectorEnv: B environments stepped in lockstep — by `step` or by `run_segment` — are
// bit-identical to the same environments stepped one by one with the documented episode seeds,
// auto-reset included (the final observation kept, the next episode's first observation
// returned), for 1, 2 and 3 threads; bad input is rejected before any environment changes; an
// environment's own exception reaches the caller.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <traad/env/lane_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/env/vector_env.hpp>

#include "support/env_checks.hpp"

namespace {

// Episodes of 120 steps after a 200-step warm-up: a 250-step run crosses two auto-resets.
traad::RingScenario short_vector_ring() {
    traad::RingScenario sc;
    sc.env.warmup_steps = 200;
    sc.env.horizon = 120;
    return sc;
}

// A deterministic policy of the observation (FLOW's ring: v/15, Δv/15, spacing/270).
template <class Row>
double policy(const Row& o, std::size_t k) {
    const double v = o[0] * 15.0;
    const double gap = o[2] * 270.0 - 5.0;
    const double v_safe = std::sqrt(1.6 * std::max(0.0, gap - 3.0));
    return std::clamp(std::min(5.0, v_safe) - v + 0.2 * std::sin(0.5 * static_cast<double>(k)), -0.95, 0.95);
}

// Environment b of `envs`, replayed alone: its outputs after each step equal the vector's row b.
template <class Env>
struct Replay {
    Env env;
    std::size_t b;
    std::uint64_t episode = 0;
    const traad::VectorEnv<Env>& envs;

    void reset() { REQUIRE(same_row(env.reset(envs.episode_seed(b, episode++)).observation, envs.observations())); }

    std::size_t collisions = 0;

    void step(double action) {
        const traad::StepResult& r = env.step(action);
        if (r.terminated) ++collisions;
        const auto row = static_cast<Eigen::Index>(b);
        CHECK(envs.rewards()(row) == r.reward);
        CHECK(envs.d_reward_d_action()(row) == r.d_reward_d_action);
        CHECK(same_row(r.d_observation_d_action, envs.d_observation_d_action()));
        CHECK(envs.terminated()[b] == (r.terminated ? 1 : 0));
        CHECK(envs.truncated()[b] == (r.truncated ? 1 : 0));
        if (r.terminated || r.truncated) {
            CHECK(same_row(r.observation, envs.final_observations()));
            reset();  // the vector has started the next episode already
        } else {
            CHECK(same_row(r.observation, envs.observations()));
        }
    }

    bool same_row(const std::vector<double>& o, const typename traad::VectorEnv<Env>::RowMatrix& m) const {
        for (std::size_t k = 0; k < o.size(); ++k)
            if (!(m(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(k)) == o[k])) return false;
        return true;
    }
};

// The action of environment b at step t: the policy above, or with `reckless` +1 m/s² for the
// odd environments, which then drive into their leaders (episodes that end in a collision,
// apart from the others).
template <class Row>
double action_of(const Row& o, std::size_t b, std::size_t t, bool reckless) {
    return reckless && b % 2 == 1 ? 1.0 : policy(o, t);
}

template <class Env>
void check_vector_equals_sequential(const Env& prototype, std::size_t count, std::size_t threads, bool segment,
                                    bool reckless = false) {
    CAPTURE(threads);
    CAPTURE(segment);
    CAPTURE(reckless);
    traad::VectorEnv<Env> envs{prototype, count, 2024, threads};
    CHECK(envs.threads() == std::min(threads, count));
    envs.reset();
    std::vector<Replay<Env>> alone;
    for (std::size_t b = 0; b < count; ++b) alone.push_back({prototype, b, 0, envs});
    for (auto& r : alone) r.reset();
    constexpr std::size_t steps = 250;
    if (segment) {
        std::vector<std::size_t> records(count, 0);
        envs.run_segment(
            steps,
            [&](std::size_t, std::size_t first, std::size_t last, std::size_t t, Eigen::Ref<Eigen::VectorXd> actions) {
                for (std::size_t b = first; b < last; ++b)
                    actions(static_cast<Eigen::Index>(b - first)) =
                        action_of(envs.observations().row(static_cast<Eigen::Index>(b)), b, t, reckless);
            },
            [&](std::size_t, std::size_t b, std::size_t t) {
                CHECK(t == records[b]++);  // in step order, once per environment
            });
        // Replay afterwards from the recorded actions is not possible (one row each), so replay
        // the segment as steps: a second vector stepped by `step` must end bit-identical.
        traad::VectorEnv<Env> stepped{prototype, count, 2024, 1};
        stepped.reset();
        Eigen::VectorXd actions(static_cast<Eigen::Index>(count));
        for (std::size_t t = 0; t < steps; ++t) {
            for (std::size_t b = 0; b < count; ++b)
                actions(static_cast<Eigen::Index>(b)) =
                    action_of(stepped.observations().row(static_cast<Eigen::Index>(b)), b, t, reckless);
            stepped.step(actions);
        }
        CHECK(stepped.observations() == envs.observations());
        CHECK(stepped.final_observations() == envs.final_observations());
        CHECK(stepped.rewards() == envs.rewards());
        for (std::size_t b = 0; b < count; ++b) {
            CHECK(records[b] == steps);
            CHECK(stepped.state(b).x == envs.state(b).x);
            if (!reckless) CHECK(stepped.episodes_started(b) == 3);  // 250 steps of 120-step episodes: two auto-resets
        }
        return;
    }
    Eigen::VectorXd actions(static_cast<Eigen::Index>(count));
    for (std::size_t t = 0; t < steps; ++t) {
        for (std::size_t b = 0; b < count; ++b)
            actions(static_cast<Eigen::Index>(b)) = action_of(envs.observations().row(static_cast<Eigen::Index>(b)), b, t, reckless);
        envs.step(actions);
        for (std::size_t b = 0; b < count; ++b) alone[b].step(actions(static_cast<Eigen::Index>(b)));
    }
    std::size_t collisions = 0;
    for (std::size_t b = 0; b < count; ++b) {
        CAPTURE(b);
        CHECK(alone[b].episode >= 3);  // the horizon (or a collision) ended at least two episodes
        CHECK(envs.finished_length(b) >= 1);
        CHECK(envs.finished_length(b) <= 120);
        collisions += alone[b].collisions;
    }
    if (reckless) CHECK(collisions >= count / 2);  // every reckless environment collided at least once
}

}  // namespace

TEST_CASE("A vector environment is bit-identical to its environments stepped one by one, auto-reset included") {
    const traad::RingEnv<traad::CombinedReward<>> ring{short_vector_ring()};
    for (std::size_t threads : {1u, 2u, 3u})
        for (bool segment : {false, true}) check_vector_equals_sequential(ring, 5, threads, segment);
    check_vector_equals_sequential(ring, 1, 2, false);  // more threads than environments
    // Collisions in some environments (each resets alone; no safety layer, as by default); the
    // paper's gate with FLOW's safe-speed layer; an episode-aware reward (the target set from
    // each episode's ring).
    const traad::RingScenario open = short_vector_ring();
    for (std::size_t threads : {1u, 2u})
        for (bool segment : {false, true})
            check_vector_equals_sequential(traad::RingEnv<traad::CombinedReward<>>{open}, 5, threads, segment, true);
    traad::RingScenario safe = open;
    safe.env.safe_speed.enabled = true;
    safe.env.gating = {true, 0.0};
    check_vector_equals_sequential(traad::RingEnv<traad::DesiredVelocity>{safe, traad::DesiredVelocity::ring_equilibrium()},
                                   4, 2, false);
    // The controlled vehicle inside the platoon (its leader is vehicle 4, not across the seam),
    // and without noise (the humans' draws skipped).
    traad::RingScenario inner = short_vector_ring();
    inner.env.controlled = 5;
    check_vector_equals_sequential(traad::RingEnv<traad::CombinedReward<>>{inner}, 3, 2, true);
    inner.env.noise = 0.0;
    check_vector_equals_sequential(traad::RingEnv<traad::CombinedReward<>>{inner}, 2, 1, false);
    traad::LaneScenario lane;
    lane.env.horizon = 120;
    check_vector_equals_sequential(traad::LaneEnv<>{lane}, 3, 2, false);
}

TEST_CASE("Each environment's episodes have their own seeds; the same seed gives the same episodes") {
    traad::VectorEnv<traad::RingEnv<>> envs{traad::RingEnv<>{short_vector_ring()}, 4, 7, 2};
    envs.reset();
    for (std::size_t a = 0; a < 4; ++a) {
        CHECK(envs.episode_seed(a, 0) != envs.episode_seed(a, 1));
        for (std::size_t b = a + 1; b < 4; ++b) {
            CHECK(envs.episode_seed(a, 0) != envs.episode_seed(b, 0));
            CHECK(envs.state(a).v != envs.state(b).v);
        }
    }
    traad::VectorEnv<traad::RingEnv<>> again{traad::RingEnv<>{short_vector_ring()}, 4, 7, 1};
    again.reset();
    CHECK(again.observations() == envs.observations());
}

TEST_CASE("Bad vector input is rejected before any environment changes") {
    traad::VectorEnv<traad::RingEnv<>> envs{traad::RingEnv<>{short_vector_ring()}, 3, 1, 2};
    CHECK_THROWS_WITH_AS(envs.step(Eigen::VectorXd::Zero(3)), doctest::Contains("call reset first"), std::logic_error);
    envs.reset();
    const auto before = envs.state(0);
    CHECK_THROWS_WITH_AS(envs.step(Eigen::VectorXd::Zero(2)), doctest::Contains("actions.size()"), traad::InvalidArgument);
    Eigen::VectorXd bad = Eigen::VectorXd::Zero(3);
    bad(1) = NAN;
    CHECK_THROWS_WITH_AS(envs.step(bad), doctest::Contains("actions[1]"), traad::InvalidArgument);
    CHECK(envs.state(0).x == before.x);
    CHECK(envs.time(0) == envs.time(1));
    CHECK_THROWS_WITH_AS((traad::VectorEnv<traad::RingEnv<>>{traad::RingEnv<>{}, 0, 1, 2}), doctest::Contains("count"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS((traad::VectorEnv<traad::RingEnv<>>{traad::RingEnv<>{}, 2, 1, 0}), doctest::Contains("threads"),
                         traad::InvalidArgument);
}

TEST_CASE("An exception thrown by an environment in a worker reaches the caller; the vector then needs a reset") {
    // A warm-up that collides: a crowded ring (1.4 m gaps) with huge noise (√0.5 · 3 m/s²) and
    // half-second Euler steps.
    traad::RingScenario crowded;
    crowded.length_min = crowded.length_max = 140.0;
    crowded.bunching = 0.0;
    crowded.env.dt = 0.5;
    crowded.env.noise = 3.0;
    crowded.env.warmup_steps = 500;
    traad::VectorEnv<traad::RingEnv<>> envs{traad::RingEnv<>{crowded}, 4, 1, 2};
    bool threw = false;
    try {
        envs.reset();
    } catch (const traad::CollisionError& e) {
        threw = true;
        CHECK(std::string(e.what()).find("warm-up") != std::string::npos);
    }
    CHECK(threw);
    CHECK_FALSE(envs.running());
    CHECK_THROWS_AS(envs.step(Eigen::VectorXd::Zero(4)), std::logic_error);
}
