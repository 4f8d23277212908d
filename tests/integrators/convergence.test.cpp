// The measured order of each IDM integrator on a smooth scenario (the one of
// examples/integrator_convergence.cpp, which prints the table in docs/integrators.md):
// explicit Euler, semi-implicit Euler and ballistic are first order, RK4 fourth order.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/rk4.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

constexpr double kHorizon = 20.0;  // s
constexpr std::array<double, 4> kSteps{0.2, 0.1, 0.05, 0.025};

// 10 IDM vehicles on a 250 m ring, perturbed from equilibrium; returns the state at 20 s and
// checks that no speed comes near 0 (no clip, no stop: the smooth regime).
template <class Integrator>
traad::TrafficState<double> simulate(const Integrator& integrator) {
    const traad::RingRoad ring{250.0};
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(10, idm.equilibrium_speed(250.0 / 10.0 - idm.length()));
    s.x[0] += 4.0;
    s.v[3] *= 0.8;
    traad::Simulation sim{idm, ring, integrator, s};
    double min_speed = 1e300;
    sim.run(static_cast<std::size_t>(std::llround(kHorizon / integrator.dt())),
            [&](const traad::TrafficState<double>& st, double) {
                min_speed = std::min(min_speed, *std::min_element(st.v.begin(), st.v.end()));
            });
    CHECK(min_speed > 10.0);
    return sim.state();
}

double position_error(const traad::TrafficState<double>& s, const traad::TrafficState<double>& ref) {
    double e = 0.0;
    for (std::size_t i = 0; i < s.size(); ++i) e = std::max(e, std::abs(s.x[i] - ref.x[i]));
    return e;
}

// Observed orders log2(e(2 dt)/e(dt)) for the successive halvings of kSteps.
template <class Integrator>
std::array<double, 3> orders(const traad::TrafficState<double>& ref) {
    std::array<double, 4> e{};
    for (std::size_t k = 0; k < kSteps.size(); ++k) e[k] = position_error(simulate(Integrator{kSteps[k]}), ref);
    return {std::log2(e[0] / e[1]), std::log2(e[1] / e[2]), std::log2(e[2] / e[3])};
}

template <class Integrator>
void check_order(const traad::TrafficState<double>& ref, double expected, double above, double last) {
    const auto p = orders<Integrator>(ref);
    for (double q : p) {
        CAPTURE(q);
        CHECK(q >= expected - 0.2);
        CHECK(q <= expected + above);  // coarse steps are still pre-asymptotic
    }
    CHECK(std::abs(p[2] - expected) <= last);  // the finest halving is close to the theory
}

}  // namespace

TEST_CASE("Convergence on a smooth ring: Euler, semi-implicit Euler, ballistic ~1, RK4 ~4") {
    const auto ref = simulate(traad::Rk4{kSteps.back() / 16.0});
    SUBCASE("explicit Euler") { check_order<traad::ExplicitEuler>(ref, 1.0, 0.5, 0.1); }
    SUBCASE("semi-implicit Euler") { check_order<traad::SemiImplicitEuler>(ref, 1.0, 0.5, 0.1); }
    SUBCASE("ballistic") { check_order<traad::Ballistic>(ref, 1.0, 0.5, 0.1); }
    SUBCASE("RK4") { check_order<traad::Rk4>(ref, 4.0, 0.6, 0.15); }
}

TEST_CASE("RK4 is far more accurate than the first-order schemes at the same step") {
    const auto ref = simulate(traad::Rk4{0.1 / 64.0});
    const double rk4 = position_error(simulate(traad::Rk4{0.1}), ref);
    for (double e : {position_error(simulate(traad::ExplicitEuler{0.1}), ref),
                     position_error(simulate(traad::SemiImplicitEuler{0.1}), ref),
                     position_error(simulate(traad::Ballistic{0.1}), ref)})
        CHECK(e > 1e3 * rk4);
}
