#pragma once
// The benchmarks' scenario: a ring of N IDM vehicles at the Sugiyama density (260 m per 22
// vehicles), perturbed and run for 150 s into a developed stop-and-go wave, then eight states
// 3.7 s apart that the timed loops cycle through.

#include <array>
#include <cstddef>

#include <traad/traad.hpp>

namespace traad::bench {

struct RingInputs {
    static constexpr std::size_t count = 8;

    Idm<> idm{IdmParameters<>::flow_highway()};
    RingRoad ring;
    ExplicitEuler euler{0.1};
    std::array<TrafficState<double>, count> states;

    explicit RingInputs(std::size_t n) : ring(260.0 / 22.0 * static_cast<double>(n)) {
        auto s = ring.evenly_spaced(n, 4.0);
        for (std::size_t i = 0; i < n; i += 7) s.x[i] += 0.5;
        Simulation sim{idm, ring, euler, s};
        sim.run(1500);
        for (auto& st : states) {
            sim.run(37);
            st = sim.state();
        }
    }
    /// The k-th prepared state, cycling.
    const TrafficState<double>& state(std::size_t k) const { return states[k % count]; }
};

}  // namespace traad::bench
