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
// The ring, its initial state and the timed loop are bench/throughput_ring.hpp's; the other
// model × integrator pairs are bench/forward_throughput.cpp's.

#include <benchmark/benchmark.h>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/models/sumo_idm.hpp>

#include "throughput_ring.hpp"

namespace {

using traad::bench::run_ring;

void euler(benchmark::State& state) {
    run_ring(state, traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::ExplicitEuler{0.1});
}

void sumo(benchmark::State& state) { run_ring(state, traad::SumoIdm<>{}, traad::SumoEuler{0.1}); }

void krauss(benchmark::State& state) {
    run_ring(state, traad::Krauss<>{traad::KraussParameters<>::deterministic()}, traad::MapStep{0.1});
}

}  // namespace

BENCHMARK(euler)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(sumo)->Arg(22)->Arg(1000)->Arg(100000);
BENCHMARK(krauss)->Arg(22)->Arg(1000)->Arg(100000);

BENCHMARK_MAIN();
