#pragma once
/// \file
/// What PPO and TRPO share: the settings, the actor (`GaussianPolicy`) and critic (`Mlp`), the
/// fixed-length rollout of any `Environment`, GAE, and the training batch with the perturbed
/// samples of `SampleEnhancement`. One iteration of either algorithm is
///
///     collect T steps with π_old  →  V(s), V(s') by the critic  →  GAE  →  batch of the T real
///     samples (+ K perturbed ones per real one for Diff*)  →  the algorithm's update
///
/// Episodes. The first episode starts from `reset(derive_seed(seed, 0))`, the k-th from
/// `derive_seed(seed, k)`; an episode that ends inside a rollout is followed at once by the next
/// one, and a rollout continues the episode the previous one left running (fixed-length
/// rollouts; the time limit bootstraps, advantage.hpp). The policy's draws and the perturbation
/// offsets come from one `EnvRandom` seeded with `derive_seed(seed, 2⁶³)`, so a run is a
/// function of its settings: bit-for-bit reproducible on one machine and build.
///
/// Observations are optionally normalised (running statistics updated with every observation
/// the environment returns, before it is normalised), rewards optionally scaled (with ∂r/∂a by
/// the same factor), normalisation.hpp. Episode returns in the curve are always the raw ones.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/env/environment.hpp"
#include "traad/env/random.hpp"
#include "traad/rl/advantage.hpp"
#include "traad/rl/gaussian_policy.hpp"
#include "traad/rl/mlp.hpp"
#include "traad/rl/normalization.hpp"
#include "traad/rl/sample_enhancement.hpp"

namespace traad {

/// Settings shared by PPO and TRPO (defaults: CleanRL / SB3, REFERENCES.md).
struct OnPolicySettings {
    std::size_t total_steps = 1'000'000;        ///< environment steps of the whole run
    std::size_t steps_per_update = 2048;        ///< T: rollout length per iteration
    double gamma = 0.99;                        ///< discount γ
    double gae_lambda = 0.95;                   ///< GAE λ
    std::vector<std::size_t> hidden = {64, 64};  ///< hidden widths of the actor and of the critic
    double initial_log_std = 0.0;               ///< log σ at the start
    bool normalize_observations = false;        ///< running observation normalisation (clip ±10)
    bool scale_rewards = false;                 ///< divide rewards (and ∂r/∂a) by the discounted return's std
    std::uint64_t seed = 1;                     ///< the run's only seed
    SampleEnhancement enhancement{};            ///< DiffPPO / DiffTRPO when enabled

    /// Throws InvalidArgument naming the field.
    void validate(const char* context) const {
        if (steps_per_update == 0) detail::throw_invalid(context, "steps_per_update", 0.0, "at least 1");
        if (total_steps < steps_per_update)
            detail::throw_invalid(context, "total_steps", static_cast<double>(total_steps),
                                  ">= steps_per_update = " + std::to_string(steps_per_update));
        if (!(gamma >= 0.0 && gamma <= 1.0)) detail::throw_invalid(context, "gamma", gamma, "a value in [0, 1]");
        if (!(gae_lambda >= 0.0 && gae_lambda <= 1.0))
            detail::throw_invalid(context, "gae_lambda", gae_lambda, "a value in [0, 1]");
        for (std::size_t k = 0; k < hidden.size(); ++k)
            if (hidden[k] == 0) detail::throw_invalid(context, "hidden[" + std::to_string(k) + "]", 0.0, "a width >= 1");
        detail::require_finite(context, "initial_log_std", initial_log_std);
        enhancement.validate(context);
    }
};

/// One row of the learning curve.
struct IterationStats {
    std::size_t iteration = 0;         ///< 1, 2, …
    std::size_t env_steps = 0;         ///< environment steps so far (real samples only)
    std::size_t episodes = 0;          ///< episodes completed in this iteration's rollout
    double mean_return = std::nan("");  ///< mean raw return of those episodes (NaN if none ended)
    double mean_length = std::nan("");  ///< their mean length, steps
    std::size_t perturbed_samples = 0;  ///< Diff*: perturbed samples added to this batch
    double approx_kl = 0.0;            ///< KL(π_old ‖ π_new) estimate after the update
    double clip_fraction = 0.0;        ///< PPO: fraction of ratios outside 1 ± clip; TRPO: 0
    double policy_loss = 0.0;          ///< −surrogate after the update (last minibatch for PPO)
    double value_loss = 0.0;           ///< ½ mean (V − R)² of the critic's last pass
    double entropy = 0.0;              ///< H(π) per state
    double explained_variance = 0.0;   ///< 1 − Var[R − V]/Var[R] of the rollout's values before the update
    double steps_per_second = 0.0;     ///< wall-clock environment steps per second of the iteration
};

/// One fixed-length rollout plus the training batch built from it.
struct RolloutBuffer {
    // The T real steps, as the policy saw them (normalised observations, scaled rewards).
    Eigen::MatrixXd observations;       ///< o_t, O × T
    Eigen::MatrixXd next_observations;  ///< o'_t, O × T
    Eigen::MatrixXd actions;            ///< a_t as sampled (before the env's clip), 1 × T
    Eigen::VectorXd rewards;            ///< r_t
    Eigen::VectorXd reward_gradients;   ///< ∂r_t/∂a
    Eigen::MatrixXd next_observation_gradients;  ///< ∂o'_t/∂a, O × T
    Eigen::VectorXd state_gradient_norms;        ///< ‖∂q'_t/∂a‖₂
    std::vector<unsigned char> terminated;       ///< the step ended its episode by a collision
    std::vector<unsigned char> episode_end;      ///< terminated or truncated
    Eigen::VectorXd values;             ///< V(o_t)
    Eigen::VectorXd next_values;        ///< V(o'_t)
    Eigen::VectorXd advantages;         ///< A_t (GAE)

    // The batch the update trains on: the T real samples first, then the perturbed ones.
    Eigen::MatrixXd batch_observations;  ///< O × M
    Eigen::MatrixXd batch_actions;       ///< 1 × M
    Eigen::VectorXd batch_log_probs;     ///< log π_old(a | o)
    Eigen::VectorXd batch_advantages;    ///< A (real) or Ã (perturbed)
    Eigen::VectorXd batch_returns;       ///< A + V(o): the critic's target
    std::size_t critic_samples = 0;      ///< the first this many batch samples train the critic
};

/// The actor, the critic, the rollout and the batch of an on-policy learner (file comment).
template <Environment Env>
class OnPolicyCore {
public:
    /// Throws InvalidArgument for bad settings or an environment without observations.
    OnPolicyCore(Env& env, OnPolicySettings settings, const char* context)
        : env_(env),
          settings_(validated(std::move(settings), context)),
          observation_size_(env.observation_size()),
          normalizer_(observation_size_ == 0 ? 1 : observation_size_),
          reward_scaler_(settings_.gamma),
          rng_(EnvRandom::derive_seed(settings_.seed, std::uint64_t{1} << 63)) {
        if (observation_size_ == 0) detail::throw_invalid(context, "env.observation_size()", 0.0, "at least 1");
        policy_ = GaussianPolicy(Mlp(layer_sizes(1)));
        critic_ = Mlp(layer_sizes(1));
        policy_theta_ = policy_.initial_parameters(rng_, 0.01, settings_.initial_log_std);
        critic_theta_ = critic_.initial_parameters(rng_, std::numbers::sqrt2, 1.0);
        const auto o = static_cast<Eigen::Index>(observation_size_);
        const auto t = static_cast<Eigen::Index>(settings_.steps_per_update);
        RolloutBuffer& b = buffer_;
        b.observations.resize(o, t);
        b.next_observations.resize(o, t);
        b.actions.resize(1, t);
        b.rewards.resize(t);
        b.reward_gradients.resize(t);
        b.next_observation_gradients.resize(o, t);
        b.state_gradient_norms.resize(t);
        b.terminated.assign(settings_.steps_per_update, 0);
        b.episode_end.assign(settings_.steps_per_update, 0);
        b.values.resize(t);
        b.next_values.resize(t);
        b.advantages.resize(t);
        step_observation_.resize(o, 1);
        step_action_.resize(1);
    }

    const OnPolicySettings& settings() const noexcept { return settings_; }
    const GaussianPolicy& policy() const noexcept { return policy_; }
    const Mlp& critic() const noexcept { return critic_; }
    Eigen::VectorXd& policy_parameters() noexcept { return policy_theta_; }
    const Eigen::VectorXd& policy_parameters() const noexcept { return policy_theta_; }
    Eigen::VectorXd& critic_parameters() noexcept { return critic_theta_; }
    const Eigen::VectorXd& critic_parameters() const noexcept { return critic_theta_; }
    /// The observation normaliser (identity statistics unless `normalize_observations`).
    const ObservationNormalizer& normalizer() const noexcept { return normalizer_; }
    const RolloutBuffer& buffer() const noexcept { return buffer_; }
    RolloutBuffer& buffer() noexcept { return buffer_; }
    EnvRandom& rng() noexcept { return rng_; }
    std::size_t env_steps() const noexcept { return env_steps_; }

    /// One iteration, timed: `collect`, then `update(stats)` (the algorithm's own step, which
    /// fills the update part of the stats). Returns the curve row.
    template <class Update>
    IterationStats iterate(Update&& update) {
        const auto start = std::chrono::steady_clock::now();
        IterationStats stats;
        stats.iteration = ++iterations_;
        collect(stats);
        stats.env_steps = env_steps_;
        update(stats);
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        stats.steps_per_second = seconds > 0.0 ? static_cast<double>(settings_.steps_per_update) / seconds : 0.0;
        return stats;
    }

    /// Collects one rollout, evaluates the critic, runs GAE and builds the batch; fills the
    /// rollout part of `stats` (episodes, returns, explained variance, perturbed samples).
    void collect(IterationStats& stats) {
        collect_rollout(stats);
        evaluate_critic();
        generalized_advantages(buffer_.rewards, buffer_.values, buffer_.next_values, buffer_.terminated,
                               buffer_.episode_end, settings_.gamma, settings_.gae_lambda, buffer_.advantages);
        stats.explained_variance = explained_variance();
        build_batch();
        stats.perturbed_samples = static_cast<std::size_t>(buffer_.batch_actions.cols()) - settings_.steps_per_update;
    }

    /// ½ mean (V(o) − R)² and its gradient (added to `gradient`) over the batch columns
    /// `columns` of `observations`/`returns`, for the critic parameters θ_v.
    double value_loss(const Eigen::Ref<const Eigen::VectorXd>& theta, const Eigen::Ref<const Eigen::MatrixXd>& observations,
                      const Eigen::Ref<const Eigen::VectorXd>& returns, MlpWorkspace& ws,
                      Eigen::Ref<Eigen::VectorXd> gradient) const {
        const Eigen::MatrixXd& v = critic_.forward(theta, observations, ws);
        const double n = static_cast<double>(returns.size());
        value_residual_ = v - returns.transpose();
        critic_.backward(theta, value_residual_ / n, ws, gradient);
        return 0.5 * value_residual_.squaredNorm() / n;
    }

private:
    static OnPolicySettings validated(OnPolicySettings s, const char* context) {
        s.validate(context);
        return s;
    }

    std::vector<std::size_t> layer_sizes(std::size_t outputs) const {
        std::vector<std::size_t> sizes{observation_size_};
        sizes.insert(sizes.end(), settings_.hidden.begin(), settings_.hidden.end());
        sizes.push_back(outputs);
        return sizes;
    }

    // Normalises a raw observation (updating the statistics first when enabled) into `out`.
    void observe(const std::vector<double>& raw, Eigen::Ref<Eigen::MatrixXd> out) {
        const Eigen::Map<const Eigen::MatrixXd> o(raw.data(), static_cast<Eigen::Index>(raw.size()), 1);
        if (static_cast<std::size_t>(raw.size()) != observation_size_)
            detail::throw_invalid("OnPolicyCore", "observation.size()", static_cast<double>(raw.size()),
                                  "env.observation_size() = " + std::to_string(observation_size_));
        if (!settings_.normalize_observations) {
            out = o;
            return;
        }
        normalizer_.update(o);
        normalizer_.normalize(o, out);
    }

    void start_episode() {
        const StepResult& r = env_.reset(EnvRandom::derive_seed(settings_.seed, episodes_started_++));
        observe(r.observation, step_observation_);
        episode_return_ = 0.0;
        episode_length_ = 0;
    }

    void collect_rollout(IterationStats& stats) {
        if (!env_.running()) start_episode();
        RolloutBuffer& b = buffer_;
        double return_sum = 0.0;
        double length_sum = 0.0;
        std::size_t episodes = 0;
        for (std::size_t k = 0; k < settings_.steps_per_update; ++k) {
            const auto t = static_cast<Eigen::Index>(k);
            b.observations.col(t) = step_observation_.col(0);
            policy_.sample(policy_theta_, step_observation_, step_ws_, rng_, step_action_);
            b.actions(0, t) = step_action_(0);
            const StepResult& r = env_.step(step_action_(0));
            episode_return_ += r.reward;
            ++episode_length_;
            const bool end = r.terminated || r.truncated;
            double scale = 1.0;
            if (settings_.scale_rewards) scale = reward_scaler_.observe(r.reward, end);
            b.rewards(t) = scale * r.reward;
            b.reward_gradients(t) = scale * r.d_reward_d_action;
            b.terminated[k] = r.terminated ? 1 : 0;
            b.episode_end[k] = end ? 1 : 0;
            double q_norm = 0.0;
            for (std::size_t i = 0; i < r.d_state_d_action.size(); ++i)
                q_norm += r.d_state_d_action.x[i] * r.d_state_d_action.x[i] + r.d_state_d_action.v[i] * r.d_state_d_action.v[i];
            b.state_gradient_norms(t) = std::sqrt(q_norm);
            const Eigen::Map<const Eigen::VectorXd> dobs(r.d_observation_d_action.data(),
                                                         static_cast<Eigen::Index>(r.d_observation_d_action.size()));
            observe(r.observation, b.next_observations.col(t));
            if (settings_.normalize_observations)
                normalizer_.scale_tangent(dobs, b.next_observation_gradients.col(t));
            else
                b.next_observation_gradients.col(t) = dobs;
            ++env_steps_;
            if (end) {
                return_sum += episode_return_;
                length_sum += static_cast<double>(episode_length_);
                ++episodes;
                start_episode();
            } else {
                step_observation_.col(0) = b.next_observations.col(t);
            }
        }
        stats.episodes = episodes;
        if (episodes > 0) {
            stats.mean_return = return_sum / static_cast<double>(episodes);
            stats.mean_length = length_sum / static_cast<double>(episodes);
        }
    }

    void evaluate_critic() {
        buffer_.values = critic_.forward(critic_theta_, buffer_.observations, rollout_ws_).row(0).transpose();
        buffer_.next_values = critic_.forward(critic_theta_, buffer_.next_observations, rollout_ws_).row(0).transpose();
    }

    double explained_variance() const {
        const Eigen::ArrayXd returns = (buffer_.advantages + buffer_.values).array();
        const double var_returns = (returns - returns.mean()).square().mean();
        if (!(var_returns > 0.0)) return 0.0;
        const Eigen::ArrayXd residual = returns - buffer_.values.array();
        return 1.0 - (residual - residual.mean()).square().mean() / var_returns;
    }

    // The T real samples, then SampleEnhancement's perturbed ones (sample_enhancement.hpp).
    void build_batch() {
        RolloutBuffer& b = buffer_;
        const SampleEnhancement& e = settings_.enhancement;
        const auto t_real = static_cast<Eigen::Index>(settings_.steps_per_update);
        // Which real samples get perturbed twins, and their offsets (drawn in sample order).
        offsets_.clear();
        sources_.clear();
        if (e.enabled) {
            for (Eigen::Index t = 0; t < t_real; ++t) {
                const double eps_max = e.max_offset(b.state_gradient_norms(t));
                if (!(eps_max > 0.0)) continue;
                for (std::size_t k = 0; k < e.samples_per_experience; ++k) {
                    offsets_.push_back(e.offset(eps_max, b.reward_gradients(t), rng_.uniform()));
                    sources_.push_back(t);
                }
            }
        }
        const auto m = t_real + static_cast<Eigen::Index>(offsets_.size());
        b.batch_observations.resize(b.observations.rows(), m);
        b.batch_actions.resize(1, m);
        b.batch_log_probs.resize(m);
        b.batch_advantages.resize(m);
        b.batch_returns.resize(m);
        b.batch_observations.leftCols(t_real) = b.observations;
        b.batch_actions.leftCols(t_real) = b.actions;
        b.batch_advantages.head(t_real) = b.advantages;
        b.batch_returns.head(t_real) = b.advantages + b.values;
        const auto extra = static_cast<Eigen::Index>(offsets_.size());
        if (extra > 0) {
            perturbed_next_.resize(b.observations.rows(), extra);
            for (Eigen::Index j = 0; j < extra; ++j) {
                const Eigen::Index t = sources_[static_cast<std::size_t>(j)];
                const double eps = offsets_[static_cast<std::size_t>(j)];
                b.batch_observations.col(t_real + j) = b.observations.col(t);
                b.batch_actions(0, t_real + j) = b.actions(0, t) + eps;
                perturbed_next_.col(j) = b.next_observations.col(t) + eps * b.next_observation_gradients.col(t);
            }
            const Eigen::MatrixXd& v_next = critic_.forward(critic_theta_, perturbed_next_, rollout_ws_);
            for (Eigen::Index j = 0; j < extra; ++j) {
                const Eigen::Index t = sources_[static_cast<std::size_t>(j)];
                const auto k = static_cast<std::size_t>(t);
                const double eps = offsets_[static_cast<std::size_t>(j)];
                const double dr = eps * b.reward_gradients(t);
                const double discount = b.terminated[k] ? 0.0 : settings_.gamma;
                const double a = e.advantage == SampleEnhancement::Advantage::CorrectedGae
                                     ? b.advantages(t) + dr + discount * (v_next(0, j) - b.next_values(t))
                                     : b.rewards(t) + dr + discount * v_next(0, j) - b.values(t);
                b.batch_advantages(t_real + j) = a;
                b.batch_returns(t_real + j) = a + b.values(t);
            }
        }
        policy_.log_prob(policy_theta_, b.batch_observations, b.batch_actions, rollout_ws_, b.batch_log_probs);
        b.critic_samples = static_cast<std::size_t>(e.enabled && e.train_critic ? m : t_real);
    }

    Env& env_;
    OnPolicySettings settings_;
    std::size_t observation_size_;
    ObservationNormalizer normalizer_;
    RewardScaler reward_scaler_;
    EnvRandom rng_;
    GaussianPolicy policy_;
    Mlp critic_;
    Eigen::VectorXd policy_theta_;
    Eigen::VectorXd critic_theta_;
    RolloutBuffer buffer_;

    std::uint64_t episodes_started_ = 0;
    double episode_return_ = 0.0;
    std::size_t episode_length_ = 0;
    std::size_t env_steps_ = 0;
    std::size_t iterations_ = 0;

    Eigen::MatrixXd step_observation_;  // the current (normalised) observation, O × 1
    Eigen::VectorXd step_action_;
    MlpWorkspace step_ws_;     // batch of 1: sampling
    MlpWorkspace rollout_ws_;  // batches of T and of the perturbed samples
    std::vector<double> offsets_;
    std::vector<Eigen::Index> sources_;
    Eigen::MatrixXd perturbed_next_;
    mutable Eigen::MatrixXd value_residual_;
};

/// Runs `learner.iterate()` until the next iteration would exceed `total_steps` environment
/// steps, calling `on_iteration(stats)` after each; returns the curve. `Learner` is `Ppo<Env>`
/// or `Trpo<Env>` (anything with `iterate()`, `settings().common` and `core().env_steps()`).
template <class Learner, class Callback>
std::vector<IterationStats> train(Learner& learner, Callback&& on_iteration) {
    std::vector<IterationStats> curve;
    const OnPolicySettings& s = learner.settings().common;
    while (learner.core().env_steps() + s.steps_per_update <= s.total_steps) {
        curve.push_back(learner.iterate());
        on_iteration(curve.back());
    }
    return curve;
}

/// `train` without a callback.
template <class Learner>
std::vector<IterationStats> train(Learner& learner) {
    return train(learner, [](const IterationStats&) {});
}

}  // namespace traad
