// RK4: exact on polynomial motion, its linearisation (JVP and VJP through the four stage
// Jacobians) against the dense Jacobian from duals through all four stages and against
// central differences, the adjoint identity, its reach of four leaders, the clip after the
// step, the parameter Jacobian against dual parameters, validation and a collision-free ring.
// The linearisation on rings and a led lane is in rk4_linearisation.test.cpp (for compile time).

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/rk4.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

#include "support/policy_check.hpp"
#include "support/scenarios.hpp"
#include "support/test_models.hpp"

#include "rk4_checks.hpp"

using namespace rk4_test;

TEST_CASE("RK4 on v' = c + k v is the degree-4 Taylor polynomial of the exact flow") {
    // For a linear ODE y' = A y RK4 gives y' = (I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24) y; with
    // y = (x, v, 1) and z = k h:
    //   v' = v + (c + k v) h (1 + z/2 + z²/6 + z³/24)
    //   x' = x + v h (1 + z/2 + z²/6 + z³/24) + c h² (1/2 + z/6 + z²/24)
    const traad::OpenLane lane{};
    for (const double k : {0.0, -0.3, 0.2}) {
        const traad::test::LinearAcceleration model{1.5, k};
        for (const double h : {0.1, 0.5, 2.0}) {
            CAPTURE(k);
            CAPTURE(h);
            const TrafficState<double> s({3.0}, {10.0});
            TrafficState<double> next;
            traad::Leaders<double> ws;
            traad::Rk4{h}.advance(model, lane, s, 0.0, next, ws);
            const double z = k * h;
            const double e1 = 1.0 + z / 2.0 + z * z / 6.0 + z * z * z / 24.0;
            const double e2 = 0.5 + z / 6.0 + z * z / 24.0;
            CHECK(next.v[0] == doctest::Approx(10.0 + (1.5 + k * 10.0) * h * e1).epsilon(1e-14));
            CHECK(next.x[0] == doctest::Approx(3.0 + 10.0 * h * e1 + 1.5 * h * h * e2).epsilon(1e-14));
        }
    }
}

TEST_CASE("RK4 couples a vehicle to four vehicles ahead, not five: it is not single-stage") {
    const traad::Idm<> idm{};
    const traad::OpenLane lane{};
    auto sc = traad::test::random_scenario(8, 4, 5.0, 5.0, 20.0, 20.0, 0);
    const Eigen::MatrixXd J = dense_by_duals<linearisation_directions>(idm, lane, traad::Rk4{0.5}, sc.state, 0.0);
    // Vehicle 7's speed row: columns of vehicles 3..7 non-zero, of vehicles 0..2 zero.
    for (int j = 0; j < 8; ++j) {
        CAPTURE(j);
        const double row = std::abs(J(15, 2 * j)) + std::abs(J(15, 2 * j + 1));
        if (j >= 3) CHECK(row > 0.0);
        else CHECK(row == 0.0);
    }
    static_assert(!traad::Rk4::single_stage);
}

TEST_CASE("RK4 clips a negative speed after the step; the clipped row has zero gradient") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{100.0};
    auto s = ring.evenly_spaced(4, 5.0);
    s.v[2] = 0.5;
    s.x[2] = s.x[1] - 5.5;  // 0.5 m behind its leader: RK4's speed would go negative
    const traad::Rk4 rk4{0.1};
    TrafficState<double> next;
    traad::Leaders<double> ws;
    traad::Rk4::StepLinearisation lin;
    rk4.advance_with_linearisation(idm, ring, s, 0.0, next, ws, lin);
    CHECK(next.v[2] == 0.0);
    CHECK(lin.clipped[2] == 1);
    CHECK(lin.clipped[1] == 0);
    const Eigen::MatrixXd J = dense_by_duals<linearisation_directions>(idm, ring, rk4, s, 0.0);
    CHECK(J.row(5).cwiseAbs().maxCoeff() == 0.0);
    CHECK(J.row(4).cwiseAbs().maxCoeff() > 0.0);  // the position still moves with the stages
    check_linearisation(idm, ring, rk4, s, 0.0);
}

TEST_CASE("RK4 parameter Jacobian (tangent chain) = dual parameters through all four stages") {
    for (bool floor : {false, true}) {
        auto p = traad::IdmParameters<>::flow_highway();
        p.floor_interaction = floor;
        const traad::Idm<> idm{p};
        const traad::Idm<traad::Dual<double, 7>> idm_dual{traad::test::seeded_idm(p)};
        auto sc = traad::test::random_scenario(12, 31, 5.0, 3.0, 40.0, 25.0, 0);
        const traad::RingRoad ring{sc.ring_length};
        const traad::Rk4 rk4{0.2};
        TrafficState<double> next;
        traad::Leaders<double> ws;
        traad::Rk4::StepLinearisation lin;
        traad::ParameterJacobian<double> P;
        rk4.advance_with_linearisation(idm, ring, sc.state, 0.0, next, ws, lin, &P);
        TrafficState<traad::Dual<double, 7>> ds(sc.state.size()), dnext;
        for (std::size_t i = 0; i < sc.state.size(); ++i) {
            ds.x[i] = traad::Dual<double, 7>(sc.state.x[i]);
            ds.v[i] = traad::Dual<double, 7>(sc.state.v[i]);
        }
        traad::Leaders<traad::Dual<double, 7>> dws;
        rk4.advance(idm_dual, ring, ds, 0.0, dnext, dws);
        double scale = 1.0, worst = 0.0;
        for (std::size_t i = 0; i < sc.state.size(); ++i)
            for (int k = 0; k < 7; ++k) {
                const auto ri = static_cast<Eigen::Index>(i);
                const auto kk = static_cast<std::size_t>(k);
                scale = std::max({scale, std::abs(dnext.x[i].d[kk]), std::abs(dnext.v[i].d[kk])});
                worst = std::max({worst, std::abs(P.dx(ri, k) - dnext.x[i].d[kk]), std::abs(P.dv(ri, k) - dnext.v[i].d[kk])});
            }
        CHECK(worst <= 1e-12 * scale);
    }
}

TEST_CASE("RK4: bad time steps and wrongly sized vectors are rejected") {
    for (double dt : {0.0, -0.1, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
        CHECK_THROWS_WITH_AS(traad::Rk4{dt}, doctest::Contains("Rk4: dt"), traad::InvalidArgument);
    const traad::RingRoad ring{100.0};
    TrafficState<double> next, wrong(2), out;
    traad::Leaders<double> ws;
    traad::Rk4::StepLinearisation lin;
    traad::Rk4{0.1}.advance_with_linearisation(traad::Idm<>{}, ring, ring.evenly_spaced(4, 3.0), 0.0, next, ws, lin);
    CHECK_THROWS_WITH_AS(lin.apply(wrong, out), doctest::Contains("vector size"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(lin.apply_transpose(wrong, out), doctest::Contains("vector size"), traad::InvalidArgument);
}

TEST_CASE("RK4: 22 IDM vehicles on a 260 m ring run 3000 steps without collision") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(22, idm.equilibrium_speed(260.0 / 22.0 - 5.0));
    s.x[0] += 5.0;
    traad::Simulation sim{idm, ring, traad::Rk4{0.1}, s};
    std::size_t standing = 0;
    sim.run(3000, [&](const TrafficState<double>& st, double) {
        for (double v : st.v) standing += v == 0.0 ? 1 : 0;
    });
    CHECK(sim.steps() == 3000);
    CHECK(standing > 0);  // the clip was exercised
}
