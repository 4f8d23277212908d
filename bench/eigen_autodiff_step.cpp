// The same IDM explicit-Euler ring step and its StepJacobian, differentiated with Eigen's own
// forward mode (unsupported/Eigen/AutoDiff, AutoDiffScalar) through traad's generic
// `ExplicitEuler::advance` — the peer a user of Eigen would reach for.
//
//   eigen_coloured   AutoDiffScalar<Matrix<double, 4, 1>> seeded with traad's colouring
//                    (the same 4 directions as jacobian::ColouredDual on an even ring)
//   eigen_dense      AutoDiffScalar<VectorXd> with all 2N directions at once (heap-sized
//                    derivative vectors, what one gets without a colouring); N <= 512
//   traad_coloured   jacobian::ColouredDual, for the ratio in the same run (called directly, as
//                    the adapter is: no traad::step and its collision check around it)
//
// N is even here, so the ring needs 2 colours.

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include <traad/traad.hpp>

#include "ring_inputs.hpp"

#include "eigen_autodiff_adapter.hpp"

namespace {

// One step of the whole state in AutoDiffScalar<VectorXd>, seeded by `seed(j, derivative of
// x_j, derivative of v_j)`, then the blocks read back by `read(i, x'_i, v'_i)`.
template <class AD, class Seed, class Read>
void eigen_step(const traad::bench::RingInputs& in, const traad::TrafficState<double>& s, traad::TrafficState<AD>& a,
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
    const traad::bench::RingInputs in(n);
    traad::bench::EigenColouredJacobian<> eigen;
    traad::StepJacobian<double> J;
    std::size_t k = 0;
    for (auto _ : state) {
        eigen(in.idm, in.ring, in.euler, in.state(k++), J);
        benchmark::DoNotOptimize(J.vv.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
}

void eigen_dense(benchmark::State& state) {
    using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
    const auto n = static_cast<std::size_t>(state.range(0));
    const traad::bench::RingInputs in(n);
    const auto width = static_cast<Eigen::Index>(2 * n);
    traad::TrafficState<AD> a, b;
    traad::Leaders<AD> ws;
    traad::StepJacobian<double> J;
    J.resize(n);
    const auto pos = J.position_rows();
    std::size_t k = 0;
    for (auto _ : state) {
        eigen_step<AD>(
            in, in.state(k++), a, b, ws,
            [&](std::size_t j, auto& dx, auto& dv) {
                dx = Eigen::VectorXd::Unit(width, 2 * static_cast<Eigen::Index>(j));
                dv = Eigen::VectorXd::Unit(width, 2 * static_cast<Eigen::Index>(j) + 1);
            },
            [&](std::size_t i, const AD& x, const AD& v) {
                const auto c = 2 * static_cast<Eigen::Index>(i);
                const auto l = 2 * static_cast<Eigen::Index>(i == 0 ? n - 1 : i - 1);
                pos.xx[i] = x.derivatives()[c];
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
    const traad::bench::RingInputs in(n);
    traad::jacobian::ColouredDual policy;
    traad::StepJacobian<double> J;
    traad::TrafficState<double> out;
    std::size_t k = 0;
    for (auto _ : state) {
        policy(in.idm, in.ring, in.euler, in.state(k++), 0.0, out, J);  // as the Eigen adapter: no collision check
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
