// traad/autodiff/dual.hpp — forward-mode automatic differentiation with dual numbers.
//
// A dual x = a + Σ u_i ε_i (ε_i ε_j = 0) holds a value a (member `v`) and K directional
// derivatives u_i (member `d`); any f evaluated on duals gives f(a) + Σ f'(a) u_i ε_i. Eager
// (no expression templates), fixed width K. Seed variables with seed<K>(a, i) (d[i] = 1),
// constants with the explicit Dual<T, K>(c); afterwards y.d[i] = ∂y/∂x_i.
//
//     using D = traad::Dual<double, 2>;
//     const D x = traad::seed<2>(1.5, 0), y = traad::seed<2>(-0.5, 1);
//     const D f = x * exp(y) + 2.0 * sin(x);  // math found by ADL (or `using std::sin;`)
//     const double fx = f.d[0], fy = f.d[1];   // ∂f/∂x, ∂f/∂y at (1.5, −0.5)
//     // second derivatives: nest, Dual<Dual<double, 1>, 1>, seeding both levels
//
// Kink rules (decided and tested):
//   max(a, b) is b if b > a, else a; min(a, b) is b if b < a, else a: ties (and NaN) go to the
//     FIRST argument, derivatives included; a scalar argument has zero derivatives.
//   abs/fabs at 0: value +0, derivative 0. floor/ceil/round/trunc: derivative 0.
//   sqrt/cbrt at 0: value 0, derivatives are IEEE u·(+inf): ±inf, NaN where u == 0.
//   pow(x, int n): repeated squaring; n == 0 gives 1 with derivative 0.
//   pow(x, real y): derivative y x^(y−1): at x == 0 it is 0 for y > 1, u for y == 1 (never NaN
//     for y ≥ 1); y == 0 gives derivative 0.
//   pow with a dual exponent: y x^(y−1) x' + x^y ln(x) y', the ln-term 0 at x == 0 (its limit
//     for y > 0) and the x'-term 0 at x == y == 0. hypot, atan2 at the origin: derivative 0.
//   isfinite: value AND all derivatives finite; isnan/isinf: value OR any derivative.
#pragma once

#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <numbers>
#include <ostream>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace traad {

/// Dual number: value `v` plus K directional derivatives `d` (eager, fixed width K).
template <class T, int K>
class Dual;

// ---------------------------------------------------------------------------------------------
// Traits
// ---------------------------------------------------------------------------------------------

namespace detail {

template <class X>
struct dual_is_dual : std::false_type {};
template <class T, int K>
struct dual_is_dual<Dual<T, K>> : std::true_type {};

template <class X>
struct dual_scalar_of {
    using type = X;
};
template <class T, int K>
struct dual_scalar_of<Dual<T, K>> {
    using type = typename dual_scalar_of<T>::type;
};

}  // namespace detail

/// True if T (cv/ref stripped) is a traad::Dual.
template <class T>
inline constexpr bool is_dual_v = detail::dual_is_dual<std::remove_cvref_t<T>>::value;

/// Underlying arithmetic type of T (cv/ref stripped), recursing through nested duals.
template <class T>
using scalar_of_t = typename detail::dual_scalar_of<std::remove_cvref_t<T>>::type;

namespace detail {

// True if a value of type B can be lifted into type A by wrapping it in duals: A == B, or A is a
// dual and B is arithmetic or is (recursively) A's value type.
template <class A, class B>
constexpr bool dual_embeds() {
    if constexpr (std::is_same_v<A, B>) {
        return true;
    } else if constexpr (dual_is_dual<A>::value) {
        return std::is_arithmetic_v<B> || dual_embeds<typename A::value_type, B>();
    } else {
        return false;
    }
}

struct dual_no_type {};

template <class A, class B>
constexpr auto dual_promote_select() {
    if constexpr (dual_embeds<A, B>()) {
        return std::type_identity<A>{};
    } else if constexpr (dual_embeds<B, A>()) {
        return std::type_identity<B>{};
    } else if constexpr (std::is_arithmetic_v<A> && std::is_arithmetic_v<B>) {
        return std::type_identity<std::common_type_t<A, B>>{};
    } else {
        return dual_no_type{};
    }
}

}  // namespace detail

/// Type of mixing A and B: the dual type if either is a dual (the deeper one when nested),
/// A if A == B, std::common_type_t for two arithmetic types; no `type` for incompatible duals.
template <class A, class B>
struct promote : decltype(detail::dual_promote_select<std::remove_cvref_t<A>, std::remove_cvref_t<B>>()) {};

/// Shorthand for promote<A, B>::type.
template <class A, class B>
using promote_t = typename promote<A, B>::type;

namespace detail {

// A plain scalar that may be mixed with Dual<T, K>: T itself or any arithmetic type but bool.
template <class S, class T>
concept dual_scalar_operand = std::same_as<S, T> ||(std::is_arithmetic_v<S> && !std::same_as<S, bool>);

// A constant real exponent for pow(Dual<T,K>, S): a floating-point type (integral
// exponents take the repeated-squaring overload).
template <class S>
concept dual_real_exponent = std::is_floating_point_v<S>;

// Converts an arithmetic scalar to T when T is arithmetic; for a dual T the scalar is passed
// through unchanged (the nested operators lower it further).
template <class T, class S>
constexpr decltype(auto) dual_lower(const S& s) {
    if constexpr (std::is_arithmetic_v<T>) {
        return static_cast<T>(s);
    } else {
        return (s);
    }
}

[[noreturn]] inline void dual_throw_bad_index(const char* who, int i, int k) {
    throw std::out_of_range(std::string(who) + ": derivative index i = " + std::to_string(i) +
                            " is outside [0, K) with K = " + std::to_string(k));
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// The dual number
// ---------------------------------------------------------------------------------------------

/// Dual number over T (a floating-point type or another Dual, for higher derivatives) with K
/// directional derivatives. Trivially copyable when T is; no padding beyond that of K + 1 T's.
template <class T, int K>
class Dual {
    static_assert(K >= 0, "traad::Dual: the number of derivatives K must be non-negative");
    static_assert(std::is_floating_point_v<scalar_of_t<T>>,
                  "traad::Dual<T, K>: T must be a floating-point type or a traad::Dual");

public:
    /// The value type (one nesting level down).
    using value_type = T;
    /// The number of directional derivatives.
    static constexpr int width = K;

    /// The value.
    T v;
    /// The K directional derivatives.
    std::array<T, static_cast<std::size_t>(K)> d;

    /// Zero value and zero derivatives.
    constexpr Dual() : v(), d() {}
    /// A constant: the given value, zero derivatives.
    explicit constexpr Dual(T value) : v(value), d() {}
    /// A constant from any other arithmetic type (e.g. `Dual<Dual<double,1>,1>(2.0)`).
    template <class S>
        requires(std::is_arithmetic_v<S> && !std::is_same_v<S, T>)
    explicit constexpr Dual(S value) : v(static_cast<T>(value)), d() {}
    /// Value and derivatives.
    constexpr Dual(T value, const std::array<T, static_cast<std::size_t>(K)>& derivatives)
        : v(value), d(derivatives) {}

    /// Compound assignment with a dual (same expansions as the binary operators).
    constexpr Dual& operator+=(const Dual& o) { return *this = *this + o; }
    constexpr Dual& operator-=(const Dual& o) { return *this = *this - o; }
    constexpr Dual& operator*=(const Dual& o) { return *this = *this * o; }
    constexpr Dual& operator/=(const Dual& o) { return *this = *this / o; }

    /// Compound assignment with a scalar (T or arithmetic).
    template <detail::dual_scalar_operand<T> S>
    constexpr Dual& operator+=(const S& s) {
        return *this = *this + s;
    }
    template <detail::dual_scalar_operand<T> S>
    constexpr Dual& operator-=(const S& s) {
        return *this = *this - s;
    }
    template <detail::dual_scalar_operand<T> S>
    constexpr Dual& operator*=(const S& s) {
        return *this = *this * s;
    }
    template <detail::dual_scalar_operand<T> S>
    constexpr Dual& operator/=(const S& s) {
        return *this = *this / s;
    }
};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// A variable: value `value`, d[i] = 1, all other derivatives 0.
/// Throws std::out_of_range (naming i and K) unless 0 <= i < K.
template <int K, class T>
constexpr Dual<T, K> seed(T value, int i) {
    if (i < 0 || i >= K) detail::dual_throw_bad_index("traad::seed", i, K);
    Dual<T, K> r(value);
    r.d[static_cast<std::size_t>(i)] = T(1);
    return r;
}

/// The value one nesting level down (x.v).
template <class T, int K>
constexpr T value(const Dual<T, K>& x) {
    return x.v;
}

/// The i-th derivative (x.d[i]); throws std::out_of_range unless 0 <= i < K.
template <class T, int K>
constexpr T derivative(const Dual<T, K>& x, int i) {
    if (i < 0 || i >= K) detail::dual_throw_bad_index("traad::derivative", i, K);
    return x.d[static_cast<std::size_t>(i)];
}

/// The arithmetic value with all dual levels stripped (identity for non-duals).
template <class X>
constexpr scalar_of_t<X> value_of(const X& x) {
    if constexpr (is_dual_v<X>) {
        return value_of(x.v);
    } else {
        return x;
    }
}

namespace detail {

// Chain rule: f(a + uε) = f(a) + f'(a) u ε, with fa = f(a) and dfa = f'(a).
template <class T, int K>
constexpr Dual<T, K> dual_chain(const T& fa, const T& dfa, const Dual<T, K>& x) {
    Dual<T, K> r;
    r.v = fa;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = dfa * x.d[i];
    return r;
}

// Two-argument chain rule: f(a + uε, b + wε) = f(a, b) + (f_a u + f_b w) ε.
template <class T, int K>
constexpr Dual<T, K> dual_chain2(const T& f, const T& fa, const Dual<T, K>& x, const T& fb, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = f;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = fa * x.d[i] + fb * y.d[i];
    return r;
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Arithmetic
// ---------------------------------------------------------------------------------------------

// +(a + uε) = a + uε
template <class T, int K>
constexpr Dual<T, K> operator+(const Dual<T, K>& x) {
    return x;
}

// -(a + uε) = -a - uε
template <class T, int K>
constexpr Dual<T, K> operator-(const Dual<T, K>& x) {
    Dual<T, K> r;
    r.v = -x.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = -x.d[i];
    return r;
}

// (a + uε) + (b + wε) = (a + b) + (u + w)ε
template <class T, int K>
constexpr Dual<T, K> operator+(const Dual<T, K>& x, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = x.v + y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = x.d[i] + y.d[i];
    return r;
}

// (a + uε) + s = (a + s) + uε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator+(const Dual<T, K>& x, const S& s) {
    Dual<T, K> r = x;
    r.v = x.v + detail::dual_lower<T>(s);
    return r;
}

// s + (b + wε) = (s + b) + wε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator+(const S& s, const Dual<T, K>& y) {
    Dual<T, K> r = y;
    r.v = detail::dual_lower<T>(s) + y.v;
    return r;
}

// (a + uε) - (b + wε) = (a - b) + (u - w)ε
template <class T, int K>
constexpr Dual<T, K> operator-(const Dual<T, K>& x, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = x.v - y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = x.d[i] - y.d[i];
    return r;
}

// (a + uε) - s = (a - s) + uε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator-(const Dual<T, K>& x, const S& s) {
    Dual<T, K> r = x;
    r.v = x.v - detail::dual_lower<T>(s);
    return r;
}

// s - (b + wε) = (s - b) - wε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator-(const S& s, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = detail::dual_lower<T>(s) - y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = -y.d[i];
    return r;
}

// (a + uε)(b + wε) = ab + (a w + u b)ε
template <class T, int K>
constexpr Dual<T, K> operator*(const Dual<T, K>& x, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = x.v * y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = x.v * y.d[i] + x.d[i] * y.v;
    return r;
}

// (a + uε) s = a s + u s ε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator*(const Dual<T, K>& x, const S& s) {
    const auto& c = detail::dual_lower<T>(s);
    Dual<T, K> r;
    r.v = x.v * c;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = x.d[i] * c;
    return r;
}

// s (b + wε) = s b + s w ε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator*(const S& s, const Dual<T, K>& y) {
    const auto& c = detail::dual_lower<T>(s);
    Dual<T, K> r;
    r.v = c * y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = c * y.d[i];
    return r;
}

// (a + uε) / (b + wε) = a/b + (u - (a/b) w) / b ε
template <class T, int K>
constexpr Dual<T, K> operator/(const Dual<T, K>& x, const Dual<T, K>& y) {
    Dual<T, K> r;
    r.v = x.v / y.v;
    const T inv = scalar_of_t<T>(1) / y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = (x.d[i] - r.v * y.d[i]) * inv;
    return r;
}

// (a + uε) / s = a/s + (u/s) ε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator/(const Dual<T, K>& x, const S& s) {
    const auto& c = detail::dual_lower<T>(s);
    Dual<T, K> r;
    r.v = x.v / c;
    const auto inv = scalar_of_t<T>(1) / c;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = x.d[i] * inv;
    return r;
}

// s / (b + wε) = s/b - (s/b)(w/b) ε. For s = 1 (a reciprocal, as `1.0 / gap` in every
// car-following model) the factor s/b · 1/b is (1/b)², one division instead of two once the
// literal 1 is inlined: the value keeps its bits, the derivative may differ from −(s/b)/b in
// the last place (bench/limits, ColouredDual: the divisions bound the dual IDM kernel).
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> operator/(const S& s, const Dual<T, K>& y) {
    Dual<T, K> r;
    const auto& c = detail::dual_lower<T>(s);
    r.v = c / y.v;
    T f;
    if constexpr (std::is_arithmetic_v<T>) f = c == T(1) ? -(r.v * r.v) : -r.v / y.v;
    else f = -r.v / y.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = f * y.d[i];
    return r;
}

// ---------------------------------------------------------------------------------------------
// Comparisons: by value only (derivatives are ignored)
// ---------------------------------------------------------------------------------------------

#define TRAAD_DUAL_COMPARISON(OP)                                          \
    template <class T, int K>                                              \
    constexpr bool operator OP(const Dual<T, K>& x, const Dual<T, K>& y) { \
        return x.v OP y.v;                                                 \
    }                                                                      \
    template <class T, int K, detail::dual_scalar_operand<T> S>            \
    constexpr bool operator OP(const Dual<T, K>& x, const S& s) {          \
        return x.v OP detail::dual_lower<T>(s);                            \
    }                                                                      \
    template <class T, int K, detail::dual_scalar_operand<T> S>            \
    constexpr bool operator OP(const S& s, const Dual<T, K>& y) {          \
        return detail::dual_lower<T>(s) OP y.v;                            \
    }

TRAAD_DUAL_COMPARISON(==)
TRAAD_DUAL_COMPARISON(!=)
TRAAD_DUAL_COMPARISON(<)
TRAAD_DUAL_COMPARISON(<=)
TRAAD_DUAL_COMPARISON(>)
TRAAD_DUAL_COMPARISON(>=)

#undef TRAAD_DUAL_COMPARISON

/// Writes `(v; d0, d1, ...)`.
template <class CharT, class Traits, class T, int K>
std::basic_ostream<CharT, Traits>& operator<<(std::basic_ostream<CharT, Traits>& os, const Dual<T, K>& x) {
    os << '(' << x.v << ';';
    for (std::size_t i = 0; i < std::size_t(K); ++i) os << (i == 0 ? " " : ", ") << x.d[i];
    return os << ')';
}

// ---------------------------------------------------------------------------------------------
// Elementary functions (found by ADL; `using std::f; f(x)` works for double and Dual alike)
// ---------------------------------------------------------------------------------------------

/// x².
// (a + uε)² = a² + 2 a u ε
template <class T, int K>
constexpr Dual<T, K> square(const Dual<T, K>& x) {
    return detail::dual_chain(x.v * x.v, scalar_of_t<T>(2) * x.v, x);
}

/// Square root; at 0 the derivatives are u·(+inf) (IEEE: ±inf, or NaN where u == 0).
// sqrt(a + uε) = √a + u / (2√a) ε
template <class T, int K>
Dual<T, K> sqrt(const Dual<T, K>& x) {
    using std::sqrt;
    const T s = sqrt(x.v);
    return detail::dual_chain(s, scalar_of_t<T>(0.5) / s, x);
}

/// Cube root; at 0 the derivatives are u·(+inf) (IEEE, as for sqrt).
// cbrt(a + uε) = ∛a + u / (3 ∛a²) ε
template <class T, int K>
Dual<T, K> cbrt(const Dual<T, K>& x) {
    using std::cbrt;
    const T c = cbrt(x.v);
    return detail::dual_chain(c, scalar_of_t<T>(1) / (scalar_of_t<T>(3) * c * c), x);
}

/// Exponential.
// exp(a + uε) = e^a + e^a u ε
template <class T, int K>
Dual<T, K> exp(const Dual<T, K>& x) {
    using std::exp;
    const T e = exp(x.v);
    return detail::dual_chain(e, e, x);
}

/// Base-2 exponential.
// exp2(a + uε) = 2^a + 2^a ln(2) u ε
template <class T, int K>
Dual<T, K> exp2(const Dual<T, K>& x) {
    using std::exp2;
    const T e = exp2(x.v);
    return detail::dual_chain(e, e * std::numbers::ln2_v<scalar_of_t<T>>, x);
}

/// e^x − 1, accurate near 0.
// expm1(a + uε) = (e^a − 1) + e^a u ε
template <class T, int K>
Dual<T, K> expm1(const Dual<T, K>& x) {
    using std::exp;
    using std::expm1;
    return detail::dual_chain(expm1(x.v), exp(x.v), x);
}

/// Natural logarithm.
// log(a + uε) = ln a + u / a ε
template <class T, int K>
Dual<T, K> log(const Dual<T, K>& x) {
    using std::log;
    return detail::dual_chain(log(x.v), scalar_of_t<T>(1) / x.v, x);
}

/// Base-2 logarithm.
// log2(a + uε) = log2 a + u / (a ln 2) ε
template <class T, int K>
Dual<T, K> log2(const Dual<T, K>& x) {
    using std::log2;
    return detail::dual_chain(log2(x.v), scalar_of_t<T>(1) / (x.v * std::numbers::ln2_v<scalar_of_t<T>>), x);
}

/// Base-10 logarithm.
// log10(a + uε) = log10 a + u / (a ln 10) ε
template <class T, int K>
Dual<T, K> log10(const Dual<T, K>& x) {
    using std::log10;
    return detail::dual_chain(log10(x.v), scalar_of_t<T>(1) / (x.v * std::numbers::ln10_v<scalar_of_t<T>>), x);
}

/// ln(1 + x), accurate near 0.
// log1p(a + uε) = ln(1 + a) + u / (1 + a) ε
template <class T, int K>
Dual<T, K> log1p(const Dual<T, K>& x) {
    using std::log1p;
    return detail::dual_chain(log1p(x.v), scalar_of_t<T>(1) / (scalar_of_t<T>(1) + x.v), x);
}

/// Sine.
// sin(a + uε) = sin a + cos a u ε
template <class T, int K>
Dual<T, K> sin(const Dual<T, K>& x) {
    using std::cos;
    using std::sin;
    return detail::dual_chain(sin(x.v), cos(x.v), x);
}

/// Cosine.
// cos(a + uε) = cos a − sin a u ε
template <class T, int K>
Dual<T, K> cos(const Dual<T, K>& x) {
    using std::cos;
    using std::sin;
    return detail::dual_chain(cos(x.v), -sin(x.v), x);
}

/// Tangent.
// tan(a + uε) = tan a + (1 + tan² a) u ε
template <class T, int K>
Dual<T, K> tan(const Dual<T, K>& x) {
    using std::tan;
    const T t = tan(x.v);
    return detail::dual_chain(t, scalar_of_t<T>(1) + t * t, x);
}

/// Arc sine.
// asin(a + uε) = asin a + u / √(1 − a²) ε
template <class T, int K>
Dual<T, K> asin(const Dual<T, K>& x) {
    using std::asin;
    using std::sqrt;
    return detail::dual_chain(asin(x.v), scalar_of_t<T>(1) / sqrt(scalar_of_t<T>(1) - x.v * x.v), x);
}

/// Arc cosine.
// acos(a + uε) = acos a − u / √(1 − a²) ε
template <class T, int K>
Dual<T, K> acos(const Dual<T, K>& x) {
    using std::acos;
    using std::sqrt;
    return detail::dual_chain(acos(x.v), scalar_of_t<T>(-1) / sqrt(scalar_of_t<T>(1) - x.v * x.v), x);
}

/// Arc tangent.
// atan(a + uε) = atan a + u / (1 + a²) ε
template <class T, int K>
Dual<T, K> atan(const Dual<T, K>& x) {
    using std::atan;
    return detail::dual_chain(atan(x.v), scalar_of_t<T>(1) / (scalar_of_t<T>(1) + x.v * x.v), x);
}

/// Hyperbolic sine.
// sinh(a + uε) = sinh a + cosh a u ε
template <class T, int K>
Dual<T, K> sinh(const Dual<T, K>& x) {
    using std::cosh;
    using std::sinh;
    return detail::dual_chain(sinh(x.v), cosh(x.v), x);
}

/// Hyperbolic cosine.
// cosh(a + uε) = cosh a + sinh a u ε
template <class T, int K>
Dual<T, K> cosh(const Dual<T, K>& x) {
    using std::cosh;
    using std::sinh;
    return detail::dual_chain(cosh(x.v), sinh(x.v), x);
}

/// Hyperbolic tangent.
// tanh(a + uε) = tanh a + (1 − tanh² a) u ε
template <class T, int K>
Dual<T, K> tanh(const Dual<T, K>& x) {
    using std::tanh;
    const T t = tanh(x.v);
    return detail::dual_chain(t, scalar_of_t<T>(1) - t * t, x);
}

/// Absolute value; derivative sign(a)·u with sign(0) = 0 (value +0 at 0).
// |a + uε| = |a| + sign(a) u ε
template <class T, int K>
constexpr Dual<T, K> abs(const Dual<T, K>& x) {
    if (x.v < 0) return -x;
    if (x.v > 0) return x;
    if (x.v == 0) return Dual<T, K>();
    return x;  // NaN value: propagate unchanged
}

/// Same as abs.
// |a + uε| = |a| + sign(a) u ε
template <class T, int K>
constexpr Dual<T, K> fabs(const Dual<T, K>& x) {
    return abs(x);
}

/// Largest integer not greater than x; derivative 0.
// floor(a + uε) = floor(a) + 0 ε
template <class T, int K>
Dual<T, K> floor(const Dual<T, K>& x) {
    using std::floor;
    return Dual<T, K>(floor(x.v));
}

/// Smallest integer not less than x; derivative 0.
// ceil(a + uε) = ceil(a) + 0 ε
template <class T, int K>
Dual<T, K> ceil(const Dual<T, K>& x) {
    using std::ceil;
    return Dual<T, K>(ceil(x.v));
}

/// Nearest integer (halfway away from zero); derivative 0.
// round(a + uε) = round(a) + 0 ε
template <class T, int K>
Dual<T, K> round(const Dual<T, K>& x) {
    using std::round;
    return Dual<T, K>(round(x.v));
}

/// Integer part; derivative 0.
// trunc(a + uε) = trunc(a) + 0 ε
template <class T, int K>
Dual<T, K> trunc(const Dual<T, K>& x) {
    using std::trunc;
    return Dual<T, K>(trunc(x.v));
}

// ---- max / min (ties go to the first argument) ----------------------------------------------
// Written as a component-wise select of values (not a select of references), so loops over
// arrays of duals stay free of branches and vectorise.

namespace detail {

template <class T, int K>
constexpr Dual<T, K> dual_select(bool take_b, const Dual<T, K>& a, const Dual<T, K>& b) {
    Dual<T, K> r;
    r.v = take_b ? b.v : a.v;
    for (std::size_t i = 0; i < std::size_t(K); ++i) r.d[i] = take_b ? b.d[i] : a.d[i];
    return r;
}

}  // namespace detail

/// b if b > a, else a (ties and NaN comparisons keep the first argument, derivatives included).
// max(a + uε, b + wε) = b + wε if b > a, else a + uε
template <class T, int K>
constexpr Dual<T, K> max(const Dual<T, K>& a, const Dual<T, K>& b) {
    return detail::dual_select(b > a, a, b);
}

/// Dual(s) if s > a, else a.
// max(a + uε, s) = s + 0ε if s > a, else a + uε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> max(const Dual<T, K>& a, const S& s) {
    return detail::dual_select(s > a, a, Dual<T, K>(s));
}

/// b if b > s, else Dual(s).
// max(s, b + wε) = b + wε if b > s, else s + 0ε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> max(const S& s, const Dual<T, K>& b) {
    return detail::dual_select(b > s, Dual<T, K>(s), b);
}

/// The integrators' speed clip (`detail::clip_at_zero`): Dual(0) if value(v) <= 0 (ties
/// clipped), else v; a NaN value is kept, derivatives included.
template <class T, int K>
constexpr Dual<T, K> speed_clip(const Dual<T, K>& v) {
    return detail::dual_select(!(value_of(v) <= 0.0), Dual<T, K>(T(0.0)), v);
}

/// b if b < a, else a (ties and NaN comparisons keep the first argument, derivatives included).
// min(a + uε, b + wε) = b + wε if b < a, else a + uε
template <class T, int K>
constexpr Dual<T, K> min(const Dual<T, K>& a, const Dual<T, K>& b) {
    return detail::dual_select(b < a, a, b);
}

/// Dual(s) if s < a, else a.
// min(a + uε, s) = s + 0ε if s < a, else a + uε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> min(const Dual<T, K>& a, const S& s) {
    return detail::dual_select(s < a, a, Dual<T, K>(s));
}

/// b if b < s, else Dual(s).
// min(s, b + wε) = b + wε if b < s, else s + 0ε
template <class T, int K, detail::dual_scalar_operand<T> S>
constexpr Dual<T, K> min(const S& s, const Dual<T, K>& b) {
    return detail::dual_select(b < s, Dual<T, K>(s), b);
}

// ---- pow --------------------------------------------------------------------------------------

namespace detail {

// base^m by repeated squaring (exact sequence of multiplications, no std::pow).
template <class T>
constexpr T dual_ipow(T base, unsigned long long m) {
    T result(1);
    while (m != 0) {
        if ((m & 1ULL) != 0) result *= base;
        m >>= 1;
        if (m != 0) base *= base;
    }
    return result;
}

}  // namespace detail

/// x^n for an integer n (any sign) by repeated squaring; pow(x, 0) == 1 with derivative 0.
// (a + uε)^n = a^n + n a^(n−1) u ε
template <class T, int K, std::integral I>
    requires(!std::same_as<I, bool>)
constexpr Dual<T, K> pow(const Dual<T, K>& x, I n) {
    using R = scalar_of_t<T>;
    if (n == 0) return Dual<T, K>(T(1));
    if constexpr (std::is_signed_v<I>) {
        if (n < 0) {
            using U = std::make_unsigned_t<I>;
            const auto m = static_cast<unsigned long long>(U(0) - static_cast<U>(n));
            const T q = detail::dual_ipow(x.v, m);  // a^|n|
            // a^n = 1 / a^|n|,  n a^(n−1) = n / (a^|n| a)
            return detail::dual_chain(R(1) / q, static_cast<R>(n) / (q * x.v), x);
        }
    }
    const T p = detail::dual_ipow(x.v, static_cast<unsigned long long>(n) - 1ULL);  // a^(n−1)
    return detail::dual_chain(p * x.v, static_cast<R>(n) * p, x);
}

/// x^y for a constant real y. Derivative y·x^(y−1): at x == 0 it is 0 for y > 1 and u for
/// y == 1 (never NaN for y >= 1); for y == 0 the derivative is 0 everywhere.
// (a + uε)^y = a^y + y a^(y−1) u ε
template <class T, int K, detail::dual_real_exponent S>
Dual<T, K> pow(const Dual<T, K>& x, const S& y) {
    using std::pow;
    const auto& c = detail::dual_lower<T>(y);
    const T val = pow(x.v, c);
    if (c == 0) return Dual<T, K>(val);
    return detail::dual_chain(val, c * pow(x.v, c - 1), x);
}

/// x^y with both dual. At x == 0 the ln-term is 0 (its limit for y > 0) and at x == y == 0 the
/// x'-term is 0, so no NaN appears there; a negative base gives NaN derivatives (ln of x < 0).
// (a + uε)^(b + wε) = a^b + (b a^(b−1) u + a^b ln(a) w) ε
template <class T, int K>
Dual<T, K> pow(const Dual<T, K>& x, const Dual<T, K>& y) {
    using std::log;
    using std::pow;
    const T val = pow(x.v, y.v);
    const bool zero_base = (x.v == 0);
    const T fa = (zero_base && y.v == 0) ? T() : y.v * pow(x.v, y.v - 1);
    const T fb = zero_base ? T() : val * log(x.v);
    return detail::dual_chain2(val, fa, x, fb, y);
}

/// x^y with a dual x and an exponent of the (dual) value type T: lifted to pow(dual, dual).
// (a + uε)^(b + 0ε) as pow(dual, dual)
template <class T, int K>
    requires is_dual_v<T>
Dual<T, K> pow(const Dual<T, K>& x, const T& y) {
    return pow(x, Dual<T, K>(y));
}

/// s^y for a constant base s; at s == 0 the derivative is 0 (limit for y > 0).
// s^(b + wε) = s^b + s^b ln(s) w ε
template <class T, int K, detail::dual_scalar_operand<T> S>
Dual<T, K> pow(const S& s, const Dual<T, K>& y) {
    if constexpr (is_dual_v<S>) {
        return pow(Dual<T, K>(s), y);
    } else {
        using std::log;
        using std::pow;
        const auto& c = detail::dual_lower<T>(s);
        const T val = pow(c, y.v);
        if (c == 0) return Dual<T, K>(val);
        return detail::dual_chain(val, val * log(c), y);
    }
}

// ---- two-argument functions -----------------------------------------------------------------

/// √(x² + y²) without undue overflow; derivative 0 at the origin.
// hypot(a + uε, b + wε) = h + (a u + b w) / h ε,  h = hypot(a, b)
template <class T, int K>
Dual<T, K> hypot(const Dual<T, K>& x, const Dual<T, K>& y) {
    using std::hypot;
    const T h = hypot(x.v, y.v);
    if (h == 0) return Dual<T, K>(h);
    const T inv = scalar_of_t<T>(1) / h;
    return detail::dual_chain2(h, x.v * inv, x, y.v * inv, y);
}

/// hypot with a constant second argument.
// hypot(a + uε, s) = h + a u / h ε
template <class T, int K, detail::dual_scalar_operand<T> S>
Dual<T, K> hypot(const Dual<T, K>& x, const S& s) {
    return hypot(x, Dual<T, K>(s));
}

/// hypot with a constant first argument.
// hypot(s, b + wε) = h + b w / h ε
template <class T, int K, detail::dual_scalar_operand<T> S>
Dual<T, K> hypot(const S& s, const Dual<T, K>& y) {
    return hypot(Dual<T, K>(s), y);
}

/// Angle of the point (x, y) (argument order as std::atan2); derivative 0 at the origin.
// atan2(a + uε, b + wε) = atan2(a, b) + (b u − a w) / (a² + b²) ε   (y = a + uε, x = b + wε)
template <class T, int K>
Dual<T, K> atan2(const Dual<T, K>& y, const Dual<T, K>& x) {
    using std::atan2;
    const T r2 = x.v * x.v + y.v * y.v;
    const T val = atan2(y.v, x.v);
    if (r2 == 0) return Dual<T, K>(val);
    const T inv = scalar_of_t<T>(1) / r2;
    return detail::dual_chain2(val, x.v * inv, y, -y.v * inv, x);
}

/// atan2 with a constant x.
// atan2(a + uε, s) = atan2(a, s) + s u / (a² + s²) ε
template <class T, int K, detail::dual_scalar_operand<T> S>
Dual<T, K> atan2(const Dual<T, K>& y, const S& s) {
    return atan2(y, Dual<T, K>(s));
}

/// atan2 with a constant y.
// atan2(s, b + wε) = atan2(s, b) − s w / (s² + b²) ε
template <class T, int K, detail::dual_scalar_operand<T> S>
Dual<T, K> atan2(const S& s, const Dual<T, K>& x) {
    return atan2(Dual<T, K>(s), x);
}

// ---- classification ---------------------------------------------------------------------------

/// True iff the value AND every derivative (recursively) are finite.
template <class T, int K>
bool isfinite(const Dual<T, K>& x) {
    using std::isfinite;
    if (!isfinite(x.v)) return false;
    for (const T& di : x.d)
        if (!isfinite(di)) return false;
    return true;
}

/// True iff the value OR any derivative (recursively) is NaN.
template <class T, int K>
bool isnan(const Dual<T, K>& x) {
    using std::isnan;
    if (isnan(x.v)) return true;
    for (const T& di : x.d)
        if (isnan(di)) return true;
    return false;
}

/// True iff the value OR any derivative (recursively) is infinite.
template <class T, int K>
bool isinf(const Dual<T, K>& x) {
    using std::isinf;
    if (isinf(x.v)) return true;
    for (const T& di : x.d)
        if (isinf(di)) return true;
    return false;
}

}  // namespace traad

// ---------------------------------------------------------------------------------------------
// std::numeric_limits: forwards to T's, limits wrapped as constant duals
// ---------------------------------------------------------------------------------------------

namespace std {

template <class T, int K>
struct numeric_limits<traad::Dual<T, K>> {
private:
    using B = std::numeric_limits<T>;
    using D = traad::Dual<T, K>;

public:
    static constexpr bool is_specialized = B::is_specialized;
    static constexpr bool is_signed = B::is_signed;
    static constexpr bool is_integer = B::is_integer;
    static constexpr bool is_exact = B::is_exact;
    static constexpr bool has_infinity = B::has_infinity;
    static constexpr bool has_quiet_NaN = B::has_quiet_NaN;
    static constexpr bool has_signaling_NaN = B::has_signaling_NaN;
    static constexpr std::float_denorm_style has_denorm = B::has_denorm;
    static constexpr bool has_denorm_loss = B::has_denorm_loss;
    static constexpr std::float_round_style round_style = B::round_style;
    static constexpr bool is_iec559 = B::is_iec559;
    static constexpr bool is_bounded = B::is_bounded;
    static constexpr bool is_modulo = B::is_modulo;
    static constexpr int digits = B::digits;
    static constexpr int digits10 = B::digits10;
    static constexpr int max_digits10 = B::max_digits10;
    static constexpr int radix = B::radix;
    static constexpr int min_exponent = B::min_exponent;
    static constexpr int min_exponent10 = B::min_exponent10;
    static constexpr int max_exponent = B::max_exponent;
    static constexpr int max_exponent10 = B::max_exponent10;
    static constexpr bool traps = B::traps;
    static constexpr bool tinyness_before = B::tinyness_before;

    static constexpr D min() noexcept { return D(B::min()); }
    static constexpr D max() noexcept { return D(B::max()); }
    static constexpr D lowest() noexcept { return D(B::lowest()); }
    static constexpr D epsilon() noexcept { return D(B::epsilon()); }
    static constexpr D round_error() noexcept { return D(B::round_error()); }
    static constexpr D infinity() noexcept { return D(B::infinity()); }
    static constexpr D quiet_NaN() noexcept { return D(B::quiet_NaN()); }
    static constexpr D signaling_NaN() noexcept { return D(B::signaling_NaN()); }
    static constexpr D denorm_min() noexcept { return D(B::denorm_min()); }
};

}  // namespace std
