// traad::Cvodes, forward solves: agreement with a small-step RK4 rollout on the ring and on an
// open lane behind a braking leader (every linear solver and Adams), the observer contract,
// negative speeds (raise and allow), bad input, CVODES failures surfaced as SolverError with
// SUNDIALS' flag name, exceptions crossing the callbacks, and the compile-time refusal of map
// models.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/cvodes.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

#include "rk4_reference.hpp"
#include "scenarios.hpp"

namespace {

using traad::CvodesLinearSolver;
using traad::CvodesMethod;
using traad::CvodesOptions;
using traad::TrafficState;

// 22 vehicles on the Sugiyama ring (260 m) in equilibrium, vehicle 0 moved 1 m forward.
TrafficState<double> perturbed_ring(const traad::RingRoad& ring, const traad::Idm<>& idm, std::size_t n = 22) {
    auto s = ring.evenly_spaced(n, idm.equilibrium_speed(ring.length() / static_cast<double>(n) - idm.length()));
    s.x[0] += 1.0;
    return s;
}


template <class Road>
TrafficState<double> rk4(const Road& road, TrafficState<double> s, double t_end, double dt = 0.002) {
    const traad::Idm<> idm{};
    traad::test::rk4_rollout(
        road, s, 0.0, dt, static_cast<std::size_t>(std::lround(t_end / dt)),
        [&](std::size_t, double v, double vl, double spacing) { return idm.acceleration(v, vl, spacing - idm.length()); },
        [](const TrafficState<double>&) { return 0.0; });
    return s;
}

// max_i |y_i − y_ref,i| / (rtol |y_ref,i| + atol) over positions and speeds.
double error_in_tolerances(const TrafficState<double>& y, const TrafficState<double>& ref, double rtol, double atol) {
    double e = 0.0;
    for (std::size_t i = 0; i < y.size(); ++i) {
        e = std::max(e, std::abs(y.x[i] - ref.x[i]) / (rtol * std::abs(ref.x[i]) + atol));
        e = std::max(e, std::abs(y.v[i] - ref.v[i]) / (rtol * std::abs(ref.v[i]) + atol));
    }
    return e;
}

std::vector<CvodesOptions> every_method() {
    std::vector<CvodesOptions> all;
    for (auto ls : {CvodesLinearSolver::band, CvodesLinearSolver::klu, CvodesLinearSolver::gmres}) {
        CvodesOptions o;
        o.linear_solver = ls;
        all.push_back(o);
    }
    CvodesOptions adams;
    adams.method = CvodesMethod::adams;
    all.push_back(adams);
    return all;
}

// The global error of the solution stays within a multiple `max_error` of the local tolerances
// asked and shrinks with them. The multiple is not a constant of the solver: the global error is
// the local errors (each within rtol |y| + atol) carried and amplified by the flow, and the ring
// is linearly unstable, so it grows with the horizon and depends on the scenario. Each bound is
// about twice the largest e measured over the four methods and both tolerances (GCC 12, SUNDIALS
// 6.4.1; the 260 m ring over 60 s: 54, BDF with KLU at 1e-9; the braking lane: 17; the 91 m ring:
// 13; the ring of one vehicle: 4.7), so an accuracy lost by a factor of 2 fails, where the former
// single bound of 200 let the small scenarios lose a factor of 10 or more.
template <class Road>
void check_against_rk4(const Road& road, const TrafficState<double>& s0, double t_end, double max_error) {
    const auto ref = rk4(road, s0, t_end);
    const std::vector<double> times{t_end};
    for (CvodesOptions o : every_method()) {
        CAPTURE(static_cast<int>(o.method));
        CAPTURE(static_cast<int>(o.linear_solver));
        double previous_error = 0.0;
        for (double tol : {1e-5, 1e-9}) {
            CAPTURE(tol);
            o.rtol = o.atol = tol;
            traad::Cvodes cv{traad::Idm<>{}, road, o};
            const auto sol = cv.integrate(s0, 0.0, times);
            const double e = error_in_tolerances(sol.state, ref, tol, tol);
            CHECK(e <= max_error);
            double absolute = 0.0;
            for (std::size_t i = 0; i < s0.size(); ++i) absolute = std::max(absolute, std::abs(sol.state.v[i] - ref.v[i]));
            if (tol < 1e-5) CHECK(absolute < previous_error / 100.0);  // 10⁴× tighter asked, ≥ 100× closer
            previous_error = absolute;
        }
    }
}

}  // namespace

TEST_CASE("Cvodes: the solution agrees with a small-step RK4 rollout within the tolerances asked") {
    const traad::Idm<> idm{};
    const traad::RingRoad ring{260.0};
    check_against_rk4(ring, perturbed_ring(ring, idm), 60.0, 100.0);
    check_against_rk4(traad::test::braking_lane(), traad::test::braking_lane_start(), 12.0, 35.0);
    // An odd ring and a single vehicle following itself across the seam.
    check_against_rk4(traad::RingRoad{91.0}, perturbed_ring(traad::RingRoad{91.0}, idm, 7), 30.0, 30.0);
    check_against_rk4(traad::RingRoad{40.0}, traad::RingRoad{40.0}.evenly_spaced(1, 1.0), 20.0, 10.0);
}

TEST_CASE("Cvodes: the observer sees t0 and every output time; stats count the work") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const auto s0 = perturbed_ring(ring, idm);
    const std::vector<double> times{1.0, 2.5, 10.0, 30.0};
    for (const CvodesOptions& o : every_method()) {
        traad::Cvodes cv{idm, ring, o};
        std::vector<double> seen;
        TrafficState<double> last;
        const auto sol = cv.integrate(s0, 0.0, times, [&](const TrafficState<double>& s, double t) {
            seen.push_back(t);
            last = s;
        });
        CHECK(seen == std::vector<double>{0.0, 1.0, 2.5, 10.0, 30.0});
        CHECK(sol.time == 30.0);
        CHECK(sol.state.x == last.x);
        CHECK(sol.state.v == last.v);
        CHECK(sol.stats.steps > 10);
        CHECK(sol.stats.rhs_evals >= sol.stats.steps);
        CHECK(sol.stats.last_order >= 1);
        if (o.method == CvodesMethod::adams) {
            CHECK(sol.stats.jacobian_evals == 0);
        } else if (o.linear_solver == CvodesLinearSolver::gmres) {
            CHECK(sol.stats.linear_iters > 0);
        } else {
            CHECK(sol.stats.jacobian_evals > 0);
            CHECK(sol.stats.jacobian_evals <= sol.stats.linear_setups);
        }
    }
}

TEST_CASE("Cvodes: automatic takes the band on an open lane and KLU on the folded ring") {
    CHECK(traad::automatic_linear_solver(3, 1) == CvodesLinearSolver::band);  // open lane
    CHECK(traad::automatic_linear_solver(1, 1) == CvodesLinearSolver::band);  // one vehicle on a ring
#if defined(TRAAD_CVODES_HAVE_KLU)
    CHECK(traad::automatic_linear_solver(5, 4) == CvodesLinearSolver::klu);   // folded ring
#else
    CHECK(traad::automatic_linear_solver(5, 4) == CvodesLinearSolver::band);
#endif
}

TEST_CASE("Cvodes: band and KLU factor the same analytic Jacobian, so they take the same steps on the ring") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const std::vector<double> times{120.0};
    CvodesOptions band, klu;
    band.linear_solver = CvodesLinearSolver::band;
    klu.linear_solver = CvodesLinearSolver::klu;
    const auto a = traad::Cvodes{idm, ring, band}.integrate(perturbed_ring(ring, idm), 0.0, times);
    const auto b = traad::Cvodes{idm, ring, klu}.integrate(perturbed_ring(ring, idm), 0.0, times);
    CHECK(a.stats.steps == b.stats.steps);
    for (std::size_t i = 0; i < a.state.size(); ++i) CHECK(a.state.v[i] == doctest::Approx(b.state.v[i]).epsilon(1e-9));
}

namespace {

// A standing obstacle 40 m ahead of one vehicle at 10 m/s: the smooth IDM stops with an
// underdamped approach, its speed dipping to about −0.13 m/s (RK4 below).
const traad::OpenLane obstacle_lane{traad::LeaderProfile{40.0, 1.0, {0.0}}};
const TrafficState<double> approaching({0.0}, {10.0});

// RK4 (dt = 1 ms) time at which v first drops below −tolerance, and the smallest speed.
std::pair<double, double> rk4_first_reversal(double tolerance) {
    const traad::Idm<> idm{};
    TrafficState<double> s = approaching;
    double first = -1.0, min_v = s.v[0];
    for (std::size_t k = 0; k < 20000; ++k) {
        traad::test::rk4_rollout(
            obstacle_lane, s, 1e-3 * static_cast<double>(k), 1e-3, 1,
            [&](std::size_t, double v, double vl, double sp) { return idm.acceleration(v, vl, sp - idm.length()); },
            [](const TrafficState<double>&) { return 0.0; });
        if (first < 0.0 && s.v[0] < -tolerance) first = 1e-3 * static_cast<double>(k + 1);
        min_v = std::min(min_v, s.v[0]);
    }
    return {first, min_v};
}

}  // namespace

TEST_CASE("Cvodes: a reversing vehicle is located by root-finding and raised, or integrated when allowed") {
    const auto [t_reverse, min_speed] = rk4_first_reversal(1e-3);
    REQUIRE(t_reverse > 0.0);
    REQUIRE(min_speed < -0.1);
    const std::vector<double> times{5.0, 20.0};
    for (CvodesOptions o : every_method()) {
        o.rtol = o.atol = 1e-8;
        traad::Cvodes cv{traad::Idm<>{}, obstacle_lane, o};
        std::vector<double> seen;
        try {
            cv.integrate(approaching, 0.0, times, [&](const TrafficState<double>&, double t) { seen.push_back(t); });
            FAIL("expected NegativeSpeedError");
        } catch (const traad::NegativeSpeedError& e) {
            CHECK(e.vehicle() == 0);
            CHECK(e.time() == doctest::Approx(t_reverse).epsilon(2e-4));
            CHECK(std::string(e.what()).find("vehicle 0") != std::string::npos);
        }
        CHECK(seen == std::vector<double>{0.0, 5.0});  // observed up to the last output time before it

        // The adjoint's forward sweep (CVodeF) finds the same root; so do forward sensitivities.
        try {
            cv.adjoint_gradient(approaching, 0.0, 20.0, traad::MeanSpeedObjective::at_end());
            FAIL("expected NegativeSpeedError");
        } catch (const traad::NegativeSpeedError& e) {
            CHECK(e.vehicle() == 0);
            CHECK(e.time() == doctest::Approx(t_reverse).epsilon(2e-4));
        }
        CHECK_THROWS_AS(cv.forward_sensitivities(approaching, 0.0, times, traad::SensitivityDirections::all_parameters(7)),
                        traad::NegativeSpeedError);

        o.negative_speed = traad::NegativeSpeedPolicy::allow;
        cv.set_options(o);
        double lowest = 0.0;
        const std::vector<double> dense = [] {
            std::vector<double> t;
            for (int k = 1; k <= 2000; ++k) t.push_back(0.01 * k);
            return t;
        }();
        cv.integrate(approaching, 0.0, dense, [&](const TrafficState<double>& s, double) { lowest = std::min(lowest, s.v[0]); });
        CHECK(lowest == doctest::Approx(min_speed).epsilon(1e-3));
    }
}

TEST_CASE("Cvodes: bad input is rejected before anything is integrated") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const auto s0 = perturbed_ring(ring, idm);
    auto bad = [](auto change) {
        CvodesOptions o;
        change(o);
        return o;
    };
    CHECK_THROWS_WITH_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.rtol = 0.0; })),
                         doctest::Contains("rtol = 0"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.atol = std::nan(""); })),
                         doctest::Contains("atol = nan"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.rtol = -1e-6; })), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.atol = std::numeric_limits<double>::infinity(); })),
                    traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.max_steps = 0; })),
                         doctest::Contains("max_steps"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::Cvodes(idm, ring, bad([](auto& o) {
                             o.method = CvodesMethod::adams;
                             o.linear_solver = CvodesLinearSolver::klu;
                         })),
                         doctest::Contains("linear_solver = klu, expected automatic with method = adams"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.min_step = 2.0, o.max_step = 1.0; })),
                    traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.negative_speed_tolerance = 0.0; })),
                    traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Cvodes(idm, ring, bad([](auto& o) { o.checkpoint_steps = 0; })), traad::InvalidArgument);

    traad::Cvodes cv{idm, ring};
    CHECK_THROWS_AS(cv.set_options(bad([](auto& o) { o.krylov_dim = -1; })), traad::InvalidArgument);
    CHECK(cv.options().krylov_dim == 0);  // unchanged
    int calls = 0;
    auto count = [&](const TrafficState<double>&, double) { ++calls; };
    using V = std::vector<double>;
    CHECK_THROWS_WITH_AS(cv.integrate(s0, 0.0, V{}, count), doctest::Contains("at least one output time"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(cv.integrate(s0, 0.0, V{1.0, 3.0, 2.0}, count),
                         doctest::Contains("output_times[2] = 2, expected > 3 (strictly increasing)"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(cv.integrate(s0, 0.0, V{1.0, 1.0}, count), doctest::Contains("output_times[1]"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(cv.integrate(s0, 5.0, V{5.0}, count), doctest::Contains("(t0; output times after the start)"),
                         traad::InvalidArgument);
    CHECK_THROWS_AS(cv.integrate(s0, 0.0, V{1.0, std::nan("")}, count), traad::InvalidArgument);
    CHECK_THROWS_AS(cv.integrate(s0, std::nan(""), V{1.0}, count), traad::InvalidArgument);
    auto overlapping = s0;
    overlapping.x[3] = overlapping.x[2] - 1.0;
    CHECK_THROWS_WITH_AS(cv.integrate(overlapping, 0.0, V{1.0}, count), doctest::Contains("gap of vehicle 3"),
                         traad::InvalidArgument);
    auto reversing = s0;
    reversing.v[1] = -0.5;
    CHECK_THROWS_AS(cv.integrate(reversing, 0.0, V{1.0}, count), traad::InvalidArgument);
    CHECK(calls == 0);

    traad::SensitivityDirections none;
    CHECK_THROWS_WITH_AS(cv.forward_sensitivities(s0, 0.0, V{1.0}, none), doctest::Contains("at least one direction"),
                         traad::InvalidArgument);
    traad::SensitivityDirections wrong;
    wrong.parameters = {7};
    CHECK_THROWS_WITH_AS(cv.forward_sensitivities(s0, 0.0, V{1.0}, wrong),
                         doctest::Contains("directions.parameters[0] = 7, expected < 7"), traad::InvalidArgument);
    wrong.parameters.clear();
    wrong.vehicle_parameters = {{22, 0}};
    CHECK_THROWS_AS(cv.forward_sensitivities(s0, 0.0, V{1.0}, wrong), traad::InvalidArgument);
    wrong.vehicle_parameters = {{0, 9}};
    CHECK_THROWS_AS(cv.forward_sensitivities(s0, 0.0, V{1.0}, wrong), traad::InvalidArgument);
    wrong.vehicle_parameters.clear();
    wrong.initial_state = {{30, traad::StateComponent::speed}};
    CHECK_THROWS_AS(cv.forward_sensitivities(s0, 0.0, V{1.0}, wrong), traad::InvalidArgument);
    CHECK_THROWS_AS(cv.adjoint_gradient(s0, 0.0, -1.0, traad::MeanSpeedObjective::at_end()), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::MeanSpeedObjective::time_averaged(0.0), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::SpeedVarianceObjective(std::nan(""), 1.0), traad::InvalidArgument);
}

TEST_CASE("Cvodes: CVODES failures surface as SolverError with the function and SUNDIALS' flag name") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const auto s0 = perturbed_ring(ring, idm);
    const std::vector<double> times{60.0};

    SUBCASE("too much work: a tiny step budget") {
        CvodesOptions o;
        o.max_steps = 5;
        traad::Cvodes cv{idm, ring, o};
        try {
            cv.integrate(s0, 0.0, times);
            FAIL("expected SolverError");
        } catch (const traad::SolverError& e) {
            CHECK(e.function() == "CVode");
            CHECK(e.flag_name() == "CV_TOO_MUCH_WORK");
            CHECK(e.sundials_message().find("mxstep") != std::string::npos);
        }
        try {
            cv.adjoint_gradient(s0, 0.0, 60.0, traad::MeanSpeedObjective::at_end());
            FAIL("expected SolverError");
        } catch (const traad::SolverError& e) {
            CHECK(e.function() == "CVodeF");  // the forward sweep of the adjoint
            CHECK(e.flag_name() == "CV_TOO_MUCH_WORK");
        }
    }
    SUBCASE("error test failures, and corrector failures, when the step is forced far above the tolerance") {
        // One vehicle starting from rest on a free road; steps of at least 1 s at tolerance 1e-12.
        const std::vector<double> t_end{60.0};
        const TrafficState<double> standing({0.0}, {0.0});
        CvodesOptions o;
        o.rtol = o.atol = 1e-12;
        o.min_step = 1.0;
        try {
            traad::Cvodes(idm, traad::OpenLane{}, o).integrate(standing, 0.0, t_end);
            FAIL("expected SolverError");
        } catch (const traad::SolverError& e) {
            CHECK(e.function() == "CVode");
            CHECK(e.flag_name() == "CV_ERR_FAILURE");
            CHECK(e.sundials_message().find("the error test failed repeatedly") != std::string::npos);
        }
        o.method = CvodesMethod::adams;  // fixed-point iteration diverges first at such steps
        try {
            traad::Cvodes(idm, traad::OpenLane{}, o).integrate(standing, 0.0, t_end);
            FAIL("expected SolverError");
        } catch (const traad::SolverError& e) {
            CHECK(e.flag_name() == "CV_CONV_FAILURE");
            CHECK(e.sundials_message().find("corrector convergence test failed") != std::string::npos);
        }
    }
}

namespace {

// An IDM whose acceleration becomes NaN above a speed: a broken model, for the recoverable
// (+1) right-hand-side path.
struct NanAboveKernel {
    traad::Idm<> idm;
    double threshold;
    double length;
    double acceleration(double v, double vl, double s) const {
        return v > threshold ? std::numeric_limits<double>::quiet_NaN() : idm.acceleration(v, vl, s);
    }
    auto partials(double v, double vl, double s) const { return idm.partials(v, vl, s); }
    auto parameter_partials(double v, double vl, double s) const { return idm.parameter_partials(v, vl, s); }
};
struct NanAbove {
    using Scalar = double;
    static constexpr std::size_t num_parameters = 7;
    traad::Idm<> idm;
    double threshold;
    double length() const { return idm.length(); }
    double acceleration(double v, double vl, double s) const { return kernel().acceleration(v, vl, s); }
    auto partials(double v, double vl, double s) const { return idm.partials(v, vl, s); }
    auto parameter_partials(double v, double vl, double s) const { return idm.parameter_partials(v, vl, s); }
    NanAboveKernel kernel() const { return {idm, threshold, idm.length()}; }
    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        return f(kernel());
    }
};

// An objective whose integrand throws: the exception must cross the C callback boundary intact.
struct ThrowingObjective {
    double terminal(const TrafficState<double>&) const { return 0.0; }
    void add_terminal_gradient(const TrafficState<double>&, TrafficState<double>&) const {}
    double integrand(const TrafficState<double>&, double t) const {
        if (t > 1.0) throw std::domain_error("objective failed at t > 1");
        return 0.0;
    }
    void add_integrand_gradient(const TrafficState<double>&, double, TrafficState<double>&) const {}
};

}  // namespace

TEST_CASE("Cvodes: a non-finite right-hand side is recoverable (+1) and, when it persists, a SolverError") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const auto s0 = perturbed_ring(ring, idm);  // speeds ≈ 4.82 m/s, vehicle 0 accelerates at once
    const std::vector<double> times{30.0};
    // Far above every speed reached: integrates normally.
    CHECK_NOTHROW(traad::Cvodes(NanAbove{idm, 50.0}, ring).integrate(s0, 0.0, times));
    // NaN from the first evaluation on: CVODES cannot recover.
    try {
        traad::Cvodes(NanAbove{idm, 1.0}, ring).integrate(s0, 0.0, times);
        FAIL("expected SolverError");
    } catch (const traad::SolverError& e) {
        CHECK(e.flag_name() == "CV_FIRST_RHSFUNC_ERR");
    }
    // NaN once vehicle 0 exceeds a speed it reaches mid-run: every step into that region fails
    // recoverably, CVODES creeps up to the boundary with shrinking steps and runs out of steps.
    // No NaN state is ever observed.
    CvodesOptions o;
    o.max_steps = 2000;
    bool finite = true;
    try {
        traad::Cvodes(NanAbove{idm, s0.v[0] + 1e-3}, ring, o).integrate(s0, 0.0, times, [&](const TrafficState<double>& s, double) {
            for (double v : s.v) finite = finite && std::isfinite(v);
        });
        FAIL("expected SolverError");
    } catch (const traad::SolverError& e) {
        CHECK(e.function() == "CVode");
        CHECK(e.flag_name() == "CV_TOO_MUCH_WORK");
    }
    CHECK(finite);
}

TEST_CASE("Cvodes: an exception inside a callback is rethrown as itself after the CVODES call") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    traad::Cvodes cv{idm, ring};
    CHECK_THROWS_WITH_AS(cv.adjoint_gradient(perturbed_ring(ring, idm), 0.0, 10.0, ThrowingObjective{}),
                         "objective failed at t > 1", std::domain_error);
    CHECK_THROWS_WITH_AS(cv.forward_gradient(perturbed_ring(ring, idm), 0.0, 10.0,
                                             traad::SensitivityDirections::all_parameters(7), ThrowingObjective{}),
                         "objective failed at t > 1", std::domain_error);
    // The integrator is usable afterwards.
    CHECK_NOTHROW(cv.integrate(perturbed_ring(ring, idm), 0.0, std::vector<double>{1.0}));
}

namespace {

// A discrete-time (map) model: it gives the next speed, not an acceleration.
struct MapModel {
    using Scalar = double;
    static constexpr std::size_t num_parameters = 1;
    double length() const { return 5.0; }
    double next_speed(double v, double, double) const { return v; }
};

template <class Model, class Road>
concept Integrable = requires { typename traad::Cvodes<Model, Road>; };

}  // namespace

TEST_CASE("Cvodes: map models and dual-parameter models are refused at compile time") {
    static_assert(traad::CvodesModel<traad::Idm<>>);
    static_assert(traad::CvodesModel<NanAbove>);
    static_assert(!traad::CvodesModel<MapModel>, "a map model has no right-hand side");
    static_assert(!traad::CvodesModel<traad::Idm<traad::Dual<double, 2>>>, "CVODES integrates double parameters");
    static_assert(Integrable<traad::Idm<>, traad::RingRoad>);
    static_assert(Integrable<traad::Idm<>, traad::OpenLane>);
    static_assert(!Integrable<MapModel, traad::RingRoad>);
    static_assert(!Integrable<traad::Idm<>, double>, "a road must give leaders and validate states");
    CHECK(true);
}
