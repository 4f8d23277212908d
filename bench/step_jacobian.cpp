// One IDM explicit-Euler step on a ring, with and without its Jacobian, for N vehicles.
//
//   forward        the step alone (traad::step)
//   analytic       step + structured StepJacobian, hand-derived (jacobian::Analytic)
//   dual           step + StepJacobian by coloured forward-mode duals (jacobian::Dual)
//   dense_dual     step + StepJacobian by all 2N dual directions (jacobian::DenseDual), O(N²)
//   dense_analytic the paper's way: analytic entries written into a zeroed 2N×2N matrix, O(N²)
//   finite_diff    step + StepJacobian by coloured central differences
//   analytic_<scheme>  the hand-derived StepJacobian of the other single-stage integrators on the
//                  same states: semi-implicit Euler and ballistic (IDM), the map step (Krauss
//                  with σ = 0, Newell) and SUMO's update (SumoIdm); the A/B of the generic driver
//
// Inputs are 8 states of a developed stop-and-go wave, cycled; buffers are reused, so no
// allocation happens inside the timed loop. Counters: "vehicles" per second (items).

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/traad.hpp>

#include "ring_inputs.hpp"

namespace {

// The step and its StepJacobian by `Policy` for `model` stepped by `integrator` on the IDM
// ring's states (RingInputs: a developed wave of IDM vehicles).
template <class Policy, class Model, class Integrator>
void bench_jacobian(benchmark::State& state, const Model& model, const Integrator& integrator) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const traad::bench::RingInputs in(n);
    Policy policy{};
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(model, in.ring, integrator, in.state(k++), 0.0, out, J, policy);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::DoNotOptimize(out.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

// The IDM explicit-Euler step of the ring (RingInputs' own model and integrator) under `Policy`.
template <class Policy>
void bench_policy(benchmark::State& state) {
    bench_jacobian<Policy>(state, traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::ExplicitEuler{0.1});
}

void forward(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const traad::bench::RingInputs in(n);
    traad::TrafficState<double> out;
    traad::Leaders<double> ws;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.state(k++), 0.0, out, ws);
        benchmark::DoNotOptimize(out.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

void dense_analytic(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const traad::bench::RingInputs in(n);
    traad::jacobian::Analytic policy;
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    Eigen::MatrixXd dense;
    J.resize(n);
    J.to_dense(dense);  // touch the 4N² doubles once, so page faults are not what is timed
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.state(k++), 0.0, out, J, policy);
        J.to_dense(dense);
        benchmark::DoNotOptimize(dense.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

// The Analytic StepJacobian of the other single-stage schemes on the same states.
using traad::jacobian::Analytic;
void analytic_semi_implicit(benchmark::State& s) {
    bench_jacobian<Analytic>(s, traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::SemiImplicitEuler{0.1});
}
void analytic_ballistic(benchmark::State& s) {
    bench_jacobian<Analytic>(s, traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::Ballistic{0.1});
}
void analytic_map_krauss(benchmark::State& s) {
    bench_jacobian<Analytic>(s, traad::Krauss<>{traad::KraussParameters<>::deterministic()}, traad::MapStep{0.1});
}
void analytic_map_newell(benchmark::State& s) { bench_jacobian<Analytic>(s, traad::Newell<>{}, traad::MapStep{0.1}); }
void analytic_sumo(benchmark::State& s) { bench_jacobian<Analytic>(s, traad::SumoIdm<>{}, traad::SumoEuler{0.1}); }

void analytic(benchmark::State& s) { bench_policy<traad::jacobian::Analytic>(s); }
void dual(benchmark::State& s) { bench_policy<traad::jacobian::Dual>(s); }
void coloured_dual(benchmark::State& s) { bench_policy<traad::jacobian::ColouredDual>(s); }
void dense_dual(benchmark::State& s) { bench_policy<traad::jacobian::DenseDual>(s); }
void finite_diff(benchmark::State& s) { bench_policy<traad::jacobian::FiniteDifference>(s); }

void sizes(benchmark::internal::Benchmark* b) {
    for (int n : {8, 64, 512, 4096}) b->Arg(n);
}

}  // namespace

BENCHMARK(forward)->Apply(sizes);
BENCHMARK(analytic)->Apply(sizes);
BENCHMARK(dual)->Apply(sizes);
BENCHMARK(coloured_dual)->Apply(sizes);
BENCHMARK(finite_diff)->Apply(sizes);
BENCHMARK(dense_analytic)->Apply(sizes);
BENCHMARK(dense_dual)->Apply(sizes);
BENCHMARK(analytic_semi_implicit)->Apply(sizes);
BENCHMARK(analytic_ballistic)->Apply(sizes);
BENCHMARK(analytic_map_krauss)->Apply(sizes);
BENCHMARK(analytic_map_newell)->Apply(sizes);
BENCHMARK(analytic_sumo)->Apply(sizes);

BENCHMARK_MAIN();
