#pragma once
/// \file
/// `detail::VectorEnvBase`: what every `VectorEnv` shares, whatever holds its environments (B
/// environment objects in the generic one, B rings in structure-of-arrays form in the ring's
/// specialisation): the B-row outputs, the episode seeds and counters, the threads and their
/// slices, the checks of the input and the episode bookkeeping of a step (env/vector_env.hpp
/// says what each output means).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/core/worker_pool.hpp"

namespace traad::detail {

/// The outputs, seeds, threads and bookkeeping of a vector of B environments (file comment).
class VectorEnvBase {
public:
    /// Row-major B × O: row b is environment b's vector (a C-ordered (B, O) array, as numpy's).
    using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

    VectorEnvBase(const VectorEnvBase&) = delete;
    VectorEnvBase& operator=(const VectorEnvBase&) = delete;

    std::size_t size() const noexcept { return count_; }
    std::size_t threads() const noexcept { return pool_.parts(); }
    std::size_t observation_size() const noexcept { return observation_size_; }
    std::uint64_t seed() const noexcept { return seed_; }
    /// Whether `reset` has run (and no environment exception has happened since).
    bool running() const noexcept { return running_; }

    /// The seed of environment b's k-th episode (b counted from `first_environment()`).
    std::uint64_t episode_seed(std::size_t b, std::uint64_t k) const noexcept {
        return EnvRandom::derive_seed(EnvRandom::derive_seed(seed_, first_ + b), k);
    }
    /// The index of environment 0 in the whole vector this one is a slice of (0 by default).
    std::size_t first_environment() const noexcept { return first_; }
    /// Episodes environment b has started.
    std::uint64_t episodes_started(std::size_t b) const { return episodes_.at(b); }

    /// True when every environment's episode has just started (no step taken in it yet).
    bool at_episode_starts() const {
        for (std::size_t length : running_length_)
            if (length != 0) return false;
        return running_;
    }

    /// Row b: the observation environment b's next action acts on (after an auto-reset, the
    /// new episode's first).
    const RowMatrix& observations() const noexcept { return observations_; }
    /// Row b, where the last step ended b's episode: that episode's last observation o'.
    const RowMatrix& final_observations() const noexcept { return final_observations_; }
    /// Row b: ∂o'/∂a of b's last step (o' = the final observation when the episode ended).
    const RowMatrix& d_observation_d_action() const noexcept { return d_observation_d_action_; }
    const Eigen::VectorXd& rewards() const noexcept { return rewards_; }
    const Eigen::VectorXd& d_reward_d_action() const noexcept { return d_reward_d_action_; }
    /// ‖∂q'/∂a‖₂ of each environment's last step (q' = [x' v'] of every vehicle).
    const Eigen::VectorXd& state_gradient_norms() const noexcept { return state_gradient_norms_; }
    /// The actions of the last step, as given (before the environments' clip).
    const Eigen::VectorXd& actions() const noexcept { return actions_; }
    const std::vector<unsigned char>& terminated() const noexcept { return terminated_; }
    const std::vector<unsigned char>& truncated() const noexcept { return truncated_; }
    bool episode_ended(std::size_t b) const { return terminated_.at(b) != 0 || truncated_.at(b) != 0; }
    /// Σ r and the length (steps) of environment b's episode that ended in its last step.
    double finished_return(std::size_t b) const { return finished_return_.at(b); }
    std::size_t finished_length(std::size_t b) const { return finished_length_.at(b); }

protected:
    /// Throws InvalidArgument unless count >= 1, threads >= 1 and observation_size >= 1.
    VectorEnvBase(std::size_t count, std::uint64_t seed, std::size_t threads, std::size_t first,
                  std::size_t observation_size)
        : count_(check_count(count)),
          seed_(seed),
          first_(first),
          pool_(check_threads(threads, count)),
          observation_size_(observation_size) {
        if (observation_size_ == 0) throw_invalid("VectorEnv", "observation_size()", 0.0, "at least 1");
        const auto b = static_cast<Eigen::Index>(count);
        const auto o = static_cast<Eigen::Index>(observation_size_);
        observations_.setZero(b, o);
        final_observations_.setZero(b, o);
        d_observation_d_action_.setZero(b, o);
        rewards_.setZero(b);
        d_reward_d_action_.setZero(b);
        state_gradient_norms_.setZero(b);
        actions_.setZero(b);
        terminated_.assign(count, 0);
        truncated_.assign(count, 0);
        episodes_.assign(count, 0);
        running_return_.assign(count, 0.0);
        running_length_.assign(count, 0);
        finished_return_.assign(count, 0.0);
        finished_length_.assign(count, 0);
    }
    ~VectorEnvBase() = default;

    /// Runs reset_slice(part, first, last) on every slice: the vector runs afterwards.
    template <class ResetSlice>
    void reset_slices(ResetSlice&& reset_slice) {
        running_ = false;
        auto task = [&](std::size_t part) {
            const auto [first, last] = slice(part);
            reset_slice(part, first, last);
        };
        pool_.run(task);
        running_ = true;
    }

    /// `restart`'s check: one episode index per environment; they become the next episodes.
    void set_episodes(const std::vector<std::uint64_t>& episodes) {
        if (episodes.size() != count_)
            throw_invalid("VectorEnv::restart", "episodes.size()", static_cast<double>(episodes.size()),
                          "the number of environments (" + std::to_string(count_) + ")");
        episodes_.assign(episodes.begin(), episodes.end());
    }

    /// `step`'s checks (a running vector, one finite action per environment), before anything
    /// changes; then the actions are stored.
    void take_actions(const Eigen::Ref<const Eigen::VectorXd>& actions) {
        require_running("step");
        if (actions.size() != actions_.size())
            throw_invalid("VectorEnv::step", "actions.size()", static_cast<double>(actions.size()),
                          "the number of environments (" + std::to_string(count_) + ")");
        for (Eigen::Index b = 0; b < actions.size(); ++b)
            if (!std::isfinite(actions(b)))
                throw_invalid("VectorEnv::step", "actions[" + std::to_string(b) + "]", actions(b),
                              "a finite acceleration in m/s^2");
        actions_ = actions;
    }

    /// `step`: the checks of `take_actions`, then step_slice(part, first, last) on every slice.
    template <class StepSlice>
    void step_slices(const Eigen::Ref<const Eigen::VectorXd>& actions, StepSlice&& step_slice) {
        take_actions(actions);
        guarded([&](std::size_t part) {
            const auto [first, last] = slice(part);
            step_slice(part, first, last);
        });
    }

    /// `run_segment`'s loop: on each slice's thread, for t < steps, `actor` writes the slice's
    /// actions, `step_slice(part, first, last)` steps it, `record(part, b, t)` sees each b.
    template <class Actor, class StepSlice, class Record>
    void run_segment_slices(std::size_t steps, Actor& actor, StepSlice&& step_slice, Record& record) {
        require_running("run_segment");
        guarded([&](std::size_t part) {
            const auto [first, last] = slice(part);
            const auto f = static_cast<Eigen::Index>(first);
            const auto n = static_cast<Eigen::Index>(last - first);
            for (std::size_t t = 0; t < steps; ++t) {
                actor(part, first, last, t, Eigen::Ref<Eigen::VectorXd>(actions_.segment(f, n)));
                step_slice(part, first, last);
                for (std::size_t b = first; b < last; ++b) record(part, b, t);
            }
        });
    }

    /// Runs task(part) on every slice's thread; an exception leaves the vector needing a reset.
    template <class Task>
    void guarded(Task&& task) {
        try {
            pool_.run(task);
        } catch (...) {
            running_ = false;
            throw;
        }
    }

    void require_running(const char* who) const {
        if (!running_)
            throw std::logic_error(std::string("traad: VectorEnv::") + who + ": call reset first (and after an exception)");
    }

    /// Slice p of the environments: ⌊pB/P⌋ … ⌊(p+1)B/P⌋ − 1.
    std::pair<std::size_t, std::size_t> slice(std::size_t part) const {
        const std::size_t parts = pool_.parts();
        return {part * count_ / parts, (part + 1) * count_ / parts};
    }

    /// Environment b's episode starts: its seed is the next of its family.
    std::uint64_t next_episode_seed(std::size_t b) {
        running_return_[b] = 0.0;
        running_length_[b] = 0;
        return episode_seed(b, episodes_[b]++);
    }

    /// The bookkeeping of environment b's step: the flags and the episode's return and length
    /// (kept as finished when it ended). Returns whether the episode ended.
    bool record_step(std::size_t b, double reward, bool terminated, bool truncated) {
        rewards_(static_cast<Eigen::Index>(b)) = reward;
        // Written only when they change: the flags of 64 environments share one cache line, and
        // a store every step from each thread's slice makes the threads take it in turns (the
        // ring's vector of 64 on 2 threads: 4.6 against 7.1·10⁶ steps/s, bench/env_step).
        const unsigned char term = terminated ? 1 : 0, trunc = truncated ? 1 : 0;
        if (terminated_[b] != term) terminated_[b] = term;
        if (truncated_[b] != trunc) truncated_[b] = trunc;
        running_return_[b] += reward;
        ++running_length_[b];
        if (!(terminated || truncated)) return false;
        finished_return_[b] = running_return_[b];
        finished_length_[b] = running_length_[b];
        return true;
    }

    std::size_t count_;
    std::uint64_t seed_;
    std::size_t first_ = 0;  // the index of environment 0 in the whole vector
    WorkerPool pool_;
    std::size_t observation_size_;
    bool running_ = false;

    RowMatrix observations_, final_observations_, d_observation_d_action_;
    Eigen::VectorXd rewards_, d_reward_d_action_, state_gradient_norms_, actions_;
    std::vector<unsigned char> terminated_, truncated_;
    std::vector<std::uint64_t> episodes_;
    std::vector<double> running_return_, finished_return_;
    std::vector<std::size_t> running_length_, finished_length_;

private:
    static std::size_t check_count(std::size_t count) {
        if (count == 0) throw_invalid("VectorEnv", "count", 0.0, "at least 1 environment");
        return count;
    }
    static std::size_t check_threads(std::size_t threads, std::size_t count) {
        if (threads == 0) throw_invalid("VectorEnv", "threads", 0.0, "at least 1");
        return threads < count ? threads : count;
    }
};

}  // namespace traad::detail
