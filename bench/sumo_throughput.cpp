// Forward throughput of traad on the ring scenarios that bench/sumo_throughput.py also runs in
// SUMO: N vehicles at the Sugiyama density (260 m per 22 vehicles), from the same initial state
// (evenly spaced, nudged, from rest), dt = 0.1 s; FLOW's IDM (SUMO's carFollowModel="IDM") and
// SUMO's Krauss with σ = 0 (carFollowModel="Krauss" sigma="0", the same passenger-car values).
//
//   euler  the paper's explicit Euler with traad's IDM (Idm + ExplicitEuler)
//   sumo   SUMO 1.15's IDM and update, operation for operation (SumoIdm + SumoEuler, K = 1)
//   krauss SUMO 1.15's Krauss with σ = 0 and its passenger-car values (Krauss + MapStep), the
//          model tests/sumo/ checks against SUMO's trace
//
// Each iteration is one step of the running simulation, in place, buffers reused. The counter
// "items_per_second" is vehicle-steps per second on one core.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/models/sumo_idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

namespace {

// The initial state of bench/sumo_throughput.py (and of tests/sumo/sumo_ring.py): evenly
// spaced, nudged by 0.8 sin(1.3 i) m, positions rounded to 1e-2 m, all at rest.
traad::TrafficState<double> initial_state(const traad::RingRoad& ring, std::size_t n) {
    traad::TrafficState<double> s(n);
    const double L = ring.length();
    for (std::size_t i = 0; i < n; ++i) {
        const double x = static_cast<double>(n - 1 - i) * L / static_cast<double>(n) + 0.8 * std::sin(1.3 * static_cast<double>(i));
        s.x[i] = std::round(ring.wrap(x) * 100.0) / 100.0;
    }
    // Front-most first: the nudge may move vehicle 0 past the seam; rotate so x is decreasing.
    std::size_t front = 0;
    for (std::size_t i = 1; i < n; ++i)
        if (s.x[i] > s.x[front]) front = i;
    traad::TrafficState<double> r(n);
    for (std::size_t i = 0; i < n; ++i) r.x[i] = s.x[(front + i) % n];
    return r;
}

template <class Model, class Integrator>
void run(benchmark::State& state, const Model& model, const Integrator& integrator) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const traad::RingRoad ring{260.0 / 22.0 * static_cast<double>(n)};
    traad::TrafficState<double> s = initial_state(ring, n);
    ring.validate(s, 5.0);
    traad::Leaders<double> leaders;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(model, ring, integrator, s, 0.1 * static_cast<double>(k++), s, leaders);
        benchmark::DoNotOptimize(s.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
    state.counters["steps"] = static_cast<double>(k);
}

void euler(benchmark::State& state) {
    run(state, traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::ExplicitEuler{0.1});
}

void sumo(benchmark::State& state) { run(state, traad::SumoIdm<>{}, traad::SumoEuler{0.1}); }

void krauss(benchmark::State& state) {
    run(state, traad::Krauss<>{traad::KraussParameters<>::deterministic()}, traad::MapStep{0.1});
}

}  // namespace

BENCHMARK(euler)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(sumo)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(krauss)->Arg(22)->Arg(1000)->Arg(100000);

BENCHMARK_MAIN();
