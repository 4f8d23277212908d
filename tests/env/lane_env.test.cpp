// LaneEnv: the platoon behind a prescribed leader — defaults, the equilibrium reset, a steady
// platoon without noise, determinism, the one-step gradients (duals, central differences, hand
// values) for the paper's reward and its ablations, and validation.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include <traad/env/lane_env.hpp>
#include <traad/models/idm.hpp>
#include <traad/objectives/rewards.hpp>

#include "support/env_checks.hpp"

namespace {

static_assert(traad::Environment<traad::LaneEnv<>>);
static_assert(traad::Scenario<traad::LaneScenario>);

// Towards the leader's speed, never faster than a speed that stops 3 m short of it at 2 m/s².
double follow(const traad::StepResult& r, std::size_t k) {
    const double v = r.observation[0] * 30.0;
    const double v_lead = v + r.observation[1] * 30.0;
    const double gap = r.observation[2] * 100.0 - 5.0;
    const double v_safe = std::sqrt(4.0 * std::max(0.0, gap - 3.0));
    return std::clamp(0.8 * (std::min(v_lead + 1.0, v_safe) - v) + 0.5 * std::sin(0.3 * static_cast<double>(k)), -2.9,
                      2.9);
}

}  // namespace

TEST_CASE("LaneEnv defaults and the equilibrium platoon at reset") {
    traad::LaneEnv<> env;
    CHECK(env.settings().vehicles == 10);
    CHECK(env.settings().controlled == 2);
    CHECK(env.settings().horizon == 1000);
    CHECK(env.action_bounds().low == -3.0);
    CHECK(env.action_bounds().high == 3.0);
    CHECK(env.observation_size() == 3);
    CHECK(env.reward().alpha() == 0.5);  // the paper's R_comb by default

    const auto& r = env.reset(3);
    const auto& lead = env.road().leader();
    const double u0 = lead.speed(0.0);
    CHECK(u0 >= 5.0);
    CHECK(u0 < 20.0);
    for (double t = 0.0; t <= 100.0; t += 10.0) {
        CHECK(lead.speed(t) >= 5.0);
        CHECK(lead.speed(t) < 20.0);
    }
    const traad::Idm<> idm{env.settings().idm};
    const double spacing = idm.equilibrium_gap(u0) + 5.0;
    const auto& s = env.state();
    CHECK(lead.position(0.0) - s.x[0] == doctest::Approx(spacing));
    for (std::size_t i = 1; i < 10; ++i) {
        CHECK(s.x[i - 1] - s.x[i] == doctest::Approx(spacing));
        CHECK(s.v[i] == u0);
    }
    CHECK(env.expert_action() == doctest::Approx(0.0).epsilon(1e-9).scale(1.0));  // in equilibrium
    CHECK(r.observation[0] == doctest::Approx(u0 / 30.0));
    CHECK(r.observation[1] == doctest::Approx(0.0).scale(1.0));
    CHECK(r.observation[2] == doctest::Approx(spacing / 100.0));
}

TEST_CASE("Without noise behind a steady leader, the expert-driven platoon stays in equilibrium") {
    traad::LaneScenario sc;
    sc.env.noise = 0.0;
    sc.leader_speed_min = sc.leader_speed_max = 12.0;
    sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    traad::LaneEnv<> env{sc};
    env.reset(1);
    for (int k = 0; k < 300; ++k) {
        const auto& r = env.step(0.0);
        for (double v : r.info.state.v) CHECK(v == doctest::Approx(12.0).epsilon(1e-6));
    }
}

TEST_CASE("LaneEnv episodes are bit-identical per seed") {
    traad::LaneEnv<> a, b;
    const auto* ra = &a.reset(17);
    const auto* rb = &b.reset(17);
    for (std::size_t k = 0; k < 300 && a.running(); ++k) {
        const double act = follow(*ra, k);
        ra = &a.step(act);
        rb = &b.step(act);
        REQUIRE(traad::test::same(*ra, *rb));
    }
}

TEST_CASE("LaneEnv one-step gradients: analytic = dual transition = central differences") {
    auto run = [](auto env) {
        const traad::StepResult* r = &env.reset(6);
        std::size_t reward_fd = 0, steps = 0;
        for (std::size_t k = 0; k < 300 && env.running(); ++k) {
            const double act = follow(*r, k);
            if (k % 7 == 0) {
                const auto g = traad::test::check_step_gradients(env, act);
                reward_fd += g.reward_fd;
                CHECK(g.entries_fd == g.entries);
                ++steps;
            }
            r = &env.step(act);
            REQUIRE_FALSE(r->info.collision);
        }
        CHECK(steps > 40);
        CHECK(reward_fd + 3 >= steps);
    };
    run(traad::LaneEnv<>{});
    run(traad::LaneEnv<>{traad::LaneScenario{}, traad::CombinedReward<>::no_fuel()});
    run(traad::LaneEnv<>{traad::LaneScenario{}, traad::CombinedReward<>::no_jerk()});
    run(traad::LaneEnv<traad::CombinedReward<traad::PolynomialFuel>>{});
    run(traad::LaneEnv<traad::MilesPerGallon<>>{});
}

TEST_CASE("LaneEnv gradient by hand: the paper's reward through the controlled vehicle") {
    traad::LaneEnv<> env;
    env.reset(2);
    const double u_prev = env.previous_command();
    const double v_before = env.state().v[2];
    const double a = 0.7, dt = 0.1;
    const auto& r = env.step(a);
    const auto& v = r.info.state.v;
    // ∂r/∂a = 0.5 dt/N + 0.5 (∂R_mpg/∂v'_c dt + ∂R_mpg/∂ā_c) − 0.1 · 2 (u − u_prev), with R_mpg's
    // M the number of vehicles that burn fuel and g_c = g(v'_c, ā_c), ā_c = (v'_c − v_c)/dt.
    std::size_t counted = 0;
    for (double rate : r.info.fuel) counted += rate > 0.0;
    const traad::PowerDemandFuel fuel{};
    const auto f = fuel.partials(v[2], (v[2] - v_before) / dt);
    const double g = f.gallons_per_second;
    const double d_mpg_dv = (1.0 / g - v[2] * f.d_speed / (g * g)) / (1609.0 * static_cast<double>(counted));
    const double d_mpg_da = -v[2] * f.d_acceleration / (g * g) / (1609.0 * static_cast<double>(counted));
    const double expected = 0.5 * dt / 10.0 + 0.5 * (d_mpg_dv * dt + d_mpg_da) - 0.1 * 2.0 * (a - u_prev);
    CHECK(r.d_reward_d_action == doctest::Approx(expected).epsilon(1e-12));
    CHECK(r.d_state_d_action.v[2] == dt);
    CHECK(r.d_observation_d_action[0] == doctest::Approx(dt / 30.0).epsilon(1e-15));
}

TEST_CASE("LaneScenario validation names the field") {
    auto bad = [](auto edit) {
        traad::LaneScenario sc;
        edit(sc);
        return traad::LaneEnv<>{sc};
    };
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.leader_speed_max = 35.0; }), doctest::Contains("desired_speed"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.leader_speed_min = 25.0; }), doctest::Contains("leader_speed_max"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.leader_sample_dt = 0.0; }), doctest::Contains("leader_sample_dt"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.controlled = 10; }), doctest::Contains("controlled"),
                         traad::InvalidArgument);
}
