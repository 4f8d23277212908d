// FigureEight: geometry (length, drawn points), virtual leaders at the crossing (projection,
// stop line, priority and ties), the road contract, validation, and 14 IDM vehicles driving
// FLOW's figure-eight for 1500 steps without a collision while the crossing constrains them.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <numbers>
#include <vector>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/leaders.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

using traad::FigureEight;
using traad::FigureEightLeader;
using traad::FigureEightSettings;
using traad::TrafficState;

double distance(traad::PlanePoint a, traad::PlanePoint b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace

TEST_CASE("FigureEight: FLOW's length by default, the bare figure-eight with no crossing length") {
    const FigureEight road;
    const double pi = std::numbers::pi;
    CHECK(road.length() == doctest::Approx(4.0 * 30.0 + 2.0 * 7.6 + 3.0 * pi * 30.0).epsilon(1e-15));
    CHECK(road.length() == doctest::Approx(417.94).epsilon(1e-5));
    FigureEightSettings bare;
    bare.crossing_length = 0.0;
    CHECK(FigureEight{bare}.length() == doctest::Approx((4.0 + 3.0 * pi) * 30.0).epsilon(1e-15));
    CHECK(road.approach_distance() == doctest::Approx(33.8));
    CHECK(road.wrap(road.length() + 3.0) == doctest::Approx(3.0));
    CHECK(road.wrap(-1.0) == doctest::Approx(road.length() - 1.0));
}

TEST_CASE("FigureEight: drawn points — both passes at the origin, loops of radius r, continuous") {
    const FigureEight road;
    const double r = road.radius(), h = r + 0.5 * road.crossing_length(), L = road.length();
    const double arc = 1.5 * std::numbers::pi * r;
    CHECK(distance(road.point(0.0), {0.0, 0.0}) < 1e-12);
    CHECK(distance(road.point(L / 2), {0.0, 0.0}) < 1e-12);
    CHECK(distance(road.point(h), {0.0, r}) < 1e-12);
    CHECK(distance(road.point(h + arc), {r, 0.0}) < 1e-12);
    CHECK(distance(road.point(3 * h + arc), {-r, 0.0}) < 1e-12);
    CHECK(distance(road.point(3 * h + 2 * arc), {0.0, -r}) < 1e-12);
    // The loops: on circles of radius r about (r, r) and (−r, −r), drawn at their arc length.
    for (double f : {0.1, 0.4, 0.77}) {
        CHECK(distance(road.point(h + f * arc), {r, r}) == doctest::Approx(r));
        CHECK(distance(road.point(3 * h + arc + f * arc), {-r, -r}) == doctest::Approx(r));
        const double s = h + f * arc;
        CHECK(distance(road.point(s + 1e-4), road.point(s - 1e-4)) == doctest::Approx(2e-4).epsilon(1e-6));
    }
    // Continuity everywhere: a small step along the loop is a small step in the plane.
    for (int k = 0; k < 4000; ++k) {
        const double s = L * k / 4000.0;
        CHECK(distance(road.point(s), road.point(s + 1e-6)) <= 1.1e-6);
    }
}

TEST_CASE("FigureEight: conflict coordinates — approaching, clearing, and the two branches") {
    const FigureEight road;
    const double L = road.length(), half = L / 2;
    auto c = road.conflict(L - 10.0);  // 10 m before the crossing on straight A
    CHECK(c.u == doctest::Approx(10.0));
    CHECK(c.branch == 0);
    c = road.conflict(L + 3.0);  // 3 m through it (one lap later): still clearing A
    CHECK(c.u == doctest::Approx(-3.0));
    CHECK(c.branch == 0);
    c = road.conflict(6.0);  // its rear has left the crossing: approaching B, half a loop away
    CHECK(c.u == doctest::Approx(half - 6.0));
    CHECK(c.branch == 1);
    c = road.conflict(half - 4.0);
    CHECK(c.u == doctest::Approx(4.0));
    CHECK(c.branch == 1);
}

TEST_CASE("FigureEight: the vehicle nearer the crossing has priority; the other follows its projection") {
    const FigureEight road;
    const double L = road.length(), half = L / 2;
    // Vehicle 0 on straight B, 8 m before the crossing; vehicle 1 on straight A, 25 m before it.
    // On the loop vehicle 1 is far behind vehicle 0 (half a loop minus 17 m).
    const TrafficState<double> s({half - 8.0, L - 25.0 - L}, {6.0, 7.0});
    traad::Leaders<double> l;
    std::vector<FigureEightLeader> kinds;
    road.leaders(s, 0.0, l, &kinds);
    CHECK(kinds[0] == FigureEightLeader::loop);
    CHECK(kinds[1] == FigureEightLeader::projection);
    CHECK(l.index[1] == 0);
    CHECK(l.spacing[1] == doctest::Approx(25.0 - 8.0));  // σ = u_1 − u_0
    CHECK(l.v_lead[1] == 6.0);
    CHECK(l.index[0] == 1);  // vehicle 0 keeps its real leader across the seam
    CHECK(l.spacing[0] == doctest::Approx(s.x[1] + L - s.x[0]));
    CHECK_NOTHROW(road.validate(s, 5.0));
    // The same without the 3-argument overload.
    traad::Leaders<double> l3;
    road.leaders(s, 0.0, l3);
    CHECK(l3.index == l.index);
    CHECK(l3.spacing == l.spacing);
}

TEST_CASE("FigureEight: alongside in projection — stop line; level — the lower index goes first") {
    const FigureEight road;
    const double half = road.length() / 2;
    traad::Leaders<double> l;
    std::vector<FigureEightLeader> kinds;
    // u_0 = 12, u_1 = 15: vehicle 1 is only 3 m behind in projection (< l + g_y = 7): stop line.
    road.leaders(TrafficState<double>({half - 12.0, -15.0}, {5.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::stop_line);
    CHECK(l.index[1] == traad::Leaders<double>::no_leader);
    CHECK(l.spacing[1] == doctest::Approx(15.0 + road.vehicle_length()));  // gap = distance to the crossing
    CHECK(l.v_lead[1] == 0.0);
    // 7 m behind exactly (σ − l = g_y): it follows the projection.
    road.leaders(TrafficState<double>({half - 12.0, -19.0}, {5.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::projection);
    // Level: u_0 = u_1 = 20. Vehicle 0 (lower index) has priority, vehicle 1 waits.
    road.leaders(TrafficState<double>({half - 20.0, -20.0}, {5.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[0] == FigureEightLeader::loop);
    CHECK(kinds[1] == FigureEightLeader::stop_line);
    // Outside the approach distance nobody looks at the other branch.
    road.leaders(TrafficState<double>({half - 40.0, -50.0}, {5.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::loop);
    // A nearer real leader wins over the projection.
    // (vehicle 2: real leader 6 m ahead, projection of vehicle 0 at 9 m; vehicle 1 waits for 0)
    road.leaders(TrafficState<double>({half - 5.0, -8.0, -14.0}, {5.0, 5.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::stop_line);
    CHECK(kinds[2] == FigureEightLeader::loop);
    CHECK(l.index[2] == 1);
    CHECK(l.spacing[2] == doctest::Approx(6.0));
}

TEST_CASE("FigureEight: a vehicle still in the crossing holds the other branch back until its rear is through") {
    const FigureEight road;
    const double half = road.length() / 2;
    traad::Leaders<double> l;
    std::vector<FigureEightLeader> kinds;
    // Vehicle 0 is 3 m into the crossing on straight B (u = −3); vehicle 1 approaches on A 10 m out.
    road.leaders(TrafficState<double>({half + 3.0, -10.0}, {4.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::projection);
    CHECK(l.index[1] == 0);
    CHECK(l.spacing[1] == doctest::Approx(13.0));
    // Once its rear is through (6 m in, l = 5) it is no longer a conflict.
    road.leaders(TrafficState<double>({half + 6.0, -10.0}, {4.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::loop);
    // 1 m before the crossing it waits at the stop line: no conflict yet.
    road.leaders(TrafficState<double>({half + 3.0, -1.0}, {4.0, 5.0}), 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::stop_line);
    CHECK(l.spacing[1] == doctest::Approx(1.0 + road.vehicle_length()));
    // Two vehicles in the crossing at once: a negative gap, which validation reports.
    const TrafficState<double> crash({half + 3.0, 1.0}, {4.0, 5.0});
    road.leaders(crash, 0.0, l, &kinds);
    CHECK(kinds[1] == FigureEightLeader::projection);
    CHECK(l.spacing[1] - road.vehicle_length() == doctest::Approx(-3.0));
    CHECK_THROWS_WITH_AS(road.validate(crash, 5.0), doctest::Contains("crossing"), traad::InvalidArgument);
}

TEST_CASE("FigureEight: the road contract — spacing moves by −dx_i and +dx_leader, whoever leads") {
    const FigureEight road;
    traad::Simulation sim{traad::Idm<>{}, road, traad::ExplicitEuler{0.1}, road.evenly_spaced(14, 0.0)};
    traad::Leaders<double> base, moved;
    std::vector<FigureEightLeader> kinds, kinds_moved;
    int checked[3] = {0, 0, 0};
    for (int k = 0; k < 600; ++k) {
        sim.step();
        const auto& s = sim.state();
        road.leaders(s, 0.0, base, &kinds);
        for (std::size_t i = 0; i < s.size(); ++i) {
            const double d = 1e-7;
            auto p = s;
            p.x[i] += d;
            road.leaders(p, 0.0, moved, &kinds_moved);
            if (moved.index[i] != base.index[i] || kinds_moved[i] != kinds[i]) continue;  // a switch: not a derivative
            CHECK(moved.spacing[i] - base.spacing[i] == doctest::Approx(-d).epsilon(1e-6));
            ++checked[static_cast<int>(kinds[i])];
            if (base.index[i] < 0) continue;
            auto q = s;
            q.x[static_cast<std::size_t>(base.index[i])] += d;
            road.leaders(q, 0.0, moved, &kinds_moved);
            if (moved.index[i] != base.index[i] || kinds_moved[i] != kinds[i]) continue;
            CHECK(moved.spacing[i] - base.spacing[i] == doctest::Approx(d).epsilon(1e-6));
        }
    }
    CHECK(checked[0] > 0);
    CHECK(checked[1] > 0);
    CHECK(checked[2] > 0);
}

TEST_CASE("FigureEight: validation and settings") {
    const FigureEight road;
    CHECK_THROWS_WITH_AS(road.validate(road.evenly_spaced(3, 0.0), 4.0), doctest::Contains("vehicle_length"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(road.validate(TrafficState<double>({10.0, 20.0}, {0.0, 0.0}), 5.0),
                         doctest::Contains("vehicle 1"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(road.validate(TrafficState<double>({road.length() - 2.0, 0.0}, {0.0, 0.0}), 5.0),
                         doctest::Contains("seam"), traad::InvalidArgument);
    CHECK_THROWS_AS(road.validate(TrafficState<double>({1.0}, {-1.0}), 5.0), traad::InvalidArgument);
    // Evenly spaced starts are valid while no two vehicles share the crossing (N <= 41 here).
    for (std::size_t n = 1; n <= 41; ++n) {
        CAPTURE(n);
        CHECK_NOTHROW(road.validate(road.evenly_spaced(n, 3.0), 5.0));
    }
    CHECK_THROWS_AS(road.validate(road.evenly_spaced(42, 3.0), 5.0), traad::InvalidArgument);
    CHECK_THROWS_AS(road.evenly_spaced(0, 1.0), traad::InvalidArgument);

    FigureEightSettings bad;
    bad.radius = 0.0;
    CHECK_THROWS_WITH_AS(FigureEight{bad}, doctest::Contains("radius"), traad::InvalidArgument);
    bad = {};
    bad.crossing_length = -1.0;
    CHECK_THROWS_WITH_AS(FigureEight{bad}, doctest::Contains("crossing_length"), traad::InvalidArgument);
    bad = {};
    bad.yield_gap = 0.0;
    CHECK_THROWS_WITH_AS(FigureEight{bad}, doctest::Contains("yield_gap"), traad::InvalidArgument);
    bad = {};
    bad.approach_distance = 205.0;  // 205 + 5 > L/2 = 208.97
    CHECK_THROWS_WITH_AS(FigureEight{bad}, doctest::Contains("approach_distance"), traad::InvalidArgument);
    bad.approach_distance = 200.0;
    CHECK_NOTHROW(FigureEight{bad});
}

TEST_CASE("FigureEight: FLOW's start — L/N apart from the foot of straight A, vehicle 0 placed last") {
    const FigureEight road;
    const double length = road.length(), foot = road.radius() + 0.5 * road.crossing_length();  // the arm h
    const auto s = road.flow_start(14, 2.0);
    REQUIRE(s.size() == 14);
    for (std::size_t i = 1; i < 14; ++i) CHECK(s.x[i - 1] - s.x[i] == doctest::Approx(length / 14.0));
    for (const double v : s.v) CHECK(v == 2.0);
    // Vehicle 13 (FLOW's first id) stands at the foot of straight A: h before the crossing on A.
    const auto c13 = road.conflict(s.x[13]);
    CHECK(c13.branch == 0);
    CHECK(c13.u == doctest::Approx(foot));
    // Vehicle 0 (FLOW's last id, the controlled vehicle) is 13 spacings on, outside the approach zone.
    const auto c0 = road.conflict(s.x[0]);
    CHECK(c0.u > road.approach_distance());
    CHECK(c0.u == doctest::Approx(foot + length / 14.0));
    CHECK_NOTHROW(road.validate(s, 5.0));
    // Vehicles 12 and 5 are level, 3.9 m before the crossing on the two branches: the lower
    // index goes first, the other waits at the stop line.
    const auto c12 = road.conflict(s.x[12]), c5 = road.conflict(s.x[5]);
    CHECK(c12.branch != c5.branch);
    CHECK(c12.u == doctest::Approx(c5.u));
    traad::Leaders<double> leaders;
    std::vector<FigureEightLeader> kinds;
    road.leaders(s, 0.0, leaders, &kinds);
    CHECK(kinds[12] == FigureEightLeader::stop_line);
    CHECK(kinds[5] == FigureEightLeader::loop);
    CHECK_THROWS_AS(road.flow_start(0, 0.0), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(road.flow_start(3, -1.0), doctest::Contains("speed"), traad::InvalidArgument);
}

TEST_CASE("FigureEight: 14 IDM vehicles, 1500 explicit-Euler steps of 0.1 s — no collision, the crossing binds") {
    const FigureEight road;
    const traad::Idm<> idm{};
    const traad::RingRoad loop{road.length()};  // the same loop without the crossing
    traad::Simulation sim{idm, road, traad::ExplicitEuler{0.1}, road.evenly_spaced(14, 0.0)};
    traad::Leaders<double> l, real;
    std::vector<FigureEightLeader> kinds;
    std::vector<int> previous;
    int braked_for_projection = 0, braked_for_stop_line = 0, leader_changes = 0;
    double mean_speed = 0.0;
    for (int k = 0; k < 1500; ++k) {
        const auto& s = sim.state();
        road.leaders(s, sim.time(), l, &kinds);
        loop.leaders(s, sim.time(), real);
        for (std::size_t i = 0; i < s.size(); ++i) {
            if (kinds[i] == FigureEightLeader::loop) continue;
            // It brakes for the crossing: decelerating, and harder than its real leader alone asks.
            const double a = idm.acceleration(s.v[i], l.v_lead[i], l.spacing[i] - idm.length());
            const double a_real = idm.acceleration(s.v[i], real.v_lead[i], real.spacing[i] - idm.length());
            if (a < 0.0 && a < a_real) {
                if (kinds[i] == FigureEightLeader::projection) ++braked_for_projection;
                if (kinds[i] == FigureEightLeader::stop_line) ++braked_for_stop_line;
            }
        }
        if (!previous.empty())
            for (std::size_t i = 0; i < s.size(); ++i) leader_changes += previous[i] != l.index[i];
        previous = l.index;
        CHECK_NOTHROW(sim.step());  // throws CollisionError on any gap <= 0, the crossing included
        if (k >= 750)
            for (double v : sim.state().v) mean_speed += v / (750.0 * 14.0);
    }
    CHECK(braked_for_projection > 0);
    CHECK(braked_for_stop_line > 0);
    CHECK(leader_changes > 0);
    // FLOW reports about 4 m/s for IDM-only traffic on its figure-eight.
    CHECK(mean_speed > 3.0);
    CHECK(mean_speed < 6.0);
    MESSAGE("mean speed over the last 750 steps: " << mean_speed << " m/s, leader changes: " << leader_changes);
}
