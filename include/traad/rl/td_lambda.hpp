#pragma once
/// \file
/// `td_lambda_targets`: the critic's regression targets of SHAC (Xu et al., ICLR 2022, eq. 8),
/// the λ-return of each step of one truncated window r_0 … r_{n−1}, bootstrapped by the
/// (target) critic's values V_{k+1} = V(o_{k+1}) of the states the steps reached:
///
///     G_{n−1} = r_{n−1} + γ V_n
///     G_k     = r_k + γ ((1 − λ) V_{k+1} + λ G_{k+1})              k = n − 2 … 0
///
/// which is the paper's (1 − λ) Σ_{l=1}^{n−k−1} λ^{l−1} G_k^{(l)} + λ^{n−k−1} G_k^{(n−k)} with the
/// l-step returns G_k^{(l)} = Σ_{j<l} γ^j r_{k+j} + γ^l V_{k+l}: the weight the infinite λ-return
/// would put on returns longer than the window goes to the longest one. A window that ends
/// with a termination passes V_n = 0 (nothing follows a collision); a time limit bootstraps.
#include <cstddef>
#include <span>
#include <string>

#include "traad/core/errors.hpp"

namespace traad {

/// G_0 … G_{n−1} of one window (file comment) into `targets`; `next_values` holds V_1 … V_n.
/// Throws InvalidArgument for sizes that differ, n = 0, or γ or λ outside [0, 1].
inline void td_lambda_targets(std::span<const double> rewards, std::span<const double> next_values, double gamma,
                              double lambda, std::span<double> targets) {
    constexpr const char* who = "td_lambda_targets";
    if (rewards.empty()) detail::throw_invalid(who, "rewards.size()", 0.0, ">= 1");
    if (next_values.size() != rewards.size() || targets.size() != rewards.size())
        detail::throw_invalid(who, "next_values.size()", static_cast<double>(next_values.size()),
                              "rewards.size() = " + std::to_string(rewards.size()) + " (targets too)");
    if (!(gamma >= 0.0 && gamma <= 1.0)) detail::throw_invalid(who, "gamma", gamma, "in [0, 1]");
    if (!(lambda >= 0.0 && lambda <= 1.0)) detail::throw_invalid(who, "lambda", lambda, "in [0, 1]");
    const std::size_t n = rewards.size();
    targets[n - 1] = rewards[n - 1] + gamma * next_values[n - 1];
    for (std::size_t k = n - 1; k-- > 0;)
        targets[k] = rewards[k] + gamma * ((1.0 - lambda) * next_values[k] + lambda * targets[k + 1]);
}

}  // namespace traad
