#pragma once
/// \file
/// `EnvBatch<Env>`: a batch of environments reset and stepped in parallel by a fixed pool of
/// `std::thread`s, each environment with its own seed.
///
///     traad::EnvBatch<traad::RingEnv<>> batch{8, traad::RingEnv<>{}, /*threads=*/2};
///     batch.reset(traad::EnvBatch<traad::RingEnv<>>::seeds(42, 8));
///     batch.step(actions);                      // one action per environment
///     const traad::StepResult& r = batch.result(3);
///
/// The n environments are split into P contiguous parts, part p holding ⌊p n / P⌋ … ⌊(p + 1) n / P⌋ − 1;
/// part 0 runs on the calling thread, the others on workers started once by the constructor. Environments share nothing and each
/// carries its own random source, so every result is bit-identical to stepping the environments
/// one by one, for any number of threads. `reset` and `step` validate their whole input first
/// (sizes, finite actions, running episodes) and throw InvalidArgument or std::logic_error before
/// any environment changes; an exception thrown by an environment itself is rethrown after every
/// part has finished (the first by environment index), the others having completed their step.

#include <condition_variable>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/env/environment.hpp"
#include "traad/env/random.hpp"

namespace traad {

namespace detail {

// Runs one task split into P parts on the calling thread and P − 1 persistent workers.
class WorkerPool {
public:
    explicit WorkerPool(std::size_t parts) : errors_(parts) {
        workers_.reserve(parts - 1);
        for (std::size_t p = 1; p < parts; ++p) workers_.emplace_back([this, p] { work(p); });
    }
    ~WorkerPool() {
        {
            const std::lock_guard lock(mutex_);
            stop_ = true;
        }
        start_.notify_all();
        for (auto& w : workers_) w.join();
    }
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;

    std::size_t parts() const noexcept { return errors_.size(); }

    // Calls task(p) for every part p (part 0 here) and returns when all are done; rethrows the
    // first exception by part.
    template <class Task>
    void run(Task& task) {
        {
            const std::lock_guard lock(mutex_);
            call_ = [](void* t, std::size_t part) { (*static_cast<Task*>(t))(part); };
            task_ = &task;
            pending_ = workers_.size();
            for (auto& e : errors_) e = nullptr;
            ++generation_;
        }
        start_.notify_all();
        try {
            task(0);
        } catch (...) {
            errors_[0] = std::current_exception();
        }
        std::unique_lock lock(mutex_);
        done_.wait(lock, [this] { return pending_ == 0; });
        for (const auto& e : errors_)
            if (e) std::rethrow_exception(e);
    }

private:
    void work(std::size_t part) {
        std::uint64_t seen = 0;
        for (;;) {
            void (*call)(void*, std::size_t) = nullptr;
            void* task = nullptr;
            {
                std::unique_lock lock(mutex_);
                start_.wait(lock, [&] { return stop_ || generation_ != seen; });
                if (stop_) return;
                seen = generation_;
                call = call_;
                task = task_;
            }
            try {
                call(task, part);
            } catch (...) {
                errors_[part] = std::current_exception();  // this part's slot only
            }
            {
                const std::lock_guard lock(mutex_);
                if (--pending_ == 0) done_.notify_one();
            }
        }
    }

    std::vector<std::thread> workers_;
    std::vector<std::exception_ptr> errors_;
    std::mutex mutex_;
    std::condition_variable start_, done_;
    void (*call_)(void*, std::size_t) = nullptr;
    void* task_ = nullptr;
    std::uint64_t generation_ = 0;
    std::size_t pending_ = 0;
    bool stop_ = false;
};

}  // namespace detail

/// Environments reset and stepped in parallel threads (file comment).
template <Environment Env>
class EnvBatch {
public:
    /// `count` copies of `prototype` on `threads` threads (the calling one included). Throws
    /// InvalidArgument unless count >= 1 and threads >= 1.
    EnvBatch(std::size_t count, const Env& prototype, std::size_t threads = 2)
        : EnvBatch(std::vector<Env>(check_count(count), prototype), threads) {}
    /// These environments on `threads` threads. Throws InvalidArgument unless there is at least
    /// one environment and threads >= 1.
    explicit EnvBatch(std::vector<Env> envs, std::size_t threads = 2)
        : envs_(std::move(envs)), pool_(check_threads(threads, envs_.size())) {}

    EnvBatch(const EnvBatch&) = delete;
    EnvBatch& operator=(const EnvBatch&) = delete;

    /// `count` seeds derived from `base` (`EnvRandom::derive_seed`).
    static std::vector<std::uint64_t> seeds(std::uint64_t base, std::size_t count) {
        std::vector<std::uint64_t> s(count);
        for (std::size_t k = 0; k < count; ++k) s[k] = EnvRandom::derive_seed(base, k);
        return s;
    }

    std::size_t size() const noexcept { return envs_.size(); }
    std::size_t threads() const noexcept { return pool_.parts(); }
    Env& env(std::size_t k) { return envs_.at(k); }
    const Env& env(std::size_t k) const { return envs_.at(k); }
    /// The last result of environment k.
    const StepResult& result(std::size_t k) const { return envs_.at(k).last(); }

    /// Resets environment k with seeds[k]. Throws InvalidArgument for a wrong number of seeds.
    void reset(std::span<const std::uint64_t> seeds) {
        check_size("EnvBatch::reset", "seeds.size()", seeds.size());
        auto task = [&](std::size_t part) {
            const auto [first, last] = range(part);
            for (std::size_t k = first; k < last; ++k) envs_[k].reset(seeds[k]);
        };
        pool_.run(task);
    }

    /// Steps environment k with actions[k]. Throws InvalidArgument for a wrong number of actions
    /// or a non-finite one and std::logic_error if an environment has no running episode, before
    /// any environment changes.
    void step(std::span<const double> actions) {
        check_size("EnvBatch::step", "actions.size()", actions.size());
        for (std::size_t k = 0; k < actions.size(); ++k) {
            if (!std::isfinite(actions[k]))
                detail::throw_invalid("EnvBatch::step", "actions[" + std::to_string(k) + "]", actions[k],
                                      "a finite acceleration in m/s^2");
            if (!envs_[k].running())
                throw std::logic_error("traad: EnvBatch::step: environment " + std::to_string(k) +
                                       " has no running episode (reset it first)");
        }
        auto task = [&](std::size_t part) {
            const auto [first, last] = range(part);
            for (std::size_t k = first; k < last; ++k) envs_[k].step(actions[k]);
        };
        pool_.run(task);
    }

private:
    static std::size_t check_count(std::size_t count) {
        if (count == 0) detail::throw_invalid("EnvBatch", "count", 0.0, "at least 1 environment");
        return count;
    }
    static std::size_t check_threads(std::size_t threads, std::size_t count) {
        if (count == 0) detail::throw_invalid("EnvBatch", "envs.size()", 0.0, "at least 1 environment");
        if (threads == 0) detail::throw_invalid("EnvBatch", "threads", 0.0, "at least 1");
        return threads;
    }
    void check_size(const char* context, const char* field, std::size_t n) const {
        if (n != envs_.size())
            detail::throw_invalid(context, field, static_cast<double>(n),
                                  "the number of environments (" + std::to_string(envs_.size()) + ")");
    }
    // The environments of one part: [⌊p n / P⌋, ⌊(p + 1) n / P⌋).
    std::pair<std::size_t, std::size_t> range(std::size_t part) const {
        const std::size_t n = envs_.size(), parts = pool_.parts();
        return {part * n / parts, (part + 1) * n / parts};
    }

    std::vector<Env> envs_;
    detail::WorkerPool pool_;
};

}  // namespace traad
