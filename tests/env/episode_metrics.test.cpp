// run_episode (env/episode_metrics.hpp): every metric recomputed independently from the steps
// of a copy of the same episode.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "traad/env/episode_metrics.hpp"
#include "traad/env/lane_env.hpp"
#include "traad/objectives/rewards.hpp"

TEST_CASE("run_episode's metrics equal the ones recomputed from the episode's steps") {
    traad::LaneScenario sc;  // 10 vehicles behind a prescribed leader, vehicle 2 controlled
    sc.env.horizon = 300;
    traad::LaneEnv<> env{sc};
    traad::LaneEnv<> replay{sc};
    const auto controller = [](const traad::StepResult& r) { return 2.0 * std::sin(10.0 * r.observation[0]); };
    std::vector<traad::StepResult> steps;
    const auto m = traad::run_episode(env, 77, controller, [&](const traad::StepResult& r) { steps.push_back(r); });

    // Replay the same episode by hand.
    const traad::StepResult* r = &replay.reset(77);
    double previous = r->info.applied_action, sum_v = 0, sum_v2 = 0, n = 0, distance = 0, fuel = 0, jerk = 0, ret = 0;
    double headway = std::numeric_limits<double>::infinity();
    std::size_t k = 0;
    traad::Leaders<double> leaders;
    while (replay.running()) {
        r = &replay.step(controller(*r));
        REQUIRE(k < steps.size());
        CHECK(r->observation == steps[k++].observation);
        for (std::size_t i = 0; i < r->info.state.size(); ++i) {
            const double v = r->info.state.v[i];
            sum_v += v;
            sum_v2 += v * v;
            n += 1;
            distance += v * 0.1;
            fuel += r->info.fuel[i] * 0.1;
        }
        jerk += std::abs(r->info.applied_action - previous);
        previous = r->info.applied_action;
        ret += r->reward;
        replay.road().leaders(r->info.state, replay.time(), leaders);
        const double v2 = r->info.state.v[2];
        if (v2 > 0.1) headway = std::min(headway, (leaders.spacing[2] - sc.env.idm.length) / v2);
    }
    CHECK(m.steps == 300);
    CHECK(k == 300);
    const double mean = sum_v / n;
    CHECK(m.mean_speed == doctest::Approx(mean).epsilon(1e-12));
    CHECK(m.speed_std == doctest::Approx(std::sqrt(sum_v2 / n - mean * mean)).epsilon(1e-9));
    CHECK(m.mpg == doctest::Approx(distance / fuel / 1609.0).epsilon(1e-12));
    CHECK(m.gallons_per_km == doctest::Approx(fuel / (distance / 1000.0)).epsilon(1e-12));
    CHECK(m.mean_jerk == doctest::Approx(jerk / 300.0).epsilon(1e-12));
    CHECK(m.episode_return == doctest::Approx(ret).epsilon(1e-12));
    CHECK(m.min_time_headway == doctest::Approx(headway).epsilon(1e-12));
    CHECK(m.min_time_headway > 0.0);
    CHECK_FALSE(m.collision);
    CHECK(m.mean_jerk > 0.0);  // the controller moves
}

TEST_CASE("run_episode reports a collision that ends the episode") {
    traad::LaneScenario sc;
    sc.env.horizon = 2000;
    traad::LaneEnv<> env{sc};
    // Vehicle 2 accelerates at the bound whatever happens: it runs into vehicle 1.
    const auto m = traad::run_episode(env, 3, [](const traad::StepResult&) { return 3.0; });
    CHECK(m.collision);
    CHECK(m.steps < 2000);
}
