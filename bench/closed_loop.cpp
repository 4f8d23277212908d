// One closed-loop step forward against one closed-loop step in reverse (env/closed_loop.hpp),
// and the memory of a long run in both of ClosedLoop's memory modes.
//
//   closed_loop_forward/N       ClosedLoop::run of T = 64 steps (policy, record, TrafficEnv::step)
//   closed_loop_reverse/N       ClosedLoop::gradient of those 64 steps, states stored (the default)
//   closed_loop_reverse_checkpoints/N   the same with ClosedLoopMemory::checkpoints (8 segments
//                               of 8 steps, each recomputed from its checkpoint first)
//   closed_loop_memory/N/T/mode one run and its gradient (mode 0: states stored, 1: checkpoints),
//                               once; counters: the recording's bytes, and max_rss_MiB (getrusage:
//                               the process's peak, meaningful when run alone with a filter;
//                               bench/run.sh runs each in its own process). N = T = 10⁴ with
//                               checkpoints is the docs' 1 GiB case; stored, it would need 2.4 GB
//
// items_per_second = closed-loop steps per second. The ring is FLOW's at its density (11.8 m of
// road per vehicle: 260 m for N = 22, 11818 m for N = 1000), the gate on, a linear policy on the
// observation, an unbounded horizon; the environment is reset (warm-up included) before timing.

#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/ring_env.hpp>

namespace {

using Ring = traad::RingEnv<>;
constexpr std::size_t segment = 64;

Ring make_ring(std::size_t n) {
    traad::RingScenario sc;
    sc.env.vehicles = n;
    sc.length_min = sc.length_max = 260.0 / 22.0 * static_cast<double>(n);
    sc.whole_metres = false;  // 11818.18 m for N = 1000
    sc.env.gating = {true, 0.0};
    sc.env.horizon = std::size_t{1} << 40;
    Ring env{sc};
    env.reset(1);
    return env;
}

const traad::LinearPolicy policy{(Eigen::VectorXd(4) << -0.1, 0.8, 0.3, 0.05).finished()};

void BM_forward(benchmark::State& state) {
    Ring env = make_ring(static_cast<std::size_t>(state.range(0)));
    traad::ClosedLoop<Ring> loop{env};
    loop.run(policy, segment, 0.99);  // warm: the records' buffers exist
    for (auto _ : state) benchmark::DoNotOptimize(loop.run(policy, segment, 0.99));
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * segment));
}

void reverse(benchmark::State& state, traad::ClosedLoopMemory memory) {
    Ring env = make_ring(static_cast<std::size_t>(state.range(0)));
    traad::ClosedLoop<Ring> loop{env, memory};
    loop.run(policy, segment, 0.99);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(4);
    loop.gradient(policy, g);  // warm
    for (auto _ : state) {
        loop.gradient(policy, g);
        benchmark::DoNotOptimize(g.data());
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * segment));
}

void BM_reverse(benchmark::State& state) { reverse(state, traad::ClosedLoopMemory::store_states); }
void BM_reverse_checkpoints(benchmark::State& state) { reverse(state, traad::ClosedLoopMemory::checkpoints); }

void BM_memory(benchmark::State& state) {
    Ring env = make_ring(static_cast<std::size_t>(state.range(0)));
    const auto steps = static_cast<std::size_t>(state.range(1));
    const auto memory = state.range(2) == 0 ? traad::ClosedLoopMemory::store_states : traad::ClosedLoopMemory::checkpoints;
    std::size_t bytes = 0;
    for (auto _ : state) {
        traad::ClosedLoop<Ring> loop{env, memory};
        loop.run(policy, steps, 0.99);
        Eigen::VectorXd g = Eigen::VectorXd::Zero(4);
        loop.gradient(policy, g);
        benchmark::DoNotOptimize(g.data());
        bytes = loop.recording_bytes();
    }
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    state.counters["recording_MiB"] = static_cast<double>(bytes) / (1024.0 * 1024.0);
    state.counters["max_rss_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(1));
}

}  // namespace

BENCHMARK(BM_forward)->Name("closed_loop_forward")->Arg(22)->Arg(1000)->UseRealTime();
BENCHMARK(BM_reverse)->Name("closed_loop_reverse")->Arg(22)->Arg(1000)->UseRealTime();
BENCHMARK(BM_reverse_checkpoints)->Name("closed_loop_reverse_checkpoints")->Arg(22)->Arg(1000)->UseRealTime();
BENCHMARK(BM_memory)
    ->Name("closed_loop_memory")
    ->Args({10000, 1000, 0})
    ->Args({10000, 1000, 1})
    ->Args({10000, 10000, 1})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_MAIN();
