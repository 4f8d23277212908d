// Tests of traad/autodiff/dual.hpp: expansions of every operator and function against closed
// forms and central finite differences, nesting for higher derivatives, the kink rules, traits.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "traad/autodiff/dual.hpp"

#include "support/approx.hpp"

namespace {

using traad::Dual;
using traad::seed;

using D1 = Dual<double, 1>;
using D3 = Dual<double, 3>;
using DD = Dual<D1, 1>;   // second derivatives
using DDD = Dual<DD, 1>;  // third derivatives

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using traad::test::approx;

// Central finite difference of a double -> double function, h ~ 1e-6 relative to |x|.
template <class F>
double central_difference(const F& f, double x) {
    const double h = 1e-6 * std::max(1.0, std::abs(x));
    const double xp = x + h;
    const double xm = x - h;
    return (f(xp) - f(xm)) / (xp - xm);
}

// x seeded at both levels of a doubly nested dual: f(x).d[0].d[0] = f''(x).
DD seed2(double x) {
    return seed<1>(seed<1>(x, 0), 0);
}
DDD seed3(double x) {
    return seed<1>(seed<1>(seed<1>(x, 0), 0), 0);
}

// Checks a unary function f (generic over double and duals) with closed-form derivative df:
// value, derivative vs df and vs central differences, K = 3 directional scaling, and the
// nested second derivative vs central differences of df.
template <class F, class DF>
void check_unary(const char* name, const F& f, const DF& df, std::initializer_list<double> points) {
    for (const double x : points) {
        CAPTURE(name);
        CAPTURE(x);
        const double fx = f(x);
        const double dfx = df(x);

        const D1 y = f(seed<1>(x, 0));
        CHECK(y.v == approx(fx, 1e-14));
        CHECK(y.d[0] == approx(dfx));
        CHECK(y.d[0] == approx(central_difference(f, x), 1e-7));

        const std::array<double, 3> u{1.0, -2.5, 0.0};
        const D3 y3 = f(D3(x, u));
        CHECK(y3.v == y.v);
        for (std::size_t i = 0; i < 3; ++i) CHECK(y3.d[i] == approx(dfx * u[i]));

        const DD z = f(seed2(x));
        CHECK(z.v.v == y.v);
        CHECK(z.v.d[0] == approx(dfx));
        CHECK(z.d[0].v == approx(dfx));
        CHECK(z.d[0].d[0] == approx(central_difference(df, x), 1e-7));
    }
}

// Checks a binary function f(x, y) with partials fx, fy: dual-dual (K = 2 seeds), dual-scalar
// and scalar-dual forms, each vs closed forms and central differences.
template <class F, class FX, class FY>
void check_binary(const char* name, const F& f, const FX& fx, const FY& fy,
                  std::initializer_list<std::array<double, 2>> points) {
    for (const auto& point : points) {
        const double a = point[0];
        const double b = point[1];
        CAPTURE(name);
        CAPTURE(a);
        CAPTURE(b);
        const double fab = f(a, b);
        const double dx = fx(a, b);
        const double dy = fy(a, b);
        const double fd_x = central_difference([&](double s) { return f(s, b); }, a);
        const double fd_y = central_difference([&](double s) { return f(a, s); }, b);

        const Dual<double, 2> r = f(seed<2>(a, 0), seed<2>(b, 1));
        CHECK(r.v == approx(fab, 1e-14));
        CHECK(r.d[0] == approx(dx));
        CHECK(r.d[1] == approx(dy));
        CHECK(r.d[0] == approx(fd_x, 1e-7));
        CHECK(r.d[1] == approx(fd_y, 1e-7));

        const D1 rx = f(seed<1>(a, 0), b);
        CHECK(rx.v == approx(fab, 1e-14));
        CHECK(rx.d[0] == approx(dx));
        const D1 ry = f(a, seed<1>(b, 0));
        CHECK(ry.v == approx(fab, 1e-14));
        CHECK(ry.d[0] == approx(dy));
    }
}

template <int K>
using Width = std::integral_constant<int, K>;

template <int K>
Dual<double, K> make_dual(double value, double d0, double step) {
    Dual<double, K> x(value);
    for (std::size_t i = 0; i < std::size_t(K); ++i) x.d[i] = d0 + step * double(i);
    return x;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Construction, layout, helpers, traits
// ---------------------------------------------------------------------------------------------

static_assert(std::is_trivially_copyable_v<Dual<double, 4>>);
static_assert(std::is_trivially_destructible_v<Dual<double, 4>>);
static_assert(std::is_standard_layout_v<Dual<double, 4>>);
static_assert(std::is_trivially_copyable_v<DD>);
static_assert(sizeof(Dual<double, 4>) == 5 * sizeof(double));
static_assert(sizeof(DD) == 4 * sizeof(double));
static_assert(!std::is_convertible_v<double, Dual<double, 2>>, "scalar -> dual is explicit");
static_assert(std::is_constructible_v<Dual<double, 2>, double>);
static_assert(std::is_constructible_v<Dual<double, 2>, int>);
static_assert(std::is_constructible_v<DD, double>);
static_assert(!std::is_convertible_v<Dual<double, 2>, double>);

static_assert(traad::is_dual_v<D3>);
static_assert(traad::is_dual_v<const DD&>);
static_assert(!traad::is_dual_v<double>);
static_assert(!traad::is_dual_v<std::array<double, 2>>);
static_assert(std::is_same_v<traad::scalar_of_t<DDD>, double>);
static_assert(std::is_same_v<traad::scalar_of_t<Dual<float, 2>>, float>);
static_assert(std::is_same_v<traad::scalar_of_t<double>, double>);
static_assert(std::is_same_v<traad::promote_t<double, D3>, D3>);
static_assert(std::is_same_v<traad::promote_t<D3, double>, D3>);
static_assert(std::is_same_v<traad::promote_t<D3, D3>, D3>);
static_assert(std::is_same_v<traad::promote_t<double, double>, double>);
static_assert(std::is_same_v<traad::promote_t<int, double>, double>);
static_assert(std::is_same_v<traad::promote_t<D1, DD>, DD>);
static_assert(std::is_same_v<traad::promote_t<DD, double>, DD>);
static_assert(std::is_same_v<traad::promote_t<const double&, D3>, D3>);

namespace {
template <class A, class B>
concept has_promote = requires {
    typename traad::promote_t<A, B>;
};
}  // namespace
static_assert(has_promote<double, D3>);
static_assert(!has_promote<Dual<double, 2>, D3>, "duals of different width do not mix");

// Arithmetic is usable in constant expressions.
static_assert(seed<2>(1.5, 1).d[1] == 1.0);
static_assert((D1(2.0, {1.0}) * D1(3.0, {0.0})).d[0] == 3.0);
static_assert((D1(2.0, {1.0}) + 1.0).v == 3.0);

TEST_CASE("dual: construction zero-initialises and keeps values") {
    const Dual<double, 3> z;
    CHECK(z.v == 0.0);
    for (const double di : z.d) CHECK(di == 0.0);

    const Dual<double, 3> c(2.5);
    CHECK(c.v == 2.5);
    for (const double di : c.d) CHECK(di == 0.0);

    const Dual<double, 3> f(1.0, {2.0, 3.0, 4.0});
    CHECK(f.v == 1.0);
    CHECK(f.d[2] == 4.0);

    const std::vector<Dual<double, 4>> many(7);
    for (const auto& m : many) {
        CHECK(m.v == 0.0);
        for (const double di : m.d) CHECK(di == 0.0);
    }

    const DD nested(2.0);  // arithmetic into a nested dual
    CHECK(nested.v.v == 2.0);
    CHECK(nested.v.d[0] == 0.0);
    CHECK(nested.d[0].v == 0.0);

    const Dual<double, 2> from_int(3);
    CHECK(from_int.v == 3.0);
}

TEST_CASE("dual: seed sets one direction and rejects bad indices") {
    const auto x = seed<3>(2.0, 1);
    static_assert(std::is_same_v<std::remove_const_t<decltype(x)>, Dual<double, 3>>);
    CHECK(x.v == 2.0);
    CHECK(x.d[0] == 0.0);
    CHECK(x.d[1] == 1.0);
    CHECK(x.d[2] == 0.0);

    CHECK_THROWS_AS(seed<3>(2.0, 3), std::out_of_range);
    CHECK_THROWS_AS(seed<3>(2.0, -1), std::out_of_range);
    CHECK_THROWS_AS(seed<0>(2.0, 0), std::out_of_range);
    try {
        (void)seed<4>(1.0, 7);
        FAIL("seed<4>(1.0, 7) did not throw");
    } catch (const std::out_of_range& e) {
        const std::string what = e.what();
        CHECK(what.find("7") != std::string::npos);
        CHECK(what.find("K = 4") != std::string::npos);
    }
}

TEST_CASE("dual: value, derivative and value_of") {
    const auto x = seed<2>(1.25, 1);
    CHECK(traad::value(x) == 1.25);
    CHECK(traad::derivative(x, 0) == 0.0);
    CHECK(traad::derivative(x, 1) == 1.0);
    CHECK_THROWS_AS((void)traad::derivative(x, 2), std::out_of_range);
    CHECK_THROWS_AS((void)traad::derivative(x, -1), std::out_of_range);

    const DDD z = seed3(0.75);
    static_assert(std::is_same_v<decltype(traad::value_of(z)), double>);
    static_assert(std::is_same_v<decltype(traad::value(z)), DD>);
    CHECK(traad::value_of(z) == 0.75);
    CHECK(traad::value_of(2.5) == 2.5);
    CHECK(traad::value_of(x) == 1.25);
    CHECK(traad::value(z).v.v == 0.75);
}

TEST_CASE("dual: numeric_limits forwards to the value type") {
    using L = std::numeric_limits<Dual<double, 2>>;
    using B = std::numeric_limits<double>;
    static_assert(L::is_specialized);
    static_assert(L::digits == B::digits && L::digits10 == B::digits10);
    static_assert(L::has_quiet_NaN && L::is_iec559 && !L::is_integer);
    static_assert(L::epsilon().v == B::epsilon());
    static_assert(std::numeric_limits<const Dual<double, 2>>::max().v == B::max());
    CHECK(L::lowest().v == B::lowest());
    CHECK(L::min().v == B::min());
    CHECK(L::infinity().v == kInf);
    CHECK(std::isnan(L::quiet_NaN().v));
    for (const double di : L::max().d) CHECK(di == 0.0);
    CHECK(std::numeric_limits<DD>::epsilon().v.v == B::epsilon());
}

TEST_CASE("dual: streaming prints value and derivatives") {
    std::ostringstream os;
    os << Dual<double, 2>(1.5, {-2.0, 0.25});
    const std::string s = os.str();
    CHECK(s.find("1.5") != std::string::npos);
    CHECK(s.find("-2") != std::string::npos);
    CHECK(s.find("0.25") != std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Arithmetic
// ---------------------------------------------------------------------------------------------

TEST_CASE_TEMPLATE("dual: arithmetic expansions, all operators and operand orders", W, Width<1>, Width<2>, Width<4>,
                   Width<7>) {
    constexpr int K = W::value;
    using D = Dual<double, K>;
    const double a = 1.7, b = -0.6, s = 2.3;
    const D x = make_dual<K>(a, 0.3, 0.25);
    const D y = make_dual<K>(b, -1.1, 0.4);
    const auto u = [&](std::size_t i) { return x.d[i]; };
    const auto w = [&](std::size_t i) { return y.d[i]; };

    const D add = x + y, sub = x - y, mul = x * y, div = x / y, neg = -x, pos = +x;
    CHECK(add.v == a + b);
    CHECK(sub.v == a - b);
    CHECK(mul.v == a * b);
    CHECK(div.v == a / b);
    CHECK(neg.v == -a);
    CHECK(pos.v == a);
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
        CAPTURE(i);
        CHECK(add.d[i] == approx(u(i) + w(i)));
        CHECK(sub.d[i] == approx(u(i) - w(i)));
        CHECK(mul.d[i] == approx(a * w(i) + u(i) * b));
        CHECK(div.d[i] == approx((u(i) * b - a * w(i)) / (b * b)));
        CHECK(neg.d[i] == -u(i));
        CHECK(pos.d[i] == u(i));
    }

    // dual (op) scalar and scalar (op) dual
    const D xs_add = x + s, sx_add = s + x, xs_sub = x - s, sx_sub = s - x;
    const D xs_mul = x * s, sx_mul = s * x, xs_div = x / s, sx_div = s / x;
    CHECK(xs_add.v == a + s);
    CHECK(sx_add.v == s + a);
    CHECK(xs_sub.v == a - s);
    CHECK(sx_sub.v == s - a);
    CHECK(xs_mul.v == a * s);
    CHECK(sx_mul.v == s * a);
    CHECK(xs_div.v == a / s);
    CHECK(sx_div.v == s / a);
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
        CAPTURE(i);
        CHECK(xs_add.d[i] == u(i));
        CHECK(sx_add.d[i] == u(i));
        CHECK(xs_sub.d[i] == u(i));
        CHECK(sx_sub.d[i] == -u(i));
        CHECK(xs_mul.d[i] == approx(u(i) * s));
        CHECK(sx_mul.d[i] == approx(s * u(i)));
        CHECK(xs_div.d[i] == approx(u(i) / s));
        CHECK(sx_div.d[i] == approx(-s * u(i) / (a * a)));
    }

    // The reciprocal (s = 1, its own branch: (1/a)² instead of (1/a)/a): the value's bits, and
    // the derivative −u/a² (an int 1 and a double 1 alike).
    const D recip = 1.0 / x, recip_int = 1 / x;
    CHECK(recip.v == 1.0 / a);
    CHECK(recip_int.v == 1.0 / a);
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
        CAPTURE(i);
        CHECK(recip.d[i] == approx(-u(i) / (a * a)));
        CHECK(recip_int.d[i] == recip.d[i]);
    }

    // int literals go through T
    const D xi_mul = x * 2, ix_mul = 2 * x, xi_add = x + 1, ix_add = 1 + x;
    const D xi_sub = x - 1, ix_sub = 1 - x, xi_div = x / 2, ix_div = 2 / x;
    CHECK(xi_mul.v == 2.0 * a);
    CHECK(ix_mul.v == 2.0 * a);
    CHECK(xi_add.v == a + 1.0);
    CHECK(ix_add.v == 1.0 + a);
    CHECK(xi_sub.v == a - 1.0);
    CHECK(ix_sub.v == 1.0 - a);
    CHECK(xi_div.v == a / 2.0);
    CHECK(ix_div.v == 2.0 / a);
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
        CHECK(xi_mul.d[i] == 2.0 * u(i));
        CHECK(ix_mul.d[i] == 2.0 * u(i));
        CHECK(xi_add.d[i] == u(i));
        CHECK(ix_add.d[i] == u(i));
        CHECK(xi_sub.d[i] == u(i));
        CHECK(ix_sub.d[i] == -u(i));
        CHECK(xi_div.d[i] == approx(u(i) / 2.0));
        CHECK(ix_div.d[i] == approx(-2.0 * u(i) / (a * a)));
    }

    // compound assignments agree with the binary operators (to rounding: the compiler may
    // contract or fold the two code paths differently)
    const auto same = [](const D& p, const D& q) {
        CHECK(p.v == approx(q.v, 1e-15));
        for (std::size_t i = 0; i < std::size_t(K); ++i) CHECK(p.d[i] == approx(q.d[i], 1e-15));
    };
    D c = x;
    c += y;
    same(c, add);
    c = x;
    c -= y;
    same(c, sub);
    c = x;
    c *= y;
    same(c, mul);
    c = x;
    c /= y;
    same(c, div);
    c = x;
    c += s;
    same(c, xs_add);
    c = x;
    c -= s;
    same(c, xs_sub);
    c = x;
    c *= s;
    same(c, xs_mul);
    c = x;
    c /= s;
    same(c, xs_div);
    c = x;
    c *= 2;
    c += 1;
    c -= 3;
    c /= 4;
    CHECK(c.v == approx((2.0 * a + 1.0 - 3.0) / 4.0));
    for (std::size_t i = 0; i < std::size_t(K); ++i) CHECK(c.d[i] == approx(u(i) / 2.0));

    // self-aliasing compound assignment: x *= x is x², x /= x is 1 with zero derivative
    D sq = x;
    const D& sq_alias = sq;
    sq *= sq_alias;
    D one = x;
    const D& one_alias = one;
    one /= one_alias;
    CHECK(sq.v == a * a);
    CHECK(one.v == 1.0);
    for (std::size_t i = 0; i < std::size_t(K); ++i) {
        CHECK(sq.d[i] == approx(2.0 * a * u(i)));
        CHECK(one.d[i] == approx(0.0));
    }
}

TEST_CASE("dual: an expression with every operator matches central differences") {
    // g(t) with x = 1.3 + t, y = 0.4 − 2t
    const auto g = [](auto t) {
        const auto x = 1.3 + t;
        const auto y = 0.4 - 2.0 * t;
        auto r = (x * y) / (x - 3.0) + 2.0 / x - y / 4.0 + (-x) * 0.5 + (+y);
        r *= x;
        r += y;
        r -= 1.5;
        r /= (y + 5.0);
        r = r * 2 + 1 - x / 3 - 7 / (x + 10);
        return r;
    };
    for (const double t : {-0.7, -0.1, 0.0, 0.35, 1.2}) {
        CAPTURE(t);
        const D1 r = g(seed<1>(t, 0));
        CHECK(r.v == approx(g(t), 1e-14));
        CHECK(r.d[0] == approx(central_difference(g, t), 1e-7));
    }
}

TEST_CASE("dual: comparisons use the value only, both operand orders") {
    const D1 a(1.0, {5.0}), b(1.0, {-3.0}), c(2.0, {0.0});
    CHECK(a == b);
    CHECK_FALSE(a != b);
    CHECK(a < c);
    CHECK(a <= b);
    CHECK(c > a);
    CHECK(c >= a);
    CHECK_FALSE(a < b);
    CHECK_FALSE(a > b);

    CHECK(a == 1.0);
    CHECK(1.0 == a);
    CHECK(a != 2.0);
    CHECK(2.0 != a);
    CHECK(a < 1.5);
    CHECK(0.5 < a);
    CHECK(a <= 1.0);
    CHECK(1.0 <= a);
    CHECK(a > 0.5);
    CHECK(1.5 > a);
    CHECK(a >= 1.0);
    CHECK(1.0 >= a);
    CHECK(a == 1);
    CHECK(2 > a);

    const DD n = seed2(3.0);
    CHECK(n == 3.0);
    CHECK(n == D1(3.0, {7.0}));
    CHECK(D1(2.0) < n);
    CHECK(n > 2);
}

TEST_CASE("dual: nested duals mix with their value type and with plain scalars") {
    const DD x = seed2(1.5);
    const D1 c(2.0, {0.5});  // a quantity varying at the inner level only
    const DD p = x * c, q = c * x, r = x + c, s = c - x, t = x / c, z = x * 2 + 1.0;
    // inner-level derivative includes c's, outer level not
    CHECK(p.v.v == 3.0);
    CHECK(p.v.d[0] == approx(1.0 * 2.0 + 1.5 * 0.5));
    CHECK(p.d[0].v == 2.0);
    CHECK(p.d[0].d[0] == 0.5);
    CHECK(q.v.d[0] == p.v.d[0]);
    CHECK(r.v.v == 3.5);
    CHECK(s.d[0].v == -1.0);
    CHECK(t.v.v == 0.75);
    CHECK(z.v.v == 4.0);
    CHECK(z.d[0].v == 2.0);
}

// ---------------------------------------------------------------------------------------------
// Elementary functions
// ---------------------------------------------------------------------------------------------

TEST_CASE("dual: unary functions vs closed forms and central differences") {
    using std::numbers::ln10;
    using std::numbers::ln2;
    check_unary(
        "sqrt",
        [](auto x) {
            using std::sqrt;
            return sqrt(x);
        },
        [](double x) { return 0.5 / std::sqrt(x); }, {0.04, 0.7, 2.0, 13.0});
    check_unary(
        "cbrt",
        [](auto x) {
            using std::cbrt;
            return cbrt(x);
        },
        [](double x) { return 1.0 / (3.0 * std::cbrt(x) * std::cbrt(x)); }, {-8.0, -0.3, 0.5, 9.0});
    check_unary(
        "square",
        [](auto x) {
            using traad::square;
            if constexpr (std::is_same_v<decltype(x), double>)
                return x * x;
            else
                return square(x);
        },
        [](double x) { return 2.0 * x; }, {-2.0, 0.0, 0.3, 4.0});
    check_unary(
        "exp",
        [](auto x) {
            using std::exp;
            return exp(x);
        },
        [](double x) { return std::exp(x); }, {-3.0, -0.2, 0.0, 1.0, 2.5});
    check_unary(
        "exp2",
        [](auto x) {
            using std::exp2;
            return exp2(x);
        },
        [](double x) { return std::exp2(x) * ln2; }, {-2.0, 0.0, 0.7, 3.0});
    check_unary(
        "expm1",
        [](auto x) {
            using std::expm1;
            return expm1(x);
        },
        [](double x) { return std::exp(x); }, {-1.0, 1e-3, 0.5, 2.0});
    check_unary(
        "log",
        [](auto x) {
            using std::log;
            return log(x);
        },
        [](double x) { return 1.0 / x; }, {0.1, 0.9, 1.0, 7.5});
    check_unary(
        "log2",
        [](auto x) {
            using std::log2;
            return log2(x);
        },
        [](double x) { return 1.0 / (x * ln2); }, {0.25, 1.0, 3.0});
    check_unary(
        "log10",
        [](auto x) {
            using std::log10;
            return log10(x);
        },
        [](double x) { return 1.0 / (x * ln10); }, {0.25, 1.0, 30.0});
    check_unary(
        "log1p",
        [](auto x) {
            using std::log1p;
            return log1p(x);
        },
        [](double x) { return 1.0 / (1.0 + x); }, {-0.5, 0.0, 1e-4, 3.0});
    check_unary(
        "sin",
        [](auto x) {
            using std::sin;
            return sin(x);
        },
        [](double x) { return std::cos(x); }, {-2.0, 0.0, 0.6, 3.0});
    check_unary(
        "cos",
        [](auto x) {
            using std::cos;
            return cos(x);
        },
        [](double x) { return -std::sin(x); }, {-2.0, 0.1, 0.6, 3.0});
    check_unary(
        "tan",
        [](auto x) {
            using std::tan;
            return tan(x);
        },
        [](double x) { return 1.0 / (std::cos(x) * std::cos(x)); }, {-1.0, 0.0, 0.4, 1.2});
    check_unary(
        "asin",
        [](auto x) {
            using std::asin;
            return asin(x);
        },
        [](double x) { return 1.0 / std::sqrt(1.0 - x * x); }, {-0.8, 0.0, 0.3, 0.6});
    check_unary(
        "acos",
        [](auto x) {
            using std::acos;
            return acos(x);
        },
        [](double x) { return -1.0 / std::sqrt(1.0 - x * x); }, {-0.8, 0.0, 0.3, 0.6});
    check_unary(
        "atan",
        [](auto x) {
            using std::atan;
            return atan(x);
        },
        [](double x) { return 1.0 / (1.0 + x * x); }, {-3.0, 0.0, 0.5, 10.0});
    check_unary(
        "sinh",
        [](auto x) {
            using std::sinh;
            return sinh(x);
        },
        [](double x) { return std::cosh(x); }, {-2.0, 0.0, 0.5, 3.0});
    check_unary(
        "cosh",
        [](auto x) {
            using std::cosh;
            return cosh(x);
        },
        [](double x) { return std::sinh(x); }, {-2.0, 0.2, 0.5, 3.0});
    check_unary(
        "tanh",
        [](auto x) {
            using std::tanh;
            return tanh(x);
        },
        [](double x) { return 1.0 - std::tanh(x) * std::tanh(x); }, {-2.0, 0.0, 0.5, 1.5});
    check_unary(
        "abs",
        [](auto x) {
            using std::abs;
            return abs(x);
        },
        [](double x) { return x > 0 ? 1.0 : -1.0; }, {-2.0, -0.1, 0.3, 5.0});
    check_unary(
        "fabs",
        [](auto x) {
            using std::fabs;
            return fabs(x);
        },
        [](double x) { return x > 0 ? 1.0 : -1.0; }, {-2.0, -0.1, 0.3, 5.0});
    check_unary(
        "pow(x, 2.5)",
        [](auto x) {
            using std::pow;
            return pow(x, 2.5);
        },
        [](double x) { return 2.5 * std::pow(x, 1.5); }, {0.2, 1.0, 3.0});
    check_unary(
        "pow(x, -1.5)",
        [](auto x) {
            using std::pow;
            return pow(x, -1.5);
        },
        [](double x) { return -1.5 * std::pow(x, -2.5); }, {0.3, 1.0, 3.0});
    check_unary(
        "pow(x, 3)",
        [](auto x) {
            using std::pow;
            return pow(x, 3);
        },
        [](double x) { return 3.0 * x * x; }, {-2.0, -0.5, 0.5, 2.0});
    check_unary(
        "pow(2.0, x)",
        [](auto x) {
            using std::pow;
            return pow(2.0, x);
        },
        [](double x) { return std::pow(2.0, x) * ln2; }, {-1.0, 0.0, 2.5});
    check_unary(
        "composite",
        [](auto x) {
            using std::exp;
            using std::sin;
            using std::sqrt;
            return exp(sin(x)) * sqrt(x * x + 1.0) / (2.0 + x);
        },
        [](double x) {
            const double e = std::exp(std::sin(x)), r = std::sqrt(x * x + 1.0), q = 2.0 + x;
            return e * std::cos(x) * r / q + e * (x / r) / q - e * r / (q * q);
        },
        {-1.0, 0.0, 0.8, 3.0});
}

TEST_CASE("dual: math functions are found by ADL without using-declarations") {
    const D1 x = seed<1>(0.5, 0);
    CHECK(sqrt(x).v == std::sqrt(0.5));
    CHECK(exp(x).d[0] == std::exp(0.5));
    CHECK(pow(x, 2).d[0] == 1.0);
    CHECK(max(x, 0.2).v == 0.5);
    CHECK(isfinite(x));
}

TEST_CASE("dual: rounding functions have zero derivative") {
    for (const double x : {-2.5, -0.3, 0.0, 0.5, 1.7}) {
        CAPTURE(x);
        const D3 y(x, {1.0, 2.0, -1.0});
        const D3 f = floor(y), c = ceil(y), r = round(y), t = trunc(y);
        CHECK(f.v == std::floor(x));
        CHECK(c.v == std::ceil(x));
        CHECK(r.v == std::round(x));
        CHECK(t.v == std::trunc(x));
        for (std::size_t i = 0; i < 3; ++i) {
            CHECK(f.d[i] == 0.0);
            CHECK(c.d[i] == 0.0);
            CHECK(r.d[i] == 0.0);
            CHECK(t.d[i] == 0.0);
        }
    }
}

TEST_CASE("dual: pow(x, n) for integer n, by repeated squaring") {
    for (const int n : {-4, -3, -2, -1, 0, 1, 2, 3, 4, 5, 7, 10}) {
        for (const double x : {-1.7, -0.4, 0.6, 1.3, 2.9}) {
            CAPTURE(n);
            CAPTURE(x);
            const D1 y = pow(seed<1>(x, 0), n);
            CHECK(y.v == approx(std::pow(x, n), 1e-14));
            CHECK(y.d[0] == approx(n == 0 ? 0.0 : n * std::pow(x, n - 1), 1e-13));
            CHECK(y.d[0] == approx(central_difference([n](double s) { return std::pow(s, n); }, x), 1e-7));
            const DD z = pow(seed2(x), n);
            CHECK(z.d[0].d[0] == approx(double(n) * (n - 1) * std::pow(x, n - 2), 1e-12));
        }
    }
    // exact sequences of products
    CHECK(pow(D1(3.0, {1.0}), 4).v == 81.0);
    CHECK(pow(D1(3.0, {1.0}), 4).d[0] == 108.0);
    CHECK(pow(D1(1.5, {1.0}), 3).v == 1.5 * 1.5 * 1.5);
    CHECK(pow(D1(2.0, {1.0}), -2).v == 0.25);
    // other integer types pick the same overload
    CHECK(pow(D1(1.5, {1.0}), 3L).d[0] == pow(D1(1.5, {1.0}), 3).d[0]);
    CHECK(pow(D1(1.5, {1.0}), 3U).d[0] == pow(D1(1.5, {1.0}), 3).d[0]);
    // the magnitude of INT_MIN does not overflow
    const D1 m = pow(D1(1.0, {1.0}), std::numeric_limits<int>::min());
    CHECK(m.v == 1.0);
    CHECK(m.d[0] == double(std::numeric_limits<int>::min()));
}

TEST_CASE("dual: pow(x, y) for a real exponent, including a negative base with integral y") {
    for (const double y : {-1.5, 0.5, 1.0, 2.0, 3.5, 4.0}) {
        for (const double x : {0.3, 1.0, 2.2}) {
            CAPTURE(y);
            CAPTURE(x);
            const D1 r = pow(seed<1>(x, 0), y);
            CHECK(r.v == std::pow(x, y));
            CHECK(r.d[0] == approx(y * std::pow(x, y - 1.0)));
            CHECK(r.d[0] == approx(central_difference([y](double s) { return std::pow(s, y); }, x), 1e-7));
        }
    }
    const D1 neg = pow(seed<1>(-2.0, 0), 3.0);
    CHECK(neg.v == -8.0);
    CHECK(neg.d[0] == approx(12.0));
    const D1 zero_exp = pow(seed<1>(2.0, 0), 0.0);
    CHECK(zero_exp.v == 1.0);
    CHECK(zero_exp.d[0] == 0.0);
    // float exponent with a double dual
    CHECK(pow(seed<1>(2.0, 0), 2.0f).d[0] == approx(4.0));
}

TEST_CASE("dual: binary functions vs closed forms and central differences") {
    check_binary(
        "pow",
        [](auto x, auto y) {
            using std::pow;
            return pow(x, y);
        },
        [](double x, double y) { return y * std::pow(x, y - 1.0); },
        [](double x, double y) { return std::pow(x, y) * std::log(x); },
        {{{0.5, 2.0}}, {{1.7, -0.8}}, {{3.0, 1.5}}, {{1.0, 0.3}}});
    check_binary(
        "hypot",
        [](auto x, auto y) {
            using std::hypot;
            return hypot(x, y);
        },
        [](double x, double y) { return x / std::hypot(x, y); },
        [](double x, double y) { return y / std::hypot(x, y); }, {{{3.0, 4.0}}, {{-1.0, 0.5}}, {{0.2, -2.0}}});
    check_binary(
        "atan2",
        [](auto y, auto x) {
            using std::atan2;
            return atan2(y, x);
        },
        [](double y, double x) { return x / (x * x + y * y); }, [](double y, double x) { return -y / (x * x + y * y); },
        {{{1.0, 2.0}}, {{1.0, -2.0}}, {{-1.5, -0.5}}, {{-0.3, 0.7}}});
    check_binary(
        "max",
        [](auto x, auto y) {
            using std::max;
            return max(x, y);
        },
        [](double x, double y) { return x > y ? 1.0 : 0.0; }, [](double x, double y) { return x > y ? 0.0 : 1.0; },
        {{{1.0, 2.0}}, {{2.5, -1.0}}, {{-3.0, -2.0}}});
    check_binary(
        "min",
        [](auto x, auto y) {
            using std::min;
            return min(x, y);
        },
        [](double x, double y) { return x < y ? 1.0 : 0.0; }, [](double x, double y) { return x < y ? 0.0 : 1.0; },
        {{{1.0, 2.0}}, {{2.5, -1.0}}, {{-3.0, -2.0}}});
    check_binary(
        "product-quotient", [](auto x, auto y) { return x * y / (x + y * y + 2.0); },
        [](double x, double y) {
            const double q = x + y * y + 2.0;
            return y / q - x * y / (q * q);
        },
        [](double x, double y) {
            const double q = x + y * y + 2.0;
            return x / q - x * y * 2.0 * y / (q * q);
        },
        {{{1.0, 2.0}}, {{-0.5, 0.3}}});
}

// ---------------------------------------------------------------------------------------------
// Higher derivatives by nesting
// ---------------------------------------------------------------------------------------------

TEST_CASE("dual: second derivatives by nesting vs closed forms") {
    for (const double x : {0.3, 1.1, 2.4}) {
        CAPTURE(x);
        // f = e^x sin x: f' = e^x (sin x + cos x), f'' = 2 e^x cos x
        const DD f = exp(seed2(x)) * sin(seed2(x));
        CHECK(f.v.v == approx(std::exp(x) * std::sin(x)));
        CHECK(f.v.d[0] == approx(std::exp(x) * (std::sin(x) + std::cos(x))));
        CHECK(f.d[0].v == approx(std::exp(x) * (std::sin(x) + std::cos(x))));
        CHECK(f.d[0].d[0] == approx(2.0 * std::exp(x) * std::cos(x)));

        // g = x^3.5: g'' = 3.5 · 2.5 x^1.5
        const DD g = pow(seed2(x), 3.5);
        CHECK(g.d[0].d[0] == approx(3.5 * 2.5 * std::pow(x, 1.5)));

        // h = sqrt(x) tanh(x) / x² vs central differences of the nested first derivative
        const auto h = [](auto t) {
            using std::sqrt;
            using std::tanh;
            return sqrt(t) * tanh(t) / (t * t);
        };
        const auto dh = [&](double t) { return h(seed<1>(t, 0)).d[0]; };
        CHECK(h(seed2(x)).d[0].d[0] == approx(central_difference(dh, x), 1e-7));

        // third derivative: (x^5)''' = 60 x², (sin x)''' = −cos x
        CHECK(pow(seed3(x), 5).d[0].d[0].d[0] == approx(60.0 * x * x));
        CHECK(sin(seed3(x)).d[0].d[0].d[0] == approx(-std::cos(x)));
    }
}

TEST_CASE("dual: mixed partial of pow(x, y) by nesting") {
    for (const auto& point : {std::array<double, 2>{0.7, 1.3}, {2.0, -0.5}, {1.5, 3.0}}) {
        const double x = point[0];
        const double y = point[1];
        CAPTURE(x);
        CAPTURE(y);
        // x varies at the outer level, y at the inner level
        const DD dx(D1(x), {D1(1.0)});
        const DD dy(D1(y, {1.0}), {D1(0.0)});
        const DD p = pow(dx, dy);
        const double xy = std::pow(x, y), lx = std::log(x);
        CHECK(p.v.v == approx(xy));
        CHECK(p.v.d[0] == approx(xy * lx));                                   // ∂/∂y
        CHECK(p.d[0].v == approx(y * std::pow(x, y - 1.0)));                  // ∂/∂x
        CHECK(p.d[0].d[0] == approx(std::pow(x, y - 1.0) * (1.0 + y * lx)));  // ∂²/∂x∂y
        // the same through pow(dual, value-type exponent)
        const DD q = pow(dx, dy.v);
        CHECK(q.d[0].d[0] == approx(p.d[0].d[0]));
        // and ∂²/∂y² of a^y for a constant base: a^y ln² a
        const DD yy = seed2(y);
        CHECK(pow(x, yy).d[0].d[0] == approx(xy * lx * lx));
    }
}

// ---------------------------------------------------------------------------------------------
// Kink rules
// ---------------------------------------------------------------------------------------------

TEST_CASE("dual: max/min ties go to the first argument, derivatives included") {
    const Dual<double, 2> a(2.0, {1.0, 0.0}), b(2.0, {0.0, 1.0});
    const Dual<double, 2> big(3.0, {5.0, 6.0}), small(1.0, {7.0, 8.0});
    using std::max;
    using std::min;

    CHECK(max(a, b).d == a.d);
    CHECK(max(b, a).d == b.d);
    CHECK(min(a, b).d == a.d);
    CHECK(min(b, a).d == b.d);
    CHECK(max(a, big).d == big.d);
    CHECK(max(big, a).d == big.d);
    CHECK(min(a, small).d == small.d);
    CHECK(min(small, a).d == small.d);

    // dual-scalar: a scalar contributes zero derivatives; ties keep the first argument
    const std::array<double, 2> zero{0.0, 0.0};
    CHECK(max(a, 2.0).d == a.d);
    CHECK(max(2.0, a).d == zero);
    CHECK(min(a, 2.0).d == a.d);
    CHECK(min(2.0, a).d == zero);
    CHECK(max(a, 3.0).v == 3.0);
    CHECK(max(a, 3.0).d == zero);
    CHECK(max(a, 1.0).d == a.d);
    CHECK(min(1.0, a).v == 1.0);
    CHECK(min(3.0, a).d == a.d);
    CHECK(max(0, a).d == a.d);  // int scalar

    // NaN comparisons are false: the first argument is returned
    const Dual<double, 2> n(kNaN, {9.0, 9.0});
    CHECK(max(a, n).d == a.d);
    CHECK(std::isnan(max(n, a).v));
}

TEST_CASE("dual: abs at zero has zero derivative") {
    const D3 z(0.0, {1.0, -1.0, 2.0});
    const D3 r = abs(z);
    CHECK(r.v == 0.0);
    for (const double di : r.d) CHECK(di == 0.0);
    const D3 m = fabs(D3(-0.0, {1.0, 1.0, 1.0}));
    CHECK(m.v == 0.0);
    CHECK_FALSE(std::signbit(m.v));
    for (const double di : m.d) CHECK(di == 0.0);
    CHECK(std::isnan(abs(D1(kNaN, {1.0})).v));
    // second derivative of |x| away from 0 is 0, at 0 everything is 0
    CHECK(abs(seed2(-1.5)).d[0].d[0] == 0.0);
    CHECK(abs(seed2(0.0)).v.d[0] == 0.0);
}

TEST_CASE("dual: pow at a zero base never gives NaN for exponents >= 1") {
    for (const double y : {1.0, 1.5, 2.0, 2.5, 3.0, 4.25}) {
        CAPTURE(y);
        const D3 x(0.0, {1.0, -2.0, 0.0});
        const D3 r = pow(x, y);
        CHECK(isfinite(r));
        CHECK(r.v == 0.0);
        const double slope = (y == 1.0) ? 1.0 : 0.0;  // y · 0^(y−1)
        CHECK(r.d[0] == slope);
        CHECK(r.d[1] == -2.0 * slope);
        CHECK(r.d[2] == 0.0);

        // dual exponent at base 0: the ln-term is 0
        const Dual<double, 2> xb(0.0, {1.0, 0.0}), yb(y, {0.0, 1.0});
        const Dual<double, 2> p = pow(xb, yb);
        CHECK(isfinite(p));
        CHECK(p.v == 0.0);
        CHECK(p.d[0] == slope);
        CHECK(p.d[1] == 0.0);

        // constant zero base, dual exponent
        const D1 c = pow(0.0, D1(y, {1.0}));
        CHECK(isfinite(c));
        CHECK(c.v == 0.0);
        CHECK(c.d[0] == 0.0);

        // nested: second derivatives at 0 are finite too (y(y−1) 0^(y−2) for y >= 2)
        const DD n = pow(seed2(0.0), y);
        if (y >= 2.0) CHECK(isfinite(n));
    }
    // 0^0 = 1 with zero derivatives, for double and dual exponents and for integer 0
    const D1 e0 = pow(D1(0.0, {1.0}), 0.0);
    CHECK(e0.v == 1.0);
    CHECK(e0.d[0] == 0.0);
    const Dual<double, 2> ee = pow(Dual<double, 2>(0.0, {1.0, 0.0}), Dual<double, 2>(0.0, {0.0, 1.0}));
    CHECK(ee.v == 1.0);
    CHECK(isfinite(ee));
    CHECK(ee.d[0] == 0.0);
    CHECK(ee.d[1] == 0.0);
    const D1 i0 = pow(D1(0.0, {1.0}), 0);
    CHECK(i0.v == 1.0);
    CHECK(i0.d[0] == 0.0);
    // integer powers at 0
    CHECK(pow(D1(0.0, {1.0}), 1).d[0] == 1.0);
    CHECK(pow(D1(0.0, {1.0}), 2).d[0] == 0.0);
    CHECK(pow(D1(0.0, {1.0}), 3).d[0] == 0.0);
    const D1 inv = pow(D1(0.0, {1.0}), -1);  // IEEE: +kInf value, -kInf slope, no NaN
    CHECK(inv.v == kInf);
    CHECK(inv.d[0] == -kInf);
}

TEST_CASE("dual: sqrt at zero gives the documented IEEE derivatives") {
    const D3 r = sqrt(D3(0.0, {1.0, -1.0, 0.0}));
    CHECK(r.v == 0.0);
    CHECK(r.d[0] == kInf);
    CHECK(r.d[1] == -kInf);
    CHECK(std::isnan(r.d[2]));
}

TEST_CASE("dual: hypot and atan2 at the origin have zero derivative") {
    const Dual<double, 2> x(0.0, {1.0, 0.0}), y(0.0, {0.0, 1.0});
    const Dual<double, 2> h = hypot(x, y), t = atan2(y, x);
    CHECK(h.v == 0.0);
    CHECK(t.v == std::atan2(0.0, 0.0));
    CHECK(isfinite(h));
    CHECK(isfinite(t));
    CHECK(h.d[0] == 0.0);
    CHECK(t.d[1] == 0.0);
}

TEST_CASE("dual: isfinite checks value and derivatives, isnan/isinf any component") {
    const D3 ok(1.0, {1.0, 2.0, 3.0});
    const D3 nan_d(1.0, {1.0, kNaN, 3.0});
    const D3 inf_d(1.0, {1.0, 2.0, -kInf});
    const D3 nan_v(kNaN, {0.0, 0.0, 0.0});
    const D3 inf_v(kInf, {0.0, 0.0, 0.0});
    CHECK(isfinite(ok));
    CHECK_FALSE(isnan(ok));
    CHECK_FALSE(isinf(ok));
    CHECK_FALSE(isfinite(nan_d));
    CHECK(isnan(nan_d));
    CHECK_FALSE(isinf(nan_d));
    CHECK_FALSE(isfinite(inf_d));
    CHECK(isinf(inf_d));
    CHECK_FALSE(isnan(inf_d));
    CHECK_FALSE(isfinite(nan_v));
    CHECK(isnan(nan_v));
    CHECK_FALSE(isfinite(inf_v));
    CHECK(isinf(inf_v));
    for (const D3& x : {ok, nan_d, inf_d, nan_v, inf_v}) CHECK(!isfinite(x) == (isnan(x) || isinf(x)));
    // recursive through nesting: a NaN second derivative
    DD n = seed2(1.0);
    CHECK(isfinite(n));
    n.d[0].d[0] = kNaN;
    CHECK_FALSE(isfinite(n));
    CHECK(isnan(n));
    // the using-std pattern works for both doubles and duals
    using std::isfinite;
    CHECK(isfinite(1.0));
    CHECK(isfinite(ok));
}

TEST_CASE("dual: float duals") {
    using F = Dual<float, 2>;
    const F x = seed<2>(1.5f, 0), y = seed<2>(0.5f, 1);
    const F r = x * 2.0 + sin(y) * x / 3 - pow(x, 2) + pow(x, 0.5f) + sqrt(y);
    static_assert(std::is_same_v<std::remove_const_t<decltype(r)>, F>);
    CHECK(r.d[0] == doctest::Approx(2.0 + std::sin(0.5) / 3.0 - 3.0 + 0.5 / std::sqrt(1.5)).epsilon(1e-5));
    CHECK(r.d[1] == doctest::Approx(std::cos(0.5) * 1.5 / 3.0 + 0.5 / std::sqrt(0.5)).epsilon(1e-5));
}
