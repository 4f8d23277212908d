// Forward throughput of every model × integrator pair on the rings of bench/sumo_throughput.cpp
// (bench/throughput_ring.hpp: N vehicles at the Sugiyama density, from the same initial state,
// dt = 0.1 s), for N in {22, 1000, 100000}, in one run: the table of docs/benchmarks.md (the
// first three pairs are also those bench/sumo_throughput.py times against SUMO). CVODES is
// timed by bench/cvodes.cpp.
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

#include "throughput_ring.hpp"

namespace {

using traad::bench::run_ring;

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
