// A steady-state environment step reuses its buffers: no heap allocation once the first steps
// have sized them; nor does a warm ClosedLoop's run and backward pass, in both memory modes.
// Counts calls of the global operator new (replaced for this test executable: support/counting_new.hpp).

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/lane_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/road/figure_eight.hpp>

#include "counting_new.hpp"

namespace {

// Allocations during `steps` steps of a running environment after `warm` steps that size the buffers.
template <class Env>
std::size_t allocations_per_episode_part(Env& env, std::size_t warm, std::size_t steps) {
    for (std::size_t k = 0; k < warm; ++k) env.step(0.1 * std::sin(static_cast<double>(k)));
    const std::size_t before = traad_test_allocations();
    for (std::size_t k = 0; k < steps; ++k) env.step(0.1 * std::sin(static_cast<double>(k)));
    return traad_test_allocations() - before;
}

}  // namespace

// The expert brakes for the small test actions when needed (gating), so no episode collides.
TEST_CASE("Steady-state steps do not allocate (ring, lane, figure-eight loop and crossing; combined reward)") {
    traad::RingScenario ring;
    ring.env.warmup_steps = 50;
    ring.env.gating = {true, 0.0};
    traad::RingEnv<traad::CombinedReward<>> r{ring};
    r.reset(1);
    CHECK(allocations_per_episode_part(r, 3, 200) == 0);

    traad::LaneScenario lane_scenario;
    lane_scenario.env.gating = {true, 0.0};
    traad::LaneEnv<> lane{lane_scenario};
    lane.reset(2);
    CHECK(allocations_per_episode_part(lane, 3, 200) == 0);

    traad::FigureEightScenario<traad::RingRoad> loop{traad::RingRoad{417.0}};
    loop.env.gating = {true, 0.0};
    traad::FigureEightEnv<traad::RingRoad> eight{loop};
    eight.reset(3);
    CHECK(allocations_per_episode_part(eight, 3, 200) == 0);

    traad::FigureEightScenario<traad::FigureEight> crossing{traad::FigureEight{}};
    crossing.env.gating = {true, 0.0};
    traad::FigureEightEnv<traad::FigureEight> real{crossing};
    real.reset(5);
    CHECK(allocations_per_episode_part(real, 3, 200) == 0);
}

namespace {

// Allocations of a second run and gradient of `steps` steps after a first one sized the buffers.
template <class Env>
std::size_t closed_loop_allocations(Env& env, traad::ClosedLoopMemory memory, std::size_t steps) {
    const traad::LinearPolicy policy{Eigen::VectorXd::Constant(static_cast<Eigen::Index>(env.observation_size() + 1), 0.05)};
    traad::ClosedLoop<Env> loop{env, memory};
    Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    loop.run(policy, steps, 0.99);
    loop.gradient(policy, g);
    const std::size_t before = traad_test_allocations();
    loop.run(policy, steps, 0.99);
    loop.gradient(policy, g);
    return traad_test_allocations() - before;
}

}  // namespace

TEST_CASE("A warm ClosedLoop's run and gradient do not allocate (ring, figure-eight; both memory modes)") {
    traad::RingScenario ring;
    ring.env.warmup_steps = 50;
    ring.env.gating = {true, 0.0};
    traad::RingEnv<> r{ring};
    r.reset(1);
    CHECK(closed_loop_allocations(r, traad::ClosedLoopMemory::store_states, 100) == 0);
    CHECK(closed_loop_allocations(r, traad::ClosedLoopMemory::checkpoints, 100) == 0);

    traad::FigureEightScenario<traad::FigureEight> crossing{traad::FigureEight{}};
    crossing.env.gating = {true, 0.0};
    traad::FigureEightEnv<traad::FigureEight> eight{crossing};
    eight.reset(5);
    CHECK(closed_loop_allocations(eight, traad::ClosedLoopMemory::store_states, 100) == 0);
    CHECK(closed_loop_allocations(eight, traad::ClosedLoopMemory::checkpoints, 100) == 0);
}

TEST_CASE("The counter sees allocations (the test above could fail)") {
    const std::size_t before = traad_test_allocations();
    traad::RingEnv<> env;
    env.reset(4);
    CHECK(traad_test_allocations() > before);
}
