#pragma once
/// \file
/// Small scalar helpers shared by models and integrators; each works for `double` and for
/// `Dual` (and nested duals), so a model written with them differentiates exactly.

#include <cmath>
#include <type_traits>

namespace traad::detail {

/// x^N for a compile-time N >= 1, by repeated squaring (exact for duals: product rule per multiply).
template <int N, class S>
constexpr S ipow(const S& x) {
    static_assert(N >= 1, "ipow<N> takes N >= 1");
    if constexpr (N == 1) {
        return x;
    } else if constexpr (N % 2 == 0) {
        const S h = ipow<N / 2>(x);
        return h * h;
    } else {
        return ipow<N - 1>(x) * x;
    }
}

/// x^n for a run-time n >= 1, by repeated squaring: x · x^(n−1) with x^(n−1) from its binary digits.
template <class S>
S ipow(const S& x, int n) {
    S result = x;
    S base = x;
    for (int m = n - 1; m > 0; m >>= 1) {
        if (m & 1) result = result * base;
        if (m > 1) base = base * base;
    }
    return result;
}

/// The integer value of `delta` when it is a whole number in [1, 64], else 0.
inline int integral_exponent(double delta) {
    if (delta >= 1.0 && delta <= 64.0 && std::floor(delta) == delta) return static_cast<int>(delta);
    return 0;
}

}  // namespace traad::detail

namespace traad::detail {

/// max(a, b) by value with the library's kink rule (ties take the first argument), for
/// doubles and duals alike. Unlike std::max it returns a value, not a reference to one of
/// two locals, which keeps hot loops vectorisable.
template <class S>
S max_of(const S& a, const S& b) {
    if constexpr (std::is_arithmetic_v<S>) {
        return b > a ? b : a;
    } else {
        using std::max;
        return max(a, b);
    }
}

/// The integrators' speed clip max(0, v) with the kink rule of `max_of(0, v)` (ties, v = 0,
/// take the clipped branch: value and derivatives 0), except that a NaN stays NaN: `max_of(0,
/// NaN)` is 0, which would turn a NaN acceleration into a standing vehicle and hide it from the
/// step checks. Duals go through `speed_clip` (autodiff/dual.hpp, found by argument-dependent
/// lookup), a select of values that keeps loops over duals vectorisable.
template <class S>
S clip_at_zero(const S& v) {
    if constexpr (std::is_arithmetic_v<S>) {
        return v <= S(0.0) ? S(0.0) : v;
    } else if constexpr (requires { speed_clip(v); }) {
        return speed_clip(v);
    } else {  // a foreign scalar (Eigen's AutoDiffScalar)
        using std::max;
        const S clipped = max(S(0.0), v);
        return v != v ? S(v) : clipped;
    }
}

/// The largest magnitude below which a double can still have a fractional part (2^52).
inline constexpr double max_fractional_double = 4503599627370496.0;

/// x rounded toward zero, like std::trunc, by integer conversion, which is inline without
/// SSE4.1 (std::trunc is then a library call) and vectorisable (GCC vectorises it, like
/// std::trunc, only with -fno-trapping-math). Exact for |x| <= 2^52; larger magnitudes
/// (already whole numbers) are clamped to ±2^52 and NaN to +2^52 first, so the conversion is
/// always defined. The two clamps are separate selects: GCC 12 does not vectorise them nested.
constexpr double trunc_clamped(double x) {
    double c = x < max_fractional_double ? x : max_fractional_double;
    c = c > -max_fractional_double ? c : -max_fractional_double;
    return static_cast<double>(static_cast<long long>(c));
}

/// ⌊x⌋, like std::floor, by integer conversion (see `trunc_clamped`: exact for |x| <= 2^52).
constexpr double floor_clamped(double x) {
    const double t = trunc_clamped(x);
    return t > x ? t - 1.0 : t;
}

/// min(a, b) by value with the library's kink rule (ties take the first argument), for
/// doubles and duals alike; see `max_of`.
template <class S>
S min_of(const S& a, const S& b) {
    if constexpr (std::is_arithmetic_v<S>) {
        return b < a ? b : a;
    } else {
        using std::min;
        return min(a, b);
    }
}

}  // namespace traad::detail
