// The paper's runtime figure: total wall time of I iterations of "one IDM step plus its
// Jacobian", I in {1, 10, 100, 1000, 10000}, N in {8, 64, 512, 4096}, per method. Each run
// starts cold — fresh policy, Jacobian and output buffers, as a user's first call would — so
// small I includes first-touch costs and large I tends to the per-step cost.
//
// Combinations whose total would exceed the time budget (the O(N²) methods at large N and I)
// are not run; bench/plot_runtime.py extrapolates them from bench/step_jacobian.cpp's per-step
// times and draws them dashed. Benchmark names: total/<method>/N/I.

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <string>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include <traad/traad.hpp>

#include "ring_inputs.hpp"

#include "eigen_autodiff_adapter.hpp"

namespace {

// One cold run of I iterations of a policy.
template <class Policy>
void run_policy(const traad::bench::RingInputs& in, std::size_t iterations) {
    Policy policy{};
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    for (std::size_t k = 0; k < iterations; ++k) {
        traad::step(in.idm, in.ring, in.euler, in.state(k), 0.0, out, J, policy);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
}

void run_dense_analytic(const traad::bench::RingInputs& in, std::size_t iterations) {
    traad::jacobian::Analytic policy;
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    Eigen::MatrixXd dense;
    for (std::size_t k = 0; k < iterations; ++k) {
        traad::step(in.idm, in.ring, in.euler, in.state(k), 0.0, out, J, policy);
        J.to_dense(dense);
        benchmark::DoNotOptimize(dense.data());
        benchmark::ClobberMemory();
    }
}

void run_eigen_coloured(const traad::bench::RingInputs& in, std::size_t iterations) {
    traad::bench::EigenColouredJacobian<> eigen;
    traad::StepJacobian<double> J;
    for (std::size_t k = 0; k < iterations; ++k) {
        eigen(in.idm, in.ring, in.euler, in.state(k), J);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
}

struct Method {
    const char* name;
    void (*run)(const traad::bench::RingInputs&, std::size_t);
    double max_n2_iterations;  // skip when N² · I exceeds this (quadratic methods), 0: never skip
};

const Method kMethods[] = {
    {"analytic", &run_policy<traad::jacobian::Analytic>, 0.0},
    {"dual", &run_policy<traad::jacobian::Dual>, 0.0},
    {"coloured_dual", &run_policy<traad::jacobian::ColouredDual>, 0.0},
    {"finite_diff", &run_policy<traad::jacobian::FiniteDifference>, 0.0},
    {"eigen_coloured", &run_eigen_coloured, 0.0},
    {"dense_analytic", &run_dense_analytic, 2e8},
    {"dense_dual", &run_policy<traad::jacobian::DenseDual>, 2e8},
};

void register_all() {
    for (const auto& m : kMethods) {
        for (std::size_t n : {8u, 64u, 512u, 4096u}) {
            for (std::size_t iterations : {1u, 10u, 100u, 1000u, 10000u}) {
                const double work = static_cast<double>(n) * static_cast<double>(n) * static_cast<double>(iterations);
                if (m.max_n2_iterations > 0.0 && work > m.max_n2_iterations) continue;
                const std::string name = std::string("total/") + m.name + "/" + std::to_string(n) + "/" +
                                         std::to_string(iterations);
                benchmark::RegisterBenchmark(name.c_str(), [m, n, iterations](benchmark::State& state) {
                    const traad::bench::RingInputs in(n);
                    for (auto _ : state) m.run(in, iterations);
                })->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(iterations >= 1000 || work >= 1e7 ? 1 : 3);
            }
        }
    }
}

}  // namespace

int main(int argc, char** argv) {
    register_all();
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
