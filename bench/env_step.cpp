// Environment steps per second with the one-step gradients (the normal `step(a)`: observation,
// reward, flags, info and ∂r/∂a, ∂s'/∂a, ∂o'/∂a), single thread and through EnvBatch.
//
//   ring/1            RingEnv (FLOW's ring, 22 vehicles) on a 260 m ring, one thread
//   figure_eight/1    FigureEightEnv<FigureEight> (FLOW's figure-eight, 14 vehicles), one thread
//   ring_batch/8      8 RingEnv in an EnvBatch on 2 threads (the calling one included)
//   figure_eight_batch/8  8 FigureEightEnv<FigureEight> in an EnvBatch on 2 threads
//   …_batch/64        the same with 64 environments (the threads' hand-off amortized)
//
// items_per_second = environment steps per second (a batch step counts its environments).
// Episodes are reset before the timed loop; when one ends (horizon or collision) the timer is
// paused while it is reset (counter "resets": episodes ended). The actions cycle through 8
// prepared values; gating is on (the safety expert takes over when it brakes), so that the
// open-loop actions do not drive the controlled vehicle into its leader and episodes run to the
// horizon, as a trained policy's would. A gated step costs what any step costs: the expert is
// evaluated every step, and the gradients are computed (they are zero when gated).

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <traad/env/batch.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

using Ring = traad::RingEnv<>;
using Eight = traad::FigureEightEnv<traad::FigureEight>;

// Small accelerations around 0 (m/s²), inside both environments' bounds.
constexpr std::array<double, 8> actions = {0.3, -0.2, 0.5, -0.4, 0.1, 0.0, -0.1, 0.2};

Ring make_ring() {
    traad::RingScenario sc;
    sc.length_min = 260.0;  // the ring bench/traci_ring.py runs in SUMO
    sc.length_max = 260.0;
    sc.env.gating = {true, 0.0};
    return Ring{sc};
}

Eight make_eight() {
    traad::FigureEightScenario<traad::FigureEight> sc{traad::FigureEight{}};
    sc.env.gating = {true, 0.0};
    return Eight{sc};
}

template <class Env>
void bench_single(benchmark::State& state, Env env) {
    std::uint64_t seed = 1;
    env.reset(seed);
    std::size_t k = 0, resets = 0;
    for (auto _ : state) {
        const traad::StepResult& r = env.step(actions[k++ % actions.size()]);
        benchmark::DoNotOptimize(r.d_reward_d_action);
        benchmark::DoNotOptimize(r.observation.data());
        if (!env.running()) {
            state.PauseTiming();
            env.reset(++seed);
            ++resets;
            state.ResumeTiming();
        }
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
    state.counters["resets"] = static_cast<double>(resets);
}

template <class Env>
void bench_batch(benchmark::State& state, const Env& prototype) {
    const auto count = static_cast<std::size_t>(state.range(0));
    traad::EnvBatch<Env> batch(count, prototype, 2);
    std::uint64_t base = 1;
    batch.reset(traad::EnvBatch<Env>::seeds(base, count));
    std::vector<double> a(count);
    std::size_t k = 0, resets = 0;
    for (auto _ : state) {
        for (std::size_t e = 0; e < count; ++e) a[e] = actions[(k + e) % actions.size()];
        ++k;
        batch.step(a);
        benchmark::DoNotOptimize(batch.result(0).d_reward_d_action);
        bool ended = false;
        for (std::size_t e = 0; e < count; ++e) ended |= !batch.env(e).running();
        if (ended) {
            state.PauseTiming();
            ++base;
            for (std::size_t e = 0; e < count; ++e)
                if (!batch.env(e).running()) {
                    batch.env(e).reset(traad::EnvRandom::derive_seed(base, e));
                    ++resets;
                }
            state.ResumeTiming();
        }
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * count));
    state.counters["resets"] = static_cast<double>(resets);
}

void BM_ring(benchmark::State& state) { bench_single(state, make_ring()); }
void BM_figure_eight(benchmark::State& state) { bench_single(state, make_eight()); }
void BM_ring_batch(benchmark::State& state) { bench_batch(state, make_ring()); }
void BM_figure_eight_batch(benchmark::State& state) { bench_batch(state, make_eight()); }

}  // namespace

BENCHMARK(BM_ring)->Name("env_step/ring/1")->UseRealTime();
BENCHMARK(BM_figure_eight)->Name("env_step/figure_eight/1")->UseRealTime();
BENCHMARK(BM_ring_batch)->Name("env_step/ring_batch")->Arg(8)->Arg(64)->UseRealTime();
BENCHMARK(BM_figure_eight_batch)->Name("env_step/figure_eight_batch")->Arg(8)->Arg(64)->UseRealTime();

BENCHMARK_MAIN();
