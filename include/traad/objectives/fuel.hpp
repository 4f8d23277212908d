#pragma once
/// \file
/// Fuel models: the fuel rate g(v, a) of one vehicle in **gallons per second** from its speed v
/// (m/s) and acceleration a (m/s²), with the hand-derived partials ∂g/∂v (gal/m) and ∂g/∂a
/// (gal·s/m). Both are the fits FLOW ships (docs/objectives.md lists their constants), road grade 0.
///
/// `PowerDemandFuel` — FLOW's power-demand model, Toyota Tacoma fit:
///
///     A = m a v + c0 + c1 v + c2 v² + c3 v³        (W: inertia + idle/friction/drag fit)
///     B = p1 a + p3 a v                            (W: power correction)
///     P = max(0, A) + max(0, B),   g = P / (W_gph · 3600)   (W_gph = 15 kW per gallon/hour)
///
///     ∂g/∂v = (χ_A (m a + c1 + 2 c2 v + 3 c3 v²) + χ_B p3 a) / (W_gph · 3600)
///     ∂g/∂a = (χ_A m v + χ_B (p1 + p3 v)) / (W_gph · 3600)
///
/// `PolynomialFuel` — polynomial fit of a midsize sedan (grams per second):
///
///     f = C0 + C1 v + C2 v² + C3 v³ + p0 a + p1 a v + p2 a v² + q0 a₊² + q1 a₊² v,   a₊ = max(a, 0)
///     fc = max(β0, f)  (g/s),   g = fc · k / 3600   (k = 1.119 gal/h per g/s)
///
///     ∂f/∂v = C1 + 2 C2 v + 3 C3 v² + p1 a + 2 p2 a v + q1 a₊²
///     ∂f/∂a = p0 + p1 v + p2 v² + 2 a₊ (q0 + q1 v)        (a₊² is C¹: no kink at a = 0)
///
/// Kinks. χ_X = 1 where X > 0 and 0 elsewhere: each `max(0, X)` contributes its derivative only
/// where its argument is strictly positive, and where `f <= β0` the sedan's rate is the constant
/// β0 with zero partials. This is the library's tie rule (`max` keeps its first argument, here
/// the floor), so the partials equal what duals give at the tie. The rate itself is continuous;
/// its gradient jumps across a kink (e.g. the Tacoma's fuel cut when A drops below 0 while
/// braking), where finite differences are not meaningful.

#include <array>
#include <cmath>
#include <concepts>
#include <string>
#include <string_view>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"

namespace traad {

/// A fuel rate and its partials at one (v, a).
struct FuelPartials {
    double gallons_per_second;  ///< g, gal/s
    double d_speed;             ///< ∂g/∂v, gal/m (gal/s per m/s)
    double d_acceleration;      ///< ∂g/∂a, gal·s/m (gal/s per m/s²)
};

/// A fuel model: `gallons_per_second(v, a)` for any scalar (double or a dual) and its
/// hand-derived `partials(v, a)`.
template <class F>
concept FuelModel = requires(const F& f, double v, Dual<double, 1> dv) {
    { f.gallons_per_second(v, v) } -> std::convertible_to<double>;
    { f.gallons_per_second(dv, dv) } -> std::same_as<Dual<double, 1>>;
    { f.partials(v, v) } -> std::same_as<FuelPartials>;
};

/// Coefficients of FLOW's power-demand model (defaults: the Toyota Tacoma fit).
struct PowerDemandParameters {
    double mass{2041.0};  ///< m, kg
    /// c0 (W), c1 (W per m/s), c2 (W per (m/s)²), c3 (W per (m/s)³): idle, friction and drag fit.
    std::array<double, 4> c{3405.5481762, 83.123929917, 6.7650718327, 0.7041355229};
    double p1{4598.7155};                      ///< power correction per m/s², W·s²/m
    double p3{975.12719};                      ///< power correction per m²/s³, W·s³/m²
    double watts_per_gallon_per_hour{15000.0};  ///< W_gph: 15 kW burn about one gallon per hour
};

/// FLOW's power-demand fuel model (file comment); rate in gal/s.
class PowerDemandFuel {
public:
    using Parameters = PowerDemandParameters;

    /// Throws InvalidArgument unless every coefficient is finite, m > 0 and W_gph > 0.
    explicit PowerDemandFuel(const Parameters& p = Parameters{}) : p_(p) {
        constexpr std::string_view ctx = "PowerDemandFuel";
        detail::require_positive(ctx, "mass", p.mass);
        for (std::size_t k = 0; k < p.c.size(); ++k) detail::require_finite(ctx, "c[" + std::to_string(k) + "]", p.c[k]);
        detail::require_finite(ctx, "p1", p.p1);
        detail::require_finite(ctx, "p3", p.p3);
        detail::require_positive(ctx, "watts_per_gallon_per_hour", p.watts_per_gallon_per_hour);
        to_gallons_ = 1.0 / (p.watts_per_gallon_per_hour * 3600.0);
    }

    const Parameters& parameters() const noexcept { return p_; }

    /// Tractive power P (W) at speed v (m/s) and acceleration a (m/s²).
    template <class S>
    S power(const S& v, const S& a) const {
        const S A = p_.mass * a * v + p_.c[0] + v * (p_.c[1] + v * (p_.c[2] + v * p_.c[3]));
        const S B = a * (p_.p1 + p_.p3 * v);
        return detail::max_of(S(0.0), A) + detail::max_of(S(0.0), B);  // ties take the floor
    }

    /// Fuel rate g (gal/s) at speed v (m/s) and acceleration a (m/s²).
    template <class S>
    S gallons_per_second(const S& v, const S& a) const {
        return power(v, a) * to_gallons_;
    }

    /// g and its hand-derived partials (file comment).
    FuelPartials partials(double v, double a) const {
        const double A = p_.mass * a * v + p_.c[0] + v * (p_.c[1] + v * (p_.c[2] + v * p_.c[3]));
        const double B = a * (p_.p1 + p_.p3 * v);
        const double chi_a = A > 0.0 ? 1.0 : 0.0;
        const double chi_b = B > 0.0 ? 1.0 : 0.0;
        FuelPartials r;
        r.gallons_per_second = (chi_a * A + chi_b * B) * to_gallons_;
        r.d_speed = (chi_a * (p_.mass * a + p_.c[1] + v * (2.0 * p_.c[2] + 3.0 * p_.c[3] * v)) + chi_b * p_.p3 * a) *
                    to_gallons_;
        r.d_acceleration = (chi_a * p_.mass * v + chi_b * (p_.p1 + p_.p3 * v)) * to_gallons_;
        return r;
    }

private:
    Parameters p_;
    double to_gallons_ = 0.0;  // gal/s per W
};

/// Coefficients of the polynomial sedan fit (grams per second; illustrative, from a FLOW fork).
struct PolynomialFuelParameters {
    /// C0 (g/s), C1 (g/m), C2 (g·s/m²), C3 (g·s²/m³): the cruising polynomial in v.
    std::array<double, 4> c{0.26765108, 0.01247457, 0.0, 2.863176e-5};
    /// p0, p1, p2: the terms linear in a (a, a v, a v²).
    std::array<double, 3> p{0.02423704, 0.06237034, 0.00196432};
    /// q0, q1: the terms in a₊² (a₊², a₊² v), a₊ = max(a, 0).
    std::array<double, 2> q{0.0, 0.01889091};
    double floor{0.0};                   ///< β0, the smallest rate, g/s
    double gallons_per_hour_per_gram{1.119};  ///< k: 1 g/s of gasoline is about 1.119 gal/h
};

/// The polynomial sedan fuel model (file comment); rate in gal/s.
class PolynomialFuel {
public:
    using Parameters = PolynomialFuelParameters;

    /// Throws InvalidArgument unless every coefficient is finite, β0 >= 0 and k > 0.
    explicit PolynomialFuel(const Parameters& p = Parameters{}) : p_(p) {
        constexpr std::string_view ctx = "PolynomialFuel";
        for (std::size_t k = 0; k < p.c.size(); ++k) detail::require_finite(ctx, "c[" + std::to_string(k) + "]", p.c[k]);
        for (std::size_t k = 0; k < p.p.size(); ++k) detail::require_finite(ctx, "p[" + std::to_string(k) + "]", p.p[k]);
        for (std::size_t k = 0; k < p.q.size(); ++k) detail::require_finite(ctx, "q[" + std::to_string(k) + "]", p.q[k]);
        detail::require_non_negative(ctx, "floor (beta0)", p.floor);
        detail::require_positive(ctx, "gallons_per_hour_per_gram", p.gallons_per_hour_per_gram);
        to_gallons_ = p.gallons_per_hour_per_gram / 3600.0;
    }

    const Parameters& parameters() const noexcept { return p_; }

    /// Fuel rate fc in grams per second at speed v (m/s) and acceleration a (m/s²).
    template <class S>
    S grams_per_second(const S& v, const S& a) const {
        const S a_plus = detail::max_of(S(0.0), a);
        const S f = p_.c[0] + v * (p_.c[1] + v * (p_.c[2] + v * p_.c[3])) + a * (p_.p[0] + v * (p_.p[1] + v * p_.p[2])) +
                    a_plus * a_plus * (p_.q[0] + p_.q[1] * v);
        return detail::max_of(S(p_.floor), f);  // ties take the floor
    }

    /// Fuel rate g (gal/s) at speed v (m/s) and acceleration a (m/s²).
    template <class S>
    S gallons_per_second(const S& v, const S& a) const {
        return grams_per_second(v, a) * to_gallons_;
    }

    /// g and its hand-derived partials (file comment).
    FuelPartials partials(double v, double a) const {
        const double a_plus = a > 0.0 ? a : 0.0;
        const double f = p_.c[0] + v * (p_.c[1] + v * (p_.c[2] + v * p_.c[3])) +
                         a * (p_.p[0] + v * (p_.p[1] + v * p_.p[2])) + a_plus * a_plus * (p_.q[0] + p_.q[1] * v);
        FuelPartials r;
        if (!(f > p_.floor)) {
            r.gallons_per_second = p_.floor * to_gallons_;
            r.d_speed = 0.0;
            r.d_acceleration = 0.0;
            return r;
        }
        r.gallons_per_second = f * to_gallons_;
        r.d_speed = (p_.c[1] + v * (2.0 * p_.c[2] + 3.0 * p_.c[3] * v) + a * (p_.p[1] + 2.0 * p_.p[2] * v) +
                     p_.q[1] * a_plus * a_plus) *
                    to_gallons_;
        r.d_acceleration =
            (p_.p[0] + v * (p_.p[1] + v * p_.p[2]) + 2.0 * a_plus * (p_.q[0] + p_.q[1] * v)) * to_gallons_;
        return r;
    }

private:
    Parameters p_;
    double to_gallons_ = 0.0;  // (gal/s) per (g/s)
};

}  // namespace traad
