#pragma once
/// \file
/// The Intelligent Driver Model (Treiber, Hennecke & Helbing 2000), the paper's car-following
/// model, with its hand-derived partials.
///
///     a_IDM = a (1 − (v/v0)^δ − (s*/s)²),   s* = s0 + I,   I = v T + v (v − v_l) / (2 √(a b))
///
/// s is the bumper-to-bumper gap (spacing − vehicle length l), v the own speed, v_l the
/// leader's. With `floor_interaction` (FLOW's and SUMO's form) I is replaced by max(0, I), so
/// a faster leader never shrinks the desired gap below s0; the default is the paper's form.
///
/// Partials (q = s*/s, r = v/v0, c = 1/(2√(ab)), χ = 1 unless the floor is active, then 0):
///
///     ∂a/∂s   =  2 a q² / s
///     ∂a/∂v   = −a δ r^(δ−1) / v0 − (2 a q / s) χ (T + (2v − v_l) c)
///     ∂a/∂v_l =  (2 a q / s) χ v c
///     ∂a/∂v0  =  a δ r^δ / v0          ∂a/∂T  = −(2 a q / s) χ v
///     ∂a/∂a   =  (1 − r^δ − q²) + (q / s) χ v (v − v_l) c
///     ∂a/∂b   =  (a q / (b s)) χ v (v − v_l) c
///     ∂a/∂δ   = −a r^δ ln r  (0 at r = 0, the limit)
///     ∂a/∂s0  = −2 a q / s             ∂a/∂l  = −∂a/∂s  (the gap is spacing − l)
///
/// At the floor's kink (I = 0 exactly) the floored branch is taken: χ = 0, as the dual `max`
/// does with its first argument 0.

#include <array>
#include <cmath>
#include <cstddef>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// IDM parameters. Units in the comments; `T` is the scalar (double, or a dual for
/// parameter sensitivities).
template <class T = double>
struct IdmParameters {
    T desired_speed{30.0};             ///< v0, m/s
    T time_headway{1.0};               ///< T, s
    T max_acceleration{1.0};           ///< a, m/s²
    T comfortable_deceleration{1.5};   ///< b, m/s²
    T delta{4.0};                      ///< δ, acceleration exponent (>= 1)
    T min_gap{2.0};                    ///< s0, m
    T length{5.0};                     ///< l, vehicle length, m (gap = spacing − l)
    bool floor_interaction{false};     ///< FLOW/SUMO: s* = s0 + max(0, I) instead of s0 + I

    /// Every field, the parameters first in `IdmParameter` order (models/derivatives.hpp).
    template <class Self>
    static auto fields(Self& p) {
        return std::tie(p.desired_speed, p.time_headway, p.max_acceleration, p.comfortable_deceleration, p.delta,
                        p.min_gap, p.length, p.floor_interaction);
    }

    /// FLOW's highway set, also Treiber's textbook highway set (the default).
    static IdmParameters flow_highway() { return IdmParameters{}; }
    /// Treiber, Hennecke & Helbing 2000: v0 = 120 km/h, T = 1.6 s, a = 0.73, b = 1.67, s0 = 2, δ = 4.
    static IdmParameters treiber_2000() {
        IdmParameters p;
        p.desired_speed = T(120.0 / 3.6);
        p.time_headway = T(1.6);
        p.max_acceleration = T(0.73);
        p.comfortable_deceleration = T(1.67);
        return p;
    }
};

/// Index of each IDM parameter in `Idm::parameter_partials` and in sensitivity outputs.
enum class IdmParameter : std::size_t {
    desired_speed,
    time_headway,
    max_acceleration,
    comfortable_deceleration,
    delta,
    min_gap,
    length
};

namespace detail {

/// The IDM with its constants precomputed, the exponent fixed at compile time where it is a
/// small integer (`Exp` > 0), a run-time integer (`Exp` == 0) or real (`Exp` == −1), and the
/// floor of the interaction term a compile-time choice, so hot loops have no branches.
/// Copied by value into hot loops, so the compiler sees that nothing aliases it.
template <class T, int Exp, bool Floor>
struct IdmKernel {
    static constexpr bool floor = Floor;
    T v0, inv_v0, time_headway, a, b, delta, s0, length, c;  // c = 1/(2√(ab))
    int delta_int;

    // r^(δ−1) for r = v/v0 >= 0. The free term r^δ is always formed as r^(δ−1)·r, in the
    // forward pass and in the partials alike, so both give bit-identical accelerations.
    template <class S>
    promote_t<S, T> power_minus_one(const S& r) const {
        using R = promote_t<S, T>;
        if constexpr (Exp > 1) {
            return R(detail::ipow<Exp - 1>(r));
        } else if constexpr (Exp == 1) {
            return R(1.0);
        } else if constexpr (Exp == 0) {
            return delta_int == 1 ? R(1.0) : R(detail::ipow(r, delta_int - 1));
        } else {
            using std::pow;
            return R(pow(r, delta - 1.0));
        }
    }

    // The interaction term I, or max(0, I) with the floor, and χ = ∂max(0, I)/∂I (0 at the tie).
    template <class S>
    std::pair<promote_t<S, T>, double> interaction(const S& v, const S& v_lead) const {
        using R = promote_t<S, T>;
        const R i = v * time_headway + v * (v - v_lead) * c;
        if constexpr (Floor) {
            const double chi = value_of(i) > 0.0 ? 1.0 : 0.0;
            return {i * chi, chi};
        } else {
            return {i, 1.0};
        }
    }

    /// a_IDM (m/s²) from own speed v, leader speed v_l (m/s) and gap s (m).
    template <class S>
    promote_t<S, T> acceleration(const S& v, const S& v_lead, const S& gap) const {
        using R = promote_t<S, T>;
        R i = v * time_headway + v * (v - v_lead) * c;
        if constexpr (Floor) i = detail::max_of(R(0.0), i);  // ties take the floor (first argument)
        const R r = v * inv_v0;
        const R q = (s0 + i) * (1.0 / gap);
        return a * (1.0 - power_minus_one(r) * r - q * q);
    }

    /// a_IDM and its partials in gap, own speed and leader speed (file comment).
    template <class S>
    AccelerationPartials<promote_t<S, T>> partials(const S& v, const S& v_lead, const S& gap) const {
        using R = promote_t<S, T>;
        const R r = v * inv_v0;
        const auto [i, chi] = interaction(v, v_lead);
        const R inv_gap = 1.0 / gap;
        const R q = (s0 + i) * inv_gap;
        const R rd1 = power_minus_one(r);
        const R two_a_q_over_s = 2.0 * a * q * inv_gap;
        AccelerationPartials<R> p;
        p.acceleration = a * (1.0 - rd1 * r - q * q);
        p.d_gap = two_a_q_over_s * q;
        p.d_speed = -a * delta * rd1 * inv_v0 - two_a_q_over_s * chi * (time_headway + (2.0 * v - v_lead) * c);
        p.d_leader_speed = two_a_q_over_s * chi * v * c;
        return p;
    }

    /// ∂a/∂θ for θ in the order of `IdmParameter`.
    template <class S>
    std::array<promote_t<S, T>, 7> parameter_partials(const S& v, const S& v_lead, const S& gap) const {
        using R = promote_t<S, T>;
        using std::log;
        const R r = v * inv_v0;
        const auto [i, chi] = interaction(v, v_lead);
        const R inv_gap = 1.0 / gap;
        const R q = (s0 + i) * inv_gap;
        const R rd = power_minus_one(r) * r;
        const R two_a_q_over_s = 2.0 * a * q * inv_gap;
        const R closing = v * (v - v_lead) * c;  // v Δv / (2√(ab))
        std::array<R, 7> d{};
        d[0] = a * delta * rd * inv_v0;
        d[1] = -two_a_q_over_s * chi * v;
        d[2] = (1.0 - rd - q * q) + q * inv_gap * chi * closing;
        d[3] = a * q * inv_gap * chi * closing / b;
        d[4] = value_of(r) > 0.0 ? R(-a * rd * log(r)) : R(0.0);
        d[5] = -two_a_q_over_s;
        d[6] = -two_a_q_over_s * q;
        return d;
    }
};

}  // namespace detail

/// The Intelligent Driver Model; parameters validated on construction.
template <class T = double>
class Idm {
public:
    using Scalar = T;
    using Parameters = IdmParameters<T>;
    static constexpr std::size_t num_parameters = 7;

    /// Throws InvalidArgument (naming the field and value) unless v0, T, a, b, s0 and l are
    /// finite and > 0 and δ is finite and >= 1 (so ∂a/∂v stays finite at v = 0).
    explicit Idm(const Parameters& p = Parameters{}) : p_(p) {
        constexpr std::string_view ctx = "Idm";
        detail::require_positive(ctx, "desired_speed (v0)", value_of(p.desired_speed));
        detail::require_positive(ctx, "time_headway (T)", value_of(p.time_headway));
        detail::require_positive(ctx, "max_acceleration (a)", value_of(p.max_acceleration));
        detail::require_positive(ctx, "comfortable_deceleration (b)", value_of(p.comfortable_deceleration));
        const double delta = value_of(p.delta);
        if (!(std::isfinite(delta) && delta >= 1.0)) detail::throw_invalid(ctx, "delta", delta, "a finite value >= 1");
        detail::require_positive(ctx, "min_gap (s0)", value_of(p.min_gap));
        detail::require_positive(ctx, "length (l)", value_of(p.length));
        using std::sqrt;
        inv_v0_ = 1.0 / p_.desired_speed;
        c_ = 1.0 / (2.0 * sqrt(p_.max_acceleration * p_.comfortable_deceleration));
        if constexpr (std::is_arithmetic_v<T>) exponent_ = detail::integral_exponent(p_.delta);
    }

    const Parameters& parameters() const noexcept { return p_; }
    /// Vehicle length l (m), the part of the spacing that is not gap.
    const T& length() const noexcept { return p_.length; }

    /// Calls `f(kernel)` with the kernel specialised for this δ (δ = 4 and δ = 2 at compile
    /// time, other integers by squaring, otherwise `pow`). Use it around hot loops.
    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        if (p_.floor_interaction) return with_exponent<true>(std::forward<F>(f));
        return with_exponent<false>(std::forward<F>(f));
    }

    /// a_IDM (m/s²) from own speed v, leader speed v_l (m/s) and gap s = spacing − l (m).
    template <class S>
    promote_t<S, T> acceleration(const S& v, const S& v_lead, const S& gap) const {
        return with_kernel([&](const auto& k) { return k.acceleration(v, v_lead, gap); });
    }
    /// a_IDM and its hand-derived partials in gap, own speed and leader speed.
    template <class S>
    AccelerationPartials<promote_t<S, T>> partials(const S& v, const S& v_lead, const S& gap) const {
        return with_kernel([&](const auto& k) { return k.partials(v, v_lead, gap); });
    }
    /// ∂a/∂θ for the parameters in the order of `IdmParameter`.
    template <class S>
    std::array<promote_t<S, T>, 7> parameter_partials(const S& v, const S& v_lead, const S& gap) const {
        return with_kernel([&](const auto& k) { return k.parameter_partials(v, v_lead, gap); });
    }

    /// Equilibrium gap at speed v (m/s): s_e = (s0 + v T) / √(1 − (v/v0)^δ), m.
    /// Throws InvalidArgument unless 0 <= v < v0.
    T equilibrium_gap(const T& v) const {
        const double vv = value_of(v);
        if (!(vv >= 0.0 && vv < value_of(p_.desired_speed)))
            detail::throw_invalid("Idm::equilibrium_gap", "v", vv, "0 <= v < desired_speed");
        using std::pow;
        using std::sqrt;
        return (p_.min_gap + v * p_.time_headway) / sqrt(1.0 - pow(v / p_.desired_speed, p_.delta));
    }

    /// Equilibrium speed for a gap (m), m/s: the v in [0, v0) with s_e(v) = gap (bisection to
    /// round-off). Gaps at or below s0 give 0. Throws InvalidArgument for a non-finite gap.
    double equilibrium_speed(double gap) const {
        detail::require_finite("Idm::equilibrium_speed", "gap", gap);
        if (gap <= value_of(p_.min_gap)) return 0.0;
        double lo = 0.0, hi = value_of(p_.desired_speed);
        for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
            const double mid = 0.5 * (lo + hi);
            (value_of(equilibrium_gap(T(mid))) < gap ? lo : hi) = mid;
        }
        return 0.5 * (lo + hi);
    }

private:
    template <bool Floor, class F>
    decltype(auto) with_exponent(F&& f) const {
        if constexpr (std::is_arithmetic_v<T>) {
            const int n = exponent_;
            if (n == 4) return f(kernel<4, Floor>(n));
            if (n == 2) return f(kernel<2, Floor>(n));
            if (n > 0) return f(kernel<0, Floor>(n));
        }
        // A dual δ keeps its derivative only through pow with a dual exponent.
        return f(kernel<-1, Floor>(0));
    }

    template <int Exp, bool Floor>
    detail::IdmKernel<T, Exp, Floor> kernel(int n) const {
        return {p_.desired_speed, inv_v0_,    p_.time_headway, p_.max_acceleration, p_.comfortable_deceleration,
                p_.delta,         p_.min_gap, p_.length,       c_,                  n};
    }

    Parameters p_;
    // Computed once (the parameters never change): each kernel call otherwise began with a
    // square root and two divisions on its critical path (bench/limits at N = 64).
    T inv_v0_{};         // 1/v0
    T c_{};              // 1/(2√(ab))
    int exponent_ = 0;  // δ when it is an integer in [1, 64] and T is arithmetic, else 0
};

}  // namespace traad
