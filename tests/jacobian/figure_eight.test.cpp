// The Jacobian policies on the figure-eight, where virtual leaders (projections and the stop
// line) make the leader graph change from step to step: Analytic = Dual = ColouredDual =
// DenseDual to 1e-12 and FiniteDifference to 1e-6 (relative to the largest entry), along a
// 14-vehicle IDM run, with one object per policy reused across all states (so cached
// colourings and buffers must follow the changing leaders).

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/sim/simulation.hpp>
#include <traad/sim/step.hpp>

#include "support/scenarios.hpp"

namespace {

using traad::FigureEight;
using traad::FigureEightLeader;
using traad::StepJacobian;
using traad::TrafficState;

// True when moving any one position by ±h (the finite-difference step for it) changes no
// vehicle's leader or kind of leader: the step is then differentiable there.
bool leaders_stable(const FigureEight& road, const TrafficState<double>& s) {
    traad::Leaders<double> base, moved;
    std::vector<FigureEightLeader> kinds, moved_kinds;
    road.leaders(s, 0.0, base, &kinds);
    for (std::size_t j = 0; j < s.size(); ++j) {
        for (double sign : {-1.0, 1.0}) {
            auto p = s;
            p.x[j] += sign * 1e-6 * std::max(1.0, std::abs(s.x[j]));
            road.leaders(p, 0.0, moved, &moved_kinds);
            if (moved.index != base.index || moved_kinds != kinds) return false;
        }
    }
    return true;
}

struct Policies {
    traad::jacobian::Analytic analytic;
    traad::jacobian::Dual dual;
    traad::jacobian::ColouredDual coloured;
    traad::jacobian::DenseDual dense;
    traad::jacobian::FiniteDifference fd;
    StepJacobian<double> J;
    TrafficState<double> next;
    Eigen::MatrixXd reference, other;
};

// Checks every policy against Analytic at state s; returns the number of checks made.
void check_at(Policies& p, const traad::Idm<>& idm, const FigureEight& road, const traad::ExplicitEuler& euler,
              const TrafficState<double>& s) {
    TrafficState<double> forward;
    traad::Leaders<double> ws;
    traad::step(idm, road, euler, s, 0.0, forward, ws);
    traad::step(idm, road, euler, s, 0.0, p.next, p.J, p.analytic);
    CHECK(p.next.x == forward.x);
    CHECK(p.next.v == forward.v);
    CHECK(p.J.leader == ws.index);  // the Jacobian carries this step's (virtual) leaders
    p.J.to_dense(p.reference);
    const double scale = traad::test::scale_of(p.reference);
    auto compare = [&](auto& policy, double tol) {
        traad::step(idm, road, euler, s, 0.0, p.next, p.J, policy);
        p.J.to_dense(p.other);
        CHECK((p.reference - p.other).cwiseAbs().maxCoeff() <= tol * scale);
        CHECK(p.next.x == forward.x);
        CHECK(p.next.v == forward.v);
    };
    compare(p.dual, 1e-12);
    compare(p.coloured, 1e-12);
    compare(p.dense, 1e-12);
    compare(p.fd, 1e-6);
}

void run_and_check(std::size_t n, bool floor) {
    const FigureEight road;
    auto params = traad::IdmParameters<>::flow_highway();
    params.floor_interaction = floor;
    const traad::Idm<> idm{params};
    const traad::ExplicitEuler euler{0.1};
    // Evenly spaced, then nudged: an exactly symmetric start keeps pairs of vehicles level in
    // projection for ever, and every state would sit on a tie.
    auto s0 = road.evenly_spaced(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) s0.x[i] += 0.4 * std::sin(1.7 * static_cast<double>(i));
    traad::Simulation sim{idm, road, euler, s0};
    Policies p;
    traad::Leaders<double> l;
    std::vector<FigureEightLeader> kinds;
    std::vector<int> previous;
    int projections = 0, stop_lines = 0, checked = 0, graph_changes = 0;
    for (int k = 0; k < 1500; ++k) {
        sim.step();
        if (k % 2 != 0) continue;
        auto s = sim.state();
        traad::test::keep_away_from_clip(s, road, idm, euler.dt());
        road.leaders(s, 0.0, l, &kinds);
        const bool virtual_active = std::any_of(kinds.begin(), kinds.end(),
                                                [](FigureEightLeader x) { return x != FigureEightLeader::loop; });
        if (!virtual_active || !leaders_stable(road, s)) continue;
        projections += static_cast<int>(std::count(kinds.begin(), kinds.end(), FigureEightLeader::projection));
        stop_lines += static_cast<int>(std::count(kinds.begin(), kinds.end(), FigureEightLeader::stop_line));
        if (!previous.empty() && previous != l.index) ++graph_changes;
        previous = l.index;
        CAPTURE(k);
        check_at(p, idm, road, euler, s);
        ++checked;
    }
    MESSAGE("N = " << n << ": " << checked << " states checked, " << projections << " projections, " << stop_lines
                   << " stop lines, " << graph_changes << " leader-graph changes between them");
    CHECK(checked >= 50);
    CHECK(projections > 0);
    CHECK(stop_lines > 0);
    CHECK(graph_changes >= 10);
}

}  // namespace

TEST_CASE("Jacobian policies agree on the figure-eight with virtual leaders active (14 vehicles)") {
    run_and_check(14, false);
}

TEST_CASE("Jacobian policies agree on a denser figure-eight, FLOW's floored IDM (22 vehicles)") {
    run_and_check(22, true);
}

TEST_CASE("A stop-line row has no leader block; a projection row has one on the other branch") {
    const FigureEight road;
    const double half = road.length() / 2;
    const traad::Idm<> idm{};
    // Vehicle 0 (branch B) 8 m out has priority. Vehicle 2 (branch A) 10 m out is alongside it in
    // projection and waits at the stop line. Vehicle 1 (branch B) 25 m out follows the projection
    // of vehicle 2 (σ = 15 m), nearer than its real leader, vehicle 0, 17 m ahead.
    const TrafficState<double> s({half - 8.0, half - 25.0, -10.0}, {6.0, 5.0, 7.0});
    std::vector<FigureEightLeader> kinds;
    traad::Leaders<double> l;
    road.leaders(s, 0.0, l, &kinds);
    REQUIRE(kinds[0] == FigureEightLeader::loop);
    REQUIRE(kinds[1] == FigureEightLeader::projection);
    REQUIRE(kinds[2] == FigureEightLeader::stop_line);
    REQUIRE(l.index[1] == 2);
    CHECK(l.spacing[1] == doctest::Approx(15.0));
    StepJacobian<double> J;
    TrafficState<double> next;
    traad::step(idm, road, traad::ExplicitEuler{0.1}, s, 0.0, next, J, traad::jacobian::Analytic{});
    const Eigen::MatrixXd D = J.to_dense();
    // Row 3 (v'_1): its own columns and vehicle 2's (the virtual leader), not vehicle 0's.
    CHECK(D(3, 4) != 0.0);
    CHECK(D(3, 5) != 0.0);
    CHECK(D(3, 0) == 0.0);
    CHECK(D(3, 1) == 0.0);
    CHECK(D(3, 4) == doctest::Approx(-D(3, 2)));  // ∂spacing/∂x_L = −∂spacing/∂x_i
    // Row 5 (v'_2): only its own columns 4, 5.
    CHECK(D(5, 4) != 0.0);
    for (int c = 0; c < 4; ++c) CHECK(D(5, c) == 0.0);
}
