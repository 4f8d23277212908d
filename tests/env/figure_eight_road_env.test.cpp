// FigureEightEnv over the real figure-eight road (road/figure_eight.hpp): FLOW's defaults and
// start, the half-spacing start that puts no two vehicles inside the crossing, a few hundred zero-action steps without a
// collision, finite one-step gradients, and ∂r/∂a against central differences of the reward.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>

#include <traad/env/figure_eight_env.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/ring_road.hpp>

#include "support/env_checks.hpp"

namespace {

using Road = traad::FigureEight;
using RoadEnv = traad::FigureEightEnv<Road>;

static_assert(traad::Environment<RoadEnv>);
static_assert(traad::Scenario<traad::FigureEightScenario<Road>>);

RoadEnv make_road_env() { return RoadEnv{traad::FigureEightScenario<Road>{Road{}}}; }

bool finite_gradients(const traad::StepResult& r) {
    if (!std::isfinite(r.d_reward_d_action)) return false;
    for (std::size_t i = 0; i < r.d_state_d_action.size(); ++i)
        if (!std::isfinite(r.d_state_d_action.x[i]) || !std::isfinite(r.d_state_d_action.v[i])) return false;
    for (const double d : r.d_observation_d_action)
        if (!std::isfinite(d)) return false;
    return true;
}

}  // namespace

TEST_CASE("FigureEightEnv<FigureEight> has FLOW's defaults, FLOW's start among them") {
    RoadEnv env = make_road_env();
    CHECK(env.settings().vehicles == 14);
    CHECK(env.settings().horizon == 1500);
    CHECK(env.observation_size() == 28);
    const traad::FigureEightScenario<Road> sc{Road{}};
    CHECK(sc.start == traad::FigureEightStart::flow);
    const auto& r = env.reset(3);
    REQUIRE(r.observation.size() == 28);
    const auto expected = sc.road.flow_start(14, 0.0);
    for (std::size_t i = 0; i < 14; ++i) {
        CHECK(env.state().x[i] == expected.x[i]);
        CHECK(r.observation[i] == 0.0);
    }
    // The controlled vehicle stands 63.6 m before the crossing, outside its approach zone.
    CHECK(sc.road.conflict(env.state().x[0]).u > 60.0);
    CHECK_FALSE(r.info.collision);
    for (std::size_t k = 0; k < 300; ++k) REQUIRE_FALSE(env.step(0.0).info.collision);
}

TEST_CASE("FigureEightEnv<FigureEight> with the half-spacing start resets half a spacing off the crossing") {
    traad::FigureEightScenario<Road> sc{Road{}};
    sc.start = traad::FigureEightStart::half_spacing;
    RoadEnv env{sc};
    const auto& r = env.reset(7);
    const double length = env.road().length();
    CHECK(length == doctest::Approx(417.94).epsilon(1e-4));
    for (std::size_t i = 0; i < 14; ++i) {
        CHECK(r.observation[i] == 0.0);
        CHECK(r.observation[14 + i] == doctest::Approx((13.0 - static_cast<double>(i) + 0.5) / 14.0));
    }
    CHECK(sc.road.conflict(env.state().x[0]).u < 15.0);  // 14.9 m before the crossing
    CHECK_FALSE(r.info.collision);
}

TEST_CASE("FigureEightScenario over a ring: the half-spacing start by default, FLOW's refused") {
    traad::FigureEightScenario<traad::RingRoad> ring{traad::RingRoad{417.94}};
    CHECK(ring.start == traad::FigureEightStart::half_spacing);
    CHECK_NOTHROW(ring.validate());
    ring.start = traad::FigureEightStart::flow;
    CHECK_THROWS_WITH_AS(ring.validate(), doctest::Contains("flow_start"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::FigureEightEnv<traad::RingRoad>{ring}, traad::InvalidArgument);
}

TEST_CASE("FigureEightEnv<FigureEight>: 400 zero-action steps, no collision, finite gradients, dr/da = FD") {
    RoadEnv env = make_road_env();
    env.reset(11);
    const double start_gap = env.state().x[0] - env.state().x[1];
    std::size_t checks = 0, reward_fd = 0;
    for (std::size_t k = 0; k < 400; ++k) {
        REQUIRE(env.running());
        if (k % 10 == 5) {
            // Probe on copies with an action inside the bounds: at a = 0 the standing controlled
            // vehicle sits on the speed clip v' = max(0, v + a dt), a kink.
            const double probe = 1.5;
            RoadEnv at = env, plus = env, minus = env;
            const double h = 1e-6;
            const auto& r = at.step(probe);
            const double fd = (plus.step(probe + h).reward - minus.step(probe - h).reward) / (2.0 * h);
            CAPTURE(k);
            CHECK(r.d_reward_d_action != 0.0);
            CHECK(std::abs(r.d_reward_d_action - fd) <= 1e-6 * std::max(1.0, std::abs(fd)));
            const auto g = traad::test::check_step_gradients(env, probe);
            reward_fd += g.reward_fd;
            CHECK(g.entries_fd == g.entries);
            ++checks;
        }
        const auto& r = env.step(0.0);
        REQUIRE_FALSE(r.info.collision);
        REQUIRE_FALSE(r.terminated);
        CHECK(r.observation.size() == 28);
        CHECK(finite_gradients(r));
        for (const double o : r.observation) CHECK(std::isfinite(o));
    }
    CHECK(checks == 40);
    CHECK(reward_fd == checks);
    // The humans closed up behind the standing controlled vehicle.
    REQUIRE(start_gap > 20.0);
    CHECK(env.state().x[0] - env.state().x[1] < 0.5 * start_gap);
}
