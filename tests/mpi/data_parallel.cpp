// Data-parallel PPO, TRPO and SHAC (rl/data_parallel.hpp, mpi/data_parallel.hpp) under
// `mpirun -n 2`: every rank also trains the same run alone (one process, the default
// DataParallel) and compares. Checks are CHECKs, never REQUIREs, so that every rank reaches
// every collective call; a failure on any rank fails the test (main).
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "rl_tasks.hpp"
#include "traad/mpi/data_parallel.hpp"
#include "traad/env/ring_env.hpp"
#include "traad/rl/ppo.hpp"
#include "traad/rl/shac.hpp"
#include "traad/rl/trpo.hpp"

namespace {

using traad::test::make_target_speed_env;

// DiffPPO with observation normalisation and reward scaling, so that every gathered array and
// the perturbed samples take part: B = 4 environments, 3 iterations of T = 100 steps each (one
// whole episode), minibatches of 64 computed in pieces of 16.
traad::OnPolicySettings common_settings() {
    traad::OnPolicySettings c;
    c.environments = 4;
    c.steps_per_update = 100;
    c.total_steps = 3 * 400;
    c.hidden = {16, 16};
    c.normalise_observations = true;
    c.scale_rewards = true;
    c.enhancement.enabled = true;
    c.enhancement.delta = 0.1;
    c.seed = 11;
    return c;
}

traad::PpoSettings ppo_settings() {
    traad::PpoSettings s;
    s.common = common_settings();
    s.epochs = 4;
    s.minibatch_size = 64;
    s.gradient_chunk = 16;
    return s;
}

// max |a − b| / max(1, max |a|).
double relative_difference(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, a.cwiseAbs().maxCoeff());
}

// Whether `theta` is the same, bit for bit, on every rank.
bool same_on_every_rank(const Eigen::VectorXd& theta) {
    Eigen::VectorXd lo = theta, hi = theta;
    const int n = static_cast<int>(theta.size());
    MPI_Allreduce(MPI_IN_PLACE, lo.data(), n, MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD);
    MPI_Allreduce(MPI_IN_PLACE, hi.data(), n, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    return lo == theta && hi == theta;
}

}  // namespace

TEST_CASE("data-parallel PPO: the rollout is the one-process rollout, the run agrees to rounding") {
    const auto env = make_target_speed_env();
    for (const auto summation : {traad::mpi::Summation::Allreduce, traad::mpi::Summation::RankOrder}) {
        CAPTURE(static_cast<int>(summation));
        traad::Ppo alone(env, ppo_settings());
        traad::PpoSettings s = ppo_settings();
        s.common.parallel = traad::mpi::data_parallel(MPI_COMM_WORLD, summation);
        traad::Ppo spread(env, s);
        CHECK(spread.core().environments().size() == 4 / s.common.parallel.ranks);

        // Iteration 1 starts from the same parameters: the gathered rollout and the batch built
        // from it are the one-process ones, bit for bit.
        const auto a = alone.iterate();
        const auto b = spread.iterate();
        const traad::RolloutBuffer& ra = alone.core().buffer();
        const traad::RolloutBuffer& rb = spread.core().buffer();
        CHECK(ra.observations == rb.observations);
        CHECK(ra.rewards == rb.rewards);
        CHECK(ra.reward_gradients == rb.reward_gradients);
        CHECK(ra.next_observation_gradients == rb.next_observation_gradients);
        CHECK(ra.episode_end == rb.episode_end);
        CHECK(ra.batch_advantages == rb.batch_advantages);
        CHECK(a.episodes == b.episodes);
        CHECK(a.perturbed_samples == b.perturbed_samples);
        CHECK(a.mean_return == doctest::Approx(b.mean_return).epsilon(1e-12));

        // The minibatch gradients differ in their summation order only.
        const double first = relative_difference(alone.policy_parameters(), spread.policy_parameters());
        CHECK(first <= 1e-12);
        alone.iterate();
        spread.iterate();
        alone.iterate();
        spread.iterate();
        const double policy = relative_difference(alone.policy_parameters(), spread.policy_parameters());
        const double critic = relative_difference(alone.critic_parameters(), spread.critic_parameters());
        MESSAGE("rank count 1 vs " << s.common.parallel.ranks << ": relative parameter difference after 1 iteration "
                                   << first << ", after 3: policy " << policy << ", critic " << critic);
        CHECK(policy <= 1e-12);  // measured: 2e-16 (docs/mpi.md)
        CHECK(critic <= 1e-12);
        CHECK(same_on_every_rank(spread.policy_parameters()));
        CHECK(same_on_every_rank(spread.critic_parameters()));
    }
}

TEST_CASE("data-parallel TRPO: the gradient, Fisher products, KL, surrogate and critic steps summed over the ranks") {
    const auto env = make_target_speed_env();
    traad::TrpoSettings s;
    s.common = common_settings();
    s.critic_minibatch_size = 48;  // minibatches that do not split evenly
    traad::Trpo alone(env, s);
    s.common.parallel = traad::mpi::data_parallel();
    traad::Trpo spread(env, s);
    std::size_t iterations = 0;
    while (alone.core().env_steps() + alone.core().real_samples() <= s.common.total_steps) {
        alone.iterate();
        spread.iterate();
        CHECK(alone.last_backtracks() == spread.last_backtracks());
        ++iterations;
    }
    CHECK(iterations == 3);
    const double policy = relative_difference(alone.policy_parameters(), spread.policy_parameters());
    const double critic = relative_difference(alone.critic_parameters(), spread.critic_parameters());
    MESSAGE("TRPO, rank count 1 vs " << s.common.parallel.ranks << ": relative parameter difference after 3 iterations: policy "
                                     << policy << ", critic " << critic);
    // Conjugate gradient on F + 0.1 I and the step's normalisation amplify the rounding of the
    // summed Fisher products: measured 2e-11 (docs/mpi.md).
    CHECK(policy <= 1e-9);
    CHECK(critic <= 1e-12);
    CHECK(same_on_every_rank(spread.policy_parameters()));
    CHECK(same_on_every_rank(spread.critic_parameters()));
}

TEST_CASE("data-parallel SHAC: the gathered windows are the one-process ones, the run agrees to rounding") {
    using Env = traad::RingEnv<traad::DesiredVelocity>;
    traad::RingScenario sc;
    sc.env.gating = {true, 0.0};
    sc.env.warmup_steps = 100;
    sc.env.horizon = 120;  // an episode ends within the run: episode counts are summed too
    const Env prototype{sc, traad::DesiredVelocity::ring_equilibrium()};
    traad::ShacSettings s;
    s.environments = 4;
    s.horizon = 32;
    s.actor_hidden = {8};
    s.critic_hidden = {8};
    s.critic_minibatches = 4;
    s.critic_iterations = 4;
    s.exploration_std = 0.1;
    s.seed = 5;
    traad::Shac<Env> alone(prototype, s);
    s.parallel = traad::mpi::data_parallel(MPI_COMM_WORLD);
    traad::Shac<Env> spread(prototype, s);
    double worst_actor = 0.0, worst_critic = 0.0;
    for (int k = 0; k < 5; ++k) {
        const auto a = alone.iterate();
        const auto b = spread.iterate();
        CHECK(b.env_steps == a.env_steps);
        CHECK(b.episodes == a.episodes);
        CHECK(b.objective == doctest::Approx(a.objective).epsilon(1e-12));
        if (k == 0) {
            // The first iteration starts from the same parameters with the same windows: the critic
            // (trained on the gathered rollout, no sum over ranks) is the one-process critic, bit
            // for bit; the actor differs only by the grouping of its gradient's sum.
            CHECK(spread.critic_parameters() == alone.critic_parameters());
        }
        worst_actor = std::max(worst_actor, relative_difference(alone.policy().parameters, spread.policy().parameters));
        worst_critic = std::max(worst_critic, relative_difference(alone.critic_parameters(), spread.critic_parameters()));
        CHECK(same_on_every_rank(spread.policy().parameters));
        CHECK(same_on_every_rank(spread.critic_parameters()));
    }
    MESSAGE("SHAC on 2 ranks against one process, 5 iterations: max relative difference actor ", worst_actor,
            ", critic ", worst_critic);
    CHECK(worst_actor <= 1e-9);
    CHECK(worst_critic <= 1e-9);
    // Each rank stepped its own share: rank r's environments are running, the others untouched.
    const auto [first, last] = s.parallel.share(4);
    for (std::size_t b = 0; b < 4; ++b) CHECK(spread.env(b).running() == (b >= first && b < last));
}

TEST_CASE("data-parallel settings: bad input and checkpoints") {
    const auto env = make_target_speed_env();
    traad::PpoSettings s = ppo_settings();
    s.common.parallel = traad::mpi::data_parallel();
    if (s.common.parallel.ranks > 1) {
        s.common.environments = s.common.parallel.ranks - 1;
        s.common.total_steps = s.common.environments * s.common.steps_per_update;
        CHECK_THROWS_WITH_AS(traad::Ppo(env, s), doctest::Contains("environments"), traad::InvalidArgument);
        s = ppo_settings();
        s.common.parallel = traad::mpi::data_parallel();
        traad::Ppo spread(env, s);
        spread.iterate();
        CHECK_THROWS_AS(spread.save_checkpoint("never_written.txt"), std::logic_error);
    }
    traad::PpoSettings t = ppo_settings();
    t.common.parallel.ranks = 2;  // no collectives given
    CHECK_THROWS_WITH_AS(traad::Ppo(env, t), doctest::Contains("parallel.sum and parallel.gather"), traad::InvalidArgument);
    t.common.parallel = {};
    t.common.parallel.rank = 3;
    CHECK_THROWS_WITH_AS(traad::Ppo(env, t), doctest::Contains("parallel.rank"), traad::InvalidArgument);
}

int main(int argc, char** argv) {
    MPI_Init(&argc, &argv);
    int failed = 0;
    {
        doctest::Context context(argc, argv);
        int rank = 0;
        MPI_Comm_rank(MPI_COMM_WORLD, &rank);
        if (rank != 0) context.setOption("out", "/dev/null");  // one report, rank 0's (every rank checks)
        failed = context.run();
    }
    int worst = failed;
    MPI_Allreduce(&failed, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    MPI_Finalize();
    return worst != 0 ? 1 : 0;
}
