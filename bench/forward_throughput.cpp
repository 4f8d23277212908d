// Forward throughput of every model × integrator pair, in one run: N vehicles on a ring at the
// Sugiyama density (260 m per 22 vehicles), from the same initial state (evenly spaced, nudged,
// from rest), dt = 0.1 s, for N in {22, 1000, 100000}; the table of docs/benchmarks.md. The
// first three pairs are also the ones bench/sumo_throughput.py times against SUMO on the same
// rings (it runs this program with a filter). CVODES is timed by bench/cvodes.cpp.
//
//   idm_euler          Idm (FLOW's highway values) + ExplicitEuler (the paper's)
//   sumo_idm           SumoIdm (FLOW's values, SUMO's defaults) + SumoEuler, 1 IDM sub-step
//   krauss             Krauss with σ = 0 (SUMO's passenger car) + MapStep
//   idm_semi_implicit  Idm + SemiImplicitEuler
//   idm_ballistic      Idm + Ballistic
//   idm_rk4            Idm + Rk4
//   sumo_idm_k4        SumoIdm + SumoEuler with 4 IDM sub-steps (stepping 0.025 s)
//   krauss_dawdling    Krauss with SUMO's σ = 0.5 + MapStep (one random draw per vehicle-step)
//   newell             Newell (v_f 30 m/s, τ 1.4 s, s_j 2 m) + MapStep

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/rk4.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/models/newell.hpp>
#include <traad/models/sumo_idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

namespace {

using traad::Leaders;
using traad::RingRoad;
using traad::TrafficState;

// The initial state (also bench/sumo_throughput.py's): evenly spaced, nudged by 0.8 sin(1.3 i) m,
// positions rounded to 1e-2 m, all at rest.
TrafficState<double> initial_state(const RingRoad& ring, std::size_t n) {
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

// Steps (model, integrator) on the ring of state.range(0) vehicles, one step of the running
// simulation per iteration, in place, buffers reused; "items_per_second" is vehicle-steps per second.
// Not inlined into the benchmark functions, so the model's parameters reach the step as run-time
// values, as in a user's program (inlined, GCC folds them and Newell's step ran 30 % slower).
template <class Model, class Integrator>
[[gnu::noinline]] void run_ring(benchmark::State& state, const Model& model, const Integrator& integrator) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const RingRoad ring{260.0 / 22.0 * static_cast<double>(n)};
    TrafficState<double> s = initial_state(ring, n);
    ring.validate(s, 5.0);  // every model here has 5 m vehicles
    Leaders<double> leaders;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(model, ring, integrator, s, 0.1 * static_cast<double>(k++), s, leaders);
        benchmark::DoNotOptimize(s.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
    state.counters["steps"] = static_cast<double>(k);
}

const traad::Idm<> flow_idm{traad::IdmParameters<>::flow_highway()};

void idm_euler(benchmark::State& state) { run_ring(state, flow_idm, traad::ExplicitEuler{0.1}); }
void sumo_idm(benchmark::State& state) { run_ring(state, traad::SumoIdm<>{}, traad::SumoEuler{0.1}); }
void krauss(benchmark::State& state) {
    run_ring(state, traad::Krauss<>{traad::KraussParameters<>::deterministic()}, traad::MapStep{0.1});
}
void idm_semi_implicit(benchmark::State& state) { run_ring(state, flow_idm, traad::SemiImplicitEuler{0.1}); }
void idm_ballistic(benchmark::State& state) { run_ring(state, flow_idm, traad::Ballistic{0.1}); }
void idm_rk4(benchmark::State& state) { run_ring(state, flow_idm, traad::Rk4{0.1}); }

void sumo_idm_k4(benchmark::State& state) {
    auto p = traad::SumoIdmParameters<>::flow();
    p.stepping = 0.025;
    run_ring(state, traad::SumoIdm<>{p}, traad::SumoEuler{0.1});
}

void krauss_dawdling(benchmark::State& state) {
    auto p = traad::KraussParameters<>{};
    p.seed = 7;
    run_ring(state, traad::Krauss<>{p}, traad::MapStep{0.1});
}

void newell(benchmark::State& state) { run_ring(state, traad::Newell<>{}, traad::MapStep{0.1}); }

}  // namespace

BENCHMARK(idm_euler)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(sumo_idm)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(krauss)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(idm_semi_implicit)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(idm_ballistic)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(idm_rk4)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(sumo_idm_k4)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(krauss_dawdling)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(newell)->Arg(22)->Arg(1000)->Arg(100000);

BENCHMARK_MAIN();
