// Simulation: validation before anything changes, time as t0 + k·dt, collisions reported,
// and the paper's physics: a perturbed 22-vehicle ring at 260 m develops stop-and-go waves.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

double speed_std(const traad::TrafficState<double>& s) {
    const double n = static_cast<double>(s.size());
    const double mean = std::accumulate(s.v.begin(), s.v.end(), 0.0) / n;
    double var = 0.0;
    for (double v : s.v) var += (v - mean) * (v - mean);
    return std::sqrt(var / n);
}

}  // namespace

TEST_CASE("Bad input is rejected with the field named, before anything is built") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    auto make = [&](traad::TrafficState<double> s) {
        return traad::Simulation{idm, ring, traad::ExplicitEuler{0.1}, std::move(s)};
    };
    CHECK_THROWS_WITH_AS(make(traad::TrafficState<double>{}), doctest::Contains("number of vehicles"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(make({{10.0, 8.0}, {0.0, 0.0}}), doctest::Contains("gap of vehicle 1"),
                         traad::InvalidArgument);  // overlapping (8 m apart with 5 m cars is fine, 2 m is not)
    CHECK_THROWS_AS(make({{10.0, 20.0}, {0.0, 0.0}}), traad::InvalidArgument);  // unordered
    CHECK_THROWS_WITH_AS(make({{10.0, nan}, {0.0, 0.0}}), doctest::Contains("x[1]"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(make({{10.0, 0.0}, {0.0, inf}}), doctest::Contains("v[1]"), traad::InvalidArgument);
    for (double dt : {0.0, -0.1, nan, inf})
        CHECK_THROWS_WITH_AS(traad::ExplicitEuler{dt}, doctest::Contains("dt"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS((traad::Simulation{idm, ring, traad::ExplicitEuler{0.1}, ring.evenly_spaced(3, 0.0), nan}),
                         doctest::Contains("t0"), traad::InvalidArgument);
}

TEST_CASE("Simulation keeps time as t0 + k dt and observes every state") {
    const traad::RingRoad ring{260.0};
    traad::Simulation sim{traad::Idm<>{}, ring, traad::ExplicitEuler{0.1}, ring.evenly_spaced(22, 5.0), 2.0};
    std::size_t calls = 0;
    double last_t = -1.0;
    sim.run(1000, [&](const traad::TrafficState<double>& s, double t) {
        ++calls;
        last_t = t;
        CHECK(s.size() == 22);
    });
    CHECK(calls == 1001);
    CHECK(sim.steps() == 1000);
    CHECK(last_t == 2.0 + 1000 * 0.1);  // exact: not accumulated
}

TEST_CASE("A collision is reported with the vehicle and the time") {
    // A fast follower 1 m behind a stopped leader with a huge time step cannot stop in time.
    const traad::OpenLane lane{};
    traad::Simulation sim{traad::Idm<>{}, lane, traad::ExplicitEuler{2.0}, traad::TrafficState<double>({100.0, 94.0}, {0.0, 20.0})};
    try {
        sim.step();
        FAIL("expected a collision");
    } catch (const traad::CollisionError& e) {
        CHECK(e.vehicle() == 1);
        CHECK(e.time() == 2.0);
    }
}

TEST_CASE("A perturbed 22-vehicle ring at 260 m develops stop-and-go waves (FLOW's IDM)") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    auto s = ring.evenly_spaced(22, idm.equilibrium_speed(260.0 / 22.0 - 5.0));
    s.x[0] += 1.0;  // a 1 m perturbation of one vehicle
    traad::Simulation sim{idm, ring, traad::ExplicitEuler{0.1}, s};
    const double initial_std = speed_std(sim.state());
    double min_speed = std::numeric_limits<double>::infinity();
    sim.run(6000, [&](const traad::TrafficState<double>& st, double t) {
        if (t > 300.0) min_speed = std::min(min_speed, *std::min_element(st.v.begin(), st.v.end()));
    });
    const double final_std = speed_std(sim.state());
    CHECK(initial_std < 0.05);
    CHECK(final_std > 1.0);       // the uniform flow is unstable: the spread grows
    CHECK(min_speed < 1.0);       // ... into stop-and-go: some vehicles (nearly) stop
}
