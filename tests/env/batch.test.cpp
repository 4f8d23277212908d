// EnvBatch: parallel reset and step with per-environment seeds are bit-identical to stepping the
// environments one by one, for 1, 2 and 3 threads; bad input is rejected before any environment
// changes; an environment's own exception reaches the caller.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include <traad/env/batch.hpp>
#include <traad/env/lane_env.hpp>
#include <traad/env/ring_env.hpp>

#include "support/env_checks.hpp"

namespace {

traad::RingScenario short_ring() {
    traad::RingScenario sc;
    sc.env.warmup_steps = 200;
    sc.env.horizon = 250;
    return sc;
}

// A deterministic policy of the observation (FLOW's ring: v/15, Δv/15, spacing/270).
double policy(const traad::StepResult& r, std::size_t k) {
    const double v = r.observation[0] * 15.0;
    const double gap = r.observation[2] * 270.0 - 5.0;
    const double v_safe = std::sqrt(1.6 * std::max(0.0, gap - 3.0));
    return std::clamp(std::min(5.0, v_safe) - v + 0.2 * std::sin(0.5 * static_cast<double>(k)), -0.95, 0.95);
}

template <class Env>
void check_batch_equals_sequential(const Env& prototype, std::size_t count, std::size_t threads) {
    CAPTURE(threads);
    const auto seeds = traad::EnvBatch<Env>::seeds(2024, count);
    traad::EnvBatch<Env> batch{count, prototype, threads};
    CHECK(batch.threads() == threads);
    std::vector<Env> alone(count, prototype);
    batch.reset(seeds);
    for (std::size_t e = 0; e < count; ++e) REQUIRE(traad::test::same(batch.result(e), alone[e].reset(seeds[e])));
    std::vector<double> actions(count);
    for (std::size_t k = 0; k < 250; ++k) {
        for (std::size_t e = 0; e < count; ++e) actions[e] = policy(batch.result(e), k);
        batch.step(actions);
        for (std::size_t e = 0; e < count; ++e) REQUIRE(traad::test::same(batch.result(e), alone[e].step(actions[e])));
    }
    for (std::size_t e = 0; e < count; ++e) CHECK(batch.result(e).truncated);
}

}  // namespace

TEST_CASE("A batch stepped in parallel is bit-identical to its environments stepped one by one") {
    const traad::RingEnv<traad::CombinedReward<>> ring{short_ring()};
    for (std::size_t threads : {1u, 2u, 3u}) check_batch_equals_sequential(ring, 5, threads);
    check_batch_equals_sequential(ring, 1, 2);  // more threads than environments
}

TEST_CASE("Per-environment seeds give different episodes; the same seed the same one") {
    const auto seeds = traad::EnvBatch<traad::RingEnv<>>::seeds(7, 4);
    for (std::size_t a = 0; a < 4; ++a)
        for (std::size_t b = a + 1; b < 4; ++b) CHECK(seeds[a] != seeds[b]);
    CHECK(traad::EnvBatch<traad::RingEnv<>>::seeds(7, 4) == seeds);
    traad::EnvBatch<traad::RingEnv<>> batch{4, traad::RingEnv<>{short_ring()}, 2};
    batch.reset(seeds);
    for (std::size_t a = 0; a < 4; ++a)
        for (std::size_t b = a + 1; b < 4; ++b)
            CHECK(batch.result(a).info.state.v != batch.result(b).info.state.v);
}

TEST_CASE("Bad batch input is rejected before any environment changes") {
    traad::EnvBatch<traad::RingEnv<>> batch{3, traad::RingEnv<>{short_ring()}, 2};
    CHECK_THROWS_WITH_AS(batch.step(std::vector<double>{0.0, 0.0, 0.0}), doctest::Contains("no running episode"),
                         std::logic_error);
    CHECK_THROWS_WITH_AS(batch.reset(std::vector<std::uint64_t>{1, 2}), doctest::Contains("seeds.size()"),
                         traad::InvalidArgument);
    batch.reset(std::vector<std::uint64_t>{1, 2, 3});
    const auto before = batch.env(0).state();
    CHECK_THROWS_WITH_AS(batch.step(std::vector<double>{0.0, 0.0}), doctest::Contains("actions.size()"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(batch.step(std::vector<double>{0.0, NAN, 0.0}), doctest::Contains("actions[1]"),
                         traad::InvalidArgument);
    CHECK(batch.env(0).state().x == before.x);
    CHECK(batch.env(0).time() == batch.env(1).time());
    CHECK_THROWS_WITH_AS((traad::EnvBatch<traad::RingEnv<>>{0, traad::RingEnv<>{}, 2}), doctest::Contains("count"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS((traad::EnvBatch<traad::RingEnv<>>{2, traad::RingEnv<>{}, 0}), doctest::Contains("threads"),
                         traad::InvalidArgument);
}

TEST_CASE("An exception thrown by an environment in a worker reaches the caller") {
    // A warm-up that collides: a crowded ring (1.4 m gaps) with huge noise (√0.5 · 3 m/s²) and
    // half-second Euler steps.
    traad::RingScenario crowded;
    crowded.length_min = crowded.length_max = 140.0;
    crowded.bunching = 0.0;
    crowded.env.dt = 0.5;
    crowded.env.noise = 3.0;
    crowded.env.warmup_steps = 500;
    traad::EnvBatch<traad::RingEnv<>> batch{4, traad::RingEnv<>{crowded}, 2};
    bool threw = false;
    try {
        batch.reset(traad::EnvBatch<traad::RingEnv<>>::seeds(1, 4));
    } catch (const traad::CollisionError& e) {
        threw = true;
        CHECK(std::string(e.what()).find("warm-up") != std::string::npos);
    }
    CHECK(threw);
}

TEST_CASE("A batch of lane environments is bit-identical too") {
    traad::EnvBatch<traad::LaneEnv<>> batch{3, traad::LaneEnv<>{}, 2};
    std::vector<traad::LaneEnv<>> alone(3);
    const std::vector<std::uint64_t> seeds{5, 6, 7};
    batch.reset(seeds);
    for (std::size_t e = 0; e < 3; ++e) alone[e].reset(seeds[e]);
    std::vector<double> actions(3);
    for (std::size_t k = 0; k < 200; ++k) {
        for (std::size_t e = 0; e < 3; ++e) {
            const auto& o = batch.result(e).observation;  // v/30, Δv/30, spacing/100: follow the leader
            const double gap = o[2] * 100.0 - 5.0, v = o[0] * 30.0;
            actions[e] = std::clamp(0.8 * (std::min(v + o[1] * 30.0 + 1.0, std::sqrt(4.0 * std::max(0.0, gap - 3.0))) - v),
                                    -2.9, 2.9);
        }
        batch.step(actions);
        for (std::size_t e = 0; e < 3; ++e) REQUIRE(traad::test::same(batch.result(e), alone[e].step(actions[e])));
    }
}
