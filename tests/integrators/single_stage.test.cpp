// The single-stage driver (integrators/single_stage.hpp): every scheme's hand-derived local
// partials against the dual default and central differences, and a scheme written as its update
// alone — no partials, no Jacobian code — whose step and parameter Jacobians come out of the
// driver and agree with duals and differences like every in-tree scheme's.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include <traad/core/errors.hpp>
#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/integrators/single_stage.hpp>
#include <traad/jacobian/check.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/newell.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/rollout.hpp>
#include <traad/sim/step.hpp>

#include "support/scenarios.hpp"

namespace {

// The trapezoidal position rule with a clipped Euler speed: v' = max(0, v + a dt),
// x' = x + (v + v')/2 dt. Its update only; the driver derives everything else by duals.
class TrapezoidEuler : public traad::SingleStage<TrapezoidEuler, traad::ModelKind::ode> {
public:
    static constexpr const char* name = "TrapezoidEuler";
    using SingleStage::SingleStage;

    template <class S>
    static traad::VehicleUpdate<S> update(const S& x, const S& v, const S& a, double dt) {
        const S v_new = traad::detail::clip_at_zero(S(v + a * dt));
        return {S(x + 0.5 * (v + v_new) * dt), v_new};
    }
};

// Whether `g.vehicle_step(k, x, v, spacing, v_lead)` (no VehicleContext) compiles.
template <class G, class K>
constexpr bool steps_without_context = requires(const G& g, const K& k, double s) { g.vehicle_step(k, s, s, s, s); };

// An ODE step may be asked without the context (it draws nothing); a map step may not, so a
// stochastic map model's draws are never keyed by a made-up {t, i}.
static_assert(steps_without_context<traad::ExplicitEuler, traad::detail::IdmKernel<double, 4, false>>);
static_assert(!steps_without_context<traad::MapStep, traad::detail::NewellKernel<double>>);

template <class Scheme>
constexpr bool has_local_partials = requires { Scheme::local_partials(0.0, 0.0, 0.0, 0.0); };

// (v, m) points: regular, a clip (or a stop) inside the step, and the tie v + m dt = 0.
struct LocalPoint {
    double v, m;
};
const std::vector<LocalPoint> local_points{{10.0, 0.5}, {3.0, -1.0}, {0.4, -5.0}, {0.0, -2.0}, {2.0, -20.0},
                                           {0.0, 1.5},  {25.0, -9.0}, {1.0, -10.0}};

template <class Scheme>
void check_local_partials(double dt) {
    CAPTURE(Scheme::name);
    CAPTURE(dt);
    for (const auto& p : local_points) {
        CAPTURE(p.v);
        CAPTURE(p.m);
        const double x = 100.0;
        const auto hand = Scheme::local_partials(x, p.v, p.m, dt);
        const auto dual = traad::detail::dual_local_partials<Scheme>(x, p.v, p.m, dt);
        const auto forward = Scheme::update(x, p.v, p.m, dt);
        // The values are the update's, bit for bit.
        CHECK(hand.x == forward.x);
        CHECK(hand.v == forward.v);
        CHECK(dual.x == forward.x);
        CHECK(dual.v == forward.v);
        // The partials: the dual default to round-off (at the tie the two take the same side).
        for (const auto& [h, d] : {std::pair{hand.x_v, dual.x_v}, std::pair{hand.x_m, dual.x_m},
                                  std::pair{hand.v_v, dual.v_v}, std::pair{hand.v_m, dual.v_m}})
            CHECK(std::abs(h - d) <= 1e-14 * std::max(1.0, std::abs(d)));
        // Central differences, away from the kink v + m dt = 0 (the clip or the stop).
        const double h = 1e-6;
        if (std::abs(p.v + p.m * dt) < 10.0 * h * (1.0 + dt)) continue;
        const auto up_v = Scheme::update(x, p.v + h, p.m, dt), down_v = Scheme::update(x, p.v - h, p.m, dt);
        const auto up_m = Scheme::update(x, p.v, p.m + h, dt), down_m = Scheme::update(x, p.v, p.m - h, dt);
        CHECK(hand.x_v == doctest::Approx((up_v.x - down_v.x) / (2 * h)).epsilon(1e-7));
        CHECK(hand.v_v == doctest::Approx((up_v.v - down_v.v) / (2 * h)).epsilon(1e-7));
        CHECK(hand.x_m == doctest::Approx((up_m.x - down_m.x) / (2 * h)).epsilon(1e-7));
        CHECK(hand.v_m == doctest::Approx((up_m.v - down_m.v) / (2 * h)).epsilon(1e-7));
    }
}

}  // namespace

TEST_CASE("SingleStage: every scheme's hand local partials = the dual default = central differences") {
    for (const double dt : {0.1, 0.5}) {
        check_local_partials<traad::ExplicitEuler>(dt);
        check_local_partials<traad::SemiImplicitEuler>(dt);
        check_local_partials<traad::Ballistic>(dt);
        check_local_partials<traad::MapStep>(dt);
    }
}

template <class Scheme>
void check_blocks(double dt) {
    CAPTURE(Scheme::name);
    CAPTURE(dt);
    const double inf = std::numeric_limits<double>::infinity();
    for (const auto& q : local_points)
        for (const traad::ModelPartials p : {traad::ModelPartials{q.m, 0.7, -1.3, 0.4},
                                             traad::ModelPartials{q.m, -inf, -inf, inf}}) {
            CAPTURE(q.v);
            CAPTURE(q.m);
            CAPTURE(p.d_gap);
            const auto own = Scheme::blocks(50.0, q.v, p, dt);
            const auto chained = traad::detail::chain_rule_blocks(Scheme::local_partials(50.0, q.v, q.m, dt), p);
            CHECK(own.x == chained.x);
            CHECK(own.v == chained.v);
            const double mine[] = {own.xx, own.xv, own.vx, own.vv, own.lxx, own.lxv, own.lvx, own.lvv};
            const double theirs[] = {chained.xx, chained.xv, chained.vx,  chained.vv,
                                     chained.lxx, chained.lxv, chained.lvx, chained.lvv};
            for (int k = 0; k < 8; ++k) {
                CAPTURE(k);
                if (std::isinf(theirs[k])) CHECK(mine[k] == theirs[k]);  // a live row at a gap of 0
                else CHECK(std::abs(mine[k] - theirs[k]) <= 1e-15 * std::max(1.0, std::abs(theirs[k])));
            }
        }
}

TEST_CASE("SingleStage: the written-out blocks of explicit and semi-implicit Euler = the chain rule") {
    for (const double dt : {0.1, 0.5}) {
        check_blocks<traad::ExplicitEuler>(dt);
        check_blocks<traad::SemiImplicitEuler>(dt);
    }
}

TEST_CASE("SingleStage: a scheme written as its update alone gets its step and parameter Jacobians") {
    static_assert(traad::jacobian::SingleStageIntegrator<TrapezoidEuler>);
    static_assert(!has_local_partials<TrapezoidEuler>, "no hand partials: the driver's dual default");
    const traad::Idm<> idm{};
    const TrapezoidEuler trapezoid{0.2};
    CHECK(trapezoid.dt() == 0.2);
    CHECK_THROWS_WITH_AS(TrapezoidEuler{-1.0}, doctest::Contains("TrapezoidEuler"), traad::InvalidArgument);

    // The step Jacobian by the driver (Analytic: the chain rule through the dual local partials
    // and IDM's hand partials) against DenseDual and central differences, with clipped vehicles.
    for (unsigned seed = 1; seed <= 3; ++seed) {
        CAPTURE(seed);
        auto sc = traad::test::random_scenario(9, 900 + seed, 5.0, 1.0, 40.0, 25.0, 3);
        const traad::RingRoad ring{sc.ring_length};
        const auto report =
            traad::jacobian::check_step_jacobian(idm, ring, trapezoid, sc.state, 0.0, traad::jacobian::Analytic{});
        CAPTURE(report.summary());
        CHECK(report.against_dual.error <= 1e-12);
        CHECK(report.against_differences.error <= 1e-5);
        // The Dual policy differentiates vehicle_step itself: the same blocks.
        traad::StepJacobian<double> analytic, dual;
        traad::TrafficState<double> out_analytic, out_dual, forward;
        traad::Leaders<double> leaders;
        traad::step(idm, ring, trapezoid, sc.state, 0.0, out_analytic, analytic, traad::jacobian::Analytic{});
        traad::step(idm, ring, trapezoid, sc.state, 0.0, out_dual, dual, traad::jacobian::Dual{});
        traad::step(idm, ring, trapezoid, sc.state, 0.0, forward, leaders);
        CHECK(out_analytic.x == forward.x);
        CHECK(out_analytic.v == forward.v);
        CHECK(out_dual.x == forward.x);
        CHECK(traad::jacobian::compare_jacobians(analytic.to_dense(), dual.to_dense()).error <= 1e-13);
    }

    // The parameter Jacobian of one step: (X_m, V_m)·∂a/∂θ against a dual pass with dual IDM parameters.
    auto sc = traad::test::random_scenario(6, 77, 5.0, 2.0, 30.0, 20.0, 0);
    const traad::RingRoad ring{sc.ring_length};
    traad::StepJacobian<double> J;
    traad::ParameterJacobian<double> P;
    traad::TrafficState<double> out;
    traad::Leaders<double> leaders;
    trapezoid.advance_with_jacobian(idm, ring, sc.state, 0.0, out, leaders, J, &P);
    constexpr int K = static_cast<int>(traad::Idm<>::num_parameters);
    using D = traad::Dual<double, K>;
    const auto dual_idm = traad::dual_parameters(idm);
    traad::TrafficState<D> din(sc.state.size()), dout;
    for (std::size_t i = 0; i < sc.state.size(); ++i) {
        din.x[i] = D(sc.state.x[i]);
        din.v[i] = D(sc.state.v[i]);
    }
    traad::Leaders<D> dleaders;
    trapezoid.advance(dual_idm, ring, din, 0.0, dout, dleaders);
    for (std::size_t i = 0; i < sc.state.size(); ++i)
        for (int k = 0; k < K; ++k) {
            const auto ri = static_cast<Eigen::Index>(i);
            CHECK(P.dx(ri, k) == doctest::Approx(dout.x[i].d[static_cast<std::size_t>(k)]).epsilon(1e-12));
            CHECK(P.dv(ri, k) == doctest::Approx(dout.v[i].d[static_cast<std::size_t>(k)]).epsilon(1e-12));
        }

    // And Rollout's gradients through it (the parameter gradient included) need nothing more.
    traad::Rollout<traad::Idm<>, traad::RingRoad, TrapezoidEuler> rollout{idm, ring, trapezoid};
    rollout.run(sc.state, 30);
    const auto g = rollout.gradient_of_final(traad::TrafficState<double>(std::vector<double>(6, 0.0),
                                                                         std::vector<double>(6, 1.0)));
    REQUIRE(g.parameters.size() == K);
    // ∂(Σ v_final)/∂v0 against central differences of the forward rollout.
    const auto final_speed_sum = [&](double v0) {
        auto p = idm.parameters();
        p.desired_speed = v0;
        const traad::Idm<> perturbed{p};
        traad::TrafficState<double> s = sc.state, next;
        traad::Leaders<double> l;
        for (int k = 0; k < 30; ++k) {
            trapezoid.advance(perturbed, ring, s, 0.2 * k, next, l);
            s = next;
        }
        double sum = 0.0;
        for (double v : s.v) sum += v;
        return sum;
    };
    const double v0 = idm.parameters().desired_speed, h = 1e-5;
    CHECK(g.parameters[0] == doctest::Approx((final_speed_sum(v0 + h) - final_speed_sum(v0 - h)) / (2 * h)).epsilon(1e-6));
}
