#pragma once
/// \file
/// `detail::WorkerPool`: one task split into P parts, part 0 on the calling thread and parts
/// 1 … P − 1 on persistent workers started once (VectorEnv). A call hands the task to
/// the workers through one condition variable and waits for all parts; an exception thrown by a
/// part is rethrown after every part has finished (the first by part index).

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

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

}  // namespace traad
