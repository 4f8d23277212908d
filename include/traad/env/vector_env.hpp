#pragma once
/// \file
/// `VectorEnv<Env>`: B environments of one scenario stepped in lockstep by one call, their
/// outputs returned as B-row matrices (row b: environment b), with Gymnasium's same-step
/// auto-reset: when environment b's episode ends in a step, its row of `observations()` is the
/// first observation of its next episode and the last observation of the finished one is kept
/// in `final_observations()` (Gymnasium < 1.0's `final_observation` info).
///
///     traad::VectorEnv<traad::RingEnv<>> envs{traad::RingEnv<>{}, /*count=*/64, /*seed=*/1, /*threads=*/2};
///     envs.reset();
///     envs.step(actions);                         // B actions -> envs.rewards(), envs.observations(), …
///     envs.run_segment(T, actor, record);         // T steps, each thread owning its environments
///
/// Episodes. Environment b's k-th episode starts from `episode_seed(b, k)` =
/// derive_seed(derive_seed(seed, b), k); environments share nothing and each carries its own
/// random source, so every output is bit-identical for any number of threads.
///
/// Threads. The B environments are split into P contiguous slices (slice p: ⌊pB/P⌋ … ⌊(p+1)B/P⌋ − 1),
/// slice 0 on the calling thread, the others on workers started once. `step` hands one step to
/// the workers (one synchronisation per step, which on small VMs costs more than a ring step);
/// `run_segment` hands them a whole segment of T steps, in which each slice chooses its actions
/// (the caller's `actor`, e.g. a policy evaluated on the slice's observations as one
/// matrix-matrix product) and records its results without meeting the others: one
/// synchronisation per segment.
///
/// Per step and environment: the reward r, terminated (a collision) and truncated (the horizon),
/// ∂r/∂a, ∂o'/∂a (the observation the step produced, the final one when the episode ended) and
/// ‖∂q'/∂a‖₂ (q' = [x' v'], the traffic state's sensitivity to the action), and on an episode's
/// end its return (Σ r) and length. `step` validates its whole input first (size, finite
/// actions) and throws InvalidArgument or std::logic_error (before `reset`) before any
/// environment changes. An exception from an environment itself (a collision in a reset's
/// warm-up, a non-finite state) is rethrown after every slice finished; the vector must then be
/// `reset` before it steps again.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/worker_pool.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"

namespace traad {

/// B environments stepped in lockstep, outputs as B-row matrices (file comment).
template <Environment Env>
class VectorEnv {
public:
    /// Row-major B × O: row b is environment b's vector (a C-ordered (B, O) array, as numpy's).
    using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

    /// `count` copies of `prototype`, episodes seeded from `seed`, on `threads` threads (the
    /// calling one included; at most `count` are used). Throws InvalidArgument unless count >= 1,
    /// threads >= 1 and the environment has an observation. `first` makes the vector one slice of
    /// a larger one (a rank's environments in a data-parallel run, rl/data_parallel.hpp): its
    /// environment b is seeded as environment first + b of the whole.
    VectorEnv(const Env& prototype, std::size_t count, std::uint64_t seed, std::size_t threads = 1, std::size_t first = 0)
        : envs_(check_count(count), prototype),
          seed_(seed),
          first_(first),
          pool_(check_threads(threads, count)),
          observation_size_(prototype.observation_size()) {
        if (observation_size_ == 0) detail::throw_invalid("VectorEnv", "observation_size()", 0.0, "at least 1");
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

    VectorEnv(const VectorEnv&) = delete;
    VectorEnv& operator=(const VectorEnv&) = delete;

    std::size_t size() const noexcept { return envs_.size(); }
    std::size_t threads() const noexcept { return pool_.parts(); }
    std::size_t observation_size() const noexcept { return observation_size_; }
    ActionBounds action_bounds() const noexcept { return envs_.front().action_bounds(); }
    std::uint64_t seed() const noexcept { return seed_; }
    Env& env(std::size_t b) { return envs_.at(b); }
    const Env& env(std::size_t b) const { return envs_.at(b); }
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

    /// Starts every environment's next episode (the first after construction).
    void reset() {
        running_ = false;
        auto task = [this](std::size_t part) {
            const auto [first, last] = slice(part);
            for (std::size_t b = first; b < last; ++b) start_episode(b);
        };
        pool_.run(task);
        running_ = true;
    }

    /// Starts episode `episodes[b]` of every environment b (its seed `episode_seed(b, episodes[b])`),
    /// e.g. to continue a run from a checkpoint. Throws InvalidArgument for a wrong size.
    void restart(const std::vector<std::uint64_t>& episodes) {
        if (episodes.size() != envs_.size())
            detail::throw_invalid("VectorEnv::restart", "episodes.size()", static_cast<double>(episodes.size()),
                                  "the number of environments (" + std::to_string(envs_.size()) + ")");
        episodes_ = episodes;
        reset();
    }

    /// True when every environment's episode has just started (no step taken in it yet).
    bool at_episode_starts() const {
        for (std::size_t length : running_length_)
            if (length != 0) return false;
        return running_;
    }

    /// One step of every environment, actions[b] to environment b (m/s², clipped by the
    /// environment to its bounds). Throws before anything changes for a wrong size, a
    /// non-finite action, or no `reset` yet.
    void step(const Eigen::Ref<const Eigen::VectorXd>& actions) {
        require_running("step");
        if (actions.size() != actions_.size())
            detail::throw_invalid("VectorEnv::step", "actions.size()", static_cast<double>(actions.size()),
                                  "the number of environments (" + std::to_string(envs_.size()) + ")");
        for (Eigen::Index b = 0; b < actions.size(); ++b)
            if (!std::isfinite(actions(b)))
                detail::throw_invalid("VectorEnv::step", "actions[" + std::to_string(b) + "]", actions(b),
                                      "a finite acceleration in m/s^2");
        actions_ = actions;
        guarded([this](std::size_t part) {
            const auto [first, last] = slice(part);
            for (std::size_t b = first; b < last; ++b) step_one(b, actions_(static_cast<Eigen::Index>(b)));
        });
    }

    /// `steps` steps of every environment, each slice on its own thread for the whole segment.
    /// Before step t of slice [first, last): `actor(part, first, last, t, actions)` writes the
    /// slice's actions into `actions` (an `Eigen::Ref<Eigen::VectorXd>` of last − first values)
    /// from `observations().middleRows(first, last − first)`; after it, `record(part, b, t)` is
    /// called for each b of the slice, in order, and may read row b of every output. The
    /// callbacks of different parts run concurrently: each must touch only its part's data.
    template <class Actor, class Record>
    void run_segment(std::size_t steps, Actor&& actor, Record&& record) {
        require_running("run_segment");
        guarded([&](std::size_t part) {
            const auto [first, last] = slice(part);
            const auto f = static_cast<Eigen::Index>(first);
            const auto n = static_cast<Eigen::Index>(last - first);
            for (std::size_t t = 0; t < steps; ++t) {
                actor(part, first, last, t, Eigen::Ref<Eigen::VectorXd>(actions_.segment(f, n)));
                for (std::size_t b = first; b < last; ++b) {
                    step_one(b, actions_(static_cast<Eigen::Index>(b)));
                    record(part, b, t);
                }
            }
        });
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

private:
    static std::size_t check_count(std::size_t count) {
        if (count == 0) detail::throw_invalid("VectorEnv", "count", 0.0, "at least 1 environment");
        return count;
    }
    static std::size_t check_threads(std::size_t threads, std::size_t count) {
        if (threads == 0) detail::throw_invalid("VectorEnv", "threads", 0.0, "at least 1");
        return threads < count ? threads : count;
    }
    void require_running(const char* who) const {
        if (!running_)
            throw std::logic_error(std::string("traad: VectorEnv::") + who + ": call reset first (and after an exception)");
    }
    std::pair<std::size_t, std::size_t> slice(std::size_t part) const {
        const std::size_t n = envs_.size(), parts = pool_.parts();
        return {part * n / parts, (part + 1) * n / parts};
    }

    // Runs task on the pool; an exception leaves the vector needing a reset.
    template <class Task>
    void guarded(Task&& task) {
        try {
            pool_.run(task);
        } catch (...) {
            running_ = false;
            throw;
        }
    }

    void copy_row(const std::vector<double>& from, RowMatrix& to, std::size_t b) {
        for (std::size_t k = 0; k < observation_size_; ++k)
            to(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(k)) = from[k];
    }

    void start_episode(std::size_t b) {
        const StepResult& r = envs_[b].reset(episode_seed(b, episodes_[b]++));
        copy_row(r.observation, observations_, b);
        running_return_[b] = 0.0;
        running_length_[b] = 0;
    }

    void step_one(std::size_t b, double action) {
        const StepResult& r = envs_[b].step(action);
        const auto row = static_cast<Eigen::Index>(b);
        rewards_(row) = r.reward;
        d_reward_d_action_(row) = r.d_reward_d_action;
        double q = 0.0;
        for (std::size_t i = 0; i < r.d_state_d_action.size(); ++i)
            q += r.d_state_d_action.x[i] * r.d_state_d_action.x[i] + r.d_state_d_action.v[i] * r.d_state_d_action.v[i];
        state_gradient_norms_(row) = std::sqrt(q);
        copy_row(r.d_observation_d_action, d_observation_d_action_, b);
        terminated_[b] = r.terminated ? 1 : 0;
        truncated_[b] = r.truncated ? 1 : 0;
        running_return_[b] += r.reward;
        ++running_length_[b];
        if (r.terminated || r.truncated) {
            copy_row(r.observation, final_observations_, b);
            finished_return_[b] = running_return_[b];
            finished_length_[b] = running_length_[b];
            start_episode(b);
        } else {
            copy_row(r.observation, observations_, b);
        }
    }

    std::vector<Env> envs_;
    std::uint64_t seed_;
    std::size_t first_ = 0;  // the index of environment 0 in the whole vector
    detail::WorkerPool pool_;
    std::size_t observation_size_;
    bool running_ = false;

    RowMatrix observations_, final_observations_, d_observation_d_action_;
    Eigen::VectorXd rewards_, d_reward_d_action_, state_gradient_norms_, actions_;
    std::vector<unsigned char> terminated_, truncated_;
    std::vector<std::uint64_t> episodes_;
    std::vector<double> running_return_, finished_return_;
    std::vector<std::size_t> running_length_, finished_length_;
};

}  // namespace traad
