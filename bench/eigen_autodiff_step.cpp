// The same IDM explicit-Euler ring step and its StepJacobian, differentiated with Eigen's own
// forward mode (unsupported/Eigen/AutoDiff, AutoDiffScalar) through traad's generic
// `ExplicitEuler::advance` — the peer a user of Eigen would reach for.
//
//   eigen_coloured   AutoDiffScalar<Matrix<double, 4, 1>> seeded with traad's colouring
//                    (the same 4 directions as jacobian::ColouredDual on an even ring)
//   eigen_dense      AutoDiffScalar<VectorXd> with all 2N directions at once (heap-sized
//                    derivative vectors, what one gets without a colouring); N <= 512
//   traad_coloured   jacobian::ColouredDual, for the ratio in the same run
//
// N is even here, so the ring needs 2 colours.

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include <traad/traad.hpp>

#include "eigen_autodiff_adapter.hpp"

namespace {

constexpr std::size_t kStates = 8;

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

// One step of the whole state in AutoDiffScalar<VectorXd>, seeded by `seed(j, derivative of
// x_j, derivative of v_j)`, then the blocks read back by `read(i, x'_i, v'_i)`.
template <class AD, class Seed, class Read>
void eigen_step(const Inputs& in, const traad::TrafficState<double>& s, traad::TrafficState<AD>& a,
                traad::TrafficState<AD>& b, traad::Leaders<AD>& ws, Seed&& seed, Read&& read) {
    const std::size_t n = s.size();
    a.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
        a.x[j].value() = s.x[j];
        a.v[j].value() = s.v[j];
        seed(j, a.x[j].derivatives(), a.v[j].derivatives());
    }
    in.euler.advance(in.idm, in.ring, a, 0.0, b, ws);
    for (std::size_t i = 0; i < n; ++i) read(i, b.x[i], b.v[i]);
}

void eigen_coloured(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    traad::bench::EigenColouredJacobian<> eigen;
    traad::StepJacobian<double> J;
    std::size_t k = 0;
    for (auto _ : state) {
        eigen(in.idm, in.ring, in.euler, in.states[k++ % kStates], J);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
}

void eigen_dense(benchmark::State& state) {
    using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    const auto width = static_cast<Eigen::Index>(2 * n);
    traad::TrafficState<AD> a, b;
    traad::Leaders<AD> ws;
    traad::StepJacobian<double> J;
    J.resize(n);
    std::size_t k = 0;
    for (auto _ : state) {
        eigen_step<AD>(
            in, in.states[k++ % kStates], a, b, ws,
            [&](std::size_t j, auto& dx, auto& dv) {
                dx = Eigen::VectorXd::Unit(width, 2 * static_cast<Eigen::Index>(j));
                dv = Eigen::VectorXd::Unit(width, 2 * static_cast<Eigen::Index>(j) + 1);
            },
            [&](std::size_t i, const AD& x, const AD& v) {
                const auto c = 2 * static_cast<Eigen::Index>(i);
                const auto l = 2 * static_cast<Eigen::Index>(i == 0 ? n - 1 : i - 1);
                J.xx[i] = x.derivatives()[c];
                J.vv[i] = v.derivatives()[c + 1];
                J.lvx[i] = v.derivatives()[l];
                J.lvv[i] = v.derivatives()[l + 1];
            });
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
}

void traad_coloured(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Inputs in(n);
    traad::jacobian::ColouredDual policy;
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    std::size_t k = 0;
    for (auto _ : state) {
        traad::step(in.idm, in.ring, in.euler, in.states[k++ % kStates], 0.0, out, J, policy);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
}

}  // namespace

BENCHMARK(traad_coloured)->Arg(8)->Arg(64)->Arg(512)->Arg(4096);
BENCHMARK(eigen_coloured)->Arg(8)->Arg(64)->Arg(512)->Arg(4096);
BENCHMARK(eigen_dense)->Arg(8)->Arg(64)->Arg(512);

BENCHMARK_MAIN();
