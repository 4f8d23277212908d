// RK4's one-step linearisation (see rk4.test.cpp) against duals through all four stages and
// central differences, on rings and a led open lane. A file of its own for compile time.

#include <doctest/doctest.h>

#include <traad/integrators/rk4.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

#include "rk4_checks.hpp"
#include "support/scenarios.hpp"

using namespace rk4_test;

TEST_CASE("RK4 linearisation = duals through all four stages (JVP, VJP) = central differences") {
    const traad::Idm<> idm{};
    const traad::Rk4 rk4{0.2};
    for (unsigned seed = 1; seed <= 4; ++seed) {
        CAPTURE(seed);
        {
            auto sc = traad::test::random_scenario(7, 700 + seed, 5.0, 4.0, 40.0, 25.0, 0);
            const traad::RingRoad ring{sc.ring_length};
            check_linearisation(idm, ring, rk4, sc.state, 1.0);
            const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 0.5, {12.0, 10.0, 14.0, 9.0}}};
            check_linearisation(idm, led, rk4, sc.state, 0.3);
        }
        auto sc = traad::test::random_scenario(3, 710 + seed, 5.0, 4.0, 40.0, 25.0, 0);
        check_linearisation(idm, traad::RingRoad{sc.ring_length}, rk4, sc.state, 0.0);
    }
    // A single vehicle following itself around a ring.
    check_linearisation(idm, traad::RingRoad{40.0}, rk4, traad::RingRoad{40.0}.evenly_spaced(1, 3.0), 0.0);
}
