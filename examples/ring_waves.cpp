// Stop-and-go waves on a ring road (Sugiyama et al. 2008; the paper's and FLOW's ring):
// 22 IDM vehicles on a 260 m ring start in equilibrium, one is nudged forward by 1 m, and
// 10 simulated minutes later the uniform flow has broken up into a travelling jam.
//
// Writes out/ring_waves.csv (t [s], id, x [m, wrapped into [0, L)], v [m/s]) every 0.5 s and
// prints the speed spread over time. `--smoke` runs one simulated minute only.
// Plot: python3 examples/plot_ring_waves.py (space-time diagram, out/ring_waves.png).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string_view>

#include <traad/core/state.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

struct Spread {
    double mean, std, min;
};

Spread speed_spread(const traad::TrafficState<double>& s) {
    const double n = static_cast<double>(s.size());
    const double mean = std::accumulate(s.v.begin(), s.v.end(), 0.0) / n;
    double var = 0.0;
    for (double v : s.v) var += (v - mean) * (v - mean);
    return {mean, std::sqrt(var / n), *std::min_element(s.v.begin(), s.v.end())};
}

}  // namespace

int main(int argc, char** argv) {
    const bool smoke = argc > 1 && std::string_view(argv[1]) == "--smoke";
    const double ring_length = 260.0;  // m
    const std::size_t vehicles = 22;
    const double dt = 0.1;                       // s
    const std::size_t steps = smoke ? 600 : 6000;  // 1 or 10 simulated minutes

    const traad::RingRoad ring{ring_length};
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    const double gap = ring_length / static_cast<double>(vehicles) - idm.length();
    auto initial = ring.evenly_spaced(vehicles, idm.equilibrium_speed(gap));
    initial.x[0] += 1.0;  // the perturbation

    traad::Simulation sim{idm, ring, traad::ExplicitEuler{dt}, initial};

    std::filesystem::create_directories("out");
    std::ofstream csv("out/ring_waves.csv");
    csv << "t,id,x,v\n";
    csv.precision(10);

    std::printf("22 IDM vehicles on a 260 m ring, equilibrium speed %.3f m/s, vehicle 0 moved 1 m\n",
                initial.v[0]);
    std::printf("%8s %12s %12s %12s\n", "t [s]", "mean v", "std v", "min v");
    sim.run(steps, [&](const traad::TrafficState<double>& s, double t) {
        const auto k = static_cast<long>(std::lround(t / dt));
        if (k % 5 == 0)
            for (std::size_t i = 0; i < s.size(); ++i) csv << t << ',' << i << ',' << ring.wrap(s.x[i]) << ',' << s.v[i] << '\n';
        if (k % 600 == 0) {
            const auto sp = speed_spread(s);
            std::printf("%8.0f %12.4f %12.4f %12.4f\n", t, sp.mean, sp.std, sp.min);
        }
    });
    const auto sp = speed_spread(sim.state());
    std::printf("speed standard deviation grew from %.2e to %.3f m/s: %s\n", speed_spread(initial).std, sp.std,
                sp.std > 1.0 ? "stop-and-go waves" : "no waves yet");
    std::printf("wrote out/ring_waves.csv (t, id, x wrapped to [0, 260) m, v)\n");
    return 0;
}
