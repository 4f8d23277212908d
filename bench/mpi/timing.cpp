// The costs of data-parallel training (docs/mpi.md, "Scaling"), not a test:
//
//   mpirun -n K <build>/bench/mpi/mpi_timing [--iterations N] [--envs B] [--quick]
//
//  1. allreduce: MPI_Allreduce of doubles for message sizes 8 B … 8 MB (median of repeats),
//     α = the 8-byte time and β = the slope from 32 KiB to 2 MiB (t ≈ α + β·bytes);
//  2. compute per minibatch (rank 0, one thread): what PPO does with n samples of a minibatch —
//     the policy's log-probability and its backward pass, the critic's forward and backward
//     passes — for n = 4096 … 64, with the FLOW preset's networks on the ring (3 inputs, hidden
//     32, 32, 32), plus one Adam step of both networks (done once per minibatch on every rank);
//  3. end to end: PPO on FLOW's ring (B environments, whole episodes of 3000 steps, hidden
//     32-32-32, minibatch 4096, 10 epochs, rewards scaled) with the environments on the K ranks:
//     seconds per iteration, of which in the gradient allreduce and in the rollout gather.
// Every rank prints nothing; rank 0 prints the tables.
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "traad/env/ring_env.hpp"
#include "traad/mpi/data_parallel.hpp"
#include "traad/rl/adam.hpp"
#include "traad/rl/gaussian_policy.hpp"
#include "traad/rl/mlp.hpp"
#include "traad/rl/ppo.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

void allreduce_table(int rank, int ranks, bool quick) {
    if (rank == 0) std::printf("allreduce on %d ranks (median of repeats)\n  %12s %14s\n", ranks, "bytes", "seconds");
    std::vector<double> xs, ys;
    for (std::size_t bytes = 8; bytes <= (quick ? 524288u : 8388608u); bytes *= 4) {
        std::vector<double> buffer(bytes / 8, 1.0);
        const int repeats = bytes < 65536 ? 400 : 40;
        std::vector<double> times;
        for (int r = 0; r < repeats; ++r) {
            MPI_Barrier(MPI_COMM_WORLD);
            const auto t = Clock::now();
            MPI_Allreduce(MPI_IN_PLACE, buffer.data(), static_cast<int>(buffer.size()), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
            times.push_back(since(t));
        }
        const double m = median(times);
        xs.push_back(static_cast<double>(bytes));
        ys.push_back(m);
        if (rank == 0) std::printf("  %12zu %14.3e\n", bytes, m);
    }
    // α: the smallest message's time; β: the slope between 32 KiB and 2 MiB (the gradient messages
    // of traad's networks lie there; beyond, shared-memory transports change protocol).
    const auto at = [&](double bytes) {
        for (std::size_t k = 0; k < xs.size(); ++k)
            if (xs[k] >= bytes) return k;
        return xs.size() - 1;
    };
    const std::size_t lo = at(32768.0), hi = at(2097152.0);
    const double alpha = ys.front();
    const double beta = hi > lo ? (ys[hi] - ys[lo]) / (xs[hi] - xs[lo]) : 0.0;
    if (rank == 0)
        std::printf("  alpha = %.3e s (8 bytes), beta = %.3e s/byte (%.2f GB/s, from %.0f to %.0f bytes)\n", alpha, beta,
                    beta > 0.0 ? 1e-9 / beta : 0.0, xs[lo], xs[hi]);
}

void compute_table() {
    const traad::Mlp actor({3, 32, 32, 32, 1}), critic({3, 32, 32, 32, 1});
    const traad::GaussianPolicy policy(actor);
    traad::EnvRandom rng(7);
    const Eigen::VectorXd theta = policy.initial_parameters(rng);
    const Eigen::VectorXd phi = critic.initial_parameters(rng);
    const auto p = theta.size(), v = phi.size();
    std::printf("compute per minibatch share (one thread; policy %ld + critic %ld parameters = %ld doubles = %ld bytes "
                "in the allreduce with the 4 sums)\n  %8s %14s %16s\n",
                static_cast<long>(p), static_cast<long>(v), static_cast<long>(p + v), static_cast<long>(8 * (p + v + 4)), "n",
                "seconds", "seconds/sample");
    traad::MlpWorkspace pws, cws;
    for (Eigen::Index n = 4096; n >= 64; n /= 2) {
        const Eigen::MatrixXd obs = Eigen::MatrixXd::Random(3, n);
        const Eigen::MatrixXd act = Eigen::MatrixXd::Random(1, n);
        const Eigen::VectorXd w = Eigen::VectorXd::Random(n);
        Eigen::VectorXd lp(n), g(p + v);
        std::vector<double> times;
        for (int r = 0; r < (n >= 1024 ? 30 : 200); ++r) {
            const auto t = Clock::now();
            g.setZero();
            policy.log_prob(theta, obs, act, pws, lp);
            policy.backward_log_prob(theta, act, w, pws, g.head(p));
            const Eigen::MatrixXd& values = critic.forward(phi, obs, cws);
            critic.backward(phi, values - w.transpose(), cws, g.tail(v));
            times.push_back(since(t));
        }
        const double m = median(times);
        std::printf("  %8ld %14.3e %16.3e\n", static_cast<long>(n), m, m / static_cast<double>(n));
    }
    traad::Adam a(static_cast<std::size_t>(p)), b(static_cast<std::size_t>(v));
    Eigen::VectorXd tp = theta, tv = phi, gp = Eigen::VectorXd::Random(p), gv = Eigen::VectorXd::Random(v);
    std::vector<double> times;
    for (int r = 0; r < 2000; ++r) {
        const auto t = Clock::now();
        a.step(tp, gp);
        b.step(tv, gv);
        times.push_back(since(t));
    }
    std::printf("  one Adam step of both networks: %.3e s\n", median(times));
}

void end_to_end(int rank, int ranks, std::size_t envs, std::size_t iterations) {
    traad::PpoSettings s;
    s.common.environments = envs;
    s.common.steps_per_update = 3000;
    s.common.total_steps = iterations * envs * 3000;
    s.common.hidden = {32, 32, 32};
    s.common.gamma = 0.999;
    s.common.gae_lambda = 1.0;
    s.common.scale_rewards = true;
    s.minibatch_size = 4096;
    s.common.parallel = traad::mpi::data_parallel();
    // Per iteration (K > 1): the local rollout (start to the first gather), the gather, the
    // replicated batch preparation plus the first minibatch (last gather to the first sum), the
    // minibatches' compute between sums, and the sums themselves.
    double rollout = 0.0, in_gather = 0.0, prepare = 0.0, between = 0.0, in_sum = 0.0;
    std::size_t sums = 0;
    Clock::time_point iteration_start = Clock::now(), last_gather_end, last_sum_end;
    bool first_gather = true, first_sum = true;
    const auto sum = s.common.parallel.sum;
    const auto gather = s.common.parallel.gather;
    if (ranks > 1) {
        s.common.parallel.sum = [&](std::span<double> x) {
            const auto t = Clock::now();
            if (x.size() > 3) {  // a minibatch's gradient (not the episode statistics)
                if (first_sum) prepare += std::chrono::duration<double>(t - last_gather_end).count();
                else between += std::chrono::duration<double>(t - last_sum_end).count();
                first_sum = false;
            }
            sum(x);
            last_sum_end = Clock::now();
            if (x.size() > 3) {
                in_sum += std::chrono::duration<double>(last_sum_end - t).count();
                ++sums;
            }
        };
        s.common.parallel.gather = [&](std::span<unsigned char> d, std::span<const std::size_t> b) {
            const auto t = Clock::now();
            if (first_gather) rollout += std::chrono::duration<double>(t - iteration_start).count();
            first_gather = false;
            gather(d, b);
            last_gather_end = Clock::now();
            in_gather += std::chrono::duration<double>(last_gather_end - t).count();
        };
    }
    traad::Ppo learner(traad::RingEnv<>{}, s);
    MPI_Barrier(MPI_COMM_WORLD);
    const auto t = Clock::now();
    iteration_start = t;
    traad::train(learner, [&](const traad::IterationStats&) {
        iteration_start = Clock::now();
        first_gather = first_sum = true;
    });
    const double total = since(t);
    const double it = static_cast<double>(iterations);
    if (rank == 0) {
        std::printf("PPO on FLOW's ring, B = %zu environments (%zu per rank), T = 3000, minibatch 4096, 10 epochs, %zu "
                    "iterations on %d rank%s:\n  %.3f s per iteration\n",
                    envs, envs / static_cast<std::size_t>(ranks), iterations, ranks, ranks == 1 ? "" : "s", total / it);
        if (ranks > 1)
            std::printf("  per iteration: local rollout %.3f s, rollout gather %.4f s, batch preparation + first minibatch "
                        "%.3f s, %zu gradient allreduces %.4f s (%.2e s each, waiting included), compute between them "
                        "%.3f s (%.2e s per minibatch)\n",
                        rollout / it, in_gather / it, prepare / it, sums / iterations, in_sum / it,
                        sums ? in_sum / static_cast<double>(sums) : 0.0, between / it,
                        sums > iterations ? between / static_cast<double>(sums - iterations) : 0.0);
    }
}

}  // namespace

int main(int argc, char** argv) {
    MPI_Init(&argc, &argv);
    const int rank = traad::mpi::rank(), ranks = traad::mpi::size();
    std::size_t iterations = 3, envs = 4;
    bool quick = false;
    for (int k = 1; k < argc; ++k) {
        const std::string a = argv[k];
        if (a == "--iterations" && k + 1 < argc) iterations = std::stoul(argv[++k]);
        else if (a == "--envs" && k + 1 < argc) envs = std::stoul(argv[++k]);
        else if (a == "--quick") quick = true;
        else {
            if (rank == 0) std::fprintf(stderr, "mpi_timing: unknown argument %s (expected --iterations N, --envs B, --quick)\n", a.c_str());
            MPI_Finalize();
            return 2;
        }
    }
    allreduce_table(rank, ranks, quick);
    if (rank == 0) compute_table();
    MPI_Barrier(MPI_COMM_WORLD);
    end_to_end(rank, ranks, envs, iterations);
    MPI_Finalize();
    return 0;
}
