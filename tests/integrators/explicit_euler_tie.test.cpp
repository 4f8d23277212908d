// Explicit Euler's clip at an exact tie v + a dt = 0 (integrators/explicit_euler.hpp: "ties
// included"): every value below is a dyadic fraction, so the IDM acceleration and the step are
// exact in double precision and the tie is hit exactly, not approximately. At the tie v' = 0
// on either branch; what the tie rule decides is the derivative: the clipped branch, a zero
// speed row and a zero parameter row, from the analytic Jacobian and from duals (whose max keeps
// its first argument, 0, on a tie). Just above the tie the row is the live one.

#include <doctest/doctest.h>

#include <array>
#include <cstddef>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

#include "support/policy_check.hpp"

namespace {

// v0 = 2, T = 1, a = 16, b = 1/4 (c = 1/(2√(ab)) = 1/4), δ = 4, s0 = 1, l = 5. Two vehicles at
// v = 1 on a ring of 14 m, 7 m apart (gap 2), so v_l = v (no closing term):
//   I = v T = 1, s* = s0 + I = 2, q = s*/s = 1, r = v/v0 = 0.5, r⁴ = 0.0625
//   a = 16 (1 − 0.0625 − 1) = −1, and with dt = 1: v + a dt = 1 − 1 = 0 exactly.
traad::IdmParameters<> tie_parameters() {
    traad::IdmParameters<> p;
    p.desired_speed = 2.0;
    p.time_headway = 1.0;
    p.max_acceleration = 16.0;
    p.comfortable_deceleration = 0.25;
    p.delta = 4.0;
    p.min_gap = 1.0;
    p.length = 5.0;
    return p;
}

const traad::RingRoad tie_ring{14.0};
const traad::TrafficState<double> tie_state({7.0, 0.0}, {1.0, 1.0});

Eigen::MatrixXd dense_jacobian(const traad::Idm<>& idm, const traad::TrafficState<double>& s, auto policy) {
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(idm, tie_ring, traad::ExplicitEuler{1.0}, s, 0.0, next, J, policy);
    return J.to_dense();
}

}  // namespace

TEST_CASE("Explicit Euler at an exact tie v + a dt = 0: v' = 0 and the clipped branch's zero speed row") {
    const traad::Idm<> idm{tie_parameters()};
    REQUIRE(idm.acceleration(1.0, 1.0, 2.0) == -1.0);  // exact: the tie is hit, not approached

    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::Leaders<double> leaders;
    traad::ParameterJacobian<double> P;
    const traad::ExplicitEuler euler{1.0};
    euler.advance_with_jacobian(idm, tie_ring, tie_state, 0.0, next, leaders, J, &P);
    CHECK(next.v[0] == 0.0);
    CHECK(next.v[1] == 0.0);
    CHECK(next.x[0] == 8.0);  // x + v dt
    CHECK(next.x[1] == 1.0);
    const Eigen::MatrixXd D = J.to_dense();
    // Position rows [1 dt | 0 0], speed rows zero (the live row would hold 1 + dt ∂a/∂v etc.).
    CHECK(D(0, 0) == 1.0);
    CHECK(D(0, 1) == 1.0);
    CHECK(D(2, 2) == 1.0);
    CHECK(D(2, 3) == 1.0);
    CHECK(D.row(1).cwiseAbs().maxCoeff() == 0.0);
    CHECK(D.row(3).cwiseAbs().maxCoeff() == 0.0);
    CHECK(P.dx.cwiseAbs().maxCoeff() == 0.0);
    CHECK(P.dv.cwiseAbs().maxCoeff() == 0.0);

    // The forward-mode policies differentiate the same max(0, v + a dt): on the tie the dual max
    // keeps its first argument, so they give the same zero rows, bit for bit.
    CHECK(dense_jacobian(idm, tie_state, traad::jacobian::Dual{}) == D);
    CHECK(dense_jacobian(idm, tie_state, traad::jacobian::ColouredDual{}) == D);
    CHECK(dense_jacobian(idm, tie_state, traad::jacobian::DenseDual{}) == D);

    // Dual parameters through the step: ∂v'/∂θ = 0 for all seven parameters.
    using D7 = traad::Dual<double, 7>;
    const traad::IdmParameters<D7> pd = traad::test::seeded_idm(tie_parameters());
    traad::TrafficState<D7> sd({D7(7.0), D7(0.0)}, {D7(1.0), D7(1.0)}), nd;
    traad::Leaders<D7> wd;
    euler.advance(traad::Idm<D7>{pd}, tie_ring, sd, 0.0, nd, wd);
    for (std::size_t i = 0; i < 2; ++i) {
        CHECK(nd.v[i].v == 0.0);
        for (std::size_t k = 0; k < 7; ++k) CHECK(nd.v[i].d[k] == 0.0);
    }
}

TEST_CASE("Explicit Euler just above the tie: the live branch, v' = v + a dt > 0 with the full speed row") {
    // The same state with a gap of 2 + 2⁻²⁰: a > −1, so v + a dt > 0 and the speed rows come back.
    const traad::Idm<> idm{tie_parameters()};
    const double above = 0x1p-20;
    const traad::TrafficState<double> s({7.0 + above, 0.0}, {1.0, 1.0});  // vehicle 1's gap grows
    traad::StepJacobian<double> J;
    traad::TrafficState<double> next;
    traad::step(idm, tie_ring, traad::ExplicitEuler{1.0}, s, 0.0, next, J, traad::jacobian::Analytic{});
    CHECK(next.v[1] > 0.0);
    CHECK(next.v[1] < 1e-4);  // ≈ dt ∂a/∂s · 2⁻²⁰ = 16·2/2 · 2⁻²⁰ ≈ 1.5e-5
    const Eigen::MatrixXd D = J.to_dense();
    // Vehicle 1 (rows 2-3) follows vehicle 0: ∂a/∂s = 2 a q²/s = 2·16·1/2 = 16 at the tie point.
    CHECK(D(3, 0) == doctest::Approx(16.0).epsilon(1e-5).scale(0.0));
    CHECK(D(3, 2) == doctest::Approx(-16.0).epsilon(1e-5).scale(0.0));
    CHECK(D.row(1).cwiseAbs().maxCoeff() == 0.0);  // vehicle 0's gap shrank: below the tie, clipped
}
