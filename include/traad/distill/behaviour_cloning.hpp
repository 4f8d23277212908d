#pragma once
/// \file
/// Behaviour cloning: fit a student f_θ to the pairs (o_n, y_n) of a `DistillDataset` by
/// minimising the imitation loss (distill/imitation_loss.hpp, L1 or L2) with Adam (rl/adam.hpp)
/// on shuffled minibatches:
///
///     for each epoch:  a permutation π of 0 … n−1 (EnvRandom(seed), Fisher–Yates)
///       for each minibatch M of `batch_size` consecutive π-indices (the last may be shorter):
///         g = ∂/∂θ (1/|M|) Σ_{m∈M} ℓ(f_θ(o_m) − y_m)     (Mlp::backward of ∂L/∂ŷ)
///         g ← clip(g, max_grad_norm)                       (when max_grad_norm > 0)
///         θ ← Adam(θ, g)
///
/// The learning rate decays linearly from `adam.learning_rate` to `final_learning_rate_fraction`
/// of it over all the minibatch steps. The fit starts from the student's current θ (a DAgger
/// refit is a warm start) with a fresh Adam state. Deterministic: the same student, data and
/// settings give bit-identical θ.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/distill/distill_dataset.hpp"
#include "traad/distill/imitation_loss.hpp"
#include "traad/distill/student.hpp"
#include "traad/core/random.hpp"
#include "traad/rl/adam.hpp"

namespace traad {

/// The fitting options (file comment).
struct CloningSettings {
    std::size_t epochs = 30;                   ///< passes over the dataset
    std::size_t batch_size = 64;               ///< samples per minibatch
    AdamSettings adam{1e-3};                   ///< lr 1e-3 (supervised regression), ε 1e-5
    double final_learning_rate_fraction = 0.1;  ///< lr at the last step / lr at the first, in (0, 1]
    double max_grad_norm = 0.0;                ///< global gradient-norm clip (0: off)
    ImitationLoss loss = ImitationLoss::L1;    ///< Learning by Cheating's
    std::uint64_t seed = 0;                    ///< the shuffles

    /// Throws InvalidArgument naming the field (epochs, batch_size >= 1; the Adam settings;
    /// the fraction in (0, 1]; max_grad_norm >= 0).
    void validate(const char* context) const {
        if (epochs == 0) detail::throw_invalid(context, "epochs", 0.0, "at least 1");
        if (batch_size == 0) detail::throw_invalid(context, "batch_size", 0.0, "at least 1");
        [[maybe_unused]] const Adam check(1, adam);
        if (!(final_learning_rate_fraction > 0.0 && final_learning_rate_fraction <= 1.0))
            detail::throw_invalid(context, "final_learning_rate_fraction", final_learning_rate_fraction,
                                  "a value in (0, 1]");
        detail::require_non_negative(context, "max_grad_norm", max_grad_norm);
    }
};

/// What a fit reports.
struct CloningStats {
    double first_epoch_loss = 0.0;  ///< mean minibatch loss of the first epoch
    double last_epoch_loss = 0.0;   ///< … of the last epoch
    std::size_t steps = 0;          ///< Adam steps taken
};

/// The mean imitation loss of `student` over `data` (no update), e.g. on held-out states.
inline double imitation_error(const MlpStudent& student, const DistillDataset& data, ImitationLoss loss) {
    if (data.empty()) detail::throw_invalid("imitation_error", "data.size()", 0.0, "at least 1 sample");
    if (data.input_size() != student.input_size())
        detail::throw_invalid("imitation_error", "data.input_size()", static_cast<double>(data.input_size()),
                              "the student's input size " + std::to_string(student.input_size()));
    const Eigen::RowVectorXd prediction = student.predict(data.inputs());
    const Eigen::Map<const Eigen::RowVectorXd> target(data.labels().data(), static_cast<Eigen::Index>(data.size()));
    Eigen::RowVectorXd gradient(prediction.size());
    return imitation_loss(loss, prediction, target, gradient);
}

/// Fits `student` to `data` (file comment). Throws InvalidArgument before anything changes for
/// bad settings, an empty dataset or a dataset of another input size.
inline CloningStats clone_behaviour(MlpStudent& student, const DistillDataset& data, const CloningSettings& settings) {
    constexpr const char* ctx = "clone_behaviour";
    settings.validate(ctx);
    if (data.empty()) detail::throw_invalid(ctx, "data.size()", 0.0, "at least 1 sample");
    if (data.input_size() != student.input_size())
        detail::throw_invalid(ctx, "data.input_size()", static_cast<double>(data.input_size()),
                              "the student's input size " + std::to_string(student.input_size()));
    const Mlp& net = student.network();
    Eigen::VectorXd& theta = student.parameters();
    Adam adam(net.parameter_count(), settings.adam);
    EnvRandom rng(settings.seed);
    const std::size_t n = data.size();
    const std::size_t batch = std::min(settings.batch_size, n);
    const std::size_t per_epoch = (n + batch - 1) / batch;
    const double total_steps = static_cast<double>(per_epoch * settings.epochs);
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), std::size_t{0});
    const auto inputs = data.inputs();
    Eigen::MatrixXd x(static_cast<Eigen::Index>(data.input_size()), static_cast<Eigen::Index>(batch));
    Eigen::RowVectorXd y(static_cast<Eigen::Index>(batch));
    Eigen::RowVectorXd dloss(static_cast<Eigen::Index>(batch));
    Eigen::VectorXd gradient(static_cast<Eigen::Index>(net.parameter_count()));
    MlpWorkspace ws;
    CloningStats stats;
    for (std::size_t epoch = 0; epoch < settings.epochs; ++epoch) {
        shuffle_indices(order, rng);
        double epoch_loss = 0.0;
        for (std::size_t start = 0; start < n; start += batch) {
            const auto b = static_cast<Eigen::Index>(std::min(batch, n - start));
            x.resize(Eigen::NoChange, b);
            y.resize(b);
            dloss.resize(b);
            for (Eigen::Index m = 0; m < b; ++m) {
                const auto idx = static_cast<Eigen::Index>(order[start + static_cast<std::size_t>(m)]);
                x.col(m) = inputs.col(idx);
                y(m) = data.labels()[static_cast<std::size_t>(idx)];
            }
            const Eigen::RowVectorXd prediction = net.forward(theta, x, ws).row(0);
            epoch_loss += imitation_loss(settings.loss, prediction, y, dloss);
            gradient.setZero();
            net.backward(theta, dloss, ws, gradient);
            if (settings.max_grad_norm > 0.0) clip_gradient_norm(gradient, settings.max_grad_norm);
            const double progress = static_cast<double>(stats.steps) / total_steps;
            adam.set_learning_rate(settings.adam.learning_rate *
                                   (1.0 - (1.0 - settings.final_learning_rate_fraction) * progress));
            adam.step(theta, gradient);
            ++stats.steps;
        }
        epoch_loss /= static_cast<double>(per_epoch);
        if (epoch == 0) stats.first_epoch_loss = epoch_loss;
        stats.last_epoch_loss = epoch_loss;
    }
    return stats;
}

}  // namespace traad
