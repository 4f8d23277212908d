#pragma once
/// \file
/// Generalised advantage estimation (Schulman et al. 2016) on a fixed-length rollout whose
/// episodes may end inside it, either terminated (a collision: the value after it is 0) or
/// truncated by the time limit (the value after it is bootstrapped from V(s'), not set to 0):
///
///     δ_t = r_t + γ (1 − term_t) V(s'_t) − V(s_t)
///     A_t = δ_t + γ λ (1 − end_t) A_{t+1},     A_T = 0,     R_t = A_t + V(s_t)
///
/// where s'_t is the observation the step produced (for a truncated step the last one of its
/// episode, not the next episode's first), end_t = term_t or trunc_t, and the rollout's last
/// step bootstraps through V(s'_{T−1}) inside δ. Passing V(s'_t) for every step — rather than
/// V(s_{t+1}) — is what makes truncation exact.

#include <cstddef>
#include <string>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"

namespace traad {

/// Writes A_t (file comment) into `advantages`; every input has the rollout's length T.
/// `terminated[t]` and `episode_end[t]` are 0 or 1; γ and λ in [0, 1].
inline void generalized_advantages(const Eigen::Ref<const Eigen::VectorXd>& rewards,
                                   const Eigen::Ref<const Eigen::VectorXd>& values,
                                   const Eigen::Ref<const Eigen::VectorXd>& next_values,
                                   std::span<const unsigned char> terminated,
                                   std::span<const unsigned char> episode_end, double gamma, double lambda,
                                   Eigen::Ref<Eigen::VectorXd> advantages) {
    constexpr const char* ctx = "generalized_advantages";
    const Eigen::Index n = rewards.size();
    const auto expect = [&](const char* field, std::size_t size) {
        if (size != static_cast<std::size_t>(n))
            detail::throw_invalid(ctx, field, static_cast<double>(size),
                                  "the rollout length " + std::to_string(n) + " (rewards.size())");
    };
    expect("values.size()", static_cast<std::size_t>(values.size()));
    expect("next_values.size()", static_cast<std::size_t>(next_values.size()));
    expect("terminated.size()", terminated.size());
    expect("episode_end.size()", episode_end.size());
    expect("advantages.size()", static_cast<std::size_t>(advantages.size()));
    if (!(gamma >= 0.0 && gamma <= 1.0)) detail::throw_invalid(ctx, "gamma", gamma, "a value in [0, 1]");
    if (!(lambda >= 0.0 && lambda <= 1.0)) detail::throw_invalid(ctx, "lambda", lambda, "a value in [0, 1]");
    double next_advantage = 0.0;
    for (Eigen::Index t = n; t-- > 0;) {
        const auto k = static_cast<std::size_t>(t);
        const double bootstrap = terminated[k] ? 0.0 : gamma * next_values(t);
        const double delta = rewards(t) + bootstrap - values(t);
        const double carry = episode_end[k] ? 0.0 : gamma * lambda * next_advantage;
        advantages(t) = delta + carry;
        next_advantage = advantages(t);
    }
}

}  // namespace traad
