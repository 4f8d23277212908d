#pragma once
// Helpers of the RK4 tests (rk4.test.cpp, rk4_linearisation.test.cpp): the dense step Jacobian
// by duals through the four stages, and one step's linearisation checked every way.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/rk4.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

#include "support/scenarios.hpp"

namespace rk4_test {

using traad::TrafficState;

// The dense 2N×2N step Jacobian (interleaved [x1 v1 …]) by one dual pass through `advance`
// with the first 2N of its K ≥ 2N directions seeded (one K serves every N ≤ K/2: one
// instantiation of the dual RK4 step per model and road).
template <int K, class Model, class Road>
Eigen::MatrixXd dense_by_duals(const Model& model, const Road& road, const traad::Rk4& rk4,
                               const TrafficState<double>& s, double t, TrafficState<double>* next = nullptr) {
    using D = traad::Dual<double, K>;
    const std::size_t n = s.size();
    REQUIRE(static_cast<int>(2 * n) <= K);
    const int m = static_cast<int>(2 * n);
    TrafficState<D> ds(n), dout;
    for (std::size_t i = 0; i < n; ++i) {
        ds.x[i] = traad::seed<K>(s.x[i], static_cast<int>(2 * i));
        ds.v[i] = traad::seed<K>(s.v[i], static_cast<int>(2 * i + 1));
    }
    traad::Leaders<D> ws;
    rk4.advance(model, road, ds, t, dout, ws);
    Eigen::MatrixXd J(m, m);
    for (std::size_t i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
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

inline TrafficState<double> vector_of(std::size_t n, double phase) {
    TrafficState<double> u(n);
    for (std::size_t i = 0; i < n; ++i) {
        u.x[i] = std::sin(phase + 1.3 * static_cast<double>(i));
        u.v[i] = std::cos(2.0 * phase + 0.7 * static_cast<double>(i));
    }
    return u;
}

inline double dot(const TrafficState<double>& a, const TrafficState<double>& b) {
    double s = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) s += a.x[i] * b.x[i] + a.v[i] * b.v[i];
    return s;
}

// Checks one step's linearisation every way: next state (bit for bit) and the JVP and VJP
// against the dense dual Jacobian, the adjoint identity, and the JVP against central differences.
// The dual directions of check_linearisation: rings and lanes of up to 8 vehicles.
inline constexpr int linearisation_directions = 16;

template <class Road>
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
    const Eigen::MatrixXd J = dense_by_duals<linearisation_directions>(idm, road, rk4, s, t, &dual_next);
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

}  // namespace rk4_test
