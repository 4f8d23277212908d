#pragma once
/// \file
/// `Adam` (Kingma & Ba 2015) on a flat parameter vector, and global gradient-norm clipping.
///
///     m ← β₁ m + (1 − β₁) g,   v ← β₂ v + (1 − β₂) g²,   t ← t + 1
///     θ ← θ − lr · (m / (1 − β₁ᵗ)) / (√(v / (1 − β₂ᵗ)) + ε)
///
/// ε = 1e-5 is CleanRL's and SB3's PPO setting (PyTorch's default is 1e-8). `step` minimises:
/// pass the gradient of the loss.
///
/// `clip_gradient_norm(g, c)` scales g by c/(‖g‖ + 10⁻⁶) when ‖g‖ > c (PyTorch's clip_grad_norm_ over
/// all parameters at once) and returns ‖g‖ before clipping.

#include <cmath>
#include <cstddef>

#include <Eigen/Core>

#include "traad/core/errors.hpp"

namespace traad {

/// Adam's hyper-parameters.
struct AdamSettings {
    double learning_rate = 3e-4;  ///< lr
    double beta1 = 0.9;           ///< β₁
    double beta2 = 0.999;         ///< β₂
    double epsilon = 1e-5;        ///< ε (CleanRL / SB3 PPO)
};

/// Adam's state for one parameter vector (file comment).
class Adam {
public:
    /// Throws InvalidArgument for lr <= 0, β outside [0, 1), ε <= 0 or a zero size.
    Adam(std::size_t parameters, AdamSettings settings = {}) : settings_(settings) {
        detail::require_positive("Adam", "learning_rate", settings.learning_rate);
        if (!(settings.beta1 >= 0.0 && settings.beta1 < 1.0))
            detail::throw_invalid("Adam", "beta1", settings.beta1, "a value in [0, 1)");
        if (!(settings.beta2 >= 0.0 && settings.beta2 < 1.0))
            detail::throw_invalid("Adam", "beta2", settings.beta2, "a value in [0, 1)");
        detail::require_positive("Adam", "epsilon", settings.epsilon);
        if (parameters == 0) detail::throw_invalid("Adam", "parameters", 0.0, "at least 1");
        m_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(parameters));
        v_ = m_;
    }

    /// One step of θ against the loss gradient g (same size as the constructor's).
    void step(Eigen::Ref<Eigen::VectorXd> theta, const Eigen::Ref<const Eigen::VectorXd>& gradient) {
        if (theta.size() != m_.size() || gradient.size() != m_.size())
            detail::throw_invalid("Adam::step", "theta.size()", static_cast<double>(theta.size()),
                                  "the optimiser's size " + std::to_string(m_.size()) + " (gradient too)");
        ++t_;
        m_ = settings_.beta1 * m_ + (1.0 - settings_.beta1) * gradient;
        v_ = settings_.beta2 * v_ + (1.0 - settings_.beta2) * gradient.cwiseAbs2();
        const double c1 = 1.0 - std::pow(settings_.beta1, static_cast<double>(t_));
        const double c2 = 1.0 - std::pow(settings_.beta2, static_cast<double>(t_));
        theta.array() -= settings_.learning_rate * (m_.array() / c1) / ((v_.array() / c2).sqrt() + settings_.epsilon);
    }

    /// Changes the learning rate (e.g. an annealing schedule); must stay > 0.
    void set_learning_rate(double lr) {
        detail::require_positive("Adam::set_learning_rate", "lr", lr);
        settings_.learning_rate = lr;
    }
    const AdamSettings& settings() const noexcept { return settings_; }
    std::size_t steps() const noexcept { return t_; }
    /// The first and second moment estimates (for a checkpoint).
    const Eigen::VectorXd& first_moment() const noexcept { return m_; }
    const Eigen::VectorXd& second_moment() const noexcept { return v_; }
    /// Restores the moments and the step count; throws unless the sizes match and v >= 0.
    void restore(const Eigen::Ref<const Eigen::VectorXd>& m, const Eigen::Ref<const Eigen::VectorXd>& v, std::size_t steps) {
        if (m.size() != m_.size() || v.size() != v_.size())
            detail::throw_invalid("Adam::restore", "m.size()", static_cast<double>(m.size()),
                                  "the optimiser's size " + std::to_string(m_.size()) + " (v too)");
        if (!(v.minCoeff() >= 0.0)) detail::throw_invalid("Adam::restore", "min(v)", v.minCoeff(), ">= 0");
        m_ = m;
        v_ = v;
        t_ = steps;
    }

private:
    AdamSettings settings_;
    Eigen::VectorXd m_;
    Eigen::VectorXd v_;
    std::size_t t_ = 0;
};

/// Scales g to norm `max_norm` if it is longer; returns ‖g‖ before. `max_norm` must be > 0.
inline double clip_gradient_norm(Eigen::Ref<Eigen::VectorXd> gradient, double max_norm) {
    detail::require_positive("clip_gradient_norm", "max_norm", max_norm);
    const double norm = gradient.norm();
    if (norm > max_norm) gradient *= max_norm / (norm + 1e-6);
    return norm;
}

}  // namespace traad
