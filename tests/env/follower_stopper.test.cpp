// FollowerStopper (env/follower_stopper.hpp): the commanded speed in each band and at the
// edges against hand-computed values, the controller reading the controlled vehicle from the
// environment (ring and lane), U's validation, and one ring episode whose speed spread it lowers.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "traad/core/errors.hpp"
#include "traad/env/episode_metrics.hpp"
#include "traad/env/follower_stopper.hpp"
#include "traad/env/lane_env.hpp"
#include "traad/env/ring_env.hpp"

TEST_CASE("follower_stopper_speed: the three bands and both edges, by hand") {
    // Closing on a slower leader: v = 5, v_L = 3, U = 4 m/s. Δv₋ = min(3 − 5, 0) = −2, Δv₋² = 4:
    //   Δx_1 = 4.5 + 4/3 = 35/6 ≈ 5.8333,  Δx_2 = 5.25 + 4/2 = 7.25,  Δx_3 = 6 + 4/1 = 10   m
    //   w = min(max(3, 0), 4) = 3 m/s
    const double v = 5.0, v_lead = 3.0, u = 4.0;
    const double dx1 = 4.5 + 4.0 / 3.0;
    // At and below the lower edge: stop.
    CHECK(traad::follower_stopper_speed(2.0, v, v_lead, u) == 0.0);
    CHECK(traad::follower_stopper_speed(dx1, v, v_lead, u) == 0.0);
    CHECK(traad::follower_stopper_speed(-1.0, v, v_lead, u) == 0.0);
    // Band 1 (Δx_1, Δx_2]: w (Δx − Δx_1)/(Δx_2 − Δx_1); Δx = 6.5: 6.5 − 35/6 = 2/3, 7.25 − 35/6 = 17/12,
    //   3 · (2/3)/(17/12) = 3 · 8/17 = 24/17 ≈ 1.4118 m/s; at Δx_2 exactly w = 3.
    CHECK(traad::follower_stopper_speed(6.5, v, v_lead, u) == doctest::Approx(24.0 / 17.0).epsilon(1e-14));
    CHECK(traad::follower_stopper_speed(7.25, v, v_lead, u) == doctest::Approx(3.0).epsilon(1e-14));
    // Just above Δx_1 the command is small: continuity at the lower edge.
    CHECK(traad::follower_stopper_speed(dx1 + 1e-9, v, v_lead, u) == doctest::Approx(0.0).epsilon(1e-7));
    // Band 2 (Δx_2, Δx_3]: w + (U − w)(Δx − Δx_2)/(Δx_3 − Δx_2); Δx = 8.5: 3 + 1 · 1.25/2.75 = 3 + 5/11
    //   ≈ 3.4545 m/s; at Δx_3 exactly 3 + 1 · 1 = 4 = U.
    CHECK(traad::follower_stopper_speed(8.5, v, v_lead, u) == doctest::Approx(3.0 + 5.0 / 11.0).epsilon(1e-14));
    CHECK(traad::follower_stopper_speed(10.0, v, v_lead, u) == doctest::Approx(4.0).epsilon(1e-14));
    // Above the upper edge: U.
    CHECK(traad::follower_stopper_speed(10.0 + 1e-9, v, v_lead, u) == 4.0);
    CHECK(traad::follower_stopper_speed(50.0, v, v_lead, u) == 4.0);

    // A faster leader: v = 2, v_L = 6, U = 4. Δv₋ = 0, so Δx_k = Δx⁰_k = 4.5, 5.25, 6; w = min(6, 4) = 4 = U:
    //   Δx = 5: 4 · (5 − 4.5)/(5.25 − 4.5) = 4 · 2/3 = 8/3 m/s; band 2 is flat at U.
    CHECK(traad::follower_stopper_speed(4.5, 2.0, 6.0, 4.0) == 0.0);
    CHECK(traad::follower_stopper_speed(5.0, 2.0, 6.0, 4.0) == doctest::Approx(8.0 / 3.0).epsilon(1e-14));
    CHECK(traad::follower_stopper_speed(5.6, 2.0, 6.0, 4.0) == doctest::Approx(4.0).epsilon(1e-14));
    CHECK(traad::follower_stopper_speed(7.0, 2.0, 6.0, 4.0) == 4.0);
    // U = 0: the command is 0 everywhere.
    CHECK(traad::follower_stopper_speed(8.5, v, v_lead, 0.0) == 0.0);
    CHECK(traad::follower_stopper_speed(50.0, v, v_lead, 0.0) == 0.0);
}

TEST_CASE("FollowerStopper reads the controlled vehicle's gap and speeds from the environment") {
    SUBCASE("ring: the same numbers as decoding FLOW's observation") {
        traad::RingScenario sc;
        sc.env.horizon = 50;
        traad::RingEnv<> env{sc};
        const traad::FollowerStopper stopper{env, 3.0};
        const traad::StepResult* r = &env.reset(7);
        while (env.running()) {
            // o = [v/15, (v_L − v)/15, spacing/270]
            const double v = r->observation[0] * 15.0;
            const double v_lead = v + r->observation[1] * 15.0;
            const double gap = r->observation[2] * sc.length_max - sc.env.idm.length;
            const double expected = (traad::follower_stopper_speed(gap, v, v_lead, 3.0) - v) / sc.env.dt;
            CHECK(stopper(*r) == doctest::Approx(expected).epsilon(1e-9).scale(1.0));
            r = &env.step(stopper(*r));
        }
    }
    SUBCASE("lane: vehicle 2 and its leader, from the road") {
        traad::LaneScenario sc;  // vehicle 2 controlled
        sc.env.horizon = 30;
        traad::LaneEnv<> env{sc};
        const traad::FollowerStopper stopper{env, 8.0};
        const traad::StepResult* r = &env.reset(11);
        traad::Leaders<double> leaders;
        while (env.running()) {
            env.road().leaders(r->info.state, env.time(), leaders);
            const double v = r->info.state.v[2];
            const double v_cmd = traad::follower_stopper_speed(leaders.spacing[2] - 5.0, v, r->info.state.v[1], 8.0);
            CHECK(stopper.commanded_speed() == v_cmd);
            CHECK(stopper.acceleration() == doctest::Approx((v_cmd - v) / 0.1).epsilon(1e-14));
            r = &env.step(stopper(*r));
        }
    }
}

TEST_CASE("FollowerStopper: U must be finite and >= 0") {
    traad::RingEnv<> env{};
    CHECK_THROWS_AS(traad::FollowerStopper(env, -0.5), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::FollowerStopper(env, std::nan("")), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::FollowerStopper(env, std::numeric_limits<double>::infinity()), traad::InvalidArgument);
    CHECK_THROWS_WITH(traad::FollowerStopper(env, -0.5), doctest::Contains("desired_speed"));
    CHECK(traad::FollowerStopper(env, 0.0).desired_speed() == 0.0);
}

TEST_CASE("FollowerStopper lowers the ring's speed spread against IDM only") {
    traad::RingScenario sc;  // FLOW's defaults: 22 vehicles, 750 warm-up steps
    sc.env.horizon = 600;
    traad::RingScenario idm_only = sc;
    idm_only.env.gating = {true, std::numeric_limits<double>::infinity()};  // the expert always drives
    traad::RingEnv<> baseline{idm_only};
    traad::RingEnv<> controlled{sc};
    const auto idm = traad::run_episode(baseline, 2024, [](const traad::StepResult&) { return 0.0; });
    const auto fs = traad::run_episode(controlled, 2024, traad::FollowerStopper{controlled, 3.0});
    MESSAGE("speed std: IDM only " << idm.speed_std << " m/s, FollowerStopper " << fs.speed_std << " m/s");
    CHECK_FALSE(idm.collision);
    CHECK_FALSE(fs.collision);
    CHECK(fs.speed_std < 0.8 * idm.speed_std);
}
