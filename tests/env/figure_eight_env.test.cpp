// FigureEightEnv over a RingRoad of FLOW's figure-eight length: the loop without the crossing
// (figure_eight_road_env.test.cpp runs the real FigureEight). Checks FLOW's settings, the
// 28-value observation and its wrap, desired_velocity, and the one-step gradients.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <traad/env/figure_eight_env.hpp>
#include <traad/road/ring_road.hpp>

#include "support/env_checks.hpp"

namespace {

using Loop = traad::RingRoad;
using Env = traad::FigureEightEnv<Loop>;
constexpr double flow_length = 417.0;  // m: FLOW's figure-eight with ring radius 30 m (about 417 m)

static_assert(traad::Environment<Env>);
static_assert(traad::Scenario<traad::FigureEightScenario<Loop>>);

Env make_env(std::size_t horizon = 1500) {
    traad::FigureEightScenario<Loop> sc{Loop{flow_length}};
    sc.env.horizon = horizon;
    return Env{sc};
}

// Towards 8 m/s, braking when the gap to the leader (from the full observation) gets short.
double drive(const Env& env, std::size_t k) {
    const auto& s = env.state();
    const double gap = s.x[13] + flow_length - s.x[0] - 5.0;  // vehicle 0 follows 13 across the seam
    const double v_safe = std::sqrt(4.0 * std::max(0.0, gap - 3.0));
    return std::clamp(std::min(8.0, v_safe) - s.v[0] + 0.5 * std::sin(0.4 * static_cast<double>(k)), -2.9, 2.9);
}

}  // namespace

TEST_CASE("FigureEightEnv defaults are FLOW's and the observation is [v/30, x/L] of all 14 vehicles") {
    Env env = make_env();
    CHECK(env.settings().vehicles == 14);
    CHECK(env.settings().horizon == 1500);
    CHECK(env.settings().warmup_steps == 0);
    CHECK(env.action_bounds().low == -3.0);
    CHECK(env.action_bounds().high == 3.0);
    CHECK(env.observation_size() == 28);
    CHECK(env.reward().target() == 20.0);
    const auto& r = env.reset(1);
    for (std::size_t i = 0; i < 14; ++i) {
        CHECK(r.observation[i] == 0.0);
        CHECK(r.observation[14 + i] == doctest::Approx(static_cast<double>(13 - i) / 14.0));
    }
}

TEST_CASE("Positions in the observation wrap into [0, 1) as vehicles lap") {
    Env env = make_env();
    env.reset(2);
    bool lapped = false;
    for (std::size_t k = 0; k < 1500 && env.running(); ++k) {
        const auto& r = env.step(drive(env, k));
        for (std::size_t i = 0; i < 14; ++i) {
            CHECK(r.observation[14 + i] >= 0.0);
            CHECK(r.observation[14 + i] < 1.0);
            CHECK(r.observation[14 + i] * flow_length == doctest::Approx(env.road().wrap(r.info.state.x[i])));
        }
        lapped |= r.info.state.x[0] > flow_length;
    }
    CHECK(lapped);
}

TEST_CASE("FigureEightEnv one-step gradients: analytic = dual = central differences = by hand") {
    Env env = make_env(600);
    env.reset(3);
    std::size_t reward_fd = 0, steps = 0;
    for (std::size_t k = 0; k < 600 && env.running(); ++k) {
        const double act = drive(env, k);
        if (k % 10 == 0) {
            const auto g = traad::test::check_step_gradients(env, act);
            reward_fd += g.reward_fd;
            CHECK(g.entries_fd == g.entries);
            ++steps;
        }
        const auto& r = env.step(act);
        REQUIRE_FALSE(r.info.collision);
        if (r.info.state.v[0] > 0.0 && std::abs(act) < 3.0) {
            // ∂o/∂a: only v_0/30 moves with the action within a step (explicit Euler: x' = x + v dt).
            for (std::size_t j = 0; j < 28; ++j)
                CHECK(r.d_observation_d_action[j] == doctest::Approx(j == 0 ? 0.1 / 30.0 : 0.0).epsilon(1e-15));
        }
    }
    CHECK(steps == 60);
    CHECK(reward_fd + 2 >= steps);
}

TEST_CASE("FigureEightScenario validation: the vehicles must fit the loop") {
    traad::FigureEightScenario<Loop> sc{Loop{60.0}};
    CHECK_THROWS_WITH_AS(Env{sc}, doctest::Contains("initial gap"), traad::InvalidArgument);
    sc = traad::FigureEightScenario<Loop>{Loop{flow_length}};
    sc.speed_scale = 0.0;
    CHECK_THROWS_WITH_AS(Env{sc}, doctest::Contains("speed_scale"), traad::InvalidArgument);
}
