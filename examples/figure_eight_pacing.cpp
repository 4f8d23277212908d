// How fast can one controlled vehicle make FLOW's figure-eight go? Hand-written controllers on
// the same environment and held-out episodes as traad-evaluate (FigureEightEnv<FigureEight>,
// 13 noisy IDM humans + 1 controlled, 1500 steps of 0.1 s, action in [−3, 3] m/s², seeds from
// 10^9), against FLOW's pass bar of 0.95 × 7.3 = 6.9 m/s fleet mean over the episode:
//
//   pace U                 the FollowerStopper (traad/env/follower_stopper.hpp) at desired speed U
//                          for the whole episode
//   gather T, then U       the controlled vehicle stands for the first T s (the humans queue
//                          behind it and at the crossing), then the FollowerStopper at U
//
// and, without any controlled vehicle, the crossing's own ceiling: 14 noise-free IDM vehicles
// started in the ideal zipper order (the two halves of the loop offset by half a spacing, so
// that the vehicles of the two branches alternate through the crossing at 14.9 m) at a common
// speed v₀, the fleet mean speed in windows of the 150 s.
//
// Both tables run from FLOW's start and from the half-spacing start (FigureEightStart). Each row
// prints the fleet mean speed over the episode and over its last 50 s (m/s) and the
// number of episodes that ended in a collision. docs/reproduction.md quotes its output.
// `--smoke` runs 2 episodes of 300 steps and a short zipper run.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string_view>
#include <vector>

#include <traad/env/episode_metrics.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/follower_stopper.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/sim/simulation.hpp>

namespace {

using Env = traad::FigureEightEnv<traad::FigureEight>;

struct Row {
    double mean_speed = 0.0;  // m/s, the episode, mean over episodes
    double last_50s = 0.0;    // m/s, the episode's last 50 s (or all of it when shorter)
    int collisions = 0;
};

// `episodes` held-out episodes in which the controlled vehicle stands (a = −3 m/s²) for
// `gather_s` seconds and then follows the FollowerStopper at `pace` m/s.
Row run(Env& env, int episodes, double gather_s, double pace) {
    Row row;
    std::vector<double> fleet;  // fleet mean speed of each step
    for (int e = 0; e < episodes; ++e) {
        const traad::FollowerStopper<Env> stopper{env, pace};
        fleet.clear();
        const auto m = traad::run_episode(
            env, 1'000'000'000ULL + static_cast<std::uint64_t>(e),
            [&](const traad::StepResult& r) {
                return env.time() < gather_s ? env.action_bounds().low : stopper(r);
            },
            [&](const traad::StepResult& r) {
                double sum = 0.0;
                for (double v : r.info.state.v) sum += v;
                fleet.push_back(sum / static_cast<double>(r.info.state.size()));
            });
        const std::size_t tail = std::min<std::size_t>(500, fleet.size());
        double last = 0.0;
        for (std::size_t k = fleet.size() - tail; k < fleet.size(); ++k) last += fleet[k] / static_cast<double>(tail);
        row.mean_speed += m.mean_speed / episodes;
        row.last_50s += last / episodes;
        row.collisions += m.collision ? 1 : 0;
    }
    return row;
}

void print(const char* label, double a, double b, const Row& r) {
    char name[64];
    std::snprintf(name, sizeof name, label, a, b);
    std::printf("%-28s %10.2f %10.2f %10d\n", name, r.mean_speed, r.last_50s, r.collisions);
}

// The zipper start: vehicles 0–6 evenly spaced by d = ℓ/14 as FigureEight::evenly_spaced puts
// them, vehicles 7–13 moved d/2 forward, all at v0; noise-free IDM (the humans' parameters).
void zipper(const traad::IdmParameters<double>& idm, double v0, std::size_t steps) {
    const traad::FigureEight road;
    const double spacing = road.length() / 14.0;
    auto start = road.evenly_spaced(14, v0);
    for (std::size_t i = 7; i < 14; ++i) start.x[i] = road.wrap(start.x[i] + 0.5 * spacing);
    traad::Simulation sim{traad::Idm<>{idm}, road, traad::ExplicitEuler{0.1}, start};
    std::printf("zipper start at %.1f m/s:", v0);
    double window = 0.0;
    for (std::size_t k = 1; k <= steps; ++k) {
        sim.step();
        for (double v : sim.state().v) window += v / (14.0 * 250.0);
        if (k % 250 == 0) {
            std::printf("  %3.0f-%3.0f s %.2f", 0.1 * static_cast<double>(k - 250), 0.1 * static_cast<double>(k),
                        window);
            window = 0.0;
        }
    }
    std::printf("\n");
}

// The rows of one start: IDM only, then each pace U, then each gather T followed by each U.
void pacing_table(const traad::FigureEightScenario<traad::FigureEight>& scenario, int episodes,
                  const std::vector<double>& paces, const std::vector<double>& gathers,
                  const std::vector<double>& gather_paces) {
    traad::FigureEightScenario<traad::FigureEight> idm_only = scenario;
    idm_only.env.gating = {true, std::numeric_limits<double>::infinity()};  // the expert always drives
    Env baseline{idm_only}, env{scenario};
    print("IDM only", 0, 0, run(baseline, episodes, 0.0, 0.0));
    for (double u : paces) print("pace U = %.0f m/s", u, 0, run(env, episodes, 0.0, u));
    for (double t : gathers)
        for (double u : gather_paces) print("gather %.0f s, then U = %.1f", t, u, run(env, episodes, t, u));
}

}  // namespace

int main(int argc, char** argv) {
    const bool smoke = argc > 1 && std::string_view(argv[1]) == "--smoke";
    const int episodes = smoke ? 2 : 10;
    traad::FigureEightScenario<traad::FigureEight> scenario;
    if (smoke) scenario.env.horizon = 300;
    std::printf("FLOW's figure-eight, %d held-out episodes of %zu steps; fleet mean speed (m/s)\n", episodes,
                scenario.env.horizon);
    std::printf("%-28s %10s %10s %10s\n", "controlled vehicle", "episode", "last 50 s", "collisions");
    const std::vector<double> paces = smoke ? std::vector<double>{7.0} : std::vector<double>{4, 5, 6, 7, 8, 9};
    // FLOW's start (FigureEightStart::flow, the default): the controlled vehicle 63.6 m before the
    // crossing, where standing does not hold up the other branch.
    std::printf("FLOW's start:\n");
    pacing_table(scenario, episodes, paces, smoke ? std::vector<double>{10} : std::vector<double>{10, 14, 16, 18, 20, 30},
                 {6.5, 7.0, 7.5});
    // Half a spacing off the crossing (FigureEightStart::half_spacing): the controlled vehicle
    // 14.9 m before it, inside its approach zone.
    std::printf("The half-spacing start:\n");
    scenario.start = traad::FigureEightStart::half_spacing;
    pacing_table(scenario, episodes, paces, smoke ? std::vector<double>{10} : std::vector<double>{10, 15, 20, 30, 60, 90},
                 {6.0, 7.0, 7.5});

    const std::size_t steps = smoke ? 250 : 1500;
    for (double v0 : {7.0, 7.5}) zipper(scenario.env.idm, v0, steps);
    return 0;
}
