// Krauss (SUMO's default model): the safe speed against a transcription of SUMO's code, its follow
// speed (closer than s0, emergency refinement) against SUMO's formulas, the
// update's behaviour (free road, dawdling statistics, stopping behind an obstacle), the
// partials (state and parameters) against duals and central differences, every Jacobian
// policy through MapStep, the tie rule at a kink, seeded reproducibility, validation, and a
// collision-free ring.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <utility>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/models/krauss.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

#include "support/map_scenarios.hpp"
#include "support/policy_check.hpp"
#include "support/scenarios.hpp"

namespace {

using traad::Krauss;
using traad::KraussParameters;
using traad::VehicleContext;

// SUMO 1.15's MSCFModel::brakeGapEuler and maximumSafeStopSpeedEuler, transcribed from its
// C++ source (semi-implicit update, headway 0 for the leader's brake gap).
double sumo_brake_gap(double speed, double decel, double ts) {
    const double speed_reduction = decel * ts;
    const int steps = int(speed / speed_reduction);
    return ts * (steps * speed - speed_reduction * steps * (steps + 1) / 2);
}
double sumo_safe_stop_speed(double gap, double decel, double headway, double ts) {
    const double g = gap - 0.001;
    if (g < 0.) return 0.;
    const double b = decel * ts;
    const double t = headway;
    const double s = ts;
    const double n = floor(.5 - ((t + (sqrt(((s * s) + (4.0 * ((s * (2.0 * g / b - t)) + (t * t))))) * -0.5)) / s));
    const double h = 0.5 * n * (n - 1) * b * s + n * b * t;
    const double r = (g - h) / (n * s + t);
    return n * b + r;
}

// SUMO 1.15's follow speed, MSCFModel::maximumSafeFollowSpeed (semi-implicit update), written
// here from its formulas: the stop speed for the leader's brake gap when g = s − s0 >= 0, else
// braking at b_e; then, if that asks for more than b, the deceleration of
// calculateEmergencyDeceleration (leader braking at b) amplified by 1.2, between b and the asked.
double sumo_follow_speed(const KraussParameters<>& p, double v, double v_lead, double s, double dt) {
    const double b = p.deceleration, be = p.emergency_deceleration, g = s - p.min_gap;
    double x = g >= 0.0 ? sumo_safe_stop_speed(g + sumo_brake_gap(v_lead, b, dt), b, p.tau, dt)
                        : std::max(v - be * dt, 0.0);
    const double asked = (v - x) / dt;
    if (b != be && asked > b + 0.001) {
        double needed = be;
        if (g > 0.0) {
            const double stop_behind = v * v / (2.0 * (g + v_lead * v_lead / (2.0 * b)));
            needed = stop_behind <= b ? stop_behind : (v * v - v_lead * v_lead) / (2.0 * g);
        }
        x = std::max(v - dt * std::min(std::max(1.2 * needed, b), asked), 0.0);
    }
    return x;
}

using D8 = traad::Dual<double, 8>;
KraussParameters<D8> seeded(const KraussParameters<>& p) {
    KraussParameters<D8> d;
    d.max_acceleration = traad::seed<8>(p.max_acceleration, 0);
    d.deceleration = traad::seed<8>(p.deceleration, 1);
    d.emergency_deceleration = traad::seed<8>(p.emergency_deceleration, 2);
    d.sigma = traad::seed<8>(p.sigma, 3);
    d.tau = traad::seed<8>(p.tau, 4);
    d.min_gap = traad::seed<8>(p.min_gap, 5);
    d.length = traad::seed<8>(p.length, 6);
    d.max_speed = traad::seed<8>(p.max_speed, 7);
    d.seed = p.seed;
    return d;
}

std::array<double, 8> values_of(const KraussParameters<>& p) {
    return {p.max_acceleration, p.deceleration, p.emergency_deceleration, p.sigma,
            p.tau,              p.min_gap,      p.length,                 p.max_speed};
}
KraussParameters<> from_values(const std::array<double, 8>& q, std::uint64_t seed) {
    KraussParameters<> p;
    p.max_acceleration = q[0];
    p.deceleration = q[1];
    p.emergency_deceleration = q[2];
    p.sigma = q[3];
    p.tau = q[4];
    p.min_gap = q[5];
    p.length = q[6];
    p.max_speed = q[7];
    p.seed = seed;
    return p;
}

struct KraussPoint {
    double v, v_lead, gap;
};

// Random points in three groups of `count`: uniform; own speed just around the safe speed at
// dt = 0.1 (where v_safe binds); own speed just around SUMO's default speed limit.
std::vector<KraussPoint> sample_points(unsigned seed, int count) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> speed(0.0, 20.0), gap(0.0, 25.0), offset(-0.8, 0.3);
    const Krauss<> krauss{};
    std::vector<KraussPoint> pts;
    for (int k = 0; k < count; ++k) pts.push_back({speed(rng), speed(rng), gap(rng)});
    for (int k = 0; k < count; ++k) {
        const double vl = speed(rng), g = gap(rng);
        pts.push_back({std::max(0.0, krauss.safe_speed(g, vl, 0.1) + offset(rng)), vl, g});
    }
    for (int k = 0; k < count; ++k) pts.push_back({krauss.parameters().max_speed + offset(rng), speed(rng), 20.0 + gap(rng)});
    return pts;
}

}  // namespace

TEST_CASE("Krauss safe speed = SUMO's maximumSafeFollowSpeed (transcribed) to round-off") {
    for (const double dt : {0.1, 0.5, 1.0}) {
        for (const double tau : {0.3, 1.0, 1.7}) {
            auto p = KraussParameters<>::deterministic();
            p.tau = tau;
            const Krauss<> krauss{p};
            for (const auto& q : sample_points(11, 100)) {
                CAPTURE(dt);
                CAPTURE(tau);
                CAPTURE(q.gap);
                CAPTURE(q.v_lead);
                const double sumo = sumo_safe_stop_speed(
                    q.gap - p.min_gap + sumo_brake_gap(q.v_lead, p.deceleration, dt), p.deceleration, tau, dt);
                CHECK(krauss.safe_speed(q.gap, q.v_lead, dt) == doctest::Approx(std::max(0.0, sumo)).epsilon(1e-14));
            }
        }
    }
    const Krauss<> krauss{};
    CHECK(krauss.safe_speed(std::numeric_limits<double>::infinity(), 10.0, 0.1) == std::numeric_limits<double>::infinity());
    CHECK(krauss.safe_speed(1.0, 0.0, 0.1) == 0.0);  // closer than s0 to a standing leader
}

TEST_CASE("Krauss follow speed = SUMO's, with the case closer than s0 and the emergency refinement") {
    int refined = 0, too_close = 0;
    for (const double dt : {0.1, 0.5, 1.0}) {
        for (const double be : {4.5, 9.0}) {
            auto p = KraussParameters<>::deterministic();
            p.emergency_deceleration = be;
            const Krauss<> krauss{p};
            std::mt19937_64 rng(31);
            std::uniform_real_distribution<double> speed(0.0, 20.0), gap(0.0, 25.0);
            for (int k = 0; k < 3000; ++k) {
                const double v = speed(rng), vl = speed(rng), s = k % 3 == 0 ? gap(rng) * 0.1 : gap(rng);
                CAPTURE(dt);
                CAPTURE(be);
                CAPTURE(v);
                CAPTURE(vl);
                CAPTURE(s);
                const double ours = krauss.follow_speed(v, vl, s, dt);
                CHECK(ours == doctest::Approx(sumo_follow_speed(p, v, vl, s, dt)).epsilon(1e-13).scale(1.0));
                const double plain = s >= p.min_gap ? krauss.safe_speed(s, vl, dt) : std::max(v - be * dt, 0.0);
                if (ours != plain) ++refined;
                if (s < p.min_gap) ++too_close;
            }
        }
    }
    CHECK(refined > 500);  // the refinement acts often on these points ...
    CHECK(too_close > 500);  // ... and so does the case closer than s0
}

TEST_CASE("Krauss emergency braking: only as hard as needed (SUMO's refinement), and a standstill below 1e-4 dt") {
    // 8.5 m/s, 1.5 m beyond s0 behind a leader at 8.5 m/s: the safe speed asks for far more than
    // b, but braking at 1.2 v²/(2 (g + v_l²/(2b))) suffices (it is above b here, below b_e).
    const double dt = 0.1, v = 8.5, vl = 8.5;
    auto p = KraussParameters<>::deterministic();
    const Krauss<> krauss{p};
    const double s = p.min_gap + 1.5;
    REQUIRE((v - krauss.safe_speed(s, vl, dt)) / dt > p.emergency_deceleration);
    const double needed = 1.2 * v * v / (2.0 * (1.5 + vl * vl / (2.0 * p.deceleration)));
    REQUIRE(needed > p.deceleration);
    REQUIRE(needed < p.emergency_deceleration);
    const VehicleContext ctx{0.0, 0};
    CHECK(krauss.next_speed(v, vl, s, dt, ctx) == doctest::Approx(v - needed * dt).epsilon(1e-14));
    // With b_e = b there is no refinement: v' = v − b dt, the lower bound.
    p.emergency_deceleration = p.deceleration;
    CHECK(Krauss<>{p}.next_speed(v, vl, s, dt, ctx) == doctest::Approx(v - p.deceleration * dt).epsilon(1e-14));
    // Creeping up to a standing leader: a next speed below 1e-4 dt (m/s) is 0, as in SUMO.
    for (const double step : {0.1, 1.0}) {
        CAPTURE(step);
        const double tiny = 0.4e-4 * step * p.tau;  // G = tiny: v_safe = G / τ < 1e-4 dt
        const double close = p.min_gap + 0.001 + tiny;
        const double creeping = krauss.follow_speed(1e-3, 0.0, close, step);
        REQUIRE(creeping > 0.0);
        REQUIRE(creeping < 1e-4 * step);
        CHECK(krauss.next_speed(1e-3, 0.0, close, step, ctx) == 0.0);
        const auto pa = krauss.partials(1e-3, 0.0, close, step, ctx);
        CHECK(pa.speed == 0.0);
        CHECK(pa.d_gap == 0.0);
        CHECK(pa.d_speed == 0.0);
        // Ten times the room: above the threshold the speed is kept.
        CHECK(krauss.next_speed(1e-3, 0.0, p.min_gap + 0.001 + 10.0 * tiny, step, ctx) > 1e-4 * step);
    }
}

TEST_CASE("Krauss safe speed is continuous where the number of braking steps n jumps") {
    const Krauss<> krauss{};
    const double dt = 0.1, B = 4.5 * dt, tau = 1.0;
    for (int n = 1; n < 40; ++n) {
        // G = h(n) is where n steps begin to fit; G = gap − s0 − ε with a standing leader.
        const double h = 0.5 * n * (n - 1) * B * dt + n * B * tau;
        const double gap = h + 2.5 + 0.001;
        const double below = krauss.safe_speed(gap - 1e-9, 0.0, dt);
        const double above = krauss.safe_speed(gap + 1e-9, 0.0, dt);
        CAPTURE(n);
        CHECK(std::abs(above - below) < 1e-8);
        CHECK(above == doctest::Approx(n * B).epsilon(1e-8));
    }
}

TEST_CASE("Krauss on a free road: v' = v_max - dt sigma a r, r uniform: mean, spread and bounds") {
    auto p = KraussParameters<>{};
    p.seed = 42;
    const Krauss<> krauss{p};
    const double dt = 0.1, inf = std::numeric_limits<double>::infinity();
    double v = 0.0, sum = 0.0, lo = 1e9, hi = -1e9;
    const int steps = 20000;
    int counted = 0;
    for (int k = 0; k < steps; ++k) {
        v = krauss.next_speed(v, v, inf, dt, VehicleContext{k * dt, 0});
        if (k < 100) continue;  // accelerating from standstill
        sum += v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
        ++counted;
    }
    const double spread = dt * p.sigma * p.max_acceleration;  // 0.13 m/s
    // v' = v_max − spread·r with r ~ U[0, 1) drawn afresh each step: n = 19900 independent samples
    // of mean v_max − spread/2 and standard deviation spread/√12, so the sample mean's standard
    // error is spread/√(12 n) = 2.7e-4 m/s; checked within 4 of them (the former 1e-3 relative
    // tolerance, with doctest's scale of 1, allowed 0.029 m/s: 100 standard errors).
    CHECK(std::abs(sum / counted - (p.max_speed - 0.5 * spread)) <= 4.0 * spread / std::sqrt(12.0 * counted));
    CHECK(lo >= p.max_speed - spread);
    CHECK(hi <= p.max_speed);
    CHECK(lo < p.max_speed - 0.99 * spread);  // the whole range is visited
    CHECK(hi > p.max_speed - 0.01 * spread);
    // Deterministic: accelerates at a up to v_max and holds it.
    const Krauss<> det{KraussParameters<>::deterministic()};
    CHECK(det.next_speed(5.0, 5.0, inf, dt, VehicleContext{0.0, 0}) == doctest::Approx(5.0 + 2.6 * dt));
    CHECK(det.next_speed(p.max_speed, 0.0, inf, dt, VehicleContext{0.0, 0}) == p.max_speed);
    // Above v_max it brakes toward v_max, at most at b_e (SUMO's lower speed bound v_min).
    CHECK(det.next_speed(20.0, 0.0, inf, dt, VehicleContext{0.0, 0}) == doctest::Approx(20.0 - 9.0 * dt));
    CHECK(det.next_speed(14.0, 0.0, inf, dt, VehicleContext{0.0, 0}) == p.max_speed);
}

TEST_CASE("Krauss stops behind a standing obstacle without touching it") {
    for (const double dt : {0.1, 0.5, 1.0}) {
        const Krauss<> krauss{KraussParameters<>::deterministic()};
        const traad::OpenLane lane{traad::LeaderProfile{100.0, 1.0, {0.0}}};
        traad::Simulation sim{krauss, lane, traad::MapStep{dt}, traad::TrafficState<double>({0.0}, {13.0})};
        double min_gap = 1e9;
        sim.run(static_cast<std::size_t>(60.0 / dt), [&](const traad::TrafficState<double>& s, double) {
            min_gap = std::min(min_gap, 100.0 - s.x[0] - 5.0);
        });
        CAPTURE(dt);
        CHECK(sim.state().v[0] < 1e-6);  // creeps up to the obstacle (v_safe -> 0), never past it
        CHECK(min_gap > 2.5 - 1e-9);  // SUMO keeps min_gap to a standing leader
        CHECK(min_gap < 2.5 + 0.1);  // ... and drives up close to it
    }
}

TEST_CASE("Krauss partials: analytic = dual (1e-12) = central differences (1e-7) away from kinks") {
    for (const double sigma : {0.0, 0.5, 1.0}) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = 5;
        const Krauss<> krauss{p};
        const double dt = 0.1;
        int safe_bound = 0, refined = 0;
        for (const auto& q : sample_points(17, 200)) {
            const VehicleContext ctx{3.0, static_cast<std::size_t>(q.gap * 10)};
            if (!traad::test::away_from_kinks(krauss, q.v, q.v_lead, q.gap, dt, ctx, 1e-4, 1e-4)) continue;
            CAPTURE(sigma);
            CAPTURE(q.v);
            CAPTURE(q.v_lead);
            CAPTURE(q.gap);
            using D = traad::Dual<double, 3>;
            const auto pa = krauss.partials(q.v, q.v_lead, q.gap, dt, ctx);
            const D d = krauss.next_speed(traad::seed<3>(q.v, 1), traad::seed<3>(q.v_lead, 2), traad::seed<3>(q.gap, 0), dt, ctx);
            CHECK(pa.speed == d.v);
            CHECK(pa.speed == krauss.next_speed(q.v, q.v_lead, q.gap, dt, ctx));
            CHECK(std::abs(pa.d_gap - d.d[0]) <= 1e-12);
            CHECK(std::abs(pa.d_speed - d.d[1]) <= 1e-12);
            CHECK(std::abs(pa.d_leader_speed - d.d[2]) <= 1e-12);
            const double h = 1e-6;
            auto f = [&](double v, double vl, double g) { return krauss.next_speed(v, vl, g, dt, ctx); };
            CHECK(std::abs(pa.d_gap - (f(q.v, q.v_lead, q.gap + h) - f(q.v, q.v_lead, q.gap - h)) / (2 * h)) <= 1e-7);
            CHECK(std::abs(pa.d_speed - (f(q.v + h, q.v_lead, q.gap) - f(q.v - h, q.v_lead, q.gap)) / (2 * h)) <= 1e-7);
            CHECK(std::abs(pa.d_leader_speed - (f(q.v, q.v_lead + h, q.gap) - f(q.v, q.v_lead - h, q.gap)) / (2 * h)) <= 1e-7);
            if (pa.d_gap != 0.0) ++safe_bound;
            if (q.gap >= p.min_gap && krauss.follow_speed(q.v, q.v_lead, q.gap, dt) != krauss.safe_speed(q.gap, q.v_lead, dt))
                ++refined;
        }
        CHECK(safe_bound > 50);  // the safe speed binds often: its partials are exercised
        CHECK(refined > 20);  // ... and so does the emergency refinement (its non-linear branches)
    }
}

TEST_CASE("Krauss parameter partials: analytic = dual parameters (1e-12) = central differences (1e-6)") {
    for (const double sigma : {0.0, 0.5}) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = 9;
        const Krauss<> krauss{p};
        const Krauss<D8> krauss_dual{seeded(p)};
        const double dt = 0.1;
        std::array<int, 8> nonzero{};
        for (const auto& q : sample_points(23, 100)) {
            const VehicleContext ctx{1.0, static_cast<std::size_t>(q.v * 100)};
            if (!traad::test::away_from_kinks(krauss, q.v, q.v_lead, q.gap, dt, ctx, 1e-3, 1e-3)) continue;
            CAPTURE(sigma);
            CAPTURE(q.v);
            CAPTURE(q.v_lead);
            CAPTURE(q.gap);
            const double spacing = q.gap + p.length;
            const auto d = krauss.parameter_partials(q.v, q.v_lead, q.gap, dt, ctx);
            const D8 e = krauss_dual.next_speed(D8(q.v), D8(q.v_lead), D8(spacing) - krauss_dual.length(), dt, ctx);
            const auto values = values_of(p);
            for (std::size_t k = 0; k < 8; ++k) {
                CAPTURE(k);
                CHECK(std::abs(d[k] - e.d[k]) <= 1e-12 * std::max(1.0, std::abs(e.d[k])));
                if (d[k] != 0.0) ++nonzero[k];
                // Central differences; σ is kept inside [0, 1] by a one-sided stencil at σ = 0.
                const double h = 1e-7 * std::max(1.0, values[k]);
                auto up = values, down = values;
                up[k] += h;
                if (!(k == 3 && values[k] == 0.0)) down[k] -= h;
                auto at = [&](const std::array<double, 8>& qv) {
                    return Krauss<>{from_values(qv, p.seed)}.next_speed(q.v, q.v_lead, spacing - qv[6], dt, ctx);
                };
                const double fd = (at(up) - at(down)) / (up[k] - down[k]);
                CHECK(std::abs(d[k] - fd) <= 1e-6 * std::max(1.0, std::abs(fd)));
            }
        }
        for (std::size_t k = 0; k < 8; ++k) {
            CAPTURE(k);
            if (k == 2) continue;  // b_e binds only in emergencies; covered by the policy tests' braking cases
            CHECK(nonzero[k] > 5);
        }
    }
}

TEST_CASE("Krauss: at a kink the first argument's branch is taken, by the analytic and the dual Jacobian") {
    auto p = KraussParameters<>::deterministic();
    const double dt = 0.1, v = 10.0, inf = std::numeric_limits<double>::infinity();
    p.max_speed = v + p.max_acceleration * dt;  // min(v_max, v + a dt) is an exact tie
    const Krauss<> krauss{p};
    const VehicleContext ctx{0.0, 0};
    using D = traad::Dual<double, 1>;
    // The tie keeps v_max (the first argument): v' = v_max, ∂v'/∂v = 0, ∂v'/∂v_max = 1.
    CHECK(krauss.next_speed(v, v, inf, dt, ctx) == p.max_speed);
    CHECK(krauss.partials(v, v, inf, dt, ctx).d_speed == 0.0);
    CHECK(krauss.next_speed(traad::seed<1>(v, 0), D(v), D(inf), dt, ctx).d[0] == 0.0);
    CHECK(krauss.parameter_partials(v, v, inf, dt, ctx)[static_cast<std::size_t>(traad::KraussParameter::max_speed)] == 1.0);
    // One ulp slower, the acceleration branch: ∂v'/∂v = 1 for both.
    const double slower = std::nextafter(v, 0.0);
    CHECK(krauss.partials(slower, v, inf, dt, ctx).d_speed == 1.0);
    CHECK(krauss.next_speed(traad::seed<1>(slower, 0), D(v), D(inf), dt, ctx).d[0] == 1.0);
}

TEST_CASE("Krauss through MapStep: every Jacobian policy agrees on rings and lanes, dawdling included") {
    for (const double sigma : {0.0, 0.5}) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = 77;
        const Krauss<> krauss{p};
        for (const double dt : {0.1, 1.0}) {
            const traad::MapStep step{dt};
            for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
                for (unsigned seed = 1; seed <= 3; ++seed) {
                    CAPTURE(sigma);
                    CAPTURE(dt);
                    CAPTURE(n);
                    CAPTURE(seed);
                    auto sc = traad::test::random_scenario(n, 500 + seed, 5.0, 0.5, 40.0, 20.0);
                    const traad::RingRoad ring{sc.ring_length};
                    REQUIRE(traad::test::nudge_off_kinks(sc.state, ring, krauss, dt, 2.0));
                    traad::test::check_policies(krauss, ring, step, sc.state, 2.0);
                }
                auto sc = traad::test::random_scenario(n, 600 + static_cast<unsigned>(n), 5.0, 0.5, 40.0, 20.0);
                const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {12.0, 10.0, 14.0}}};
                REQUIRE(traad::test::nudge_off_kinks(sc.state, led, krauss, dt, 0.5));
                traad::test::check_policies(krauss, led, step, sc.state, 0.5);
                const traad::OpenLane free_lane{};
                REQUIRE(traad::test::nudge_off_kinks(sc.state, free_lane, krauss, dt, 0.0));
                traad::test::check_policies(krauss, free_lane, step, sc.state, 0.0);
            }
        }
    }
}

// A road that hands out prescribed leaders (spacing, leader speed), whatever the state: the
// test below chooses each vehicle's situation directly.
struct PrescribedLeaders {
    traad::Leaders<double> given;
    void leaders(const traad::TrafficState<double>&, double, traad::Leaders<double>& out) const { out = given; }
};

TEST_CASE("Krauss through MapStep: the common-branch pass gives next_speed's bits, refused vehicles included") {
    // sample_points plus one vehicle for each case the common branch refuses (closer than s0,
    // no room to brake, emergency refinement) or treats specially (free road, standstill snap),
    // 909 vehicles in all: three full blocks of 256 and a partial one.
    std::vector<KraussPoint> pts = sample_points(41, 300);
    const double inf = std::numeric_limits<double>::infinity();
    for (const KraussPoint special : {KraussPoint{15.0, 0.0, 3.0}, KraussPoint{5.0, 5.0, 1.0}, KraussPoint{5.0, 0.0, 0.0005},
                                KraussPoint{10.0, 10.0, inf}, KraussPoint{0.0, 0.0, 2.5004}, KraussPoint{13.0, 2.0, 2.6},
                                KraussPoint{0.0, 0.0, 0.0}, KraussPoint{20.0, 19.0, 2.5}, KraussPoint{8.0, 0.0, 6.0}})
        pts.push_back(special);
    const std::size_t n = pts.size();
    auto same_bound = KraussParameters<>::deterministic();
    same_bound.emergency_deceleration = same_bound.deceleration;  // b_e = b: never refines
    for (const auto& p : {KraussParameters<>::deterministic(), same_bound}) {
        const Krauss<> krauss{p};
        for (const double dt : {0.1, 1.0}) {
            CAPTURE(dt);
            PrescribedLeaders road;
            road.given.resize(n);
            traad::TrafficState<double> in(n);
            for (std::size_t i = 0; i < n; ++i) {
                road.given.spacing[i] = pts[i].gap + p.length;
                road.given.v_lead[i] = pts[i].v_lead;
                in.x[i] = 5000.0 - 7.0 * static_cast<double>(i);
                in.v[i] = pts[i].v;
            }
            // Both paths are exercised: the common branch takes most vehicles, refuses some.
            std::size_t refused = 0;
            krauss.with_kernel([&](const auto& k) {
                if constexpr (requires(double out) { k.common_speed(1.0, 1.0, 1.0, 1.0, 1.0, out); }) {
                    for (std::size_t i = 0; i < n; ++i) {
                        double v_safe = 0.0, room = 0.0, speed = 0.0;
                        k.common_safe_speed(pts[i].gap, pts[i].v_lead, dt, v_safe, room);
                        if (k.common_speed(pts[i].v, pts[i].gap, v_safe, room, dt, speed))
                            CHECK(speed == k.next_speed(pts[i].v, pts[i].v_lead, pts[i].gap, dt, VehicleContext{0.0, i}));
                        else
                            ++refused;
                    }
                } else {
                    FAIL("Krauss with sigma = 0 has no common branch");
                }
            });
            CHECK(refused >= 4);
            CHECK(refused < n / 2);

            const traad::MapStep step{dt};
            traad::Leaders<double> workspace;
            traad::TrafficState<double> out;
            step.advance(krauss, road, in, 2.0, out, workspace);
            traad::TrafficState<double> in_place = in;
            step.advance(krauss, road, in_place, 2.0, in_place, workspace);
            for (std::size_t i = 0; i < n; ++i) {
                CAPTURE(i);
                const double gap = road.given.spacing[i] - p.length;  // as MapStep computes it
                const double v_next = krauss.next_speed(pts[i].v, pts[i].v_lead, gap, dt, VehicleContext{2.0, i});
                CHECK(out.v[i] == v_next);
                CHECK(out.x[i] == in.x[i] + v_next * dt);
                CHECK(in_place.v[i] == out.v[i]);
                CHECK(in_place.x[i] == out.x[i]);
            }
        }
    }
}

TEST_CASE("Krauss through MapStep: the parameter Jacobian equals dual parameters") {
    for (const double sigma : {0.0, 0.5}) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = 3;
        auto sc = traad::test::random_scenario(24, 13, 5.0, 0.5, 40.0, 20.0);
        const traad::RingRoad ring{sc.ring_length};
        traad::test::check_parameter_jacobian<8>(Krauss<>{p}, Krauss<D8>{seeded(p)}, ring, traad::MapStep{0.1},
                                                 sc.state, 4.0);
    }
}

TEST_CASE("Krauss: the same seed gives bit-identical runs, another seed another run, sigma = 0 no randomness") {
    const traad::RingRoad ring{260.0};
    auto run = [&](double sigma, std::uint64_t seed) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = seed;
        traad::Simulation sim{Krauss<>{p}, ring, traad::MapStep{0.1}, ring.evenly_spaced(22, 0.0)};
        sim.run(500);
        return sim.state();
    };
    const auto a = run(0.5, 1), b = run(0.5, 1), c = run(0.5, 2);
    CHECK(a.x == b.x);
    CHECK(a.v == b.v);
    CHECK(a.x != c.x);
    const auto d0 = run(0.0, 1), d1 = run(0.0, 123456789);
    CHECK(d0.x == d1.x);
    CHECK(d0.v == d1.v);
    CHECK(d0.x != a.x);
}

TEST_CASE("Krauss: 22 vehicles on a 260 m ring run 3000 steps without collision, with and without dawdling") {
    const traad::RingRoad ring{260.0};
    for (const double sigma : {0.0, 0.5, 1.0}) {
        auto p = KraussParameters<>{};
        p.sigma = sigma;
        p.seed = 2024;
        auto s = ring.evenly_spaced(22, 0.0);
        s.x[0] += 3.0;
        traad::Simulation sim{Krauss<>{p}, ring, traad::MapStep{0.1}, s};
        double mean_speed = 0.0;
        sim.run(3000, [&](const traad::TrafficState<double>& st, double) {
            mean_speed = 0.0;
            for (double v : st.v) mean_speed += v / 22.0;
        });
        CAPTURE(sigma);
        CHECK(sim.steps() == 3000);
        CHECK(mean_speed > 1.0);  // traffic flows
    }
}

TEST_CASE("Krauss rejects every bad parameter, naming it") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    using Field = double KraussParameters<>::*;
    const std::array<std::pair<Field, const char*>, 5> positive{
        {{&KraussParameters<>::max_acceleration, "max_acceleration"},
         {&KraussParameters<>::deceleration, "deceleration (b)"},
         {&KraussParameters<>::tau, "tau"},
         {&KraussParameters<>::length, "length"},
         {&KraussParameters<>::max_speed, "max_speed"}}};
    for (const auto& [field, name] : positive) {
        for (double bad : {0.0, -1.0, nan, inf}) {
            CAPTURE(name);
            CAPTURE(bad);
            KraussParameters<> p;
            p.*field = bad;
            if (field == &KraussParameters<>::deceleration) p.emergency_deceleration = 9.0;
            CHECK_THROWS_WITH_AS(Krauss<>{p}, doctest::Contains(name), traad::InvalidArgument);
        }
    }
    for (double bad : {-0.1, 1.1, nan, inf}) {
        KraussParameters<> p;
        p.sigma = bad;
        CHECK_THROWS_WITH_AS(Krauss<>{p}, doctest::Contains("sigma"), traad::InvalidArgument);
    }
    for (double bad : {-0.1, nan, inf}) {
        KraussParameters<> p;
        p.min_gap = bad;
        CHECK_THROWS_WITH_AS(Krauss<>{p}, doctest::Contains("min_gap"), traad::InvalidArgument);
    }
    for (double bad : {4.0, nan, inf}) {  // below the deceleration 4.5
        KraussParameters<> p;
        p.emergency_deceleration = bad;
        CHECK_THROWS_WITH_AS(Krauss<>{p}, doctest::Contains("emergency_deceleration"), traad::InvalidArgument);
    }
    KraussParameters<> ok;
    ok.sigma = 0.0;
    ok.min_gap = 0.0;
    ok.emergency_deceleration = ok.deceleration;
    CHECK_NOTHROW(Krauss<>{ok});
    ok.sigma = 1.0;
    CHECK_NOTHROW(Krauss<>{ok});
}

TEST_CASE("Krauss hand values with a leader at a different speed (sigma = 0, dt = 0.1)") {
    // SUMO's passenger type: a = 2.6, b = 4.5, b_e = 9, τ = 1, s0 = 2.5, v_max = 13.89; B = b dt = 0.45,
    // ε = 0.001. The arithmetic (python3, decimal, the file comment's formulas):
    const Krauss<> krauss{KraussParameters<>::deterministic()};
    const VehicleContext ctx{0.0, 0};
    SUBCASE("v = 10 behind a slower leader at 6, gap 20: the safe speed binds") {
        // m = ⌊6/0.45⌋ = 13, brakeGap = 0.1 (13·6 − 0.45·13·14/2) = 0.1 (78 − 40.95) = 3.705
        // G = 20 − 2.5 + 3.705 − 0.001 = 21.204
        // disc = dt² + 4 (dt (2G/B − τ) + τ²) = 0.01 + 4 (0.1 (94.24 − 1) + 1) = 41.306, √ = 6.42697...
        // n = ⌊½ − (1 − 6.42697/2)/0.1⌋ = ⌊22.63⌋ = 22,  h = ½·22·21·0.45·0.1 + 22·0.45·1 = 10.395 + 9.9 = 20.295
        // v_safe = 22·0.45 + (21.204 − 20.295)/(2.2 + 1) = 9.9 + 0.909/3.2 = 10.1840625
        // v' = max(v_min, v_pos): v_pos = min(13.89, 10 + 0.26, 10.1840625) = 10.1840625,
        //      v_min = min(10 − 0.45, max(v_pos, 10 − 0.9)) = 9.55, so v' = 10.1840625
        // ∂v'/∂s = w = 1/(n dt + τ) = 1/3.2 = 0.3125, ∂v'/∂v_l = w dt m = 0.3125·0.1·13 = 0.40625, ∂v'/∂v = 0
        CHECK(krauss.safe_speed(20.0, 6.0, 0.1) == doctest::Approx(10.1840625).epsilon(1e-14).scale(0.0));
        CHECK(krauss.next_speed(10.0, 6.0, 20.0, 0.1, ctx) == doctest::Approx(10.1840625).epsilon(1e-14).scale(0.0));
        const auto p = krauss.partials(10.0, 6.0, 20.0, 0.1, ctx);
        CHECK(p.speed == doctest::Approx(10.1840625).epsilon(1e-14).scale(0.0));
        CHECK(p.d_gap == doctest::Approx(0.3125).epsilon(1e-14).scale(0.0));
        CHECK(p.d_leader_speed == doctest::Approx(0.40625).epsilon(1e-14).scale(0.0));
        CHECK(p.d_speed == 0.0);
    }
    SUBCASE("v = 8 behind a faster leader at 12, gap 9: the leader's brake gap makes room, a dt binds") {
        // m = ⌊12/0.45⌋ = 26, brakeGap = 0.1 (26·12 − 0.45·26·27/2) = 0.1 (312 − 157.95) = 15.405
        // G = 9 − 2.5 + 15.405 − 0.001 = 21.904, disc = 0.01 + 4 (0.1 (97.3511 − 1) + 1) = 42.5504444, n = 23
        // h = ½·23·22·0.45·0.1 + 23·0.45 = 11.385 + 10.35 = 21.735
        // v_safe = 10.35 + (21.904 − 21.735)/3.3 = 10.35 + 0.0512121... = 10.401212121212121
        // v' = min(13.89, 8 + 2.6·0.1, v_safe) = 8.26 (v_min = 7.55)
        CHECK(krauss.safe_speed(9.0, 12.0, 0.1) == doctest::Approx(10.401212121212121).epsilon(1e-14).scale(0.0));
        CHECK(krauss.next_speed(8.0, 12.0, 9.0, 0.1, ctx) == doctest::Approx(8.26).epsilon(1e-15).scale(0.0));
        const auto p = krauss.partials(8.0, 12.0, 9.0, 0.1, ctx);
        CHECK(p.d_speed == 1.0);  // v + a dt
        CHECK(p.d_gap == 0.0);
        CHECK(p.d_leader_speed == 0.0);
    }
    SUBCASE("v = 10, 0.5 m beyond s0 behind a standing leader: the refinement asks for more than b_e") {
        // m = 0, G = 3 − 2.5 − 0.001 = 0.499, disc = 0.01 + 4 (0.1 (2.21778 − 1) + 1) = 4.49711, n = 1,
        // h = 0.45, v_safe = 0.45 + 0.049/1.1 = 0.49454545...; D = (10 − 0.4945)/0.1 = 95.05 > b + ε:
        // refined with g = 0.5: ½v² = 50 > b (g + 0) = 2.25, so b_req = (v² − 0)/(2g) = 100 and
        // q = min(max(120, 4.5), 95.05) = 95.05: x = 0.4945 (unchanged). Then v_pos = 0.4945,
        // v_min = min(10 − 0.45, max(0.4945, 10 − 0.9)) = 9.1: v' = 9.1 = v − b_e dt, ∂v'/∂v = 1.
        CHECK(krauss.safe_speed(3.0, 0.0, 0.1) == doctest::Approx(0.49454545454545454).epsilon(1e-14).scale(0.0));
        CHECK(krauss.next_speed(10.0, 0.0, 3.0, 0.1, ctx) == doctest::Approx(9.1).epsilon(1e-15).scale(0.0));
        const auto p = krauss.partials(10.0, 0.0, 3.0, 0.1, ctx);
        CHECK(p.d_speed == 1.0);
        CHECK(p.d_gap == 0.0);
    }
}
