// End-to-end on-policy training throughput on FLOW's ring: environment steps per second of whole
// PPO iterations (the rollout of B environments in lockstep, the critic, GAE, the batch and 10
// epochs of minibatch updates), as `figure_eight_rl --preset flow` trains.
//
//   ppo/B/P     PPO, FLOW-sized networks ([32, 32, 32] actor and critic), minibatch 4096,
//               B environments on P threads, T = 500 steps each per iteration
//   diffppo/B/P the same with DiffPPO (δ = 0.1: one perturbed sample per unclipped real one)
//   rollout/B/P the rollout alone (OnPolicyCore::collect: environments, policy, critic, GAE,
//               batch), to show how the time splits between collecting and learning
//
// items_per_second = real environment steps per second (T·B per iteration). The learner is
// built, and one iteration run, before the timer starts, so buffers are touched and episodes are
// running; episodes then end and reset inside the timed rollouts as in training.

#include <benchmark/benchmark.h>

#include <cstddef>
#include <cstdint>

#include <traad/env/ring_env.hpp>
#include <traad/rl/ppo.hpp>

namespace {

constexpr std::size_t kRollout = 500;

traad::PpoSettings flow_ppo(std::size_t environments, std::size_t threads, bool diff) {
    traad::PpoSettings s;
    s.common.environments = environments;
    s.common.threads = threads;
    s.common.steps_per_update = kRollout;
    s.common.total_steps = kRollout * environments * 1'000'000;
    s.common.hidden = {32, 32, 32};
    s.common.gamma = 0.999;
    s.common.gae_lambda = 0.97;
    s.common.scale_rewards = true;
    s.common.enhancement.enabled = diff;
    s.minibatch_size = 4096;
    return s;
}

traad::RingEnv<traad::DesiredVelocity> ring() {
    traad::RingScenario sc;
    sc.env.gating = {true, 0.0};
    return traad::RingEnv<traad::DesiredVelocity>{sc, traad::DesiredVelocity::ring_equilibrium()};
}

void run_iterations(benchmark::State& state, bool diff) {
    const auto b = static_cast<std::size_t>(state.range(0));
    traad::Ppo ppo(ring(), flow_ppo(b, static_cast<std::size_t>(state.range(1)), diff));
    ppo.iterate();
    for (auto _ : state) benchmark::DoNotOptimize(ppo.iterate().approx_kl);
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kRollout * b));
}

void BM_ppo(benchmark::State& state) { run_iterations(state, false); }
void BM_diffppo(benchmark::State& state) { run_iterations(state, true); }

void BM_rollout(benchmark::State& state) {
    const auto b = static_cast<std::size_t>(state.range(0));
    const auto env = ring();
    traad::OnPolicyCore core(env, flow_ppo(b, static_cast<std::size_t>(state.range(1)), false).common, "bench");
    traad::IterationStats stats;
    core.collect(stats);
    for (auto _ : state) {
        core.collect(stats);
        benchmark::DoNotOptimize(stats.explained_variance);
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kRollout * b));
}

}  // namespace

BENCHMARK(BM_ppo)->Name("training/ppo")->Args({20, 1})->Args({20, 2})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_diffppo)->Name("training/diffppo")->Args({20, 2})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_rollout)->Name("training/rollout")->Args({20, 1})->Args({20, 2})->Args({64, 2})->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
