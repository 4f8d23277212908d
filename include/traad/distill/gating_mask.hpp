#pragma once
/// \file
/// `GatingMask`: in TrAAD the phase-1 teacher supervises the student's acceleration only where
/// the safety expert (IDM with the same leader, no noise; `StepInfo::expert_action`) does not
/// brake; where it brakes, the label is the expert's own command:
///
///     label = a_expert            if the mask is enabled and a_expert < threshold (the expert brakes)
///             a_teacher           otherwise
///
/// The same rule as the environment's `Gating` (env/environment.hpp), so a student trained with
/// the mask learns what a gated vehicle actually executes. Threshold 0 m/s² (the default): any
/// braking command of the expert is kept.

#include <cmath>

#include "traad/core/errors.hpp"
#include "traad/env/environment.hpp"

namespace traad {

/// The label rule of the file comment.
struct GatingMask {
    bool enabled = true;     ///< apply the rule (false: the teacher labels every state)
    double threshold = 0.0;  ///< m/s²: the expert brakes when a_expert < threshold

    /// The mask of an environment's gating settings.
    static GatingMask from(const Gating& g) { return GatingMask{g.enabled, g.threshold}; }

    /// Throws InvalidArgument for a NaN threshold (±∞ is allowed: never / always the expert).
    void validate(const char* context) const {
        if (std::isnan(threshold)) detail::throw_invalid(context, "mask.threshold", threshold, "a number");
    }

    /// True where the teacher supervises (the expert does not brake).
    bool teacher_supervises(double expert) const noexcept { return !(enabled && expert < threshold); }

    /// The label of the file comment, m/s².
    double label(double teacher, double expert) const noexcept {
        return teacher_supervises(expert) ? teacher : expert;
    }
};

}  // namespace traad
