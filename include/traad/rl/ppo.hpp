#pragma once
/// \file
/// `Ppo<Env>`: proximal policy optimisation (Schulman et al. 2017) with CleanRL's
/// `ppo_continuous_action` defaults, over any `Environment`; with `enhancement.enabled` it is
/// the paper's DiffPPO (sample_enhancement.hpp). One iteration (`iterate`):
///
///     collect T = 2048 steps, GAE (γ 0.99, λ 0.95), batch (+ perturbed samples)  — on_policy.hpp
///     for epoch = 1 … 10: shuffle the M batch samples; for each minibatch of 64:
///         ρ = exp(log π_θ(a|o) − log π_old(a|o)),   Â = (A − mean A)/(std A + 10⁻⁸) in the minibatch
///         L_π = −mean min(ρ Â, clip(ρ, 1 − 0.2, 1 + 0.2) Â) − c_H H(π)
///         L_V = ½ mean (V(o) − R)²   (over the minibatch's critic samples)
///         one Adam step (lr 3e-4, ε 1e-5, linearly annealed to 0) on [θ_π, θ_v] against
///         L_π + c_V L_V with the global gradient norm clipped to 0.5
///
/// The clipped objective's gradient is ∂/∂θ of −min(·): −ρ Â ∂log π/∂θ where the unclipped
/// term is the smaller (or ρ is inside the clip range), 0 where the clip is active. Diagnostics
/// as CleanRL: approx KL = mean((ρ − 1) − log ρ), the clip fraction, entropy, explained
/// variance; the value loss is not clipped (SB3's default). Actor and critic are separate
/// networks under one gradient-norm clip, as in CleanRL; Adam is elementwise, so its two
/// instances (one per network, stepped together) are CleanRL's one optimiser over [θ_π, θ_v].

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/env/environment.hpp"
#include "traad/rl/adam.hpp"
#include "traad/rl/on_policy.hpp"

namespace traad {

/// PPO's settings beyond the shared ones (CleanRL / SB3 defaults).
struct PpoSettings {
    OnPolicySettings common{};             ///< rollout, GAE, networks, seed, enhancement
    std::size_t epochs = 10;               ///< passes over the batch per iteration
    std::size_t minibatch_size = 64;       ///< samples per Adam step
    double clip = 0.2;                     ///< ratio clip range ε_clip
    double learning_rate = 3e-4;           ///< Adam's lr at the start
    bool anneal_learning_rate = true;      ///< lr decays linearly to 0 over total_steps (CleanRL)
    double max_grad_norm = 0.5;            ///< global gradient-norm clip
    double value_coefficient = 0.5;        ///< c_V
    double entropy_coefficient = 0.0;      ///< c_H
    bool normalize_advantages = true;      ///< per minibatch

    void validate() const {
        constexpr const char* ctx = "PpoSettings";
        common.validate(ctx);
        if (epochs == 0) detail::throw_invalid(ctx, "epochs", 0.0, "at least 1");
        if (minibatch_size == 0) detail::throw_invalid(ctx, "minibatch_size", 0.0, "at least 1");
        detail::require_positive(ctx, "clip", clip);
        detail::require_positive(ctx, "learning_rate", learning_rate);
        detail::require_positive(ctx, "max_grad_norm", max_grad_norm);
        detail::require_non_negative(ctx, "value_coefficient", value_coefficient);
        detail::require_non_negative(ctx, "entropy_coefficient", entropy_coefficient);
    }
};

/// PPO / DiffPPO on an `Environment` (file comment). The environment given is the prototype of the
/// `settings.common.environments` copies the learner steps (it is not stepped itself).
template <Environment Env>
class Ppo {
public:
    explicit Ppo(const Env& env, PpoSettings settings = {})
        : settings_(validated(std::move(settings))),
          core_(env, settings_.common, "PpoSettings"),
          policy_optimizer_(static_cast<std::size_t>(core_.policy_parameters().size()), adam_settings()),
          critic_optimizer_(static_cast<std::size_t>(core_.critic_parameters().size()), adam_settings()) {
        gradient_.resize(core_.policy_parameters().size() + core_.critic_parameters().size());
    }

    /// One iteration: rollout, GAE, epochs of minibatch updates. Returns its curve row.
    IterationStats iterate() {
        return core_.iterate([this](IterationStats& stats) {
            if (settings_.anneal_learning_rate) {
                const double progress = static_cast<double>(core_.env_steps() - core_.real_samples()) /
                                        static_cast<double>(settings_.common.total_steps);
                const double lr = std::max(1e-12, settings_.learning_rate * (1.0 - progress));
                policy_optimizer_.set_learning_rate(lr);
                critic_optimizer_.set_learning_rate(lr);
            }
            update(stats);
        });
    }

    const PpoSettings& settings() const noexcept { return settings_; }
    const GaussianPolicy& policy() const noexcept { return core_.policy(); }
    const Eigen::VectorXd& policy_parameters() const noexcept { return core_.policy_parameters(); }
    const Eigen::VectorXd& critic_parameters() const noexcept { return core_.critic_parameters(); }
    const ObservationNormalizer& normalizer() const noexcept { return core_.normalizer(); }
    const OnPolicyCore<Env>& core() const noexcept { return core_; }

private:
    AdamSettings adam_settings() const { return AdamSettings{settings_.learning_rate, 0.9, 0.999, 1e-5}; }

    static PpoSettings validated(PpoSettings s) {
        s.validate();
        return s;
    }

    void update(IterationStats& stats) {
        RolloutBuffer& b = core_.buffer();
        const GaussianPolicy& policy = core_.policy();
        const auto m = static_cast<std::size_t>(b.batch_actions.cols());
        const auto p = core_.policy_parameters().size();
        const auto v = core_.critic_parameters().size();
        order_.resize(m);
        double clipped = 0.0;
        double ratios = 0.0;
        for (std::size_t epoch = 0; epoch < settings_.epochs; ++epoch) {
            std::iota(order_.begin(), order_.end(), std::size_t{0});
            shuffle_indices(order_, core_.rng());
            for (std::size_t begin = 0; begin < m; begin += settings_.minibatch_size) {
                const std::size_t n = std::min(settings_.minibatch_size, m - begin);
                gather(b, begin, n);
                gradient_.setZero();

                // Policy: clipped surrogate.
                log_prob_.resize(static_cast<Eigen::Index>(n));
                policy.log_prob(core_.policy_parameters(), mb_observations_, mb_actions_, policy_ws_, log_prob_);
                double mean_a = mb_advantages_.mean();
                double std_a = std::sqrt((mb_advantages_.array() - mean_a).square().mean());
                if (!settings_.normalize_advantages || n < 2) {
                    mean_a = 0.0;
                    std_a = 1.0;
                } else {
                    std_a += 1e-8;
                }
                weights_.resize(static_cast<Eigen::Index>(n));
                double surrogate = 0.0;
                for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(n); ++j) {
                    const double adv = (mb_advantages_(j) - mean_a) / std_a;
                    const double ratio = std::exp(log_prob_(j) - mb_log_probs_(j));
                    const double lo = 1.0 - settings_.clip;
                    const double hi = 1.0 + settings_.clip;
                    const double clipped_ratio = std::clamp(ratio, lo, hi);
                    const bool active = ratio * adv > clipped_ratio * adv;  // the clipped term is the min
                    surrogate += std::min(ratio * adv, clipped_ratio * adv);
                    // ∂(−min)/∂log π = −ρ Â where the unclipped term is selected, else 0.
                    weights_(j) = active ? 0.0 : -ratio * adv / static_cast<double>(n);
                    if (epoch + 1 == settings_.epochs) {
                        clipped += (ratio < lo || ratio > hi) ? 1.0 : 0.0;
                        ratios += 1.0;
                    }
                }
                policy.backward_log_prob(core_.policy_parameters(), mb_actions_, weights_, policy_ws_, gradient_.head(p));
                // Entropy bonus: ∂(−c_H H)/∂log σ_k = −c_H.
                gradient_.segment(p - static_cast<Eigen::Index>(policy.action_size()),
                                  static_cast<Eigen::Index>(policy.action_size()))
                    .array() -= settings_.entropy_coefficient;
                stats.policy_loss = -surrogate / static_cast<double>(n);

                // Critic on the minibatch's critic samples (the real ones unless train_critic).
                const Eigen::Index critic_n = critic_count_;
                if (critic_n > 0) {
                    stats.value_loss = core_.value_loss(core_.critic_parameters(), mb_observations_.leftCols(critic_n),
                                                        mb_returns_.head(critic_n), critic_ws_, gradient_.tail(v));
                    gradient_.tail(v) *= settings_.value_coefficient;
                }

                clip_gradient_norm(gradient_, settings_.max_grad_norm);  // over [θ_π, θ_v] together
                policy_optimizer_.step(core_.policy_parameters(), gradient_.head(p));
                critic_optimizer_.step(core_.critic_parameters(), gradient_.tail(v));
            }
        }
        // Diagnostics over the whole batch with the final parameters.
        log_prob_.resize(static_cast<Eigen::Index>(m));
        policy.log_prob(core_.policy_parameters(), b.batch_observations, b.batch_actions, policy_ws_, log_prob_);
        const Eigen::ArrayXd log_ratio = (log_prob_ - b.batch_log_probs).array();
        stats.approx_kl = ((log_ratio.exp() - 1.0) - log_ratio).mean();
        stats.clip_fraction = ratios > 0.0 ? clipped / ratios : 0.0;
        stats.entropy = policy.entropy(core_.policy_parameters());
    }

    // Copies minibatch samples order_[begin, begin + n) so that its critic samples come first.
    void gather(const RolloutBuffer& b, std::size_t begin, std::size_t n) {
        const auto rows = b.batch_observations.rows();
        mb_observations_.resize(rows, static_cast<Eigen::Index>(n));
        mb_actions_.resize(1, static_cast<Eigen::Index>(n));
        mb_log_probs_.resize(static_cast<Eigen::Index>(n));
        mb_advantages_.resize(static_cast<Eigen::Index>(n));
        mb_returns_.resize(static_cast<Eigen::Index>(n));
        Eigen::Index front = 0;
        Eigen::Index back = static_cast<Eigen::Index>(n);
        for (std::size_t j = 0; j < n; ++j) {
            const std::size_t s = order_[begin + j];
            const Eigen::Index at = s < b.critic_samples ? front++ : --back;
            const auto si = static_cast<Eigen::Index>(s);
            mb_observations_.col(at) = b.batch_observations.col(si);
            mb_actions_(0, at) = b.batch_actions(0, si);
            mb_log_probs_(at) = b.batch_log_probs(si);
            mb_advantages_(at) = b.batch_advantages(si);
            mb_returns_(at) = b.batch_returns(si);
        }
        critic_count_ = front;
    }

    PpoSettings settings_;
    OnPolicyCore<Env> core_;
    Adam policy_optimizer_;
    Adam critic_optimizer_;

    Eigen::VectorXd gradient_;  // [∂L/∂θ_π, ∂L/∂θ_v] of a minibatch
    std::vector<std::size_t> order_;
    Eigen::MatrixXd mb_observations_;
    Eigen::MatrixXd mb_actions_;
    Eigen::VectorXd mb_log_probs_;
    Eigen::VectorXd mb_advantages_;
    Eigen::VectorXd mb_returns_;
    Eigen::Index critic_count_ = 0;
    Eigen::VectorXd log_prob_;
    Eigen::VectorXd weights_;
    MlpWorkspace policy_ws_;
    MlpWorkspace critic_ws_;
};

}  // namespace traad
