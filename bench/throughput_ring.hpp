#pragma once
// The forward-throughput scenario of bench/sumo_throughput.cpp and bench/forward_throughput.cpp
// (and of bench/sumo_throughput.py, which builds the same ring in SUMO): N vehicles on a ring at
// the Sugiyama density (260 m per 22 vehicles), evenly spaced, nudged by 0.8 sin(1.3 i) m,
// positions rounded to 1e-2 m, all at rest; dt = 0.1 s. Each benchmark iteration is one step of
// the running simulation, in place, buffers reused; "items_per_second" is vehicle-steps per second.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

namespace traad::bench {

inline TrafficState<double> throughput_initial_state(const RingRoad& ring, std::size_t n) {
    TrafficState<double> s(n);
    const double L = ring.length();
    for (std::size_t i = 0; i < n; ++i) {
        const double x = static_cast<double>(n - 1 - i) * L / static_cast<double>(n) + 0.8 * std::sin(1.3 * static_cast<double>(i));
        s.x[i] = std::round(ring.wrap(x) * 100.0) / 100.0;
    }
    // Front-most first: the nudge may move vehicle 0 past the seam; rotate so x is decreasing.
    std::size_t front = 0;
    for (std::size_t i = 1; i < n; ++i)
        if (s.x[i] > s.x[front]) front = i;
    TrafficState<double> r(n);
    for (std::size_t i = 0; i < n; ++i) r.x[i] = s.x[(front + i) % n];
    return r;
}

/// Steps (model, integrator) on the ring of state.range(0) vehicles, one step per iteration.
template <class Model, class Integrator>
void run_ring(benchmark::State& state, const Model& model, const Integrator& integrator, double length = 5.0) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const RingRoad ring{260.0 / 22.0 * static_cast<double>(n)};
    TrafficState<double> s = throughput_initial_state(ring, n);
    ring.validate(s, length);
    Leaders<double> leaders;
    std::size_t k = 0;
    for (auto _ : state) {
        step(model, ring, integrator, s, 0.1 * static_cast<double>(k++), s, leaders);
        benchmark::DoNotOptimize(s.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
    state.counters["steps"] = static_cast<double>(k);
}

}  // namespace traad::bench
