#pragma once
/// \file
/// `Shac<Env>`: short-horizon actor-critic (SHAC; Xu et al., "Accelerated Policy Learning with
/// Parallel Differentiable Simulation", ICLR 2022) on a `TrafficEnv`, the actor's gradient taken
/// through the simulator by `ClosedLoop` (env/closed_loop.hpp). With the critic off and the
/// horizon at least the episode's length it is BPTT over whole episodes (rl/episode_bptt.hpp).
///
/// One iteration on B copies of the prototype environment, each from where its episode stands
/// (an environment whose episode ended starts its next one, seed `derive_seed(derive_seed(seed,
/// b), k)` for its k-th episode, first):
///
///  1. Rollout (the observation statistics frozen): n_b <= h steps of a_k = μ_θ(õ_k) + σ ε_k,
///     õ = normalise(o), ε_k ~ N(0, 1) drawn before the window (the reparameterisation: an input
///     of the closed loop, not differentiated). A window ends early when its episode ends.
///  2. Actor (paper eq. 5): L_θ = −(1/Σ_b n_b) Σ_b J_b with
///         J_b = Σ_{k<n_b} γ^k r_k + γ^{n_b} V'(o_{n_b})        (no value after a collision),
///     V' the target critic. ∂J_b/∂θ is exact: `ClosedLoop::gradient` with the terminal
///     observation gradient γ^{n_b} ∂V'/∂o (the critic's input gradient through the normaliser,
///     whose clip has derivative 0). ‖∇L‖ is clipped at `max_gradient_norm`, then one Adam step.
///  3. Critic (eq. 7–8): targets G_k by TD(λ) over each window with V' (rl/td_lambda.hpp); then
///     `critic_iterations` passes, each over the rollout's steps shuffled into
///     `critic_minibatches` minibatches, of one Adam step on mean_k (V(õ_k) − G_k)² (its gradient
///     norm clipped at `max_gradient_norm` too).
///  4. Target critic: θ' ← α θ' + (1 − α) θ (α = `target_critic_alpha`).
///  5. The observation statistics take in every observation the steps returned.
///
/// Buffers have the rollout's full size B·h (unused columns of short windows masked out), so a
/// warm learner does not allocate. docs/rl.md lists the defaults and the choices.
///
/// Data-parallel runs (`settings.parallel`, rl/data_parallel.hpp; docs/mpi.md): rank r steps its
/// share of the B environments (each seeded and explored as in one process) and computes their
/// windows' actor gradients; `sum` adds the gradients (and the objective and episode counts) over
/// the ranks before the clip and Adam's step, and `gather` hands every rank every window's
/// columns, so the critic's targets, minibatches and the observation statistics are the
/// one-process ones on every rank. Only the grouping of the actor gradient's sum depends on the
/// rank count: K ranks agree with one process to rounding, amplified over the updates.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <optional>
#include <span>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/env/closed_loop.hpp"
#include "traad/rl/data_parallel.hpp"
#include "traad/env/environment.hpp"
#include "traad/env/random.hpp"
#include "traad/rl/adam.hpp"
#include "traad/rl/deterministic_policy.hpp"
#include "traad/rl/gaussian_policy.hpp"
#include "traad/rl/mlp.hpp"
#include "traad/rl/normalisation.hpp"
#include "traad/rl/policy_file.hpp"
#include "traad/rl/td_lambda.hpp"

namespace traad {

/// An `Environment` that `ClosedLoop` can differentiate (a `TrafficEnv`).
template <class E>
concept ClosedLoopEnvironment = Environment<E> && requires(const E& e) {
    e.state();
    e.noise();
    { e.previous_command() } -> std::convertible_to<double>;
    { e.total_steps() } -> std::convertible_to<std::size_t>;
};

/// SHAC's settings (defaults: the paper's, docs/rl.md; `validate` names a bad field).
struct ShacSettings {
    std::size_t horizon = 32;                        ///< h: steps per window
    std::size_t environments = 8;                    ///< B: environments per iteration
    double gamma = 0.99;                             ///< discount γ
    double lambda = 0.95;                            ///< TD(λ) of the critic's targets
    std::vector<std::size_t> actor_hidden = {64, 64};   ///< tanh hidden widths of μ_θ
    std::vector<std::size_t> critic_hidden = {64, 64};  ///< tanh hidden widths of V
    double actor_learning_rate = 2e-3;               ///< Adam, actor
    double critic_learning_rate = 2e-3;              ///< Adam, critic
    double adam_beta1 = 0.7;                         ///< β₁ of both Adams (the paper's)
    double adam_beta2 = 0.95;                        ///< β₂ of both Adams
    double max_gradient_norm = 1.0;                  ///< clip of ‖∇L‖ (actor and critic)
    bool critic = true;                              ///< false: no value term, no critic (BPTT)
    std::size_t critic_iterations = 16;              ///< passes over the rollout per iteration
    std::size_t critic_minibatches = 4;              ///< minibatches per pass; must divide B·h
    double target_critic_alpha = 0.2;                ///< α of θ' ← α θ' + (1 − α) θ
    double exploration_std = 0.0;                    ///< σ of the reparameterised action noise, m/s²
    double initial_action = 0.0;                     ///< the actor's output bias at the start, m/s²
    bool normalise_observations = true;              ///< running observation normalisation (clip ±10)
    std::uint64_t seed = 1;                          ///< the run's only seed
    DataParallel parallel{};                         ///< this process's share of a data-parallel run (one rank by default)

    /// Throws InvalidArgument naming the field.
    void validate(const char* context) const {
        if (horizon == 0) detail::throw_invalid(context, "horizon", 0.0, "at least 1 step");
        if (environments == 0) detail::throw_invalid(context, "environments", 0.0, "at least 1");
        parallel.validate(context, environments);
        if (!(gamma >= 0.0 && gamma <= 1.0)) detail::throw_invalid(context, "gamma", gamma, "a value in [0, 1]");
        if (!(lambda >= 0.0 && lambda <= 1.0)) detail::throw_invalid(context, "lambda", lambda, "a value in [0, 1]");
        for (std::size_t k = 0; k < actor_hidden.size(); ++k)
            if (actor_hidden[k] == 0)
                detail::throw_invalid(context, "actor_hidden[" + std::to_string(k) + "]", 0.0, "a width >= 1");
        for (std::size_t k = 0; k < critic_hidden.size(); ++k)
            if (critic_hidden[k] == 0)
                detail::throw_invalid(context, "critic_hidden[" + std::to_string(k) + "]", 0.0, "a width >= 1");
        detail::require_positive(context, "actor_learning_rate", actor_learning_rate);
        detail::require_positive(context, "critic_learning_rate", critic_learning_rate);
        if (!(adam_beta1 >= 0.0 && adam_beta1 < 1.0)) detail::throw_invalid(context, "adam_beta1", adam_beta1, "a value in [0, 1)");
        if (!(adam_beta2 >= 0.0 && adam_beta2 < 1.0)) detail::throw_invalid(context, "adam_beta2", adam_beta2, "a value in [0, 1)");
        detail::require_positive(context, "max_gradient_norm", max_gradient_norm);
        if (critic_iterations == 0) detail::throw_invalid(context, "critic_iterations", 0.0, "at least 1");
        if (critic_minibatches == 0 || (horizon * environments) % critic_minibatches != 0)
            detail::throw_invalid(context, "critic_minibatches", static_cast<double>(critic_minibatches),
                                  "a divisor of horizon x environments = " + std::to_string(horizon * environments));
        if (!(target_critic_alpha >= 0.0 && target_critic_alpha < 1.0))
            detail::throw_invalid(context, "target_critic_alpha", target_critic_alpha, "a value in [0, 1)");
        detail::require_non_negative(context, "exploration_std", exploration_std);
        detail::require_finite(context, "initial_action", initial_action);
    }
};

/// One iteration's numbers.
struct ShacIterationStats {
    std::size_t iteration = 0;          ///< 1, 2, …
    std::size_t env_steps = 0;          ///< environment steps so far (all environments, warm-ups excluded)
    std::size_t episodes = 0;           ///< episodes that ended in this iteration
    double mean_return = std::nan("");  ///< their mean raw return Σ r (NaN when none ended)
    double objective = 0.0;             ///< −L_θ = Σ_b J_b / Σ_b n_b before the update
    double gradient_norm = 0.0;         ///< ‖∇_θ L‖ before the clip
    double critic_loss = std::nan("");  ///< mean (V − G)² over the rollout before the critic's update (NaN without critic)
};

/// V(õ(o)) of a single raw observation and its gradient ∂V/∂o (through the normaliser, whose
/// clip has derivative 0) into `gradient`, for a critic `net` (one output) with parameters
/// `theta`; `ws`, `input`, `input_gradient` and `theta_scratch` are the caller's scratch. Throws
/// InvalidArgument unless o and `gradient` have the network's input size.
inline double value_and_observation_gradient(const Mlp& net, const Eigen::Ref<const Eigen::VectorXd>& theta,
                                             const ObservationNormaliser& normaliser, bool normalise,
                                             std::span<const double> o, MlpWorkspace& ws, Eigen::MatrixXd& input,
                                             Eigen::MatrixXd& input_gradient, Eigen::VectorXd& theta_scratch,
                                             std::span<double> gradient) {
    if (o.size() != net.input_size() || gradient.size() != o.size())
        detail::throw_invalid("value_and_observation_gradient", "o.size()", static_cast<double>(o.size()),
                              "the critic's input size " + std::to_string(net.input_size()) + " (gradient too)");
    const auto n = static_cast<Eigen::Index>(o.size());
    const Eigen::Map<const Eigen::VectorXd> raw(o.data(), n);
    input.resize(n, 1);
    if (normalise)
        normaliser.normalise(raw, input);
    else
        input.col(0) = raw;
    const double value = net.forward(theta, input, ws)(0, 0);
    theta_scratch.setZero(theta.size());
    const Eigen::Matrix<double, 1, 1> one = Eigen::Matrix<double, 1, 1>::Ones();
    net.backward(theta, one, ws, theta_scratch, &input_gradient);
    for (Eigen::Index j = 0; j < n; ++j) {
        double scale = 1.0;
        if (normalise) {
            const double inverse_std =
                1.0 / std::sqrt(normaliser.statistics().variance()[j] + ObservationNormaliser::variance_epsilon);
            const double z = (o[static_cast<std::size_t>(j)] - normaliser.statistics().mean()[j]) * inverse_std;
            scale = std::abs(z) < normaliser.clip() ? inverse_std : 0.0;
        }
        gradient[static_cast<std::size_t>(j)] = input_gradient(j, 0) * scale;
    }
    return value;
}

/// Short-horizon actor-critic through the simulator (file comment).
template <ClosedLoopEnvironment Env>
class Shac {
public:
    /// B copies of `prototype` (not stepped). Throws InvalidArgument for bad settings before
    /// anything is built.
    Shac(const Env& prototype, ShacSettings settings) : settings_(validated(std::move(settings))) {
        const std::size_t O = prototype.observation_size();
        const std::size_t B = settings_.environments, H = settings_.horizon;
        envs_.reserve(B);  // the loops point into envs_: it never reallocates
        for (std::size_t b = 0; b < B; ++b) envs_.push_back(prototype);
        loops_.reserve(B);
        for (std::size_t b = 0; b < B; ++b) loops_.emplace_back(envs_[b]);
        episodes_.assign(B, 0);
        episode_return_.assign(B, 0.0);
        window_steps_.assign(B, 0);
        terminated_.assign(B, 0);
        std::tie(first_env_, last_env_) = settings_.parallel.share(B);
        returns_.assign(B, 0.0);
        explore_.assign(B, std::vector<double>(settings_.exploration_std > 0.0 ? H : 0, 0.0));
        for (std::size_t b = 0; b < B; ++b) noise_rng_.emplace_back(EnvRandom::derive_seed(settings_.seed, (1ULL << 63) + 1 + b));

        rng_.seed(EnvRandom::derive_seed(settings_.seed, 1ULL << 63));
        std::vector<std::size_t> sizes{O};
        sizes.insert(sizes.end(), settings_.actor_hidden.begin(), settings_.actor_hidden.end());
        sizes.push_back(1);
        const GaussianPolicy gaussian{Mlp{sizes}};
        const double log_std = settings_.exploration_std > 0.0 ? std::log(settings_.exploration_std) : 0.0;
        SavedPolicy saved{gaussian, gaussian.initial_parameters(rng_, 0.01, log_std), settings_.normalise_observations,
                          ObservationNormaliser{O}};
        saved.parameters[static_cast<Eigen::Index>(gaussian.mean_network().parameter_count()) - 1] = settings_.initial_action;
        actor_.emplace(std::move(saved));
        actor_adam_.emplace(actor().parameter_count(), adam_settings(settings_.actor_learning_rate));
        actor_gradient_.setZero(static_cast<Eigen::Index>(actor().parameter_count()));

        sizes = {O};
        sizes.insert(sizes.end(), settings_.critic_hidden.begin(), settings_.critic_hidden.end());
        sizes.push_back(1);
        critic_net_ = Mlp{sizes};
        critic_ = critic_net_.initial_parameters(rng_, std::numbers::sqrt2, 1.0);
        target_critic_ = critic_;
        critic_adam_.emplace(critic_net_.parameter_count(), adam_settings(settings_.critic_learning_rate));
        critic_gradient_.setZero(critic_.size());

        const auto columns = static_cast<Eigen::Index>(B * H);
        raw_next_.setZero(static_cast<Eigen::Index>(O), columns);
        observations_.setZero(static_cast<Eigen::Index>(O), columns);
        next_observations_.setZero(static_cast<Eigen::Index>(O), columns);
        rewards_.setZero(columns);
        next_values_.setZero(columns);
        values_.setZero(columns);
        targets_.setZero(columns);
        mask_.setZero(columns);
        order_.resize(B * H);
        const auto mb = columns / static_cast<Eigen::Index>(settings_.critic_minibatches);
        minibatch_observations_.setZero(static_cast<Eigen::Index>(O), mb);
        minibatch_output_gradient_.setZero(1, mb);
        terminal_gradient_.assign(O, 0.0);
    }
    Shac(const Shac&) = delete;  // the loops point into this object's environments
    Shac& operator=(const Shac&) = delete;

    const ShacSettings& settings() const noexcept { return settings_; }
    /// The actor (its parameters, normaliser and saved form).
    const DeterministicPolicy& actor() const noexcept { return *actor_; }
    /// The actor as a policy file (its log σ is log `exploration_std`, or 0 without exploration).
    const SavedPolicy& policy() const noexcept { return actor().saved(); }
    /// The critic's network and parameters, and the target critic's.
    const Mlp& critic_network() const noexcept { return critic_net_; }
    const Eigen::VectorXd& critic_parameters() const noexcept { return critic_; }
    const Eigen::VectorXd& target_critic_parameters() const noexcept { return target_critic_; }
    std::size_t env_steps() const noexcept { return env_steps_; }
    std::size_t iterations() const noexcept { return iteration_; }
    const Env& env(std::size_t b) const { return envs_.at(b); }

    /// One iteration (file comment).
    ShacIterationStats iterate() {
        const std::size_t B = settings_.environments, H = settings_.horizon;
        ShacIterationStats st;
        st.iteration = ++iteration_;
        double return_sum = 0.0;
        mask_.setZero();
        // 1. Rollout: this rank's environments (all of them in one process), then every rank's
        // columns into every rank.
        for (std::size_t b = first_env_; b < last_env_; ++b) {
            Env& env = envs_[b];
            if (!env.running()) {
                env.reset(EnvRandom::derive_seed(EnvRandom::derive_seed(settings_.seed, b), episodes_[b]++));
                episode_return_[b] = 0.0;
            }
            for (double& e : explore_[b]) e = settings_.exploration_std * noise_rng_[b].normal();
            returns_[b] = loops_[b].run(actor(), H, settings_.gamma, explore_[b]);
            const std::size_t n = loops_[b].steps();
            window_steps_[b] = n;
            terminated_[b] = env.last().terminated ? 1 : 0;
            for (std::size_t k = 0; k < n; ++k) {
                const auto c = column(b, k);
                rewards_[c] = loops_[b].reward(k);
                mask_[c] = 1.0;
                episode_return_[b] += rewards_[c];
                const std::span<const double> next = k + 1 < n ? loops_[b].observation(k + 1) : std::span<const double>(env.last().observation);
                raw_next_.col(c) = Eigen::Map<const Eigen::VectorXd>(next.data(), raw_next_.rows());
                normalise(loops_[b].observation(k), observations_.col(c));
                normalise(next, next_observations_.col(c));
            }
            if (!env.running()) {
                ++st.episodes;
                return_sum += episode_return_[b];
            }
        }
        if (settings_.parallel.distributed()) gather_rollout();
        for (std::size_t b = 0; b < B; ++b) env_steps_ += window_steps_[b];
        st.env_steps = env_steps_;

        // 2. Actor: the analytic gradient of the windows' returns plus the terminal values, summed
        // over this rank's environments, then over the ranks (with the episode counts).
        const double steps = mask_.sum();
        actor_gradient_.setZero();
        double objective = 0.0;
        for (std::size_t b = first_env_; b < last_env_; ++b) {
            const std::size_t n = window_steps_[b];
            double J = returns_[b];
            std::span<const double> terminal{};
            if (settings_.critic && !terminated_[b]) {
                const double w = std::pow(settings_.gamma, static_cast<double>(n));
                J += w * value_and_observation_gradient(critic_net_, target_critic_, actor_->normaliser(),
                                                        settings_.normalise_observations, envs_[b].last().observation,
                                                        value_ws_, value_input_, value_input_gradient_, value_scratch_,
                                                        terminal_gradient_);
                for (double& g : terminal_gradient_) g *= w;
                terminal = terminal_gradient_;
            }
            objective += J;
            loops_[b].gradient(actor(), actor_gradient_, terminal);
        }
        if (settings_.parallel.distributed()) {
            const auto P = static_cast<std::size_t>(actor_gradient_.size());
            sums_.resize(P + 3);
            std::copy(actor_gradient_.data(), actor_gradient_.data() + P, sums_.begin());
            sums_[P] = objective;
            sums_[P + 1] = static_cast<double>(st.episodes);
            sums_[P + 2] = return_sum;
            settings_.parallel.sum(sums_);
            std::copy(sums_.begin(), sums_.begin() + static_cast<std::ptrdiff_t>(P), actor_gradient_.data());
            objective = sums_[P];
            st.episodes = static_cast<std::size_t>(sums_[P + 1]);
            return_sum = sums_[P + 2];
        }
        if (st.episodes > 0) st.mean_return = return_sum / static_cast<double>(st.episodes);
        st.objective = objective / steps;
        actor_gradient_ *= -1.0 / steps;  // ∇L = −∇(Σ J_b)/Σ n_b
        st.gradient_norm = clip_gradient_norm(actor_gradient_, settings_.max_gradient_norm);
        actor_adam_->step(actor_->parameters(), actor_gradient_);

        // 3.–4. Critic and target critic.
        if (settings_.critic) {
            train_critic(st);
            target_critic_ = settings_.target_critic_alpha * target_critic_ + (1.0 - settings_.target_critic_alpha) * critic_;
        }
        // 5. Observation statistics.
        if (settings_.normalise_observations)
            for (std::size_t b = 0; b < B; ++b)
                if (window_steps_[b] > 0)
                    actor_->normaliser().update(
                        raw_next_.middleCols(column(b, 0), static_cast<Eigen::Index>(window_steps_[b])));
        return st;
    }

private:
    static ShacSettings validated(ShacSettings s) {
        s.validate("Shac");
        return s;
    }
    AdamSettings adam_settings(double lr) const {
        AdamSettings a;
        a.learning_rate = lr;
        a.beta1 = settings_.adam_beta1;
        a.beta2 = settings_.adam_beta2;
        return a;
    }
    Eigen::Index column(std::size_t b, std::size_t k) const noexcept {
        return static_cast<Eigen::Index>(b * settings_.horizon + k);
    }
    void normalise(std::span<const double> o, Eigen::Ref<Eigen::VectorXd> out) const {
        const Eigen::Map<const Eigen::VectorXd> raw(o.data(), static_cast<Eigen::Index>(o.size()));
        if (settings_.normalise_observations)
            actor().saved().normaliser.normalise(raw, out);
        else
            out = raw;
    }

    // Data-parallel: every rank's columns (environment b's H columns are b·H … b·H + H − 1, so
    // rank q's are one contiguous block of each array) and window facts into every rank. From
    // there on — the critic's targets and minibatches, the observation statistics — every rank
    // computes what one process would (rl/data_parallel.hpp).
    void gather_rollout() {
        const DataParallel& par = settings_.parallel;
        const std::size_t B = settings_.environments;
        const auto blocks = [&](std::size_t bytes_per_environment) {
            gather_bytes_.resize(par.ranks);
            for (std::size_t q = 0; q < par.ranks; ++q) {
                const auto [first, last] = DataParallel::share(B, q, par.ranks);
                gather_bytes_[q] = (last - first) * bytes_per_environment;
            }
            return std::span<const std::size_t>(gather_bytes_);
        };
        const auto columns = [&](auto& m) {  // rows × B·H (or B·H): one environment's H columns contiguous
            using Scalar = typename std::decay_t<decltype(m)>::Scalar;
            const std::size_t bytes = static_cast<std::size_t>(m.size()) * sizeof(Scalar);
            par.gather({reinterpret_cast<unsigned char*>(m.data()), bytes}, blocks(bytes / B));
        };
        columns(raw_next_);
        columns(observations_);
        columns(next_observations_);
        columns(rewards_);
        columns(mask_);
        par.gather({reinterpret_cast<unsigned char*>(window_steps_.data()), B * sizeof(std::size_t)},
                   blocks(sizeof(std::size_t)));
        par.gather({terminated_.data(), B}, blocks(1));
    }

    // TD(λ) targets with the target critic, then the critic's minibatch steps.
    void train_critic(ShacIterationStats& st) {
        const std::size_t B = settings_.environments, H = settings_.horizon;
        next_values_ = critic_net_.forward(target_critic_, next_observations_, critic_ws_).row(0).transpose();
        for (std::size_t b = 0; b < B; ++b) {
            const std::size_t n = window_steps_[b];
            if (n == 0) continue;
            const Eigen::Index c0 = column(b, 0);
            if (terminated_[b]) next_values_[c0 + static_cast<Eigen::Index>(n) - 1] = 0.0;  // nothing after a collision
            td_lambda_targets({rewards_.data() + c0, n}, {next_values_.data() + c0, n}, settings_.gamma,
                              settings_.lambda, {targets_.data() + c0, n});
        }
        values_ = critic_net_.forward(critic_, observations_, critic_ws_).row(0).transpose();
        st.critic_loss = ((values_ - targets_).array().square() * mask_.array()).sum() / mask_.sum();
        const std::size_t per = B * H / settings_.critic_minibatches;
        for (std::size_t pass = 0; pass < settings_.critic_iterations; ++pass) {
            std::iota(order_.begin(), order_.end(), std::size_t{0});
            shuffle_indices(order_, rng_);
            for (std::size_t m = 0; m < settings_.critic_minibatches; ++m) {
                double used = 0.0;
                for (std::size_t j = 0; j < per; ++j) {
                    const auto c = static_cast<Eigen::Index>(order_[m * per + j]);
                    minibatch_observations_.col(static_cast<Eigen::Index>(j)) = observations_.col(c);
                    used += mask_[c];
                }
                if (used == 0.0) continue;
                const Eigen::MatrixXd& v = critic_net_.forward(critic_, minibatch_observations_, minibatch_ws_);
                for (std::size_t j = 0; j < per; ++j) {  // ∂/∂V_j of mean_j (V_j − G_j)² over the used samples
                    const auto c = static_cast<Eigen::Index>(order_[m * per + j]);
                    minibatch_output_gradient_(0, static_cast<Eigen::Index>(j)) =
                        2.0 * mask_[c] * (v(0, static_cast<Eigen::Index>(j)) - targets_[c]) / used;
                }
                critic_gradient_.setZero();
                critic_net_.backward(critic_, minibatch_output_gradient_, minibatch_ws_, critic_gradient_);
                clip_gradient_norm(critic_gradient_, settings_.max_gradient_norm);
                critic_adam_->step(critic_, critic_gradient_);
            }
        }
    }

    ShacSettings settings_;
    std::vector<Env> envs_;
    std::vector<ClosedLoop<Env>> loops_;
    std::vector<std::uint64_t> episodes_;      // episodes started per environment
    std::vector<double> episode_return_;       // Σ r of each running episode
    std::vector<std::size_t> window_steps_;    // n_b of the last window
    std::vector<unsigned char> terminated_;    // the last window ended in a collision (1), bytes: gathered
    std::vector<double> returns_;              // Σ γ^k r_k of each window
    std::vector<std::vector<double>> explore_;  // σ ε_k of each environment's window
    std::vector<EnvRandom> noise_rng_;          // environment b's exploration noise
    EnvRandom rng_{1};                          // initial parameters, minibatch shuffles

    std::optional<DeterministicPolicy> actor_;  // set by the constructor
    std::optional<Adam> actor_adam_, critic_adam_;
    Eigen::VectorXd actor_gradient_;
    Mlp critic_net_;
    Eigen::VectorXd critic_, target_critic_, critic_gradient_;

    // The rollout, column b·h + k = environment b's step k (masked out beyond n_b).
    Eigen::MatrixXd raw_next_, observations_, next_observations_;
    Eigen::VectorXd rewards_, next_values_, values_, targets_, mask_;
    std::vector<std::size_t> order_;
    Eigen::MatrixXd minibatch_observations_, minibatch_output_gradient_;
    MlpWorkspace critic_ws_, minibatch_ws_, value_ws_;
    Eigen::MatrixXd value_input_, value_input_gradient_;
    Eigen::VectorXd value_scratch_;
    std::vector<double> terminal_gradient_;
    std::size_t env_steps_ = 0;
    std::size_t iteration_ = 0;
    std::size_t first_env_ = 0, last_env_ = 0;  // this rank's environments [first, last) (all in one process)
    std::vector<double> sums_;                  // the actor's gradient and counts, summed over the ranks
    std::vector<std::size_t> gather_bytes_;     // each rank's block of one gathered array
};

}  // namespace traad
