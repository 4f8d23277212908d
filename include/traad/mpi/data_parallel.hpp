#pragma once
/// \file
/// `traad::mpi::data_parallel(comm)`: the `DataParallel` of rl/data_parallel.hpp over an MPI
/// communicator, for PPO / TRPO with their environments spread over the ranks (target
/// traad::mpi; docs/mpi.md). MPI must be initialised before and finalised after the learner.
///
///     MPI_Init(&argc, &argv);
///     traad::PpoSettings s;
///     s.common.environments = 64;                                  // B over all ranks
///     s.common.parallel = traad::mpi::data_parallel(MPI_COMM_WORLD);
///     traad::Ppo learner(env, s);                                  // on every rank, same settings
///     traad::train(learner);                                       // same parameters on every rank
///
/// `sum` is one MPI_Allreduce (MPI_SUM of doubles) per call: PPO calls it once per minibatch
/// with the gradient of both networks and four loss sums. MPI leaves the order in which an
/// allreduce adds the K contributions to the library (OpenMPI picks an algorithm by message size
/// and K); with `Summation::RankOrder` the contributions are instead gathered (MPI_Allgather) and
/// added in rank order on every rank: the same bits for a given K whatever the MPI library does,
/// at K times the received volume. `gather` is one MPI_Allgatherv in place per rollout array.

#include <mpi.h>

#include <climits>
#include <cstddef>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/rl/data_parallel.hpp"

namespace traad::mpi {

/// How `sum` adds the ranks' contributions (file comment).
enum class Summation {
    Allreduce,  ///< MPI_Allreduce(MPI_SUM): the MPI library's order
    RankOrder,  ///< MPI_Allgather, then rank 0 + rank 1 + … on every rank
};

/// An MPI call that returned an error (with MPI_ERRORS_RETURN); the message names the call.
class MpiError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

namespace detail {

[[noreturn]] inline void fail(const char* call, int code) {
    char text[MPI_MAX_ERROR_STRING];
    int length = 0;
    MPI_Error_string(code, text, &length);
    throw MpiError(std::string("traad::mpi: ") + call + " failed: " + std::string(text, static_cast<std::size_t>(length)));
}

inline void check(const char* call, int code) {
    if (code != MPI_SUCCESS) fail(call, code);
}

inline int count_of(std::size_t n, const char* what) {
    if (n > static_cast<std::size_t>(INT_MAX))
        traad::detail::throw_invalid("traad::mpi::data_parallel", what, static_cast<double>(n),
                                     "at most INT_MAX = " + std::to_string(INT_MAX) + " elements per MPI call");
    return static_cast<int>(n);
}

}  // namespace detail

/// This process's rank in `comm` and the communicator's size.
inline int rank(MPI_Comm comm = MPI_COMM_WORLD) {
    int r = 0;
    detail::check("MPI_Comm_rank", MPI_Comm_rank(comm, &r));
    return r;
}
inline int size(MPI_Comm comm = MPI_COMM_WORLD) {
    int k = 1;
    detail::check("MPI_Comm_size", MPI_Comm_size(comm, &k));
    return k;
}

/// The `DataParallel` of this process in `comm` (file comment). The communicator must outlive
/// the learner; errors of MPI calls throw MpiError with MPI's message (set the communicator's
/// error handler to MPI_ERRORS_RETURN for MPI to return them instead of aborting).
inline DataParallel data_parallel(MPI_Comm comm = MPI_COMM_WORLD, Summation summation = Summation::Allreduce) {
    DataParallel p;
    p.rank = static_cast<std::size_t>(rank(comm));
    p.ranks = static_cast<std::size_t>(size(comm));
    const std::size_t ranks = p.ranks;
    if (summation == Summation::Allreduce) {
        p.sum = [comm](std::span<double> values) {
            detail::check("MPI_Allreduce", MPI_Allreduce(MPI_IN_PLACE, values.data(), detail::count_of(values.size(), "values"),
                                                         MPI_DOUBLE, MPI_SUM, comm));
        };
    } else {
        auto scratch = std::make_shared<std::vector<double>>();
        p.sum = [comm, ranks, scratch](std::span<double> values) {
            const std::size_t n = values.size();
            scratch->resize(n * ranks);
            const int count = detail::count_of(n, "values");
            detail::count_of(n * ranks, "values x ranks");
            detail::check("MPI_Allgather", MPI_Allgather(values.data(), count, MPI_DOUBLE, scratch->data(), count, MPI_DOUBLE, comm));
            for (std::size_t j = 0; j < n; ++j) {
                double s = (*scratch)[j];
                for (std::size_t q = 1; q < ranks; ++q) s += (*scratch)[q * n + j];
                values[j] = s;
            }
        };
    }
    auto layout = std::make_shared<std::vector<int>>();
    p.gather = [comm, ranks, layout](std::span<unsigned char> data, std::span<const std::size_t> bytes) {
        if (bytes.size() != ranks)
            traad::detail::throw_invalid("traad::mpi::data_parallel gather", "bytes.size()", static_cast<double>(bytes.size()),
                                         "the number of ranks (" + std::to_string(ranks) + ")");
        layout->assign(2 * ranks, 0);
        std::size_t offset = 0;
        for (std::size_t q = 0; q < ranks; ++q) {
            (*layout)[q] = detail::count_of(bytes[q], "bytes");
            (*layout)[ranks + q] = detail::count_of(offset, "offset");
            offset += bytes[q];
        }
        if (offset != data.size())
            traad::detail::throw_invalid("traad::mpi::data_parallel gather", "sum of bytes", static_cast<double>(offset),
                                         "the array's size (" + std::to_string(data.size()) + " bytes)");
        detail::check("MPI_Allgatherv", MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data.data(), layout->data(),
                                                       layout->data() + ranks, MPI_BYTE, comm));
    };
    return p;
}

}  // namespace traad::mpi
