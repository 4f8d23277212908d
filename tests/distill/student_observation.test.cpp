// The student observation (distill/student_observation.hpp): the readings of one vehicle's
// sensors computed by hand on a ring, the scaling, the history, and bad settings.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/env/ring_env.hpp"
#include "traad/road/leaders.hpp"
#include "traad/road/open_lane.hpp"
#include "traad/road/ring_road.hpp"

TEST_CASE("read_vehicle: gap and closing speed on a ring, the seam included") {
    const traad::RingRoad road{100.0};
    traad::TrafficState<double> s(3);
    s.x = {60.0, 30.0, 5.0};  // vehicle 0 front-most; it follows vehicle 2 across the seam
    s.v = {8.0, 10.0, 7.0};
    traad::Leaders<double> scratch;
    const auto r1 = traad::read_vehicle(road, s, 0.0, 1, 5.0, 200.0, scratch);
    CHECK(r1.speed == 10.0);
    CHECK(r1.gap == doctest::Approx(60.0 - 30.0 - 5.0));
    CHECK(r1.closing == doctest::Approx(10.0 - 8.0));
    const auto r0 = traad::read_vehicle(road, s, 0.0, 0, 5.0, 200.0, scratch);
    CHECK(r0.gap == doctest::Approx(5.0 + 100.0 - 60.0 - 5.0));
    CHECK(r0.closing == doctest::Approx(8.0 - 7.0));
    // the maximum gap clips
    CHECK(traad::read_vehicle(road, s, 0.0, 0, 5.0, 20.0, scratch).gap == 20.0);
    CHECK_THROWS_AS(traad::read_vehicle(road, s, 0.0, 3, 5.0, 200.0, scratch), traad::InvalidArgument);
}

TEST_CASE("read_vehicle: a free road's infinite gap becomes the maximum gap") {
    const traad::OpenLane road;
    traad::TrafficState<double> s(1);
    s.x = {0.0};
    s.v = {12.0};
    traad::Leaders<double> scratch;
    const auto r = traad::read_vehicle(road, s, 0.0, 0, 5.0, 150.0, scratch);
    CHECK(r.gap == 150.0);
    CHECK(r.closing == 0.0);
}

TEST_CASE("StudentObservation: scaling and a history of k readings, newest first") {
    traad::StudentObservationSettings set;
    set.history = 2;
    set.speed_scale = 10.0;
    set.gap_scale = 20.0;
    traad::StudentObservation o(set);
    REQUIRE(o.size() == 9);
    o.reset(traad::VehicleReading{5.0, 10.0, 1.0});
    for (std::size_t lag = 0; lag < 3; ++lag) {
        CHECK(o.values()[3 * lag] == doctest::Approx(0.5));
        CHECK(o.values()[3 * lag + 1] == doctest::Approx(0.5));
        CHECK(o.values()[3 * lag + 2] == doctest::Approx(0.1));
    }
    o.update(traad::VehicleReading{6.0, 12.0, -2.0});
    o.update(traad::VehicleReading{7.0, 14.0, 3.0});
    const double expected[9] = {0.7, 0.7, 0.3, 0.6, 0.6, -0.2, 0.5, 0.5, 0.1};
    for (std::size_t k = 0; k < 9; ++k) CHECK(o.values()[k] == doctest::Approx(expected[k]));
}

TEST_CASE("StudentObservation of a RingEnv is its controlled vehicle's reading, not the teacher's observation") {
    traad::RingScenario sc;
    sc.env.warmup_steps = 50;
    sc.env.horizon = 20;
    traad::RingEnv<> env(sc);
    const traad::StepResult& r = env.reset(3);
    traad::StudentObservation o({1, 15.0, 50.0, 200.0});
    o.reset(env);
    // FLOW's observation is [v/15, (v_L − v)/15, d/270]; the student's [v/15, (d − l)/50, (v − v_L)/15, …]
    CHECK(o.values()[0] == doctest::Approx(r.observation[0]));
    CHECK(o.values()[2] == doctest::Approx(-r.observation[1]));
    CHECK(o.values()[1] == doctest::Approx((r.observation[2] * 270.0 - sc.env.idm.length) / 50.0));
    const double before = o.values()[0];
    env.step(1.0);
    o.update(env);
    CHECK(o.values()[3] == before);
    CHECK(o.values()[0] == doctest::Approx(env.last().observation[0]));
}

TEST_CASE("StudentObservationSettings: bad settings are rejected naming the field") {
    traad::StudentObservationSettings s;
    s.gap_scale = 0.0;
    CHECK_THROWS_WITH_AS(traad::StudentObservation{s}, doctest::Contains("gap_scale"), traad::InvalidArgument);
    s = {};
    s.speed_scale = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_WITH_AS(traad::StudentObservation{s}, doctest::Contains("speed_scale"), traad::InvalidArgument);
    s = {};
    s.history = 5000;
    CHECK_THROWS_WITH_AS(traad::StudentObservation{s}, doctest::Contains("history"), traad::InvalidArgument);
    s = {};
    s.gap_max = -1.0;
    CHECK_THROWS_WITH_AS(traad::StudentObservation{s}, doctest::Contains("gap_max"), traad::InvalidArgument);
}
