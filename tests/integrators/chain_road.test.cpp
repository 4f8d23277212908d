// The single-stage driver on a chain road (road/leaders.hpp, `ChainRoad`: rings and open lanes),
// which takes the leaders inside its vehicle loop, against the same road without `front_leader`
// (the road's `leaders` pass first): the same states, Jacobians and leader indices bit for bit,
// out of place and in place, for doubles and duals (in a `TrafficState` and as a `DualArrayState`),
// every scheme, clipped vehicles included; and `transpose_step`, Jᵀw without J, against the
// stored Jacobian's `apply_transpose`.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/autodiff/dual_arrays.hpp>
#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/jacobian/step_jacobian.hpp>
#include <traad/models/gipps.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

#include "support/scenarios.hpp"

namespace {

// A road with the leaders of `Road` but not its `front_leader`: not a ChainRoad, so the driver
// takes the road's leaders pass, as for any other road.
template <class Road>
struct LeadersOnly {
    Road road;
    template <class S>
    void leaders(const traad::TrafficState<S>& s, double t, traad::Leaders<S>& out) const {
        road.leaders(s, t, out);
    }
};

static_assert(traad::ChainRoad<traad::RingRoad> && traad::ChainRoad<traad::OpenLane>);
static_assert(!traad::ChainRoad<LeadersOnly<traad::RingRoad>>);

void check_same_jacobian(const traad::StepJacobian<double>& a, const traad::StepJacobian<double>& b) {
    CHECK(a.leader == b.leader);
    CHECK(a.vx == b.vx);
    CHECK(a.vv == b.vv);
    CHECK(a.lvx == b.lvx);
    CHECK(a.lvv == b.lvv);
    for (std::size_t i = 0; i < a.size(); ++i) {
        CHECK(a.self_xx(i) == b.self_xx(i));
        CHECK(a.self_xv(i) == b.self_xv(i));
        CHECK(a.leader_xx(i) == b.leader_xx(i));
        CHECK(a.leader_xv(i) == b.leader_xv(i));
    }
}

// One step of `integrator` on `road` against the same step on LeadersOnly<Road>, out of place
// and in place (where the forward step runs backwards and the Jacobian step takes the leaders pass).
template <class Model, class Road, class Integrator>
void check_step(const Model& model, const Road& road, const Integrator& integrator, const traad::TrafficState<double>& s) {
    const LeadersOnly<Road> plain{road};
    const double t = 2.5;
    traad::Leaders<double> la, lb;
    traad::TrafficState<double> a, b;
    integrator.advance(model, road, s, t, a, la);
    integrator.advance(model, plain, s, t, b, lb);
    CHECK(a.x == b.x);
    CHECK(a.v == b.v);
    // In place (Simulation steps its state in place): every vehicle reads its leader's start state.
    traad::TrafficState<double> in_place = s;
    integrator.advance(model, road, in_place, t, in_place, la);
    CHECK(in_place.x == b.x);
    CHECK(in_place.v == b.v);

    traad::StepJacobian<double> Ja, Jb;
    integrator.advance_with_jacobian(model, road, s, t, a, la, Ja);
    integrator.advance_with_jacobian(model, plain, s, t, b, lb, Jb);
    CHECK(a.x == b.x);
    CHECK(a.v == b.v);
    check_same_jacobian(Ja, Jb);
    in_place = s;
    integrator.advance_with_jacobian(model, road, in_place, t, in_place, la, Ja);
    CHECK(in_place.v == b.v);
    check_same_jacobian(Ja, Jb);

    // Duals: a tangent through the chain path equals the one through the leaders pass.
    using D = traad::Dual<double, 2>;
    traad::TrafficState<D> da(s.size()), db;
    for (std::size_t i = 0; i < s.size(); ++i) {
        da.x[i] = D(s.x[i], {1.0 + 0.1 * static_cast<double>(i), 0.0});
        da.v[i] = D(s.v[i], {0.0, 1.0 - 0.05 * static_cast<double>(i)});
    }
    traad::Leaders<D> dla, dlb;
    traad::TrafficState<D> out_a, out_b;
    integrator.advance(model, road, da, t, out_a, dla);
    integrator.advance(model, plain, da, t, out_b, dlb);
    for (std::size_t i = 0; i < s.size(); ++i) {
        CHECK(out_a.v[i].v == out_b.v[i].v);
        CHECK(out_a.v[i].d[0] == out_b.v[i].d[0]);
        CHECK(out_a.v[i].d[1] == out_b.v[i].d[1]);
        CHECK(out_a.x[i].d[1] == out_b.x[i].d[1]);
    }

    // The same duals stored as arrays (DualArrayState): the same bits, out of place and in place.
    traad::DualArrayState<2> arrays, arrays_out;
    arrays.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        arrays.x.set(i, da.x[i]);
        arrays.v.set(i, da.v[i]);
    }
    auto check_arrays = [&](const traad::DualArrayState<2>& r) {
        REQUIRE(r.size() == s.size());
        for (std::size_t i = 0; i < s.size(); ++i) {
            for (const auto& [got, want] : {std::pair{r.x[i], out_b.x[i]}, std::pair{r.v[i], out_b.v[i]}}) {
                CHECK(got.v == want.v);
                CHECK(got.d[0] == want.d[0]);
                CHECK(got.d[1] == want.d[1]);
            }
        }
    };
    integrator.advance(model, road, arrays, t, arrays_out);
    check_arrays(arrays_out);
    integrator.advance(model, road, arrays, t, arrays);
    check_arrays(arrays);

    // Jᵀw in one vehicle loop (transpose_step), J never formed: the bits of J.apply_transpose(w).
    traad::TrafficState<double> w(s.size()), expected, lambda, lead;
    for (std::size_t i = 0; i < s.size(); ++i) {
        w.x[i] = 0.3 - 0.01 * static_cast<double>(i);
        w.v[i] = 1.0 + 0.02 * static_cast<double>(i % 7);
    }
    Ja.apply_transpose(w, expected);
    integrator.transpose_step(model, road, s, t, w, lambda, lead);
    CHECK(lambda.x == expected.x);
    CHECK(lambda.v == expected.v);

    // The same with w and λ in two parts, w_i = w_own_i + w_lead_{i+1}: the bits of transpose_step
    // of that sum once joined.
    const std::size_t n = s.size();
    traad::TrafficState<double> w_own(n), w_lead(n + 1), whole(n), whole_lambda, own, own_lead;
    for (std::size_t i = 0; i < n; ++i) {
        w_own.x[i] = w.x[i];
        w_own.v[i] = w.v[i];
        w_lead.x[i + 1] = 0.07 * std::cos(static_cast<double>(i));
        w_lead.v[i + 1] = 0.3 + 0.011 * static_cast<double>(i);
        whole.x[i] = w_own.x[i] + w_lead.x[i + 1];
        whole.v[i] = w_own.v[i] + w_lead.v[i + 1];
    }
    integrator.transpose_step(model, road, s, t, whole, whole_lambda, lead);
    integrator.transpose_step_in_parts(model, road, s, t, w_own, w_lead, own, own_lead);
    CHECK(own_lead.size() == n + 1);
    Integrator::join_transposed_parts(own, own_lead);
    CHECK(own.x == whole_lambda.x);
    CHECK(own.v == whole_lambda.v);
}

template <class Model, class Integrator>
void check_roads(const Model& model, const Integrator& integrator) {
    for (const std::size_t n : {std::size_t{1}, std::size_t{2}, std::size_t{9}, std::size_t{40}}) {
        CAPTURE(n);
        auto sc = traad::test::random_scenario(n, 17 + static_cast<unsigned>(n), 5.0, 0.5, 30.0);
        check_step(model, traad::RingRoad{sc.ring_length}, integrator, sc.state);
        check_step(model, traad::OpenLane{}, integrator, sc.state);
        const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 25.0, 1.0, {12.0, 10.0, 14.0, 9.0}}};
        check_step(model, led, integrator, sc.state);
    }
}

}  // namespace

TEST_CASE("On rings and open lanes the driver's in-loop leaders give the leaders pass's bits") {
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    SUBCASE("explicit Euler") { check_roads(idm, traad::ExplicitEuler{0.5}); }
    SUBCASE("semi-implicit Euler") { check_roads(idm, traad::SemiImplicitEuler{0.5}); }
    SUBCASE("ballistic") { check_roads(idm, traad::Ballistic{0.5}); }
    SUBCASE("map step: Krauss with and without dawdling (its batched speeds), Gipps") {
        auto p = traad::KraussParameters<>{};
        check_roads(traad::Krauss<>{p}, traad::MapStep{0.5});
        p.sigma = 0.5;
        p.seed = 3;
        check_roads(traad::Krauss<>{p}, traad::MapStep{0.5});
        check_roads(traad::Gipps<>{}, traad::MapStep{0.5});
    }
}

TEST_CASE("transpose_step refuses a cotangent of the wrong size, an aliased output and a bad state") {
    const traad::Idm<> idm{};
    const traad::ExplicitEuler euler{0.1};
    const auto sc = traad::test::random_scenario(6, 5);
    const traad::RingRoad ring{sc.ring_length};
    traad::TrafficState<double> w(6), lambda, lead;
    traad::TrafficState<double> short_w(5);
    CHECK_THROWS_WITH_AS(euler.transpose_step(idm, ring, sc.state, 0.0, short_w, lambda, lead),
                         doctest::Contains("w.size()"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(euler.transpose_step(idm, ring, sc.state, 0.0, w, w, lead), doctest::Contains("lambda"),
                         traad::InvalidArgument);
    CHECK_THROWS_AS(euler.transpose_step(idm, ring, sc.state, 0.0, w, lambda, lambda), traad::InvalidArgument);
    auto s_copy = sc.state;
    CHECK_THROWS_AS(euler.transpose_step(idm, ring, s_copy, 0.0, w, s_copy, lead), traad::InvalidArgument);
    CHECK(s_copy.x == sc.state.x);
    auto bad = sc.state;
    bad.v.pop_back();
    CHECK_THROWS_AS(euler.transpose_step(idm, ring, bad, 0.0, w, lambda, lead), traad::InvalidArgument);
    CHECK(lambda.size() == 0);  // nothing written before the checks
    const traad::TrafficState<double> none;
    euler.transpose_step(idm, ring, none, 0.0, none, lambda, lead);
    CHECK(lambda.size() == 0);
}

TEST_CASE("transpose_step_in_parts and join_transposed_parts refuse a leaders' part of the wrong size and aliases") {
    const traad::Idm<> idm{};
    const traad::ExplicitEuler euler{0.1};
    const auto sc = traad::test::random_scenario(6, 5);
    const traad::RingRoad ring{sc.ring_length};
    traad::TrafficState<double> w(6), w_lead(7), own, lead;
    traad::TrafficState<double> short_lead(6);
    CHECK_THROWS_WITH_AS(euler.transpose_step_in_parts(idm, ring, sc.state, 0.0, w, short_lead, own, lead),
                         doctest::Contains("w_lead.size()"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(euler.transpose_step_in_parts(idm, ring, sc.state, 0.0, w, w_lead, own, w_lead),
                         doctest::Contains("w_lead"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(euler.transpose_step_in_parts(idm, ring, sc.state, 0.0, w, w_lead, w, lead),
                         doctest::Contains("lambda"), traad::InvalidArgument);
    traad::TrafficState<double> short_w(5);
    CHECK_THROWS_WITH_AS(euler.transpose_step_in_parts(idm, ring, sc.state, 0.0, short_w, w_lead, own, lead),
                         doctest::Contains("w.size()"), traad::InvalidArgument);
    CHECK(own.size() == 0);  // nothing written before the checks
    CHECK(lead.size() == 0);
    euler.transpose_step_in_parts(idm, ring, sc.state, 0.0, w, w_lead, own, lead);
    CHECK(lead.size() == 7);
    CHECK_THROWS_WITH_AS(traad::ExplicitEuler::join_transposed_parts(own, short_lead), doctest::Contains("lead.size()"),
                         traad::InvalidArgument);
    const traad::TrafficState<double> none, one_zero(1);
    traad::TrafficState<double> none_own;
    euler.transpose_step_in_parts(idm, ring, none, 0.0, none, one_zero, none_own, lead);
    CHECK(none_own.size() == 0);
    CHECK(lead.size() == 1);
}
