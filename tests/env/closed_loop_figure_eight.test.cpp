// ClosedLoop (env/closed_loop.hpp) on the figure-eight, through the crossing's changing leader
// graph (virtual leaders, the stop line): each O(N) backward step against dense forward-mode duals
// of transition_from, the return's gradient against forward-mode duals through the same closed
// loop and central differences of J, the two memory modes bit for bit, and the observation's VJP.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/road/figure_eight.hpp>

#include "closed_loop_checks.hpp"

using namespace closed_loop_checks;

namespace {

using Eight = traad::FigureEightEnv<traad::FigureEight>;

// FLOW's figure-eight with the gate (no collision: the expert brakes when it must), after 150
// steps of moving traffic, when leaders change at the crossing.
Eight moving_eight() {
    traad::FigureEightScenario<traad::FigureEight> eight;  // a named scenario: FigureEight's constructor is explicit
    eight.env.gating = {true, 0.0};
    Eight env{eight};
    env.reset(5);
    for (int k = 0; k < 150; ++k) env.step(1.0);
    return env;
}

traad::LinearPolicy eight_policy() {
    Eigen::VectorXd theta = Eigen::VectorXd::Zero(29);
    for (Eigen::Index j = 0; j < 28; ++j) theta[j] = 0.2 * std::sin(1.7 * static_cast<double>(j));
    theta[28] = 0.5;
    return traad::LinearPolicy{theta};
}

}  // namespace

TEST_CASE("ClosedLoop on the figure-eight: through the crossing's changing leader graph") {
    const Eight env = moving_eight();
    DualRun dual;
    check_three_ways(env, eight_policy(), 150, 1.0, {0, 7, 20, 28}, dual);
    CHECK(dual.leader_changes > 0);
}

TEST_CASE("TransitionAdjoint on the figure-eight = dense duals, through leader changes") {
    const std::vector<double> offsets{0.0, 2.0, -1.0, 4.0};  // 4 m/s² is clipped to 3
    const StepCounts counts = check_backward_steps(moving_eight(), eight_policy(), 100, offsets);
    CHECK(counts.steps == 100);
    CHECK(counts.leader_changes > 0);
    CHECK(counts.clipped > 0);
    for (std::size_t term = 0; term < 4; ++term) CHECK(counts.nonzero[term] > 0);
}

TEST_CASE("The figure-eight: checkpoints bit for bit, the observation's VJP against duals") {
    const Eight start = moving_eight();
    const auto policy = eight_policy();
    const Eigen::VectorXd stored = closed_loop_gradient(start, policy, 90, 1.0);
    const Eigen::VectorXd recomputed = closed_loop_gradient(start, policy, 90, 1.0, traad::ClosedLoopMemory::checkpoints);
    CHECK((stored.array() == recomputed.array()).all());
    CHECK(stored.cwiseAbs().maxCoeff() > 0.0);
    check_observation_adjoint(start, 6);
}
