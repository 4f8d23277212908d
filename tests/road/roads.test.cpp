// Roads: leaders and spacings on the ring (seam included) and the open lane, the prescribed
// leader's exact position integral, and validation of initial states.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include <traad/road/leaders.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

TEST_CASE("RingRoad: vehicle 0 follows vehicle N-1 across the seam") {
    const traad::RingRoad ring{100.0};
    const traad::TrafficState<double> s({90.0, 50.0, 20.0}, {1.0, 2.0, 3.0});
    traad::Leaders<double> l;
    ring.leaders(s, 0.0, l);
    CHECK(l.index == std::vector<int>{2, 0, 1});
    CHECK(l.spacing[0] == doctest::Approx(30.0));  // 20 + 100 − 90
    CHECK(l.spacing[1] == doctest::Approx(40.0));
    CHECK(l.spacing[2] == doctest::Approx(30.0));
    CHECK(l.v_lead[0] == 3.0);
    CHECK(l.v_lead[2] == 2.0);
    // A single vehicle follows itself one lap ahead.
    ring.leaders(traad::TrafficState<double>({7.0}, {1.0}), 0.0, l);
    CHECK(l.index[0] == 0);
    CHECK(l.spacing[0] == doctest::Approx(100.0));
}

TEST_CASE("RingRoad: evenly spaced states, wrapping, validation") {
    const traad::RingRoad ring{260.0};
    const auto s = ring.evenly_spaced(22, 3.0);
    CHECK_NOTHROW(ring.validate(s, 5.0));
    traad::Leaders<double> l;
    ring.leaders(s, 0.0, l);
    for (double d : l.spacing) CHECK(d == doctest::Approx(260.0 / 22.0));
    CHECK(ring.wrap(265.0) == doctest::Approx(5.0));
    CHECK(ring.wrap(-1.0) == doctest::Approx(259.0));

    CHECK_THROWS_WITH_AS(traad::RingRoad{0.0}, doctest::Contains("length"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::RingRoad{std::numeric_limits<double>::quiet_NaN()}, traad::InvalidArgument);
    // Unordered, overlapping and over-long states.
    CHECK_THROWS_WITH_AS(ring.validate(traad::TrafficState<double>({10.0, 20.0}, {0.0, 0.0}), 5.0),
                         doctest::Contains("vehicle 1"), traad::InvalidArgument);
    CHECK_THROWS_AS(ring.validate(traad::TrafficState<double>({10.0, 6.0}, {0.0, 0.0}), 5.0), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(ring.validate(traad::TrafficState<double>({258.0, 0.0}, {0.0, 0.0}), 5.0),
                         doctest::Contains("seam"), traad::InvalidArgument);
}

TEST_CASE("OpenLane: free front vehicle has infinite spacing and no leader") {
    const traad::OpenLane lane{};
    traad::Leaders<double> l;
    lane.leaders(traad::TrafficState<double>({30.0, 10.0}, {5.0, 6.0}), 0.0, l);
    CHECK(l.index[0] == traad::Leaders<double>::no_leader);
    CHECK(std::isinf(l.spacing[0]));
    CHECK(l.index[1] == 0);
    CHECK(l.spacing[1] == 20.0);
    CHECK_THROWS_AS(lane.validate(traad::TrafficState<double>({10.0, 10.0}, {0.0, 0.0}), 5.0), traad::InvalidArgument);
}

TEST_CASE("LeaderProfile: linear speed, exactly integrated position") {
    const traad::LeaderProfile p{100.0, 2.0, {10.0, 14.0, 6.0}};
    CHECK(p.speed(0.0) == 10.0);
    CHECK(p.speed(1.0) == doctest::Approx(12.0));
    CHECK(p.speed(3.0) == doctest::Approx(10.0));
    CHECK(p.speed(100.0) == 6.0);
    CHECK(p.position(2.0) == doctest::Approx(124.0));             // 100 + 2·(10+14)/2
    CHECK(p.position(1.0) == doctest::Approx(100.0 + 10.0 + 1.0));  // ∫0..1 (10 + 2t) dt
    CHECK(p.position(6.0) == doctest::Approx(124.0 + 20.0 + 12.0)); // then 2·(14+6)/2, then 6·2
    // Position is the integral of speed: a central difference of position gives speed.
    for (double t : {0.3, 1.7, 2.5, 3.9, 7.0}) CHECK((p.position(t + 1e-5) - p.position(t - 1e-5)) / 2e-5 == doctest::Approx(p.speed(t)).epsilon(1e-6));

    CHECK_THROWS_AS((traad::LeaderProfile{0.0, 0.0, {1.0}}), traad::InvalidArgument);
    CHECK_THROWS_AS((traad::LeaderProfile{0.0, 1.0, {}}), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS((traad::LeaderProfile{0.0, 1.0, {1.0, -2.0}}), doctest::Contains("speeds[1]"),
                         traad::InvalidArgument);

    const traad::OpenLane lane{p};
    CHECK_THROWS_WITH_AS(lane.validate(traad::TrafficState<double>({98.0}, {0.0}), 5.0),
                         doctest::Contains("prescribed leader"), traad::InvalidArgument);
    traad::Leaders<double> l;
    lane.leaders(traad::TrafficState<double>({80.0}, {0.0}), 2.0, l);
    CHECK(l.spacing[0] == doctest::Approx(44.0));
    CHECK(l.v_lead[0] == doctest::Approx(14.0));
}
