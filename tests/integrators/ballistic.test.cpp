// The ballistic update (Treiber & Kanagaraj 2015): the step by hand, the stop inside the step
// (continuity, no NaN for a standing vehicle that brakes, the tie rule), its hand-derived step
// and parameter Jacobians on both branches against every policy, and a stop-and-go ring.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#include <traad/integrators/ballistic.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

#include "support/policy_check.hpp"
#include "support/scenarios.hpp"
#include "support/test_models.hpp"

using traad::test::LinearAcceleration;

TEST_CASE("Ballistic: constant acceleration over the step, x' = x + v dt + a dt²/2") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{200.0};
    auto s = ring.evenly_spaced(4, 8.0);
    s.v[1] = 12.0;
    traad::TrafficState<double> next;
    traad::Leaders<double> ws;
    const double dt = 0.1;
    traad::Ballistic{dt}.advance(idm, ring, s, 0.0, next, ws);
    ring.leaders(s, 0.0, ws);
    for (std::size_t i = 0; i < s.size(); ++i) {
        const double a = idm.acceleration(s.v[i], ws.v_lead[i], ws.spacing[i] - idm.length());
        CHECK(s.v[i] + a * dt > 0.0);
        CHECK(next.v[i] == s.v[i] + a * dt);
        CHECK(next.x[i] == doctest::Approx(s.x[i] + 0.5 * (s.v[i] + next.v[i]) * dt).epsilon(1e-15));
    }
}

TEST_CASE("Ballistic: a vehicle that would reverse stops inside the step at x - v^2/(2a)") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{100.0};
    auto s = ring.evenly_spaced(4, 5.0);
    s.v[2] = 3.0;
    s.x[2] = s.x[1] - 5.5;  // 0.5 m behind its leader: brakes hard
    traad::TrafficState<double> next;
    traad::Leaders<double> ws;
    traad::Ballistic{0.5}.advance(idm, ring, s, 0.0, next, ws);
    ring.leaders(s, 0.0, ws);
    const double a = idm.acceleration(s.v[2], ws.v_lead[2], ws.spacing[2] - idm.length());
    REQUIRE(s.v[2] + a * 0.5 < 0.0);
    CHECK(next.v[2] == 0.0);
    CHECK(next.x[2] == s.x[2] - s.v[2] * s.v[2] / (2.0 * a));
    CHECK(next.x[2] > s.x[2]);  // it still moves forward, to the vertex of the parabola,
    CHECK(next.x[2] > s.x[2] + s.v[2] * 0.5 + 0.5 * a * 0.25);  // not back to where the parabola ends
}

TEST_CASE("Ballistic: a standing vehicle that brakes keeps its position, Jacobian [1 0; 0 0], no NaN") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{100.0};
    auto s = ring.evenly_spaced(4, 5.0);
    s.v[2] = 0.0;
    s.x[2] = s.x[1] - 6.0;  // 1 m gap < s0: a < 0 at v = 0
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    for (const double dt : {0.1, 1.0}) {
        traad::step(idm, ring, traad::Ballistic{dt}, s, 0.0, next, J, traad::jacobian::Analytic{});
        CHECK(next.x[2] == s.x[2]);
        CHECK(next.v[2] == 0.0);
        const Eigen::MatrixXd D = J.to_dense();
        CHECK(D.allFinite());
        CHECK(D(4, 4) == 1.0);
        CHECK(D.row(4).cwiseAbs().sum() == 1.0);
        CHECK(D.row(5).cwiseAbs().maxCoeff() == 0.0);
        const Eigen::MatrixXd Dd = traad::test::run_policy(idm, ring, traad::Ballistic{dt}, s, 0.0, traad::jacobian::Dual{}).dense;
        CHECK(Dd.allFinite());
        CHECK((D - Dd).cwiseAbs().maxCoeff() <= 1e-12 * traad::test::scale_of(D));
    }
}

TEST_CASE("Ballistic: continuous at v + a dt = 0, and the tie takes the regular branch (strict <)") {
    const double dt = 0.1;
    traad::OpenLane lane{};
    traad::TrafficState<double> s({0.0}, {1.0});
    traad::TrafficState<double> next;
    traad::Leaders<double> ws;
    // a = -10 + 0·v: v + a dt = 1 - 1 = 0 exactly.
    const LinearAcceleration tie{-10.0, 0.0};
    REQUIRE(1.0 + (-10.0) * dt == 0.0);
    traad::Ballistic{dt}.advance(tie, lane, s, 0.0, next, ws);
    CHECK(next.v[0] == 0.0);
    CHECK(next.x[0] == doctest::Approx(0.05).epsilon(1e-15));  // x + v dt + a dt²/2 = x - v²/(2a) = 0.05
    // Just past the tie the stop formula gives the same position to first order.
    const LinearAcceleration past{-10.0 - 1e-9, 0.0};
    traad::TrafficState<double> next_past;
    traad::Ballistic{dt}.advance(past, lane, s, 0.0, next_past, ws);
    CHECK(next_past.v[0] == 0.0);
    CHECK(std::abs(next_past.x[0] - next.x[0]) < 1e-10);
    // At the tie, the derivative is the regular branch's: ∂v'/∂v = 1 + dt·∂a/∂v, for both
    // the hand-derived and the dual Jacobian.
    const LinearAcceleration sloped{-10.0 - 0.5 * 1.0, 0.5};  // a = -10.5 + 0.5 v = -10 at v = 1
    REQUIRE(1.0 + (-10.5 + 0.5 * 1.0) * dt == 0.0);
    const auto analytic = traad::test::run_policy(sloped, lane, traad::Ballistic{dt}, s, 0.0, traad::jacobian::Analytic{});
    const auto dual = traad::test::run_policy(sloped, lane, traad::Ballistic{dt}, s, 0.0, traad::jacobian::Dual{});
    CHECK(analytic.dense(1, 1) == doctest::Approx(1.0 + dt * 0.5));
    CHECK(dual.dense(1, 1) == doctest::Approx(1.0 + dt * 0.5));
    CHECK(analytic.dense(0, 1) == doctest::Approx(dt + 0.5 * dt * dt * 0.5));
    CHECK(dual.dense(0, 1) == doctest::Approx(dt + 0.5 * dt * dt * 0.5));
}

TEST_CASE("Ballistic: every Jacobian policy agrees on both branches") {
    const traad::Idm<> idm{};
    for (const double dt : {0.1, 0.5}) {
        const traad::Ballistic ballistic{dt};
        for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
            for (unsigned seed = 1; seed <= 3; ++seed) {
                CAPTURE(dt);
                CAPTURE(n);
                CAPTURE(seed);
                auto sc = traad::test::random_scenario(n, 90 + seed);
                if (n >= 3) {  // vehicle 2 closes in fast on vehicle 1: it stops inside the step
                    sc.state.x[2] = sc.state.x[1] - 5.8;
                    sc.state.v[1] = 2.0;
                    sc.state.v[2] = 8.0;
                }
                const traad::RingRoad ring{sc.ring_length};
                const std::size_t stopped = traad::test::keep_away_from_clip(sc.state, ring, idm, dt);
                if (n >= 3) CHECK(stopped > 0);
                traad::test::check_policies(idm, ring, ballistic, sc.state, 2.0);
            }
            auto sc = traad::test::random_scenario(n, 120 + static_cast<unsigned>(n));
            const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {12.0, 10.0, 14.0, 9.0}}};
            traad::test::keep_away_from_clip(sc.state, led, idm, dt);
            traad::test::check_policies(idm, led, ballistic, sc.state, 1.5);
        }
    }
}

TEST_CASE("Ballistic: the parameter Jacobian equals dual parameters on both branches") {
    for (bool floor : {false, true}) {
        auto p = traad::IdmParameters<>::flow_highway();
        p.floor_interaction = floor;
        const traad::Idm<> idm{p};
        const traad::Idm<traad::Dual<double, 7>> idm_dual{traad::test::seeded_idm(p)};
        auto sc = traad::test::random_scenario(12, 8, 5.0, 1.0, 40.0, 25.0, /*standing_every=*/4);
        sc.state.x[5] = sc.state.x[4] - 5.6;  // stops inside the step
        sc.state.v[4] = 2.0;
        sc.state.v[5] = 9.0;
        const traad::RingRoad ring{sc.ring_length};
        CHECK(traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1) > 0);
        traad::test::check_parameter_jacobian<7>(idm, idm_dual, ring, traad::Ballistic{0.1}, sc.state, 0.0);
    }
}

TEST_CASE("Ballistic: bad time steps are rejected, naming dt") {
    for (double dt : {0.0, -0.1, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
        CHECK_THROWS_WITH_AS(traad::Ballistic{dt}, doctest::Contains("Ballistic: dt"), traad::InvalidArgument);
}

TEST_CASE("Ballistic: 22 IDM vehicles on a 260 m ring run 3000 steps without collision") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(22, idm.equilibrium_speed(260.0 / 22.0 - 5.0));
    s.x[0] += 5.0;  // a strong perturbation: stop-and-go waves with standing vehicles
    traad::Simulation sim{idm, ring, traad::Ballistic{0.1}, s};
    std::size_t standing = 0;
    sim.run(3000, [&](const traad::TrafficState<double>& st, double) {
        for (double v : st.v) standing += v == 0.0 ? 1 : 0;
    });
    CHECK(sim.steps() == 3000);
    CHECK(standing > 0);  // the stop branch was visited
}
