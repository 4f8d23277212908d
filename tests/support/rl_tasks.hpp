#pragma once
// A small known task for the RL tests: hold a target speed on an open lane. One controlled
// vehicle behind a prescribed leader at 25 m/s starts at 25 m/s; the reward is FLOW's
// desired_velocity with target 15 m/s (1 − |v − 15|/15 for one vehicle), so it must brake by
// 10 m/s and hold. 100 steps of 0.1 s, action in [−3, 3] m/s², no noise (one vehicle, no humans).
//
// A policy that does nothing earns about 100 · (1 − 10/15) ≈ 33 per episode; braking at
// −3 m/s² for 3.3 s and then holding earns about 88.

#include <cstddef>

#include "traad/env/lane_env.hpp"
#include "traad/objectives/rewards.hpp"

namespace traad::test {

using TargetSpeedEnv = LaneEnv<DesiredVelocity>;

inline TargetSpeedEnv make_target_speed_env() {
    LaneScenario sc;
    sc.env.vehicles = 1;
    sc.env.controlled = 0;
    sc.env.horizon = 100;
    sc.env.noise = 0.0;
    sc.leader_speed_min = 25.0;
    sc.leader_speed_max = 25.0;
    return TargetSpeedEnv(sc, DesiredVelocity(15.0));
}

}  // namespace traad::test
