#pragma once
/// \file
/// Traffic objectives and the rewards built from them, each with its hand-derived gradient.
///
/// An objective is a function of one step's outcome (`RewardInput`): the speeds v_i (m/s) of
/// the N vehicles of the lane after the step, their accelerations ā_i (m/s²) over the step,
/// the controlled vehicle's applied command u_t and its previous command u_{t−1} (m/s²), and
/// the policy's action a_t (m/s²: clipped to the action bounds, before any safety layer — the
/// environments' gate and safe-speed cap may replace it, u_t ≠ a_t then):
///
///     R_vel  = (1/N) Σ_i v_i                                          (m/s; the paper's traffic flow)
///     R_mpg  = 1/(1609 M) Σ_{i: g_i > 0} v_i / g_i,  g_i = g(v_i, ā_i)  (miles per gallon; FLOW counts
///              only vehicles that burn fuel, M of them; R_mpg = 0 when M = 0)
///     J      = |u_t − u_{t−1}|   or, squared,  (u_t − u_{t−1})²        (m/s², (m/s²)²; "jerk")
///     R_comb = α R_vel + β R_mpg − λ J                                (the paper; its authors' code:
///              α = β = 0.5, λ = 0.1, squared J)
///     R_des  = max(‖v* 1‖ − ‖v − v* 1‖, 0) / ‖v* 1‖                    (FLOW's desired_velocity, v* = 20 m/s,
///              or the ring's equilibrium speed of each episode: `DesiredVelocity::ring_equilibrium()`)
///     R_ring = η₂ mean(v) / v_ref − η |a_t|                           (FLOW's ring: η₂ = η = 4, v_ref = 20 m/s;
///              FLOW penalises the RL action, not the command SUMO applied)
///     R_spread = −σ,  σ = √((1/N) Σ_i (v_i − v̄)²), v̄ = (1/N) Σ_i v_i    (m/s; minus the lane's speed spread
///              at this step, what a wave-damping controller lowers; objectives/weighted_sum.hpp adds it
///              to another objective)
///
/// Gradients (w = the weight the caller accumulates with; g_v = ∂g/∂v, g_a = ∂g/∂a):
///
///     ∂R_vel/∂v_i = 1/N
///     ∂R_mpg/∂v_i = (1/g_i − v_i g_v/g_i²) / (1609 M),   ∂R_mpg/∂ā_i = −v_i g_a / (g_i² 1609 M)
///     ∂J/∂u_t = sign(u_t − u_{t−1})  or  2 (u_t − u_{t−1});   ∂J/∂u_{t−1} = −∂J/∂u_t
///     ∂R_des/∂v_i = −(v_i − v*) / (‖v − v* 1‖ ‖v* 1‖)   where the max is active
///     ∂R_ring/∂v_i = η₂ / (v_ref N),   ∂R_ring/∂a_t = −η sign(a_t)
///     ∂R_spread/∂v_i = −(v_i − v̄) / (N σ)   (the terms through v̄ sum to 0)
///
/// Kinks (the library's rules): sign(0) = 0, so |·| has zero derivative at 0 (J at u_t = u_{t−1},
/// R_ring at a_t = 0); R_des has zero gradient where the max is clipped (ties included) and where
/// v = v* 1 exactly (the norm's kink), R_spread where all speeds are equal (σ = 0); R_mpg inherits the fuel model's kinks (objectives/fuel.hpp)
/// and jumps where a vehicle's g crosses 0 (M changes). The gradients are exact elsewhere. The
/// mpg gradient is in gallons throughout (the authors' code multiplied ml/s by 3785 instead of
/// 0.000264172; traad's fuel models return gal/s directly).
///
/// Every objective offers `value(in)` for any scalar (double or a dual: the tests check the
/// hand-derived gradients against it) and `add_gradient(in, w, g)`, which adds w·∂R into `g`
/// and returns R; `value_and_gradient(objective, in, g)` resets `g` first.
///
/// Episode hook. An objective may also offer `begin_episode(const EpisodeStart&)` (concept
/// `EpisodeAware`); `TrafficEnv::reset` calls it with facts of the new episode's road before
/// the warm-up. `DesiredVelocity::ring_equilibrium()` takes its target from it; objectives
/// without the member are untouched.

#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/objectives/fuel.hpp"

namespace traad {

/// Metres per mile in R_mpg (the paper's and FLOW's 1609).
inline constexpr double metres_per_mile = 1609.0;

/// One step's outcome as the objectives see it; S is double or a dual.
template <class S>
struct RewardInput {
    std::span<const S> speed;         ///< v_i after the step, m/s (every vehicle of the lane)
    std::span<const S> acceleration;  ///< ā_i over the step, m/s² (same length as `speed`)
    S command{};                      ///< u_t, the controlled vehicle's applied command, m/s²
    S previous_command{};             ///< u_{t−1}, m/s²
    S action{};                       ///< a_t, the policy's action clipped to the bounds, before any safety layer, m/s²
};

/// ∂R with respect to every input of a `RewardInput` (same layout).
struct RewardGradient {
    std::vector<double> d_speed;         ///< ∂R/∂v_i, per m/s
    std::vector<double> d_acceleration;  ///< ∂R/∂ā_i, per m/s²
    double d_command = 0.0;              ///< ∂R/∂u_t, per m/s²
    double d_previous_command = 0.0;     ///< ∂R/∂u_{t−1}, per m/s²
    double d_action = 0.0;               ///< ∂R/∂a_t, per m/s²

    /// N vehicles, all entries 0; keeps capacity, so a reused gradient does not allocate.
    void reset(std::size_t n) {
        d_speed.assign(n, 0.0);
        d_acceleration.assign(n, 0.0);
        d_command = 0.0;
        d_previous_command = 0.0;
        d_action = 0.0;
    }
};

/// What `TrafficEnv::reset` tells an `EpisodeAware` objective about a new episode.
struct EpisodeStart {
    /// The IDM equilibrium speed (m/s) of the uniform flow of the episode's N vehicles evenly
    /// spread over the road's length ℓ (gap ℓ/N − l, `Idm::equilibrium_speed`); NaN on a road
    /// without a length (an open lane).
    double equilibrium_speed = std::numeric_limits<double>::quiet_NaN();
};

/// An objective with the episode hook `begin_episode(start)` (file comment).
template <class R>
concept EpisodeAware = requires(R& r, const EpisodeStart& start) { r.begin_episode(start); };

/// An objective of one step: `value(in)` for double and dual inputs, and `add_gradient(in, w, g)`
/// adding w·∂R into g (sized to the input by the caller) and returning R.
template <class R>
concept Objective = requires(const R& r, const RewardInput<double>& in, const RewardInput<Dual<double, 1>>& din,
                             RewardGradient& g) {
    { r.value(in) } -> std::convertible_to<double>;
    { r.value(din) } -> std::same_as<Dual<double, 1>>;
    { r.add_gradient(in, 1.0, g) } -> std::convertible_to<double>;
};

namespace detail {

// Throws InvalidArgument unless the input has N >= 1 vehicles and matching lengths.
template <class S>
void check_reward_input(std::string_view context, const RewardInput<S>& in) {
    if (in.speed.empty()) throw_invalid(context, "speed.size()", 0.0, "at least 1 vehicle");
    if (in.acceleration.size() != in.speed.size())
        throw_invalid(context, "acceleration.size()", static_cast<double>(in.acceleration.size()),
                      "speed.size() = " + std::to_string(in.speed.size()));
}

// Throws unless g can take the gradient of `in`.
inline void check_gradient_size(std::string_view context, const RewardGradient& g, std::size_t n) {
    if (g.d_speed.size() != n || g.d_acceleration.size() != n)
        throw_invalid(context, "gradient size", static_cast<double>(g.d_speed.size()),
                      "the number of vehicles (" + std::to_string(n) + "); call RewardGradient::reset(n)");
}

// sign(x) with sign(0) = 0.
inline double sign_of(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

// |x| with the library's kink rule (derivative 0 at 0), for doubles and duals.
template <class S>
S abs_of(const S& x) {
    using std::abs;
    return abs(x);
}

}  // namespace detail

/// R from `objective` and its full gradient in `g` (reset to the input's size first).
template <Objective R>
double value_and_gradient(const R& objective, const RewardInput<double>& in, RewardGradient& g) {
    g.reset(in.speed.size());
    return objective.add_gradient(in, 1.0, g);
}

/// R_vel: the mean speed of the lane, m/s.
struct MeanSpeed {
    template <class S>
    S value(const RewardInput<S>& in) const {
        detail::check_reward_input("MeanSpeed", in);
        S sum{};
        for (const S& v : in.speed) sum += v;
        return sum / static_cast<double>(in.speed.size());
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        detail::check_reward_input("MeanSpeed", in);
        detail::check_gradient_size("MeanSpeed", g, in.speed.size());
        const double inv_n = 1.0 / static_cast<double>(in.speed.size());
        double sum = 0.0;
        for (std::size_t i = 0; i < in.speed.size(); ++i) {
            sum += in.speed[i];
            g.d_speed[i] += weight * inv_n;
        }
        return sum * inv_n;
    }
};

/// R_mpg: the paper's miles per gallon, 1/(1609 M) Σ v_i/g_i over the M vehicles with g_i > 0.
template <FuelModel Fuel = PowerDemandFuel>
struct MilesPerGallon {
    Fuel fuel{};

    template <class S>
    S value(const RewardInput<S>& in) const {
        detail::check_reward_input("MilesPerGallon", in);
        S sum{};
        std::size_t counted = 0;
        for (std::size_t i = 0; i < in.speed.size(); ++i) {
            const S g = fuel.gallons_per_second(in.speed[i], in.acceleration[i]);
            if (!(value_of(g) > 0.0)) continue;  // FLOW: only vehicles that burn fuel count
            sum += in.speed[i] / g;
            ++counted;
        }
        if (counted == 0) return S(0.0);
        return sum / (metres_per_mile * static_cast<double>(counted));
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        detail::check_reward_input("MilesPerGallon", in);
        detail::check_gradient_size("MilesPerGallon", g, in.speed.size());
        std::size_t counted = 0;
        for (std::size_t i = 0; i < in.speed.size(); ++i)
            if (fuel.gallons_per_second(in.speed[i], in.acceleration[i]) > 0.0) ++counted;
        if (counted == 0) return 0.0;
        const double scale = 1.0 / (metres_per_mile * static_cast<double>(counted));
        double sum = 0.0;
        for (std::size_t i = 0; i < in.speed.size(); ++i) {
            const FuelPartials f = fuel.partials(in.speed[i], in.acceleration[i]);
            if (!(f.gallons_per_second > 0.0)) continue;
            const double v = in.speed[i];
            const double inv_g = 1.0 / f.gallons_per_second;
            sum += v * inv_g;
            g.d_speed[i] += weight * scale * (inv_g - v * f.d_speed * inv_g * inv_g);
            g.d_acceleration[i] += weight * scale * (-v * f.d_acceleration * inv_g * inv_g);
        }
        return sum * scale;
    }
};

/// The jerk penalty J = |u_t − u_{t−1}| (m/s²) or, with `squared`, (u_t − u_{t−1})² (m²/s⁴).
struct JerkPenalty {
    bool squared = true;  ///< the authors' code squared the action difference

    template <class S>
    S value(const RewardInput<S>& in) const {
        const S diff = in.command - in.previous_command;
        return squared ? S(diff * diff) : detail::abs_of(diff);
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        const double diff = in.command - in.previous_command;
        const double d = squared ? 2.0 * diff : detail::sign_of(diff);
        g.d_command += weight * d;
        g.d_previous_command -= weight * d;
        return squared ? diff * diff : std::abs(diff);
    }
};

/// The paper's R_comb = α R_vel + β R_mpg − λ J. The ablations set one weight to 0.
template <FuelModel Fuel = PowerDemandFuel>
class CombinedReward {
public:
    /// The authors' weights (as `paper()`).
    CombinedReward() : CombinedReward(0.5, 0.5, 0.1) {}
    /// Throws InvalidArgument unless α, β and λ are finite and >= 0.
    CombinedReward(double alpha, double beta, double lambda, bool squared_jerk = true, Fuel fuel = Fuel{})
        : alpha_(alpha), beta_(beta), lambda_(lambda), mpg_{std::move(fuel)}, jerk_{squared_jerk} {
        constexpr std::string_view ctx = "CombinedReward";
        detail::require_non_negative(ctx, "alpha", alpha);
        detail::require_non_negative(ctx, "beta", beta);
        detail::require_non_negative(ctx, "lambda", lambda);
    }

    /// The authors' weights: α = β = 0.5, λ = 0.1, squared action difference.
    static CombinedReward paper(Fuel fuel = Fuel{}) { return CombinedReward(0.5, 0.5, 0.1, true, std::move(fuel)); }
    /// The paper's ablations: one term dropped, the other weights as in `paper()`.
    static CombinedReward no_velocity(Fuel fuel = Fuel{}) { return CombinedReward(0.0, 0.5, 0.1, true, std::move(fuel)); }
    static CombinedReward no_fuel(Fuel fuel = Fuel{}) { return CombinedReward(0.5, 0.0, 0.1, true, std::move(fuel)); }
    static CombinedReward no_jerk(Fuel fuel = Fuel{}) { return CombinedReward(0.5, 0.5, 0.0, true, std::move(fuel)); }

    double alpha() const noexcept { return alpha_; }
    double beta() const noexcept { return beta_; }
    double lambda() const noexcept { return lambda_; }
    const MilesPerGallon<Fuel>& mpg() const noexcept { return mpg_; }
    const JerkPenalty& jerk() const noexcept { return jerk_; }

    template <class S>
    S value(const RewardInput<S>& in) const {
        S r = alpha_ * velocity_.value(in);
        if (beta_ != 0.0) r += beta_ * mpg_.value(in);  // a dropped term costs nothing
        r -= lambda_ * jerk_.value(in);
        return r;
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        double r = alpha_ * velocity_.add_gradient(in, weight * alpha_, g);
        if (beta_ != 0.0) r += beta_ * mpg_.add_gradient(in, weight * beta_, g);
        r -= lambda_ * jerk_.add_gradient(in, -weight * lambda_, g);
        return r;
    }

private:
    double alpha_, beta_, lambda_;
    MeanSpeed velocity_{};
    MilesPerGallon<Fuel> mpg_;
    JerkPenalty jerk_;
};

/// FLOW's `desired_velocity`: max(‖v* 1‖ − ‖v − v* 1‖, 0) / ‖v* 1‖, in [0, 1]. FLOW adds float32's
/// epsilon (1.2e-7) to the denominator against a zero target; traad requires v* > 0 instead.
/// The target is fixed, or (`ring_equilibrium()`) the equilibrium speed of each episode's road.
class DesiredVelocity {
public:
    /// Throws InvalidArgument unless the target speed v* (m/s) is finite and > 0.
    explicit DesiredVelocity(double target = 20.0) : target_(target) {
        detail::require_positive("DesiredVelocity", "target", target);
    }

    /// v* = f × the IDM equilibrium speed of the uniform flow on each episode's road (the ring's
    /// length is drawn per episode; f = `fraction`, 1 by default), set by `begin_episode` at every
    /// `TrafficEnv::reset`. Until the first reset there is no target: `value` and `add_gradient`
    /// throw std::logic_error. Throws InvalidArgument unless f is finite and > 0.
    static DesiredVelocity ring_equilibrium(double fraction = 1.0) {
        detail::require_positive("DesiredVelocity::ring_equilibrium", "fraction", fraction);
        DesiredVelocity r;
        r.target_ = std::numeric_limits<double>::quiet_NaN();
        r.follows_equilibrium_ = true;
        r.fraction_ = fraction;
        return r;
    }

    /// v*, m/s (NaN for `ring_equilibrium()` before the first episode).
    double target() const noexcept { return target_; }
    /// The target follows each episode's equilibrium speed (`ring_equilibrium()`).
    bool follows_equilibrium() const noexcept { return follows_equilibrium_; }

    /// The episode hook: with `ring_equilibrium(f)`, v* = f × start.equilibrium_speed; throws
    /// InvalidArgument (nothing changes) unless that is finite and > 0 (a road with a length on
    /// which the uniform flow moves). A fixed target ignores it.
    void begin_episode(const EpisodeStart& start) {
        if (!follows_equilibrium_) return;
        detail::require_positive("DesiredVelocity::ring_equilibrium", "equilibrium_speed (the target of the episode)",
                                 start.equilibrium_speed);
        target_ = fraction_ * start.equilibrium_speed;
    }

    template <class S>
    S value(const RewardInput<S>& in) const {
        detail::check_reward_input("DesiredVelocity", in);
        require_target();
        using std::sqrt;
        const double max_cost = target_ * std::sqrt(static_cast<double>(in.speed.size()));
        S sq{};
        for (const S& v : in.speed) sq += (v - target_) * (v - target_);
        const S cost = value_of(sq) > 0.0 ? S(sqrt(sq)) : S(0.0);  // the norm's kink: zero derivative
        return detail::max_of(S(0.0), S(max_cost - cost)) / max_cost;
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        detail::check_reward_input("DesiredVelocity", in);
        detail::check_gradient_size("DesiredVelocity", g, in.speed.size());
        require_target();
        const double max_cost = target_ * std::sqrt(static_cast<double>(in.speed.size()));
        double sq = 0.0;
        for (double v : in.speed) sq += (v - target_) * (v - target_);
        const double cost = std::sqrt(sq);
        const double margin = max_cost - cost;
        if (!(margin > 0.0)) return 0.0;
        if (cost > 0.0) {
            const double f = -weight / (cost * max_cost);
            for (std::size_t i = 0; i < in.speed.size(); ++i) g.d_speed[i] += f * (in.speed[i] - target_);
        }
        return margin / max_cost;
    }

private:
    void require_target() const {
        if (!(target_ > 0.0))
            throw std::logic_error(
                "traad: DesiredVelocity::ring_equilibrium: no target yet (TrafficEnv::reset sets it at every episode)");
    }

    double target_;
    bool follows_equilibrium_ = false;
    double fraction_ = 1.0;  // f of ring_equilibrium(f)
};

/// R_spread: minus the speed spread σ of the lane at this step, m/s (file comment).
struct SpeedSpread {
    template <class S>
    S value(const RewardInput<S>& in) const {
        using std::sqrt;
        const auto [mean, sq] = moments(in);
        const double n = static_cast<double>(in.speed.size());
        return value_of(sq) > 0.0 ? S(-sqrt(sq / n)) : S(0.0);  // σ's kink at equal speeds: zero derivative
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        const auto [mean, sq] = moments(in);
        detail::check_gradient_size("SpeedSpread", g, in.speed.size());
        if (!(sq > 0.0)) return 0.0;
        const double n = static_cast<double>(in.speed.size());
        const double sigma = std::sqrt(sq / n);
        const double f = -weight / (n * sigma);
        for (std::size_t i = 0; i < in.speed.size(); ++i) g.d_speed[i] += f * (in.speed[i] - mean);
        return -sigma;
    }

private:
    // v̄ and Σ_i (v_i − v̄)², after checking the input.
    template <class S>
    static std::pair<S, S> moments(const RewardInput<S>& in) {
        detail::check_reward_input("SpeedSpread", in);
        S mean{};
        for (const S& v : in.speed) mean += v;
        mean /= static_cast<double>(in.speed.size());
        S sq{};
        for (const S& v : in.speed) sq += (v - mean) * (v - mean);
        return {mean, sq};
    }
};

/// FLOW's reward on the ring (WaveAttenuationEnv): η₂ mean(v) / v_ref − η |a_t|, a_t the policy's
/// (clipped) action, not the applied command u_t (FLOW's compute_reward sees the RL action).
class WaveAttenuationReward {
public:
    /// Throws InvalidArgument unless η₂, η >= 0 and v_ref > 0 (all finite). Defaults are FLOW's.
    explicit WaveAttenuationReward(double speed_weight = 4.0, double reference_speed = 20.0,
                                   double action_weight = 4.0)
        : speed_weight_(speed_weight), reference_speed_(reference_speed), action_weight_(action_weight) {
        constexpr std::string_view ctx = "WaveAttenuationReward";
        detail::require_non_negative(ctx, "speed_weight", speed_weight);
        detail::require_positive(ctx, "reference_speed", reference_speed);
        detail::require_non_negative(ctx, "action_weight", action_weight);
    }

    template <class S>
    S value(const RewardInput<S>& in) const {
        return speed_weight_ / reference_speed_ * velocity_.value(in) - action_weight_ * detail::abs_of(in.action);
    }
    double add_gradient(const RewardInput<double>& in, double weight, RewardGradient& g) const {
        const double k = speed_weight_ / reference_speed_;
        const double mean = velocity_.add_gradient(in, weight * k, g);
        g.d_action -= weight * action_weight_ * detail::sign_of(in.action);
        return k * mean - action_weight_ * std::abs(in.action);
    }

private:
    double speed_weight_, reference_speed_, action_weight_;
    MeanSpeed velocity_{};
};

}  // namespace traad
