// Numerical faults (issue 16): a NaN acceleration is not clipped into a standing vehicle (the
// explicit- and semi-implicit-Euler clip and their Jacobians keep it), Simulation and Rollout
// report a NaN or an infinite speed at the step that produced it (NumericalError naming the
// vehicle, the time and the quantity), and at a gap of exactly 0 the analytic Jacobian agrees
// with the dual one (clipped rows exactly 0, not 0·∞ = NaN).

#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/rollout.hpp>
#include <traad/sim/simulation.hpp>
#include <traad/sim/step.hpp>

namespace {

// Extreme but accepted parameters: a = b = 1e-310 (positive, finite, subnormal) make
// 2√(ab) underflow to 0, so c = 1/(2√(ab)) = ∞, and in a uniform flow (Δv = 0) the closing term
// v·Δv·c is 0·∞ = NaN: the paper's IDM (no floor) gives a NaN acceleration to every vehicle.
traad::Idm<> nan_idm() {
    auto p = traad::IdmParameters<>::flow_highway();
    p.max_acceleration = 1e-310;
    p.comfortable_deceleration = 1e-310;
    p.floor_interaction = false;
    return traad::Idm<>{p};
}

const traad::RingRoad ring{260.0};

}  // namespace

TEST_CASE("a NaN acceleration stays NaN through the clip: no standing vehicle") {
    const traad::TrafficState<double> s = ring.evenly_spaced(4, 5.0);
    traad::TrafficState<double> out;
    traad::Leaders<double> leaders;
    traad::step(nan_idm(), ring, traad::ExplicitEuler{0.1}, s, 0.0, out, leaders);
    CHECK(std::isnan(out.v[0]));  // was max_of(0, NaN) = 0: a standing car
    traad::step(nan_idm(), ring, traad::SemiImplicitEuler{0.1}, s, 0.0, out, leaders);
    CHECK(std::isnan(out.v[0]));

    traad::StepJacobian<double> J;
    traad::step(nan_idm(), ring, traad::ExplicitEuler{0.1}, s, 0.0, out, J, traad::jacobian::Analytic{});
    CHECK(std::isnan(out.v[1]));
    traad::step(nan_idm(), ring, traad::ExplicitEuler{0.1}, s, 0.0, out, J, traad::jacobian::Dual{});
    CHECK(std::isnan(out.v[1]));
    CHECK(std::isnan(J.vv[1]));
}

TEST_CASE("Simulation reports a NaN speed at the step that produced it, naming vehicle, time and quantity") {
    traad::Simulation sim{nan_idm(), ring, traad::ExplicitEuler{0.1}, ring.evenly_spaced(4, 5.0), 2.0};
    try {
        sim.step();
        FAIL("expected a NumericalError");
    } catch (const traad::NumericalError& e) {
        CHECK(e.vehicle() == 0);
        CHECK(e.time() == doctest::Approx(2.1));
        CHECK(std::string(e.what()).find("non-finite speed v[0] = nan of vehicle 0 at t = 2.1") != std::string::npos);
    }
    traad::Simulation with_j{nan_idm(), ring, traad::ExplicitEuler{0.1}, ring.evenly_spaced(4, 5.0)};
    traad::StepJacobian<double> J;
    CHECK_THROWS_AS(with_j.step(J, traad::jacobian::Analytic{}), traad::NumericalError);
}

TEST_CASE("an infinite speed is reported at its own step, not one step later") {
    // One vehicle alone on a long ring: a = 1e308 m/s² free acceleration, dt = 10 s, so
    // v' = 0 + 1e308·10 = ∞ after the first step while x' = x + 0·10 is still finite.
    auto p = traad::IdmParameters<>::flow_highway();
    p.max_acceleration = 1e308;
    const traad::RingRoad long_ring{1e6};
    traad::Simulation sim{traad::Idm<>{p}, long_ring, traad::ExplicitEuler{10.0}, long_ring.evenly_spaced(1, 0.0)};
    try {
        sim.step();
        FAIL("expected a NumericalError in the first step");
    } catch (const traad::NumericalError& e) {
        CHECK(e.vehicle() == 0);
        CHECK(e.time() == 10.0);
        CHECK(std::string(e.what()).find("speed v[0] = inf") != std::string::npos);
    }
}

TEST_CASE("a Rollout stops at the NaN, is marked failed and gives no gradient") {
    traad::Rollout rollout{nan_idm(), ring, traad::ExplicitEuler{0.1}};
    CHECK_THROWS_WITH_AS(rollout.run(ring.evenly_spaced(4, 5.0), 50), doctest::Contains("non-finite speed"),
                         traad::NumericalError);
    CHECK(rollout.failed());
    CHECK(rollout.steps() == 1);
    traad::TrafficState<double> g(4);
    CHECK_THROWS_WITH_AS(rollout.gradient_of_final(g), doctest::Contains("in step 0 of 50"), std::logic_error);
}

TEST_CASE("at a gap of exactly 0 the analytic Jacobian agrees with Dual: clipped rows are 0, not NaN") {
    // Vehicle 1 touches vehicle 0 (spacing 5 m = the length): a = −∞, v' clipped to 0, and the
    // partials are infinite; the clipped v'-row is exactly zero in both.
    const traad::Idm<> idm{};
    const traad::TrafficState<double> s{{5.0 + idm.length(), 5.0}, {3.0, 4.0}};
    const traad::RingRoad r{100.0};
    const auto compare = [&](const auto& integrator) {
        traad::TrafficState<double> out_a, out_d;
        traad::StepJacobian<double> Ja, Jd;
        traad::step(idm, r, integrator, s, 0.0, out_a, Ja, traad::jacobian::Analytic{});
        traad::step(idm, r, integrator, s, 0.0, out_d, Jd, traad::jacobian::Dual{});
        CHECK(out_a.v[1] == 0.0);
        CHECK(out_a.v == out_d.v);
        CHECK(out_a.x == out_d.x);
        for (std::size_t i = 0; i < 2; ++i) {
            CAPTURE(i);
            CHECK(Ja.vx[i] == Jd.vx[i]);
            CHECK(Ja.vv[i] == Jd.vv[i]);
            CHECK(Ja.lvx[i] == Jd.lvx[i]);
            CHECK(Ja.lvv[i] == Jd.lvv[i]);
            CHECK(Ja.self_xx(i) == Jd.self_xx(i));
            CHECK(Ja.self_xv(i) == Jd.self_xv(i));
        }
        CHECK(Ja.vx[1] == 0.0);
        CHECK(Ja.lvx[1] == 0.0);
    };
    SUBCASE("explicit Euler") { compare(traad::ExplicitEuler{0.1}); }
    SUBCASE("semi-implicit Euler") { compare(traad::SemiImplicitEuler{0.1}); }
}
