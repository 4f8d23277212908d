#pragma once
/// \file
/// The imitation losses of behaviour cloning, on a batch of B predictions ŷ_n (the student's
/// accelerations, m/s²) and labels y_n, with the residual r_n = ŷ_n − y_n:
///
///     L1   L = (1/B) Σ_n |r_n|          ∂L/∂ŷ_n = sign(r_n) / B      (0 at r_n = 0)
///     L2   L = (1/B) Σ_n ½ r_n²         ∂L/∂ŷ_n = r_n / B
///
/// L1 is Learning by Cheating's choice (Chen et al. 2019: robust to the teacher's occasional
/// large commands, it fits the median); L2 fits the mean and is smooth at a zero residual. At the
/// kink of L1 the subgradient 0 is taken: a sample the student already matches exactly does
/// not pull the parameters.

#include <cmath>
#include <string>

#include <Eigen/Core>

#include "traad/core/errors.hpp"

namespace traad {

/// Which imitation loss (file comment).
enum class ImitationLoss {
    L1,  ///< mean |ŷ − y| (Learning by Cheating)
    L2,  ///< mean ½ (ŷ − y)²
};

/// L of the file comment; writes ∂L/∂ŷ into `gradient` (same size). Throws InvalidArgument when
/// the sizes differ or the batch is empty.
inline double imitation_loss(ImitationLoss loss, const Eigen::Ref<const Eigen::RowVectorXd>& prediction,
                             const Eigen::Ref<const Eigen::RowVectorXd>& target, Eigen::Ref<Eigen::RowVectorXd> gradient) {
    if (prediction.size() == 0) detail::throw_invalid("imitation_loss", "prediction.size()", 0.0, "at least 1 sample");
    if (target.size() != prediction.size() || gradient.size() != prediction.size())
        detail::throw_invalid("imitation_loss", "target.size()", static_cast<double>(target.size()),
                              "the prediction's size " + std::to_string(prediction.size()) + " (gradient too)");
    const double inv_b = 1.0 / static_cast<double>(prediction.size());
    double total = 0.0;
    for (Eigen::Index n = 0; n < prediction.size(); ++n) {
        const double r = prediction(n) - target(n);
        if (loss == ImitationLoss::L1) {
            total += std::abs(r);
            gradient(n) = r > 0.0 ? inv_b : (r < 0.0 ? -inv_b : 0.0);
        } else {
            total += 0.5 * r * r;
            gradient(n) = r * inv_b;
        }
    }
    return total * inv_b;
}

}  // namespace traad
