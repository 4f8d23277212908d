// Environment steps per second with the one-step gradients (the normal `step(a)`: observation,
// reward, flags, info and ∂r/∂a, ∂s'/∂a, ∂o'/∂a), single thread and through VectorEnv.
//
//   ring/1            RingEnv (FLOW's ring, 22 vehicles) on a 260 m ring, one thread
//   ring/1_with_resets  the same with its resets (each a 750-step warm-up) timed, as a
//                     learner's rollout pays them and as the VectorEnv rows below count them
//   figure_eight/1    FigureEightEnv<FigureEight> (FLOW's figure-eight, 14 vehicles), one thread
//   ring_vector_step/B/P     B RingEnv in a VectorEnv on P threads, `step` (one hand-off per step)
//   ring_vector_segment/B/P  the same through `run_segment` of 256 steps (one hand-off per segment)
//   ring_vector_segment_generic/B/P  the same rings through the generic VectorEnv (each
//                            RingEnv stepping its own 22 vehicles), against the specialisation
//                            VectorEnv<RingEnv> (structure of arrays across the environments)
//   figure_eight_vector_…    the same with FigureEightEnv<FigureEight>
//
// items_per_second = environment steps per second (a vector step counts its environments).
// Single environments are reset before the timed loop and, when an episode ends, with the timer
// paused (counter "resets"); a VectorEnv resets its ended episodes itself inside the timed
// step, as a learner's rollout does (a reset runs the warm-up, so those steps cost more).
// The actions cycle through 8
// prepared values; gating is on (the safety expert takes over when it brakes), so that the
// open-loop actions do not drive the controlled vehicle into its leader and episodes run to the
// horizon, as a trained policy's would. A gated step costs what any step costs: the expert is
// evaluated every step, and the gradients are computed (they are zero when gated).

#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include <traad/env/figure_eight_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/env/vector_env.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

using Ring = traad::RingEnv<>;
using Eight = traad::FigureEightEnv<traad::FigureEight>;

// The same environment as a distinct type, which VectorEnv's ring specialisation does not
// match: VectorEnv<GenericRing> is the generic one, B RingEnv objects.
struct GenericRing : Ring {
    explicit GenericRing(const Ring& ring) : Ring(ring) {}
};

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
void bench_single(benchmark::State& state, Env env, bool time_resets = false) {
    std::uint64_t seed = 1;
    env.reset(seed);
    std::size_t k = 0, resets = 0;
    for (auto _ : state) {
        const traad::StepResult& r = env.step(actions[k++ % actions.size()]);
        benchmark::DoNotOptimize(r.d_reward_d_action);
        benchmark::DoNotOptimize(r.observation.data());
        if (!env.running()) {
            if (!time_resets) state.PauseTiming();
            env.reset(++seed);
            ++resets;
            if (!time_resets) state.ResumeTiming();
        }
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
    state.counters["resets"] = static_cast<double>(resets);
}

template <class Env>
void bench_vector_step(benchmark::State& state, const Env& prototype) {
    const auto count = static_cast<std::size_t>(state.range(0));
    traad::VectorEnv<Env> envs(prototype, count, 1, static_cast<std::size_t>(state.range(1)));
    envs.reset();
    Eigen::VectorXd a(static_cast<Eigen::Index>(count));
    std::size_t k = 0;
    for (auto _ : state) {
        for (std::size_t e = 0; e < count; ++e) a(static_cast<Eigen::Index>(e)) = actions[(k + e) % actions.size()];
        ++k;
        envs.step(a);
        benchmark::DoNotOptimize(envs.d_reward_d_action().data());
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * count));
}

template <class Env>
void bench_vector_segment(benchmark::State& state, const Env& prototype) {
    constexpr std::size_t steps = 256;
    const auto count = static_cast<std::size_t>(state.range(0));
    traad::VectorEnv<Env> envs(prototype, count, 1, static_cast<std::size_t>(state.range(1)));
    envs.reset();
    const auto actor = [](std::size_t, std::size_t first, std::size_t, std::size_t t, Eigen::Ref<Eigen::VectorXd> a) {
        for (Eigen::Index j = 0; j < a.size(); ++j) a(j) = actions[(t + first + static_cast<std::size_t>(j)) % actions.size()];
    };
    const auto record = [&](std::size_t, std::size_t e, std::size_t) {
        benchmark::DoNotOptimize(envs.d_reward_d_action()(static_cast<Eigen::Index>(e)));
    };
    for (auto _ : state) envs.run_segment(steps, actor, record);
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * count * steps));
}

void BM_ring(benchmark::State& state) { bench_single(state, make_ring()); }
void BM_ring_with_resets(benchmark::State& state) { bench_single(state, make_ring(), true); }
void BM_figure_eight(benchmark::State& state) { bench_single(state, make_eight()); }
void BM_ring_vector_step(benchmark::State& state) { bench_vector_step(state, make_ring()); }
void BM_ring_vector_segment(benchmark::State& state) { bench_vector_segment(state, make_ring()); }
void BM_ring_vector_segment_generic(benchmark::State& state) { bench_vector_segment(state, GenericRing{make_ring()}); }
void BM_figure_eight_vector_step(benchmark::State& state) { bench_vector_step(state, make_eight()); }
void BM_figure_eight_vector_segment(benchmark::State& state) { bench_vector_segment(state, make_eight()); }

}  // namespace

BENCHMARK(BM_ring)->Name("env_step/ring/1")->UseRealTime();
BENCHMARK(BM_ring_with_resets)->Name("env_step/ring/1_with_resets")->UseRealTime();
BENCHMARK(BM_figure_eight)->Name("env_step/figure_eight/1")->UseRealTime();
BENCHMARK(BM_ring_vector_step)->Name("env_step/ring_vector_step")->Args({64, 1})->Args({64, 2})->UseRealTime();
BENCHMARK(BM_ring_vector_segment)->Name("env_step/ring_vector_segment")->Args({64, 1})->Args({64, 2})->UseRealTime();
BENCHMARK(BM_ring_vector_segment_generic)->Name("env_step/ring_vector_segment_generic")->Args({64, 1})->Args({64, 2})->UseRealTime();
BENCHMARK(BM_figure_eight_vector_step)->Name("env_step/figure_eight_vector_step")->Args({64, 1})->Args({64, 2})->UseRealTime();
BENCHMARK(BM_figure_eight_vector_segment)->Name("env_step/figure_eight_vector_segment")->Args({64, 1})->Args({64, 2})->UseRealTime();

BENCHMARK_MAIN();
