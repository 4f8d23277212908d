// Reverse mode through a rollout: the gradient of the sum of final speeds with respect to the
// initial state over T = 100 explicit-Euler IDM steps on a ring, N = 512 and 4096.
//
//   forward_rollout    100 plain steps (the cost to compare against)
//   record             Rollout::run: 100 steps storing the states (the default)
//   vjp_chain          its backward pass: per step J_k recomputed from s_k, then J_kᵀ λ
//   gradient           record + backward: what a user pays for ∂Φ/∂s_0
//   gradient_params    the same with the 7 IDM parameters' gradient as well
//   *_stored           the same with RolloutOptions::store_jacobians (J_k kept, not recomputed)
//   dual_gradient      forward mode: 2N/8 passes of the rollout with Dual<double, 8>
//   rollout_memory/N/T/mode  one run of T steps and its gradient, once (mode 0: every state
//                      stored, 1: checkpoints every ⌈√T⌉ steps, recomputed segment by segment);
//                      bench/run.sh runs each in its own process, so max RSS is that run's peak
//
// A first run outside the timed loop touches every buffer, so page faults are not measured.

#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <cstddef>
#include <cstdint>

#include <traad/traad.hpp>

namespace {

constexpr std::size_t kSteps = 100;

struct Setup {
    traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::RingRoad ring;
    traad::ExplicitEuler euler{0.1};
    traad::TrafficState<double> initial;

    explicit Setup(std::size_t n) : ring(260.0 / 22.0 * static_cast<double>(n)) {
        auto s = ring.evenly_spaced(n, 4.0);
        for (std::size_t i = 0; i < n; i += 7) s.x[i] += 0.5;
        traad::Simulation sim{idm, ring, euler, s};
        sim.run(1500);
        initial = sim.state();
    }
    traad::TrafficState<double> final_speed_weights() const {
        traad::TrafficState<double> g(initial.size());
        for (auto& w : g.v) w = 1.0;
        return g;
    }
};

traad::RolloutOptions options(bool parameters, bool store = false) {
    traad::RolloutOptions o;
    o.parameter_gradient = parameters;
    o.check_collisions = false;
    o.store_jacobians = store;
    return o;
}

void items(benchmark::State& state, std::size_t n) {
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n * kSteps));
}

void forward_rollout(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    traad::TrafficState<double> a = s.initial, b;
    traad::Leaders<double> ws;
    for (auto _ : state) {
        a = s.initial;
        for (std::size_t k = 0; k < kSteps; ++k) {
            traad::step(s.idm, s.ring, s.euler, a, 0.1 * static_cast<double>(k), b, ws);
            std::swap(a, b);
        }
        benchmark::DoNotOptimize(a.v.data());
        benchmark::ClobberMemory();
    }
    items(state, s.initial.size());
}

template <bool Store>
void record(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    traad::Rollout rollout{s.idm, s.ring, s.euler, options(false, Store)};
    rollout.run(s.initial, kSteps);
    for (auto _ : state) {
        rollout.run(s.initial, kSteps);
        benchmark::ClobberMemory();
    }
    items(state, s.initial.size());
}

template <bool Store>
void vjp_chain(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    traad::Rollout rollout{s.idm, s.ring, s.euler, options(false, Store)};
    rollout.run(s.initial, kSteps);
    const auto g = s.final_speed_weights();
    for (auto _ : state) {
        auto grad = rollout.gradient_of_final(g);
        benchmark::DoNotOptimize(grad.initial_state.v.data());
    }
    items(state, s.initial.size());
}

template <bool Store>
void gradient(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    traad::Rollout rollout{s.idm, s.ring, s.euler, options(false, Store)};
    rollout.run(s.initial, kSteps);
    const auto g = s.final_speed_weights();
    for (auto _ : state) {
        rollout.run(s.initial, kSteps);
        auto grad = rollout.gradient_of_final(g);
        benchmark::DoNotOptimize(grad.initial_state.v.data());
    }
    items(state, s.initial.size());
}

void gradient_params(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    traad::Rollout rollout{s.idm, s.ring, s.euler, options(true)};
    rollout.run(s.initial, kSteps);
    const auto g = s.final_speed_weights();
    for (auto _ : state) {
        rollout.run(s.initial, kSteps);
        auto grad = rollout.gradient_of_final(g);
        benchmark::DoNotOptimize(grad.parameters.data());
    }
    items(state, s.initial.size());
}

void dual_gradient(benchmark::State& state) {
    constexpr int K = 8;
    using D = traad::Dual<double, K>;
    const Setup s(static_cast<std::size_t>(state.range(0)));
    const std::size_t n = s.initial.size();
    traad::TrafficState<D> a(n), b(n);
    traad::Leaders<D> ws;
    traad::TrafficState<double> grad(n);
    for (auto _ : state) {
        for (std::size_t first = 0; first < 2 * n; first += K) {  // columns of the 2N inputs
            for (std::size_t i = 0; i < n; ++i) {
                a.x[i] = D(s.initial.x[i]);
                a.v[i] = D(s.initial.v[i]);
            }
            for (std::size_t c = first; c < first + K && c < 2 * n; ++c)
                (c % 2 == 0 ? a.x[c / 2] : a.v[c / 2]).d[c - first] = 1.0;
            for (std::size_t k = 0; k < kSteps; ++k) {
                s.euler.advance(s.idm, s.ring, a, 0.1 * static_cast<double>(k), b, ws);
                std::swap(a, b);
            }
            for (std::size_t c = first; c < first + K && c < 2 * n; ++c) {
                double sum = 0.0;
                for (std::size_t i = 0; i < n; ++i) sum += a.v[i].d[c - first];
                (c % 2 == 0 ? grad.x[c / 2] : grad.v[c / 2]) = sum;
            }
        }
        benchmark::DoNotOptimize(grad.v.data());
    }
    items(state, n);
}

void memory(benchmark::State& state) {
    const Setup s(static_cast<std::size_t>(state.range(0)));
    const auto steps = static_cast<std::size_t>(state.range(1));
    traad::RolloutOptions o = options(false);
    if (state.range(2) == 1) o.checkpoint_interval = traad::RolloutOptions::square_root_interval(steps);
    const auto g = s.final_speed_weights();
    std::size_t bytes = 0;
    for (auto _ : state) {
        traad::Rollout rollout{s.idm, s.ring, s.euler, o};
        rollout.run(s.initial, steps);
        auto grad = rollout.gradient_of_final(g);
        benchmark::DoNotOptimize(grad.initial_state.v.data());
        bytes = rollout.state_bytes();
    }
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    state.counters["recording_MiB"] = static_cast<double>(bytes) / (1024.0 * 1024.0);
    state.counters["max_rss_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0) * state.range(1));
}

void sizes(benchmark::internal::Benchmark* b) {
    b->Arg(512)->Arg(4096)->Unit(benchmark::kMicrosecond);
}

}  // namespace

BENCHMARK(forward_rollout)->Apply(sizes);
BENCHMARK(record<false>)->Name("record")->Apply(sizes);
BENCHMARK(vjp_chain<false>)->Name("vjp_chain")->Apply(sizes);
BENCHMARK(gradient<false>)->Name("gradient")->Apply(sizes);
BENCHMARK(record<true>)->Name("record_stored")->Apply(sizes);
BENCHMARK(vjp_chain<true>)->Name("vjp_chain_stored")->Apply(sizes);
BENCHMARK(gradient<true>)->Name("gradient_stored")->Apply(sizes);
BENCHMARK(gradient_params)->Apply(sizes);
BENCHMARK(dual_gradient)->Arg(512)->Unit(benchmark::kMillisecond);
BENCHMARK(dual_gradient)->Arg(4096)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(memory)
    ->Name("rollout_memory")
    ->Args({10000, 10000, 0})
    ->Args({10000, 10000, 1})
    ->Args({100000, 100000, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK_MAIN();
