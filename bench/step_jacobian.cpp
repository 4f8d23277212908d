// One IDM explicit-Euler step on a ring, with and without its Jacobian, for N vehicles.
//
//   forward        the step alone (traad::step)
//   analytic       step + structured StepJacobian, hand-derived (jacobian::Analytic)
//   dual           step + StepJacobian by coloured forward-mode duals (jacobian::Dual)
//   dense_dual     step + StepJacobian by all 2N dual directions (jacobian::DenseDual), O(N²)
//   dense_analytic the paper's way: analytic entries written into a zeroed 2N×2N matrix, O(N²)
//   finite_diff    step + StepJacobian by coloured central differences
//
// Inputs are 8 states of a developed stop-and-go wave, cycled; buffers are reused, so no
// allocation happens inside the timed loop. Counters: "vehicles" per second (items).

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/traad.hpp>

namespace {

constexpr std::size_t kStates = 8;

// Eight states of a perturbed ring of N vehicles at the Sugiyama density (260 m per 22 vehicles).
struct Inputs {
    traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::RingRoad ring;
    traad::ExplicitEuler euler{0.1};
    std::array<traad::TrafficState<double>, kStates> states;

    explicit Inputs(std::size_t n) : ring(260.0 / 22.0 * static_cast<double>(n)) {
        auto s = ring.evenly_spaced(n, 4.0);
        for (std::size_t i = 0; i < n; i += 7) s.x[i] += 0.5;
        traad::Simulation sim{idm, ring, euler, s};
        sim.run(1500);
        for (auto& st : states) {
            sim.run(37);
            st = sim.state();
        }
    }
};

template <class Policy>
void bench_policy(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    Policy policy{};
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.states[k++ % kStates], 0.0, out, J, policy);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::DoNotOptimize(out.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

void forward(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    traad::TrafficState<double> out;
    traad::Leaders<double> ws;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.states[k++ % kStates], 0.0, out, ws);
        benchmark::DoNotOptimize(out.v.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

void dense_analytic(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    traad::jacobian::Analytic policy;
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    Eigen::MatrixXd dense;
    J.resize(n);
    J.to_dense(dense);  // touch the 4N² doubles once, so page faults are not what is timed
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.states[k++ % kStates], 0.0, out, J, policy);
        J.to_dense(dense);
        benchmark::DoNotOptimize(dense.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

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

BENCHMARK_MAIN();
