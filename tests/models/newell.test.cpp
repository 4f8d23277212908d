// Newell's simplified model: the speed rule and Newell's shifted trajectories, the partials
// (state and parameters) against duals and central differences, every Jacobian policy through
// MapStep, the tie rule at both kinks, validation, and a collision-free ring.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <utility>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/models/newell.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

#include "support/map_scenarios.hpp"
#include "support/policy_check.hpp"
#include "support/scenarios.hpp"

namespace {

using traad::Newell;
using traad::NewellParameters;
constexpr traad::VehicleContext kCtx{0.0, 0};

NewellParameters<traad::Dual<double, 4>> seeded(const NewellParameters<>& p) {
    NewellParameters<traad::Dual<double, 4>> d;
    d.free_speed = traad::seed<4>(p.free_speed, 0);
    d.wave_time = traad::seed<4>(p.wave_time, 1);
    d.jam_gap = traad::seed<4>(p.jam_gap, 2);
    d.length = traad::seed<4>(p.length, 3);
    return d;
}

}  // namespace

TEST_CASE("Newell: v' = min(v_f, max(0, (s - s_j)/tau)) on its three branches") {
    const Newell<> newell{};  // v_f = 30, tau = 1.4, s_j = 2
    CHECK(newell.next_speed(10.0, 10.0, 1.0, 0.1, kCtx) == 0.0);                         // standing
    CHECK(newell.next_speed(10.0, 10.0, 16.0, 0.1, kCtx) == doctest::Approx(10.0));      // congested
    CHECK(newell.next_speed(10.0, 10.0, 100.0, 0.1, kCtx) == 30.0);                      // free
    CHECK(newell.next_speed(0.0, 0.0, std::numeric_limits<double>::infinity(), 0.1, kCtx) == 30.0);  // free road
    CHECK(newell.jam_spacing() == 7.0);
    CHECK(newell.wave_speed() == doctest::Approx(5.0));
}

TEST_CASE("Newell: with dt = tau a congested follower repeats its leader's trajectory shifted by (tau, d)") {
    const NewellParameters<> p{};
    const Newell<> newell{p};
    // A platoon behind a leader that slows down and speeds up again, all in congestion.
    const traad::OpenLane lane{traad::LeaderProfile{100.0, p.wave_time, {12.0, 10.0, 6.0, 4.0, 8.0, 12.0, 12.0}}};
    traad::TrafficState<double> s({90.0, 80.0, 70.0, 60.0}, {10.0, 10.0, 10.0, 10.0});
    traad::Simulation sim{newell, lane, traad::MapStep{p.wave_time}, s};
    auto previous = sim.state();
    for (int k = 0; k < 8; ++k) {
        sim.step();
        const auto& now = sim.state();
        for (std::size_t i = 1; i < now.size(); ++i) {
            CAPTURE(k);
            CAPTURE(i);
            CHECK(now.v[i] < p.free_speed);  // congested, so the rule applies
            CHECK(now.x[i] == doctest::Approx(previous.x[i - 1] - newell.jam_spacing()).epsilon(1e-13));
        }
        previous = now;
    }
}

TEST_CASE("Newell partials: analytic = dual (1e-15) = central differences (1e-8), state and parameters") {
    const NewellParameters<> p{};
    const Newell<> newell{p};
    const Newell<traad::Dual<double, 4>> newell_dual{seeded(p)};
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> gap(0.1, 50.0), speed(0.0, 35.0);
    int branches[3] = {0, 0, 0};
    for (int k = 0; k < 400; ++k) {
        const double g = gap(rng), v = speed(rng), vl = speed(rng);
        const double c = (g - p.jam_gap) / p.wave_time;
        if (std::abs(c) < 1e-4 || std::abs(c - p.free_speed) < 1e-4) continue;  // FD would straddle a kink
        ++branches[c <= 0.0 ? 0 : c < p.free_speed ? 1 : 2];
        CAPTURE(g);
        using D = traad::Dual<double, 3>;
        const auto pa = newell.partials(v, vl, g, 0.1, kCtx);
        const D d = newell.next_speed(traad::seed<3>(v, 1), traad::seed<3>(vl, 2), traad::seed<3>(g, 0), 0.1, kCtx);
        CHECK(pa.speed == d.v);
        CHECK(pa.speed == newell.next_speed(v, vl, g, 0.1, kCtx));
        CHECK(std::abs(pa.d_gap - d.d[0]) <= 1e-15);
        CHECK(pa.d_speed == d.d[1]);
        CHECK(pa.d_leader_speed == d.d[2]);
        const double h = 1e-6;
        const double fd = (newell.next_speed(v, vl, g + h, 0.1, kCtx) - newell.next_speed(v, vl, g - h, 0.1, kCtx)) / (2 * h);
        CHECK(std::abs(pa.d_gap - fd) <= 1e-8);

        // Parameters: a dual length enters through the gap = spacing − l.
        const double spacing = g + p.length;
        const auto dp = newell.parameter_partials(v, vl, g, 0.1, kCtx);
        using D4 = traad::Dual<double, 4>;
        const D4 e = newell_dual.next_speed(D4(v), D4(vl), D4(spacing) - newell_dual.length(), 0.1, kCtx);
        const std::array<double, 4> values{p.free_speed, p.wave_time, p.jam_gap, p.length};
        for (std::size_t j = 0; j < 4; ++j) {
            CAPTURE(j);
            CHECK(std::abs(dp[j] - e.d[j]) <= 1e-15 * std::max(1.0, std::abs(e.d[j])));
            std::array<double, 4> up = values, down = values;
            up[j] += h;
            down[j] -= h;
            auto at = [&](const std::array<double, 4>& q) {
                const Newell<> m{NewellParameters<>{q[0], q[1], q[2], q[3]}};
                return m.next_speed(v, vl, spacing - q[3], 0.1, kCtx);
            };
            CHECK(std::abs(dp[j] - (at(up) - at(down)) / (2 * h)) <= 1e-8);
        }
    }
    CHECK(branches[0] > 10);  // all three branches were sampled
    CHECK(branches[1] > 10);
    CHECK(branches[2] > 10);
}

TEST_CASE("Newell: at a kink the first argument's branch is taken, by the analytic and the dual Jacobian") {
    NewellParameters<> p;
    p.free_speed = 20.0;
    p.wave_time = 1.0;
    p.jam_gap = 2.0;
    const Newell<> newell{p};
    using D = traad::Dual<double, 1>;
    // c = (s - s_j)/tau = 0 exactly: max(0, c) keeps 0, so v' = 0 and ∂v'/∂s = 0 (not 1/tau).
    // c = v_f exactly (s = 22): min(v_f, c) keeps v_f, so ∂v'/∂s = 0 and ∂v'/∂v_f = 1.
    for (const double gap : {2.0, 22.0}) {
        CAPTURE(gap);
        const auto pa = newell.partials(5.0, 5.0, gap, 0.1, kCtx);
        const D d = newell.next_speed(D(5.0), D(5.0), traad::seed<1>(gap, 0), 0.1, kCtx);
        CHECK(pa.d_gap == 0.0);
        CHECK(d.d[0] == 0.0);
        CHECK(newell.parameter_partials(5.0, 5.0, gap, 0.1, kCtx)[0] == (gap == 22.0 ? 1.0 : 0.0));
        // One ulp into the congested branch the slope is 1/tau.
        const double inside = gap == 2.0 ? std::nextafter(gap, 100.0) : std::nextafter(gap, 0.0);
        CHECK(newell.partials(5.0, 5.0, inside, 0.1, kCtx).d_gap == 1.0);
        CHECK(newell.next_speed(D(5.0), D(5.0), traad::seed<1>(inside, 0), 0.1, kCtx).d[0] == 1.0);
    }
}

TEST_CASE("Newell through MapStep: every Jacobian policy agrees on rings and lanes") {
    const Newell<> newell{};
    for (const double dt : {0.1, 1.4}) {
        const traad::MapStep step{dt};
        for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
            for (unsigned seed = 1; seed <= 3; ++seed) {
                CAPTURE(dt);
                CAPTURE(n);
                CAPTURE(seed);
                auto sc = traad::test::random_scenario(n, 300 + seed, 5.0, 0.5, 50.0);
                const traad::RingRoad ring{sc.ring_length};
                REQUIRE(traad::test::nudge_off_kinks(sc.state, ring, newell, dt, 1.0));
                traad::test::check_policies(newell, ring, step, sc.state, 1.0);
            }
            auto sc = traad::test::random_scenario(n, 400 + static_cast<unsigned>(n), 5.0, 0.5, 50.0);
            const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {12.0, 10.0, 14.0}}};
            REQUIRE(traad::test::nudge_off_kinks(sc.state, led, newell, dt, 0.5));
            traad::test::check_policies(newell, led, step, sc.state, 0.5);
        }
    }
}

TEST_CASE("Newell through MapStep: the parameter Jacobian equals dual parameters") {
    const NewellParameters<> p{};
    auto sc = traad::test::random_scenario(20, 9, 5.0, 0.5, 50.0);
    const traad::RingRoad ring{sc.ring_length};
    traad::test::check_parameter_jacobian<4>(Newell<>{p}, Newell<traad::Dual<double, 4>>{seeded(p)}, ring,
                                             traad::MapStep{0.1}, sc.state, 0.0);
}

TEST_CASE("Newell rejects every bad parameter, naming it") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    using Field = double NewellParameters<>::*;
    const std::array<std::pair<Field, const char*>, 3> positive{{{&NewellParameters<>::free_speed, "free_speed"},
                                                                 {&NewellParameters<>::wave_time, "wave_time"},
                                                                 {&NewellParameters<>::length, "length"}}};
    for (const auto& [field, name] : positive) {
        for (double bad : {0.0, -1.0, nan, inf}) {
            CAPTURE(name);
            CAPTURE(bad);
            NewellParameters<> p;
            p.*field = bad;
            CHECK_THROWS_WITH_AS(Newell<>{p}, doctest::Contains(name), traad::InvalidArgument);
        }
    }
    for (double bad : {-0.1, nan, inf}) {
        NewellParameters<> p;
        p.jam_gap = bad;
        CHECK_THROWS_WITH_AS(Newell<>{p}, doctest::Contains("jam_gap"), traad::InvalidArgument);
    }
    NewellParameters<> p;
    p.jam_gap = 0.0;  // vehicles may touch at standstill: allowed
    CHECK_NOTHROW(Newell<>{p});
    for (double dt : {0.0, -0.1, nan, inf})
        CHECK_THROWS_WITH_AS(traad::MapStep{dt}, doctest::Contains("MapStep: dt"), traad::InvalidArgument);
}

TEST_CASE("Newell: 22 vehicles on a 260 m ring run 3000 steps; no gap falls below min(initial, s_j)") {
    const traad::RingRoad ring{260.0};
    const Newell<> newell{};
    auto s = ring.evenly_spaced(22, 0.0);
    s.x[0] += 5.0;
    s.x[5] -= 3.0;
    traad::Simulation sim{newell, ring, traad::MapStep{0.1}, s};
    traad::Leaders<double> l;
    ring.leaders(s, 0.0, l);
    double floor = newell.parameters().jam_gap;
    for (double sp : l.spacing) floor = std::min(floor, sp - 5.0);
    double smallest = 1e9;
    sim.run(3000, [&](const traad::TrafficState<double>& st, double t) {
        ring.leaders(st, t, l);
        for (double sp : l.spacing) smallest = std::min(smallest, sp - 5.0);
    });
    CHECK(sim.steps() == 3000);
    CHECK(smallest >= floor - 1e-9);
}

TEST_CASE("Newell hand values: the speeds do not enter, the gap does (leader at another speed)") {
    // v_f = 30, τ = 1.4, s_j = 2, l = 5. Own speed 3 m/s, leader at 12 m/s, gap 9 m:
    //   v' = min(30, max(0, (9 − 2)/1.4)) = 7/1.4 = 5,  ∂v'/∂s = 1/τ = 0.7142857142857143,
    //   ∂v'/∂τ = −c/τ = −5/1.4 = −3.5714285714285716,  ∂v'/∂s_j = ∂v'/∂l = −1/τ, ∂v'/∂v = ∂v'/∂v_l = 0.
    const Newell<> newell{};
    CHECK(newell.next_speed(3.0, 12.0, 9.0, 0.1, kCtx) == doctest::Approx(5.0).epsilon(1e-15).scale(0.0));
    CHECK(newell.next_speed(12.0, 3.0, 9.0, 0.1, kCtx) == newell.next_speed(3.0, 12.0, 9.0, 0.1, kCtx));
    const auto p = newell.partials(3.0, 12.0, 9.0, 0.1, kCtx);
    CHECK(p.speed == doctest::Approx(5.0).epsilon(1e-15).scale(0.0));
    CHECK(p.d_gap == doctest::Approx(0.7142857142857143).epsilon(1e-15).scale(0.0));
    CHECK(p.d_speed == 0.0);
    CHECK(p.d_leader_speed == 0.0);
    const auto d = newell.parameter_partials(3.0, 12.0, 9.0, 0.1, kCtx);
    CHECK(d[0] == 0.0);  // congested: v_f does not bind
    CHECK(d[1] == doctest::Approx(-3.5714285714285716).epsilon(1e-15).scale(0.0));
    CHECK(d[2] == doctest::Approx(-0.7142857142857143).epsilon(1e-15).scale(0.0));
    CHECK(d[3] == doctest::Approx(-0.7142857142857143).epsilon(1e-15).scale(0.0));
    // Gap 50: (50 − 2)/1.4 = 34.29 > v_f, the free branch: v' = 30, ∂v'/∂v_f = 1, ∂v'/∂s = 0.
    CHECK(newell.next_speed(3.0, 12.0, 50.0, 0.1, kCtx) == 30.0);
    CHECK(newell.parameter_partials(3.0, 12.0, 50.0, 0.1, kCtx)[0] == 1.0);
    CHECK(newell.partials(3.0, 12.0, 50.0, 0.1, kCtx).d_gap == 0.0);
}
