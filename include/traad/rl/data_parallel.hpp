#pragma once
/// \file
/// `DataParallel`: how an on-policy learner shares one run among K processes (ranks), DD-PPO's
/// scheme (Wijmans et al. 2020) with the same global batch for any K. It holds the rank, the
/// rank count and two collective operations; the learners call them and know nothing of the
/// transport. The default (K = 1) does nothing, and a learner with it is the plain learner, bit
/// for bit. `traad/mpi/data_parallel.hpp` (target traad::mpi) makes one over an MPI communicator.
///
/// What the ranks share (docs/mpi.md):
///
/// - **Rollout.** Rank r steps environments ⌊rB/K⌋ … ⌊(r+1)B/K⌋ − 1 of the B (each seeded as in
///   one process: `VectorEnv`'s `first`), writes their T columns each into the rollout, and
///   `gather` hands every rank every other rank's columns. From there on (observation
///   normalisation, reward scaling, the critic's values, GAE, the perturbed samples, the
///   shuffles) every rank computes the same numbers from the same rollout as one process would.
/// - **PPO's minibatch gradient** (rl/ppo.hpp): rank r computes the samples ⌊rn/K⌋ … ⌊(r+1)n/K⌋ − 1
///   of each minibatch of n (in pieces of `gradient_chunk`, on its threads), and `sum` adds the K
///   partial gradients (and the loss sums) over the ranks before the norm clip and Adam's step,
///   which every rank then takes identically. The minibatches are the same for any K; only the
///   grouping of the gradient's sum changes, so a K-rank run agrees with the 1-rank run to
///   rounding, amplified over the run's updates (docs/mpi.md measures it).
/// - **TRPO's update** (rl/trpo.hpp): the surrogate, its gradient, every Fisher-vector product of
///   the conjugate gradient and the KL of every line-search trial are sums over this rank's span of
///   the batch (or of the real states), added over the ranks; so is each critic minibatch's gradient.
///   The conjugate gradient and the step then run identically on every rank; the result agrees with
///   one process to rounding amplified by the conjugate gradient (docs/mpi.md).
///
/// Every rank must hold B >= K environments; checkpoints are written by one process only
/// (`OnPolicyCore::save` throws std::logic_error for K > 1).

#include <cstddef>
#include <functional>
#include <span>
#include <string>

#include "traad/core/errors.hpp"

namespace traad {

/// A learner's share of a data-parallel run (file comment). Default: one rank, no collectives.
struct DataParallel {
    std::size_t rank = 0;   ///< this process's rank r, 0 … ranks − 1
    std::size_t ranks = 1;  ///< K
    /// Elementwise sum over the ranks, in place: afterwards every rank holds the same sum.
    std::function<void(std::span<double>)> sum;
    /// `data` is the whole array on every rank; rank q's block is the `bytes[q]` bytes after
    /// Σ_{p<q} bytes[p]. Fills every rank's array with every rank's block (rank r's own in place).
    std::function<void(std::span<unsigned char> data, std::span<const std::size_t> bytes)> gather;

    bool distributed() const noexcept { return ranks > 1; }

    /// [first, last) of `count` items owned by `rank`: ⌊rank·count/ranks⌋ … ⌊(rank+1)·count/ranks⌋.
    static std::pair<std::size_t, std::size_t> share(std::size_t count, std::size_t rank, std::size_t ranks) noexcept {
        return {rank * count / ranks, (rank + 1) * count / ranks};
    }
    std::pair<std::size_t, std::size_t> share(std::size_t count) const noexcept { return share(count, rank, ranks); }

    /// Throws InvalidArgument naming the field: ranks >= 1, rank < ranks, both collectives set
    /// when ranks > 1, and `environments` >= ranks (every rank steps at least one).
    void validate(const char* context, std::size_t environments) const {
        if (ranks == 0) detail::throw_invalid(context, "parallel.ranks", 0.0, "at least 1");
        if (rank >= ranks)
            detail::throw_invalid(context, "parallel.rank", static_cast<double>(rank),
                                  "a rank below parallel.ranks = " + std::to_string(ranks));
        if (ranks > 1 && (!sum || !gather))
            detail::throw_invalid(context, "parallel.ranks", static_cast<double>(ranks),
                                  "1 unless parallel.sum and parallel.gather are set");
        if (environments < ranks)
            detail::throw_invalid(context, "environments", static_cast<double>(environments),
                                  "at least parallel.ranks = " + std::to_string(ranks) + " (every rank steps one or more)");
    }
};

}  // namespace traad
