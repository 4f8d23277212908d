#pragma once
// Checks shared by the integrator and model tests: every Jacobian policy against the analytic
// one on one state, and an integrator's analytic parameter Jacobian against dual parameters.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/core/state.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/jacobian/step_jacobian.hpp>
#include <traad/road/leaders.hpp>
#include <traad/sim/step.hpp>

#include "scenarios.hpp"

namespace traad::test {

// The dense step Jacobian and the next state one policy gives.
struct PolicyResult {
    Eigen::MatrixXd dense;
    TrafficState<double> next;
};

template <class Model, class Road, class Integrator, class Policy>
PolicyResult run_policy(const Model& model, const Road& road, const Integrator& g, const TrafficState<double>& s,
                        double t, Policy&& policy) {
    PolicyResult r;
    StepJacobian<double> J;
    traad::step(model, road, g, s, t, r.next, J, policy);
    r.dense = J.to_dense();
    return r;
}

// Analytic = Dual = ColouredDual = DenseDual to 1e-12 and FiniteDifference to `fd_tolerance`
// (relative to the largest entry); every policy's next state equals a plain forward step bit
// for bit. Returns the analytic Jacobian.
template <class Model, class Road, class Integrator>
Eigen::MatrixXd check_policies(const Model& model, const Road& road, const Integrator& g, const TrafficState<double>& s,
                               double t, double fd_tolerance = 1e-6) {
    TrafficState<double> forward;
    Leaders<double> ws;
    traad::step(model, road, g, s, t, forward, ws);

    const auto analytic = run_policy(model, road, g, s, t, jacobian::Analytic{});
    const auto dual = run_policy(model, road, g, s, t, jacobian::Dual{});
    const auto coloured = run_policy(model, road, g, s, t, jacobian::ColouredDual{});
    const auto dense_dual = run_policy(model, road, g, s, t, jacobian::DenseDual{});
    const auto fd = run_policy(model, road, g, s, t, jacobian::FiniteDifference{});

    const double scale = scale_of(analytic.dense);
    CHECK((analytic.dense - dual.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - dense_dual.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - coloured.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - fd.dense).cwiseAbs().maxCoeff() <= fd_tolerance * scale);
    for (const auto* r : {&analytic, &dual, &coloured, &dense_dual, &fd}) {
        CHECK(r->next.x == forward.x);
        CHECK(r->next.v == forward.v);
    }
    return analytic.dense;
}

// The analytic ∂(x', v')/∂θ of `g.advance_with_jacobian` against one `advance` on a state of
// constant duals with the model's parameters seeded (`dual_model`, direction k = parameter k),
// to 1e-12 relative to the largest entry.
template <int P, class Model, class DualModel, class Road, class Integrator>
void check_parameter_jacobian(const Model& model, const DualModel& dual_model, const Road& road, const Integrator& g,
                              const TrafficState<double>& s, double t) {
    using D = Dual<double, P>;
    const std::size_t n = s.size();
    TrafficState<double> next;
    Leaders<double> ws;
    StepJacobian<double> J;
    ParameterJacobian<double> params;
    g.advance_with_jacobian(model, road, s, t, next, ws, J, &params);
    REQUIRE(params.dx.cols() == P);

    TrafficState<D> ds(n), dnext;
    for (std::size_t i = 0; i < n; ++i) {
        ds.x[i] = D(s.x[i]);
        ds.v[i] = D(s.v[i]);
    }
    Leaders<D> dws;
    g.advance(dual_model, road, ds, t, dnext, dws);
    double scale = 1.0;
    for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < P; ++k)
            scale = std::max({scale, std::abs(dnext.x[i].d[static_cast<std::size_t>(k)]),
                              std::abs(dnext.v[i].d[static_cast<std::size_t>(k)])});
    double worst = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        CHECK(dnext.x[i].v == next.x[i]);
        CHECK(dnext.v[i].v == next.v[i]);
        const auto ri = static_cast<Eigen::Index>(i);
        for (int k = 0; k < P; ++k) {
            worst = std::max(worst, std::abs(params.dx(ri, k) - dnext.x[i].d[static_cast<std::size_t>(k)]));
            worst = std::max(worst, std::abs(params.dv(ri, k) - dnext.v[i].d[static_cast<std::size_t>(k)]));
        }
    }
    CHECK(worst <= 1e-12 * scale);
}

// IDM parameters as duals, parameter k seeded in direction k (the order of `IdmParameter`).
inline IdmParameters<Dual<double, 7>> seeded_idm(const IdmParameters<>& p) {
    using D = Dual<double, 7>;
    IdmParameters<D> d;
    d.desired_speed = seed<7>(p.desired_speed, 0);
    d.time_headway = seed<7>(p.time_headway, 1);
    d.max_acceleration = seed<7>(p.max_acceleration, 2);
    d.comfortable_deceleration = seed<7>(p.comfortable_deceleration, 3);
    d.delta = seed<7>(p.delta, 4);
    d.min_gap = seed<7>(p.min_gap, 5);
    d.length = seed<7>(p.length, 6);
    d.floor_interaction = p.floor_interaction;
    return d;
}

}  // namespace traad::test
