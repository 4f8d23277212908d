// FLOW's "stabilizing the ring" as a traad environment: 21 noisy IDM humans and one controlled
// vehicle on a ring whose length is drawn per episode (220–270 m), 750 warm-up steps, then the
// horizon. Two runs from the same seed (so the same ring and the same warm-up):
//
//   IDM only     the controlled vehicle drives as its IDM expert (gating with threshold +inf)
//   controlled   it follows a FollowerStopper (Stern et al. 2018, traad/env/follower_stopper.hpp):
//                a commanded speed that ramps from 0 to min(v_L, U) to U as the gap opens past
//                three braking-distance thresholds, turned into an acceleration (v_cmd − v)/dt,
//                clipped to [−1, 1] m/s²; U = 3 m/s, a little above the mean speed of the
//                stop-and-go traffic
//
// For each run: the mean speed and the speed standard deviation over all vehicles and steps of
// the horizon (m/s), the fleet's fuel economy over the horizon (total distance / total fuel of the
// Tacoma power-demand model, miles per gallon), FLOW's mean reward and the mean |u_t − u_{t−1}|.
// The controlled run's steps are written to out/ring_env_dataset.csv (traad/io/dataset.hpp).
// It then prints the IDM-only baselines of LaneEnv and FigureEightEnv on FLOW's figure-eight.
// `--smoke` runs 300 steps of horizon instead of FLOW's 3000 (1500 on the figure-eight).

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string_view>

#include <traad/env/episode_metrics.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/follower_stopper.hpp>
#include <traad/env/lane_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/io/dataset.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

void print(const char* name, const traad::EpisodeMetrics& s) {
    std::printf("%-12s %10.3f %10.3f %10.2f %12.4f %12.4f%s\n", name, s.mean_speed, s.speed_std, s.mpg,
                s.episode_return / static_cast<double>(s.steps), s.mean_jerk, s.collision ? "  collision" : "");
}

}  // namespace

int main(int argc, char** argv) {
    const bool smoke = argc > 1 && std::string_view(argv[1]) == "--smoke";
    const std::uint64_t seed = 2024;
    const double desired_speed = 3.0;  // FollowerStopper's U, m/s

    traad::RingScenario scenario;  // FLOW's defaults
    if (smoke) scenario.env.horizon = 300;

    traad::RingScenario idm_only = scenario;
    idm_only.env.gating = {true, std::numeric_limits<double>::infinity()};  // the expert always drives
    traad::RingEnv<> baseline{idm_only};
    const auto a = traad::run_episode(baseline, seed, [](const traad::StepResult&) { return 0.0; });
    const double length = baseline.road().length();

    std::filesystem::create_directories("out");
    std::ofstream csv("out/ring_env_dataset.csv");
    traad::RingEnv<> controlled{scenario};
    traad::DatasetWriter writer{csv, scenario.env.vehicles, controlled.observation_size()};
    // Reads the controlled vehicle's gap and speeds from `controlled`; the env clips its command.
    const traad::FollowerStopper stopper{controlled, desired_speed};
    const auto b = traad::run_episode(controlled, seed, stopper,
                                      [&](const traad::StepResult& r) { writer.write(0, controlled.steps(), r); });

    std::printf("ring of %.0f m (seed %llu), 21 IDM humans (noise 0.2 m/s^2) + 1 controlled vehicle,\n", length,
                static_cast<unsigned long long>(seed));
    std::printf("750 warm-up steps, then %zu steps of 0.1 s; statistics over the horizon\n", scenario.env.horizon);
    std::printf("%-12s %10s %10s %10s %12s %12s\n", "run", "mean v", "std v", "mpg", "mean reward", "mean |du|");
    print("IDM only", a);
    print("controlled", b);
    std::printf("speed std %+.1f %%, fuel economy %+.1f %% with the FollowerStopper (U = %.1f m/s)\n",
                100.0 * (b.speed_std / a.speed_std - 1.0), 100.0 * (b.mpg / a.mpg - 1.0), desired_speed);
    std::printf("wrote out/ring_env_dataset.csv (%zu rows: observation, actions, [x v] of 22 vehicles, reward, "
                "gradients)\n",
                writer.rows());

    // The IDM-only baselines of the other two environments: the numbers a learned controller must beat.
    traad::LaneScenario lane;
    lane.env.gating = {true, std::numeric_limits<double>::infinity()};
    if (smoke) lane.env.horizon = 300;
    traad::LaneEnv<> lane_env{lane};
    traad::FigureEightScenario<traad::FigureEight> eight{traad::FigureEight{}};
    eight.env.gating = {true, std::numeric_limits<double>::infinity()};
    if (smoke) eight.env.horizon = 300;
    traad::FigureEightEnv<traad::FigureEight> eight_env{eight};
    const auto zero = [](const traad::StepResult&) { return 0.0; };
    std::printf("\nIDM-only baselines (the controlled vehicle drives as its IDM expert)\n");
    std::printf("%-12s %10s %10s %10s %12s %12s\n", "env", "mean v", "std v", "mpg", "mean reward", "mean |du|");
    print("ring", a);
    print("lane", traad::run_episode(lane_env, seed, zero));
    print("figure-eight", traad::run_episode(eight_env, seed, zero));
    return 0;
}
