// ClosedLoop (env/closed_loop.hpp) on the lane (LaneEnv: a platoon behind a prescribed leader,
// vehicle 2 controlled, the paper's R_comb with speed, fuel economy and the squared jerk of the
// command): each O(N) backward step against dense forward-mode duals of transition_from, the
// return's gradient against forward-mode duals through the same closed loop and central
// differences of J, the two memory modes bit for bit, and the observation's VJP with the
// external leader's and a free road's leaders.
#include <doctest/doctest.h>

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/lane_env.hpp>

#include "closed_loop_checks.hpp"

using namespace closed_loop_checks;

namespace {

traad::LaneEnv<> lane(bool gate) {
    traad::LaneScenario sc;
    sc.env.gating = {gate, 0.0};
    traad::LaneEnv<> env{sc};
    env.reset(17);
    for (int k = 0; k < 40; ++k) env.step(0.2);
    return env;
}

// a = 3 (v_L − v_c)/30-scaled + 1.2 spacing/100-scaled − 0.5 own-speed/30-scaled + 0.1
const traad::LinearPolicy lane_policy{(Eigen::VectorXd(4) << -0.5, 3.0, 1.2, 0.1).finished()};

}  // namespace

TEST_CASE("ClosedLoop on the lane: reverse mode = forward duals = central differences") {
    DualRun dual;
    check_three_ways(lane(true), lane_policy, 200, 0.99, {0, 1, 2, 3}, dual);
    CHECK(dual.gated < 200);
}

TEST_CASE("TransitionAdjoint on the lane = dense duals: R_comb's speed, fuel and jerk terms, the gate") {
    const std::vector<double> offsets{0.0, -2.5, 1.0, 4.0, -4.0};  // ±4 m/s² are clipped to ±3
    const StepCounts counts = check_backward_steps(lane(true), lane_policy, 80, offsets);
    CHECK(counts.steps == 80);
    CHECK(counts.gated > 0);
    CHECK(counts.clipped > 0);
    for (std::size_t term = 0; term < 4; ++term) CHECK(counts.nonzero[term] > 0);
}

TEST_CASE("The lane: checkpoints bit for bit, the observation's VJP against duals") {
    const auto start = lane(false);
    const Eigen::VectorXd stored = closed_loop_gradient(start, lane_policy, 120, 0.99);
    const Eigen::VectorXd recomputed =
        closed_loop_gradient(start, lane_policy, 120, 0.99, traad::ClosedLoopMemory::checkpoints);
    CHECK((stored.array() == recomputed.array()).all());
    CHECK(stored.cwiseAbs().maxCoeff() > 0.0);
    check_observation_adjoint(start, 7);
    // A free road (OpenLane without a leader): the front vehicle's leader speed is its own.
    traad::Leaders<double> free_leaders;
    traad::OpenLane{}.leaders(start.state(), 0.0, free_leaders);
    traad::LeadersAdjoint g;
    g.reset(start.state().size());
    g.spacing[0] = 2.0;
    g.v_lead[0] = 3.0;
    traad::TrafficState<double> out(start.state().size());
    traad::add_leaders_adjoint(free_leaders, g, out);
    CHECK(out.v[0] == 3.0);  // v_lead_0 = v_0
    CHECK(out.x[0] == 0.0);  // the spacing is +∞, a constant
}
