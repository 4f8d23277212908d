// The ODE CVODES integrates (integrators/detail/traffic_ode.hpp): its right-hand side, its
// Jacobian structure and values against the explicit-Euler analytic step Jacobian
// (J_f = (J_euler − I)/dt on unclipped rows), J and Jᵀ products against each other and against
// central differences of the right-hand side, the folded slot order on a ring, and the
// fixed-leader-graph check.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Core>

#include <traad/integrators/detail/traffic_ode.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

#include "scenarios.hpp"

namespace {

using Matrix = Eigen::MatrixXd;

// The dense Jacobian of f in the *vehicle-interleaved* order [x0 v0 x1 v1 …] from the entries.
template <class Ode>
Matrix dense_from_entries(const Ode& ode, const traad::detail::Linearisation& lin) {
    const auto n = static_cast<Eigen::Index>(ode.vehicles());
    std::vector<Eigen::Index> vehicle_index(ode.dimension());
    for (std::size_t i = 0; i < ode.vehicles(); ++i) {
        vehicle_index[ode.x_index(i)] = 2 * static_cast<Eigen::Index>(i);
        vehicle_index[ode.v_index(i)] = 2 * static_cast<Eigen::Index>(i) + 1;
    }
    Matrix J = Matrix::Zero(2 * n, 2 * n);
    for (const auto& e : ode.entries()) J(vehicle_index[e.row], vehicle_index[e.col]) += lin.value(e);
    return J;
}

template <class Road>
void check_against_euler(const Road& road, traad::TrafficState<double> s, const traad::Idm<>& idm) {
    const double dt = 1e-3;
    traad::test::keep_away_from_clip(s, road, idm, dt);
    traad::detail::TrafficOde<traad::Idm<>, Road> ode(idm, road);
    ode.prepare(s, 0.0);
    std::vector<double> y(ode.dimension()), f(ode.dimension());
    ode.pack(s, y.data());
    REQUIRE(ode.rhs(0.0, y.data(), f.data()));
    const auto& lin = ode.linearise(0.0, y.data(), true);

    // f against one Euler step: (x' − x)/dt = v, (v' − v)/dt = a on unclipped rows.
    traad::StepJacobian<double> Je;
    traad::TrafficState<double> next;
    traad::step(idm, road, traad::ExplicitEuler{dt}, s, 0.0, next, Je, traad::jacobian::Analytic{});
    Matrix expected = Je.to_dense();
    const auto n = static_cast<Eigen::Index>(s.size());
    for (Eigen::Index r = 0; r < 2 * n; ++r) {
        const auto i = static_cast<std::size_t>(r / 2);
        if (r % 2 == 1 && next.v[i] == 0.0) {  // clipped by Euler: rebuild this row from the partials
            expected.row(r).setZero();
            continue;
        }
        expected.row(r) = (expected.row(r) - Matrix::Identity(2 * n, 2 * n).row(r)) / dt;
        if (r % 2 == 0) CHECK(f[ode.x_index(i)] == doctest::Approx(s.v[i]));
        else CHECK(f[ode.v_index(i)] == doctest::Approx((next.v[i] - s.v[i]) / dt).epsilon(1e-9));
    }
    const Matrix J = dense_from_entries(ode, lin);
    for (Eigen::Index r = 0; r < 2 * n; ++r) {
        if (expected.row(r).isZero()) continue;
        CAPTURE(r);
        CHECK((J.row(r) - expected.row(r)).cwiseAbs().maxCoeff() <= 1e-10 * traad::test::scale_of(expected.row(r)));
    }

    // J u and Jᵀ w against the dense matrix, and ⟨w, J u⟩ = ⟨Jᵀ w, u⟩.
    std::mt19937_64 rng(7);
    std::normal_distribution<double> normal;
    std::vector<double> u(ode.dimension()), w(ode.dimension()), Ju(ode.dimension()), Jtw(ode.dimension());
    for (auto& e : u) e = normal(rng);
    for (auto& e : w) e = normal(rng);
    ode.jvp(lin, u.data(), Ju.data());
    ode.vjp(lin, w.data(), Jtw.data());
    Eigen::VectorXd uv(2 * n), wv(2 * n), Juv(2 * n), Jtwv(2 * n);
    for (std::size_t i = 0; i < s.size(); ++i) {
        const auto k = 2 * static_cast<Eigen::Index>(i);
        uv[k] = u[ode.x_index(i)], uv[k + 1] = u[ode.v_index(i)];
        wv[k] = w[ode.x_index(i)], wv[k + 1] = w[ode.v_index(i)];
        Juv[k] = Ju[ode.x_index(i)], Juv[k + 1] = Ju[ode.v_index(i)];
        Jtwv[k] = Jtw[ode.x_index(i)], Jtwv[k + 1] = Jtw[ode.v_index(i)];
    }
    CHECK((Juv - J * uv).norm() <= 1e-12 * (1.0 + (J * uv).norm()));
    CHECK((Jtwv - J.transpose() * wv).norm() <= 1e-12 * (1.0 + (J.transpose() * wv).norm()));
    CHECK(std::abs(wv.dot(Juv) - uv.dot(Jtwv)) <= 1e-12 * (1.0 + std::abs(wv.dot(Juv))));

    // J u against a central difference of f along u.
    const double h = 1e-6;
    std::vector<double> yp(y), ym(y), fp(y.size()), fm(y.size());
    for (std::size_t k = 0; k < y.size(); ++k) {
        yp[k] += h * u[k];
        ym[k] -= h * u[k];
    }
    ode.rhs(0.0, yp.data(), fp.data());
    ode.rhs(0.0, ym.data(), fm.data());
    for (std::size_t k = 0; k < y.size(); ++k) CHECK(Ju[k] == doctest::Approx((fp[k] - fm[k]) / (2 * h)).epsilon(1e-6));

    // ∂a/∂θ against a central difference of f in each parameter (the length through the gap).
    for (std::size_t p = 0; p < 7; ++p) {
        CAPTURE(p);
        auto shifted = [&](double delta) {
            auto q = idm.parameters();
            double* fields[] = {&q.desired_speed, &q.time_headway, &q.max_acceleration, &q.comfortable_deceleration,
                                &q.delta, &q.min_gap, &q.length};
            *fields[p] += delta;
            traad::detail::TrafficOde<traad::Idm<>, Road> other(traad::Idm<>{q}, road);
            other.prepare(s, 0.0);
            std::vector<double> out(y.size());
            other.rhs(0.0, y.data(), out.data());
            return out;
        };
        const double theta[] = {idm.parameters().desired_speed, idm.parameters().time_headway,
                                idm.parameters().max_acceleration, idm.parameters().comfortable_deceleration,
                                idm.parameters().delta, idm.parameters().min_gap, idm.parameters().length};
        const double hp = 1e-4 * theta[p];  // accelerations reach 10³ m/s² here: keep rounding small
        const auto plus = shifted(hp), minus = shifted(-hp);
        for (std::size_t i = 0; i < s.size(); ++i) {
            const double fd = (plus[ode.v_index(i)] - minus[ode.v_index(i)]) / (2 * hp);
            CHECK(lin.d_parameters[i * 7 + p] == doctest::Approx(fd).epsilon(1e-6).scale(1e-3));
        }
    }
}

}  // namespace

TEST_CASE("TrafficOde: f, J, Jᵀ and ∂f/∂θ agree with the Euler step Jacobian, duals' structure and differences") {
    const traad::Idm<> idm{};
    for (std::size_t n : {1u, 2u, 3u, 7u, 22u}) {
        CAPTURE(n);
        auto sc = traad::test::random_scenario(n, 11u + static_cast<unsigned>(n), 5.0, 3.0, 30.0, 20.0, 4);
        check_against_euler(traad::RingRoad{sc.ring_length}, sc.state, idm);
        check_against_euler(traad::OpenLane{}, sc.state, idm);
        traad::OpenLane lane{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {8.0, 4.0}}};
        check_against_euler(lane, sc.state, idm);
    }
}

TEST_CASE("TrafficOde: the folded ring is banded (5 below, 4 above), the lane 3 below, 1 above") {
    const traad::Idm<> idm{};
    for (std::size_t n : {3u, 4u, 22u, 101u}) {
        const traad::RingRoad ring{12.0 * static_cast<double>(n)};
        traad::detail::TrafficOde<traad::Idm<>, traad::RingRoad> ode(idm, ring);
        ode.prepare(ring.evenly_spaced(n, 3.0), 0.0);
        CHECK(ode.lower_bandwidth() <= 5);
        CHECK(ode.upper_bandwidth() <= 4);
        // Every vehicle sits within two slots of its leader, the seam included.
        for (std::size_t i = 0; i < n; ++i) {
            const auto l = static_cast<std::size_t>(ode.leader()[i]);
            const auto d = ode.x_index(i) > ode.x_index(l) ? ode.x_index(i) - ode.x_index(l) : ode.x_index(l) - ode.x_index(i);
            CHECK(d <= 4);
        }
        traad::detail::TrafficOde<traad::Idm<>, traad::OpenLane> lane(idm, traad::OpenLane{});
        lane.prepare(ring.evenly_spaced(n, 3.0), 0.0);
        CHECK(lane.lower_bandwidth() == 3);
        CHECK(lane.upper_bandwidth() == 1);
    }
}

namespace {

// A road whose first vehicle's leader switches after t = 1 s: not integrable by CVODES here.
struct SwitchingRoad {
    traad::RingRoad ring{100.0};
    template <class S>
    void leaders(const traad::TrafficState<S>& s, double t, traad::Leaders<S>& out) const {
        ring.leaders(s, t, out);
        if (t > 1.0) out.index[0] = traad::Leaders<S>::no_leader;
    }
};

}  // namespace

TEST_CASE("TrafficOde: a leader graph that changes during the integration is reported") {
    traad::detail::TrafficOde<traad::Idm<>, SwitchingRoad> ode(traad::Idm<>{}, SwitchingRoad{});
    const auto s = traad::RingRoad{100.0}.evenly_spaced(4, 2.0);
    ode.prepare(s, 0.0);
    std::vector<double> y(ode.dimension()), f(ode.dimension());
    ode.pack(s, y.data());
    CHECK(ode.rhs(0.5, y.data(), f.data()));
    CHECK_THROWS_WITH_AS(ode.rhs(2.0, y.data(), f.data()),
                         doctest::Contains("the leader of vehicle 0 changed from 3 to -1"), traad::InvalidArgument);
}

TEST_CASE("TrafficOde: a non-finite acceleration is reported, not hidden") {
    traad::detail::TrafficOde<traad::Idm<>, traad::RingRoad> ode(traad::Idm<>{}, traad::RingRoad{100.0});
    auto s = traad::RingRoad{100.0}.evenly_spaced(3, 2.0);
    ode.prepare(s, 0.0);
    std::vector<double> y(ode.dimension()), f(ode.dimension());
    ode.pack(s, y.data());
    y[ode.v_index(1)] = std::numeric_limits<double>::quiet_NaN();
    CHECK_FALSE(ode.rhs(0.0, y.data(), f.data()));
}
