// Semi-implicit Euler (SUMO's update): the step by hand, its clip, its hand-derived step and
// parameter Jacobians against every policy and dual parameters, and a stop-and-go ring.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>

#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/integrators/single_stage.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

#include "support/policy_check.hpp"
#include "support/scenarios.hpp"

TEST_CASE("Semi-implicit Euler: speed first, then the position with the new speed") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{200.0};
    auto s = ring.evenly_spaced(4, 8.0);
    s.v[1] = 12.0;
    traad::TrafficState<double> next;
    traad::Leaders<double> ws;
    const double dt = 0.1;
    traad::SemiImplicitEuler{dt}.advance(idm, ring, s, 0.0, next, ws);
    ring.leaders(s, 0.0, ws);
    for (std::size_t i = 0; i < s.size(); ++i) {
        const double a = idm.acceleration(s.v[i], ws.v_lead[i], ws.spacing[i] - idm.length());
        CHECK(next.v[i] == s.v[i] + a * dt);
        CHECK(next.x[i] == s.x[i] + next.v[i] * dt);  // not x + v dt (explicit Euler)
    }
}

TEST_CASE("Semi-implicit Euler: where the clip is active the vehicle stands, its rows are [1 0; 0 0]") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{100.0};
    auto s = ring.evenly_spaced(4, 5.0);
    s.v[2] = 0.5;
    s.x[2] = s.x[1] - 5.5;  // 0.5 m behind its leader: v + a dt < 0
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(idm, ring, traad::SemiImplicitEuler{0.1}, s, 0.0, next, J, traad::jacobian::Analytic{});
    CHECK(next.v[2] == 0.0);
    CHECK(next.x[2] == s.x[2]);
    const Eigen::MatrixXd D = J.to_dense();
    CHECK(D.row(5).cwiseAbs().maxCoeff() == 0.0);
    CHECK(D(4, 4) == 1.0);
    CHECK(D.row(4).cwiseAbs().sum() == 1.0);
}

TEST_CASE("Semi-implicit Euler: the x-row is [1, 0] + dt times the v-row") {
    const traad::Idm<> idm{};
    auto sc = traad::test::random_scenario(9, 21);
    const traad::RingRoad ring{sc.ring_length};
    const double dt = 0.2;
    traad::test::keep_away_from_clip(sc.state, ring, idm, dt);
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(idm, ring, traad::SemiImplicitEuler{dt}, sc.state, 0.0, next, J, traad::jacobian::Analytic{});
    for (std::size_t i = 0; i < J.size(); ++i) {
        CHECK(J.self_xx(i) == doctest::Approx(1.0 + dt * J.vx[i]).epsilon(1e-15));
        CHECK(J.self_xv(i) == doctest::Approx(dt * J.vv[i]).epsilon(1e-15));
        CHECK(J.leader_xx(i) == doctest::Approx(dt * J.lvx[i]).epsilon(1e-15));
        CHECK(J.leader_xv(i) == doctest::Approx(dt * J.lvv[i]).epsilon(1e-15));
    }
}

TEST_CASE("Semi-implicit Euler: every Jacobian policy agrees, clipped and standing vehicles included") {
    const traad::Idm<> idm{};
    const traad::SemiImplicitEuler sie{0.1};
    for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
        for (unsigned seed = 1; seed <= 3; ++seed) {
            CAPTURE(n);
            CAPTURE(seed);
            auto sc = traad::test::random_scenario(n, 40 + seed);
            if (n >= 3) {  // vehicle 2 closes in fast on vehicle 1: its step clips
                sc.state.x[2] = sc.state.x[1] - 5.8;
                sc.state.v[1] = 2.0;
                sc.state.v[2] = 8.0;
            }
            const traad::RingRoad ring{sc.ring_length};
            const std::size_t clipped = traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1);
            if (n >= 3) CHECK(clipped > 0);
            traad::test::check_policies(idm, ring, sie, sc.state, 2.0);
        }
        auto sc = traad::test::random_scenario(n, 70 + static_cast<unsigned>(n));
        const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {12.0, 10.0, 14.0, 9.0}}};
        traad::test::keep_away_from_clip(sc.state, led, idm, 0.1);
        traad::test::check_policies(idm, led, sie, sc.state, 1.5);
        const traad::OpenLane free_lane{};
        traad::test::keep_away_from_clip(sc.state, free_lane, idm, 0.1);
        traad::test::check_policies(idm, free_lane, sie, sc.state, 0.0);
    }
}

TEST_CASE("Semi-implicit Euler: the parameter Jacobian equals dual parameters, clipped rows zero") {
    for (bool floor : {false, true}) {
        auto p = traad::IdmParameters<>::flow_highway();
        p.floor_interaction = floor;
        const traad::Idm<> idm{p};
        const traad::Idm<traad::Dual<double, 7>> idm_dual{traad::test::seeded_idm(p)};
        auto sc = traad::test::random_scenario(12, 5, 5.0, 1.0, 40.0, 25.0, /*standing_every=*/0);
        sc.state.x[4] = sc.state.x[3] - 5.6;  // clipped
        sc.state.v[3] = 2.0;
        sc.state.v[4] = 9.0;
        const traad::RingRoad ring{sc.ring_length};
        CHECK(traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1) > 0);
        traad::test::check_parameter_jacobian<7>(idm, idm_dual, ring, traad::SemiImplicitEuler{0.1}, sc.state, 0.0);
    }
}

TEST_CASE("Semi-implicit Euler: bad time steps are rejected, naming dt") {
    for (double dt : {0.0, -0.1, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
        CHECK_THROWS_WITH_AS(traad::SemiImplicitEuler{dt}, doctest::Contains("SemiImplicitEuler: dt"),
                             traad::InvalidArgument);
}

TEST_CASE("Semi-implicit Euler: 22 IDM vehicles on a 260 m ring run 3000 steps without collision") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(22, idm.equilibrium_speed(260.0 / 22.0 - 5.0));
    s.x[0] += 5.0;  // a strong perturbation: stop-and-go waves with standing vehicles
    traad::Simulation sim{idm, ring, traad::SemiImplicitEuler{0.1}, s};
    std::size_t standing = 0;
    sim.run(3000, [&](const traad::TrafficState<double>& st, double) {
        for (double v : st.v) standing += v == 0.0 ? 1 : 0;
    });
    CHECK(sim.steps() == 3000);
    CHECK(standing > 0);  // the clip branch was visited
}
