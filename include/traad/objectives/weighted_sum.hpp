#pragma once
/// \file
/// `WeightedSum<A, B>`: R = R_A + κ R_B, two objectives of one step (objectives/rewards.hpp) added
/// with a fixed weight κ on the second, e.g. FLOW's desired_velocity with a speed-spread term,
///
///     WeightedSum<DesiredVelocity, SpeedSpread>{DesiredVelocity::ring_equilibrium(), SpeedSpread{}, κ}
///
/// Its gradient is ∂R_A + κ ∂R_B. The episode hook (`begin_episode`) exists when either part has
/// one and is forwarded to both; if a part refuses the episode, neither changes.

#include <utility>

#include "traad/core/errors.hpp"
#include "traad/objectives/rewards.hpp"

namespace traad {

template <Objective A, Objective B>
class WeightedSum {
public:
    /// Throws InvalidArgument unless κ (`weight`) is finite.
    WeightedSum(A first, B second, double weight)
        : first_(std::move(first)), second_(std::move(second)), weight_(weight) {
        detail::require_finite("WeightedSum", "weight", weight);
    }

    const A& first() const noexcept { return first_; }
    const B& second() const noexcept { return second_; }
    double weight() const noexcept { return weight_; }

    void begin_episode(const EpisodeStart& start)
        requires(EpisodeAware<A> || EpisodeAware<B>)
    {
        A first = first_;
        B second = second_;
        if constexpr (EpisodeAware<A>) first.begin_episode(start);
        if constexpr (EpisodeAware<B>) second.begin_episode(start);
        first_ = std::move(first);
        second_ = std::move(second);
    }

    template <class S>
    S value(const RewardInput<S>& in) const {
        return first_.value(in) + weight_ * second_.value(in);
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        const double first = first_.add_gradient(in, weight, g);
        return first + weight_ * second_.add_gradient(in, weight * weight_, g);
    }

private:
    A first_;
    B second_;
    double weight_;
};

}  // namespace traad
