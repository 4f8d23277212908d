// Compile-time contracts: ODE models and map models are told apart, an ODE-only integrator
// refuses a map model (and MapStep an ODE model) through its concept-constrained `advance`,
// and the StepJacobian policies refuse a multi-stage integrator. Each check is a
// static_assert on a requires-expression: a regression fails to compile.

#include <doctest/doctest.h>

#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/concepts.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/models/newell.hpp>
#include <traad/road/ring_road.hpp>

namespace {

template <class Integrator, class Model>
concept CanAdvance = requires(const Integrator& g, const Model& m, const traad::RingRoad& r,
                              const traad::TrafficState<double>& s, traad::TrafficState<double>& out,
                              traad::Leaders<double>& l, traad::StepJacobian<double>& J) {
    g.advance(m, r, s, 0.0, out, l);
    g.advance_with_jacobian(m, r, s, 0.0, out, l, J);
};

template <class Policy, class Integrator>
concept PolicyAccepts = requires(Policy& p, const traad::Idm<>& m, const traad::RingRoad& r, const Integrator& g,
                                 const traad::TrafficState<double>& s, traad::TrafficState<double>& out,
                                 traad::StepJacobian<double>& J) { p(m, r, g, s, 0.0, out, J); };

// A do-nothing integrator that says it is not single-stage.
struct MultiStage {
    static constexpr bool single_stage = false;
    double dt() const { return 0.1; }
    template <class M, class R, class S>
    void advance(const M&, const R&, const traad::TrafficState<S>&, double, traad::TrafficState<S>&,
                 traad::Leaders<S>&) const {}
};

static_assert(traad::OdeModel<traad::Idm<>>);
static_assert(!traad::MapModel<traad::Idm<>>);
static_assert(traad::MapModel<traad::Krauss<>>);
static_assert(traad::MapModel<traad::Newell<>>);
static_assert(!traad::OdeModel<traad::Krauss<>>);
static_assert(!traad::OdeModel<traad::Newell<>>);

static_assert(CanAdvance<traad::ExplicitEuler, traad::Idm<>>);
static_assert(CanAdvance<traad::SemiImplicitEuler, traad::Idm<>>);
static_assert(CanAdvance<traad::Ballistic, traad::Idm<>>);
static_assert(CanAdvance<traad::MapStep, traad::Krauss<>>);
static_assert(CanAdvance<traad::MapStep, traad::Newell<>>);
static_assert(!CanAdvance<traad::ExplicitEuler, traad::Krauss<>>);
static_assert(!CanAdvance<traad::SemiImplicitEuler, traad::Newell<>>);
static_assert(!CanAdvance<traad::Ballistic, traad::Krauss<>>);
static_assert(!CanAdvance<traad::MapStep, traad::Idm<>>);

static_assert(PolicyAccepts<traad::jacobian::FiniteDifference, traad::ExplicitEuler>);
static_assert(!PolicyAccepts<traad::jacobian::FiniteDifference, MultiStage>);
static_assert(!PolicyAccepts<traad::jacobian::ColouredDual, MultiStage>);
static_assert(!PolicyAccepts<traad::jacobian::DenseDual, MultiStage>);

}  // namespace

TEST_CASE("Model and integrator concepts are checked at compile time (static_asserts in this file)") {
    CHECK(traad::jacobian::SingleStageIntegrator<traad::MapStep>);
    CHECK_FALSE(traad::jacobian::SingleStageIntegrator<MultiStage>);
}
