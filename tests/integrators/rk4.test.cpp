// RK4: exact on polynomial motion, its linearisation (JVP and VJP through the four stage
// Jacobians) against the dense Jacobian from duals through all four stages and against
// central differences, the adjoint identity, its reach of four leaders, the clip after the
// step, the parameter Jacobian against dual parameters, validation and a collision-free ring.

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

namespace {

using traad::TrafficState;

// The dense 2N×2N step Jacobian (interleaved [x1 v1 …]) by one dual pass through `advance`
// with all K = 2N directions seeded.
template <int K, class Model, class Road>
Eigen::MatrixXd dense_by_duals(const Model& model, const Road& road, const traad::Rk4& rk4,
                               const TrafficState<double>& s, double t, TrafficState<double>* next = nullptr) {
    using D = traad::Dual<double, K>;
    const std::size_t n = s.size();
    REQUIRE(static_cast<int>(2 * n) == K);
    TrafficState<D> ds(n), dout;
    for (std::size_t i = 0; i < n; ++i) {
        ds.x[i] = traad::seed<K>(s.x[i], static_cast<int>(2 * i));
        ds.v[i] = traad::seed<K>(s.v[i], static_cast<int>(2 * i + 1));
    }
    traad::Leaders<D> ws;
    rk4.advance(model, road, ds, t, dout, ws);
    Eigen::MatrixXd J(K, K);
    for (std::size_t i = 0; i < n; ++i)
        for (int j = 0; j < K; ++j) {
            J(static_cast<Eigen::Index>(2 * i), j) = dout.x[i].d[static_cast<std::size_t>(j)];
            J(static_cast<Eigen::Index>(2 * i + 1), j) = dout.v[i].d[static_cast<std::size_t>(j)];
        }
    if (next) {
        next->resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            next->x[i] = dout.x[i].v;
            next->v[i] = dout.v[i].v;
        }
    }
    return J;
}

TrafficState<double> vector_of(std::size_t n, double phase) {
    TrafficState<double> u(n);
    for (std::size_t i = 0; i < n; ++i) {
        u.x[i] = std::sin(phase + 1.3 * static_cast<double>(i));
        u.v[i] = std::cos(2.0 * phase + 0.7 * static_cast<double>(i));
    }
    return u;
}

double dot(const TrafficState<double>& a, const TrafficState<double>& b) {
    double s = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) s += a.x[i] * b.x[i] + a.v[i] * b.v[i];
    return s;
}

// Checks one step's linearisation every way: next state (bit for bit) and the JVP and VJP
// against the dense dual Jacobian, the adjoint identity, and the JVP against central differences.
template <int K, class Road>
void check_linearisation(const traad::Idm<>& idm, const Road& road, const traad::Rk4& rk4,
                         const TrafficState<double>& s, double t) {
    const std::size_t n = s.size();
    TrafficState<double> next, lin_next, dual_next;
    traad::Leaders<double> ws;
    rk4.advance(idm, road, s, t, next, ws);
    traad::Rk4::StepLinearisation lin;
    rk4.advance_with_linearisation(idm, road, s, t, lin_next, ws, lin);
    CHECK(lin_next.x == next.x);
    CHECK(lin_next.v == next.v);
    const Eigen::MatrixXd J = dense_by_duals<K>(idm, road, rk4, s, t, &dual_next);
    CHECK(dual_next.x == next.x);
    CHECK(dual_next.v == next.v);
    const double scale = traad::test::scale_of(J);
    for (int k = 0; k < 3; ++k) {
        const auto u = vector_of(n, 0.4 + k), w = vector_of(n, 2.9 + 1.7 * k);
        TrafficState<double> ju, jtw;
        lin.apply(u, ju);
        lin.apply_transpose(w, jtw);
        const Eigen::VectorXd qu = u.to_interleaved(), qw = w.to_interleaved();
        CHECK((ju.to_interleaved() - J * qu).cwiseAbs().maxCoeff() <= 1e-12 * scale);
        CHECK((jtw.to_interleaved() - J.transpose() * qw).cwiseAbs().maxCoeff() <= 1e-12 * scale);
        CHECK(std::abs(dot(jtw, u) - dot(w, ju)) <= 1e-12 * scale * static_cast<double>(n));
        // Central differences along u.
        const double h = 1e-6;
        TrafficState<double> up = s, down = s, f_up, f_down;
        for (std::size_t i = 0; i < n; ++i) {
            up.x[i] += h * u.x[i];
            up.v[i] += h * u.v[i];
            down.x[i] -= h * u.x[i];
            down.v[i] -= h * u.v[i];
        }
        rk4.advance(idm, road, up, t, f_up, ws);
        rk4.advance(idm, road, down, t, f_down, ws);
        double worst = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
            worst = std::max(worst, std::abs((f_up.x[i] - f_down.x[i]) / (2 * h) - ju.x[i]));
            worst = std::max(worst, std::abs((f_up.v[i] - f_down.v[i]) / (2 * h) - ju.v[i]));
        }
        CHECK(worst <= 1e-6 * scale);
    }
}

}  // namespace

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

TEST_CASE("RK4 linearisation = duals through all four stages (JVP, VJP) = central differences") {
    const traad::Idm<> idm{};
    const traad::Rk4 rk4{0.2};
    for (unsigned seed = 1; seed <= 4; ++seed) {
        CAPTURE(seed);
        {
            auto sc = traad::test::random_scenario(7, 700 + seed, 5.0, 4.0, 40.0, 25.0, 0);
            const traad::RingRoad ring{sc.ring_length};
            check_linearisation<14>(idm, ring, rk4, sc.state, 1.0);
            const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 0.5, {12.0, 10.0, 14.0, 9.0}}};
            check_linearisation<14>(idm, led, rk4, sc.state, 0.3);
        }
        auto sc = traad::test::random_scenario(3, 710 + seed, 5.0, 4.0, 40.0, 25.0, 0);
        check_linearisation<6>(idm, traad::RingRoad{sc.ring_length}, rk4, sc.state, 0.0);
    }
    // A single vehicle following itself around a ring.
    check_linearisation<2>(idm, traad::RingRoad{40.0}, rk4, traad::RingRoad{40.0}.evenly_spaced(1, 3.0), 0.0);
}

TEST_CASE("RK4 couples a vehicle to four vehicles ahead, not five: it is not single-stage") {
    const traad::Idm<> idm{};
    const traad::OpenLane lane{};
    auto sc = traad::test::random_scenario(8, 4, 5.0, 5.0, 20.0, 20.0, 0);
    const Eigen::MatrixXd J = dense_by_duals<16>(idm, lane, traad::Rk4{0.5}, sc.state, 0.0);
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
    const Eigen::MatrixXd J = dense_by_duals<8>(idm, ring, rk4, s, 0.0);
    CHECK(J.row(5).cwiseAbs().maxCoeff() == 0.0);
    CHECK(J.row(4).cwiseAbs().maxCoeff() > 0.0);  // the position still moves with the stages
    check_linearisation<8>(idm, ring, rk4, s, 0.0);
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
