#pragma once
/// \file
/// The paper's gradient sample enhancement, which turns PPO and TRPO into DiffPPO and DiffTRPO.
/// From each real experience (s, a, r, s', ∂r/∂a, ∂s'/∂a) it builds K perturbed ones
///
///     ã = a + ε,   r̃ = r + ε ∂r/∂a,   õ' = o' + ε ∂o'/∂a,   |ε| ‖∂q'/∂a‖ ≤ δ
///
/// — first-order Taylor copies of the step, exact to O(ε²) because the environment's
/// gradients are exact. The paper leaves these choices open; ours, each an option:
///
/// 1. **The bound δ is on the traffic state** q' = [x' v'] (the paper's s'), so
///    ε_max = δ / ‖∂q'/∂a‖₂ in m/s² (on the figure-eight ‖∂q'/∂a‖ = dt while the action acts,
///    so δ = 0.1 allows ε up to 1 m/s²). The perturbed *observation* õ' then follows by the
///    chain rule through the environment's ∂o'/∂a (in the normalised space when observations
///    are normalised). Where ∂q'/∂a = 0 — the action was clipped at a bound or the safety
///    expert overrode it — no ε is bounded and no perturbed sample is made: locally the step
///    does not depend on the action, and a copy would only repeat the real sample.
/// 2. **ε is uniform in [−ε_max, ε_max]** (`Direction::Uniform`, the default: unbiased around
///    the real action, so the pair of samples measures the advantage's slope along a) or
///    `Direction::AlongRewardGradient`: |ε| uniform in [0, ε_max] with the sign of ∂r/∂a (all
///    extra samples lie uphill in the immediate reward; biased, offered to compare).
/// 3. **The advantage of a perturbed sample** (`Advantage::CorrectedGae`, the default) is the
///    real GAE advantage with its first TD term replaced,
///        Ã_t = A_t + (r̃ − r) + γ (1 − term_t) (V(õ') − V(o')),
///    i.e. GAE over the perturbed trajectory whose continuation after s̃' is approximated by
///    the real one — only the step the gradients describe changes. `Advantage::OneStepTd`
///    uses the perturbed step alone, Ã_t = r̃ + γ (1 − term_t) V(õ') − V(s_t) (lower variance,
///    more bias from the critic).
/// 5. **ã stays inside the action bounds**: ε is drawn from the part of [−ε_max, ε_max] that keeps
///    a + ε in [low, high] (the environment would clip a larger ã, and the Taylor copy would then
///    describe a step that cannot happen).
/// 4. **Log-probabilities are recomputed for ã** under the policy that collected the rollout
///    (π_old(ã|s), the denominator of PPO's ratio and TRPO's surrogate); the perturbed sample's
///    state is the real s. The critic learns from real samples only by default
///    (`train_critic = false`): its target is V(s), and s is not perturbed.
///
/// K = `samples_per_experience` (default 1: each real sample gets one perturbed twin). The
/// draws come from the trainer's seeded generator, so Diff runs are reproducible.

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "traad/core/errors.hpp"

namespace traad {

/// Options of the gradient sample enhancement (file comment); `enabled = false` is plain PPO/TRPO.
struct SampleEnhancement {
    enum class Direction { Uniform, AlongRewardGradient };
    enum class Advantage { CorrectedGae, OneStepTd };

    bool enabled = false;                     ///< make perturbed samples (DiffPPO / DiffTRPO)
    double delta = 0.1;                       ///< δ: bound on |ε| ‖∂q'/∂a‖ (m and m/s of the traffic state)
    std::size_t samples_per_experience = 1;   ///< K perturbed samples per real one
    Direction direction = Direction::Uniform;  ///< how ε is drawn
    Advantage advantage = Advantage::CorrectedGae;  ///< how a perturbed sample's advantage is formed
    bool train_critic = false;                ///< also fit V(s) to the perturbed returns Ã + V(s)

    /// Throws InvalidArgument (naming the field) unless δ is finite and > 0 and K >= 1 when enabled.
    void validate(const char* context) const {
        if (!enabled) return;
        detail::require_positive(context, "enhancement.delta", delta);
        if (samples_per_experience == 0)
            detail::throw_invalid(context, "enhancement.samples_per_experience", 0.0, "at least 1 when enabled");
    }

    /// ε_max = δ / ‖∂q'/∂a‖, or 0 where ∂q'/∂a = 0 (no perturbed sample).
    double max_offset(double state_gradient_norm) const {
        return state_gradient_norm > 0.0 ? delta / state_gradient_norm : 0.0;
    }

    /// ε from a uniform draw u in [0, 1) (file comment, choice 2), kept inside [lo, hi] — the
    /// offsets that leave ã = a + ε inside the action bounds (lo = low − a <= 0 <= hi = high − a):
    /// uniform over [max(−ε_max, lo), min(ε_max, hi)], or along ∂r/∂a over [0, min(ε_max, hi)]
    /// (or [max(−ε_max, lo), 0] when ∂r/∂a < 0).
    double offset(double max_offset_value, double lo, double hi, double reward_gradient, double u) const {
        const double from = std::max(-max_offset_value, std::min(lo, 0.0));
        const double to = std::min(max_offset_value, std::max(hi, 0.0));
        if (direction == Direction::AlongRewardGradient && reward_gradient != 0.0)
            return reward_gradient > 0.0 ? u * to : u * from;
        return from + u * (to - from);
    }
};

}  // namespace traad
