// Tests of traad/autodiff/eigen.hpp: dual matrices and vectors in Eigen products, reductions,
// norms and dense solvers, against the same computations in doubles (values), the product
// rule / implicit differentiation (derivatives) and central finite differences. Here: the
// traits, construction, fixed-size matrices and the reductions; the products are in
// eigen_products.test.cpp and the solvers in eigen_solvers.test.cpp (split for compile time).
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <sstream>
#include <type_traits>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_test_helpers.hpp"

using namespace eigen_test;

// ---------------------------------------------------------------------------------------------
// Traits
// ---------------------------------------------------------------------------------------------

TEST_CASE("eigen: NumTraits of a dual") {
    using D = Dual<double, 4>;
    using NT = Eigen::NumTraits<D>;
    static_assert(NT::IsComplex == 0);
    static_assert(NT::IsInteger == 0);
    static_assert(NT::IsSigned == 1);
    static_assert(NT::RequireInitialization == 1);
    static_assert(NT::ReadCost == 5 && NT::AddCost == 5 && NT::MulCost > NT::AddCost);
    static_assert(std::is_same_v<NT::Real, D>);
    static_assert(std::is_same_v<Eigen::ScalarBinaryOpTraits<D, double>::ReturnType, D>);
    static_assert(std::is_same_v<Eigen::ScalarBinaryOpTraits<double, D>::ReturnType, D>);
    static_assert(std::is_same_v<Eigen::ScalarBinaryOpTraits<D, D>::ReturnType, D>);
    using DD = Dual<Dual<double, 1>, 1>;
    static_assert(std::is_same_v<Eigen::ScalarBinaryOpTraits<DD, Dual<double, 1>>::ReturnType, DD>);
    CHECK(NT::epsilon().v == std::numeric_limits<double>::epsilon());
    CHECK(NT::dummy_precision().v == Eigen::NumTraits<double>::dummy_precision());
    CHECK(NT::highest().v == std::numeric_limits<double>::max());
    CHECK(NT::lowest().v == std::numeric_limits<double>::lowest());
    CHECK(NT::digits10() == std::numeric_limits<double>::digits10);
    CHECK(NT::digits() == std::numeric_limits<double>::digits);
    CHECK(std::isinf(NT::infinity().v));
    CHECK(std::isnan(NT::quiet_NaN().v));
}

TEST_CASE("eigen: dynamic dual vectors construct, fill and resize") {
    using D = Dual<double, 4>;
    Vec<D> v(5);
    for (Eigen::Index i = 0; i < v.size(); ++i) {
        CHECK(v(i).v == 0.0);  // RequireInitialization: zero, not garbage
        for (const double di : v(i).d) CHECK(di == 0.0);
    }
    v = Vec<D>::Constant(5, D(2.0));
    CHECK(v.sum().v == 10.0);
    v.setZero();
    CHECK(v.squaredNorm().v == 0.0);
    v = Vec<D>::Ones(5);
    v(4) = seed<4>(3.0, 2);
    v.conservativeResize(7);
    CHECK(v(4).v == 3.0);
    CHECK(v(4).d[2] == 1.0);
    CHECK(v.head(5).sum().v == 7.0);
    std::ostringstream os;
    os << v.head(2).transpose();
    CHECK_FALSE(os.str().empty());
}

TEST_CASE("eigen: fixed-size dual matrices") {
    using D = Dual<double, 2>;
    Eigen::Matrix<D, 3, 3> M;
    M << D(2.0), D(0.5), D(0.0), D(0.5), seed<2>(3.0, 0), D(1.0), D(0.0), D(1.0), seed<2>(4.0, 1);
    const Eigen::Matrix<D, 3, 1> v(D(1.0), D(-1.0), D(2.0));
    const Eigen::Matrix<D, 3, 1> Mv = M * v;
    // ∂(Mv)/∂M11 = e1 v1, ∂(Mv)/∂M22 = e2 v2
    CHECK(Mv(1).d[0] == -1.0);
    CHECK(Mv(2).d[1] == 2.0);
    CHECK(Mv(0).d[0] == 0.0);
    const Eigen::Matrix3d Mv_value = values(M);
    CHECK(near(values(Mv), Mv_value * Eigen::Vector3d(1.0, -1.0, 2.0), 1e-15));
    const Eigen::Matrix<D, 3, 1> Mw = M * Eigen::Vector3d(1.0, -1.0, 2.0);
    CHECK(Mw(1).d[0] == -1.0);
}

// ---------------------------------------------------------------------------------------------
// Reductions and norms
// ---------------------------------------------------------------------------------------------

TEST_CASE("eigen: dot, sum, norm and cwise operations follow the chain rule") {
    constexpr int K = 4;
    using D = Dual<double, K>;
    std::mt19937 rng(11);
    const Eigen::Index n = 9;
    const Vec<double> xv = random_matrix(n, 1, rng), yv = random_matrix(n, 1, rng);
    std::array<Mat<double>, static_cast<std::size_t>(K)> xd, yd;
    for (auto& m : xd) m = random_matrix(n, 1, rng);
    for (auto& m : yd) m = random_matrix(n, 1, rng);
    const Vec<D> x = make_dual<K>(Mat<double>(xv), xd), y = make_dual<K>(Mat<double>(yv), yd);

    const D dot = x.dot(y), sum = x.sum(), norm = x.norm(), sq = x.squaredNorm();
    const D mixed_dot = x.dot(yv);
    CHECK(dot.v == approx(xv.dot(yv)));
    CHECK(sum.v == approx(xv.sum()));
    CHECK(norm.v == approx(xv.norm()));
    CHECK(sq.v == approx(xv.squaredNorm()));
    for (std::size_t k = 0; k < K; ++k) {
        CAPTURE(k);
        const Vec<double> xk = xd[k], yk = yd[k];
        CHECK(dot.d[k] == approx(xk.dot(yv) + xv.dot(yk)));
        CHECK(mixed_dot.d[k] == approx(xk.dot(yv)));
        CHECK(sum.d[k] == approx(xk.sum()));
        CHECK(norm.d[k] == approx(xv.dot(xk) / xv.norm()));  // d‖x‖ = x·x'/‖x‖
        CHECK(sq.d[k] == approx(2.0 * xv.dot(xk)));
    }

    // norm derivative vs central differences along direction 0
    const auto norm_at = [&](double t) { return (xv + t * Vec<double>(xd[0])).norm(); };
    const double h = 1e-6;
    CHECK(norm.d[0] == approx((norm_at(h) - norm_at(-h)) / (2.0 * h), 1e-7));

    // cwise product / quotient / array functions
    const Vec<D> prod = x.cwiseProduct(y), quot = x.cwiseQuotient(y);
    const Vec<D> ex = x.array().exp().matrix(), ab = x.cwiseAbs(), sn = x.array().sin().matrix();
    const Vec<D> unit = x.normalized();
    for (Eigen::Index i = 0; i < n; ++i) {
        CAPTURE(i);
        const double a = xv(i), b = yv(i), u = xd[1](i), w = yd[1](i);
        CHECK(prod(i).d[1] == approx(u * b + a * w));
        CHECK(quot(i).d[1] == approx((u * b - a * w) / (b * b)));
        CHECK(ex(i).d[1] == approx(std::exp(a) * u));
        CHECK(ab(i).d[1] == approx(a > 0 ? u : -u));
        CHECK(sn(i).d[1] == approx(std::cos(a) * u));
        // d(x/‖x‖) = x'/‖x‖ − x (x·x') / ‖x‖³
        const double nx = xv.norm();
        CHECK(unit(i).d[1] == approx(u / nx - a * xv.dot(Vec<double>(xd[1])) / (nx * nx * nx)));
    }
    // maxCoeff picks the largest value, carrying its derivatives
    Eigen::Index arg = 0;
    const D mx = x.maxCoeff(&arg);
    Eigen::Index arg_v = 0;
    xv.maxCoeff(&arg_v);
    CHECK(arg == arg_v);
    CHECK(mx.d == x(arg).d);
    CHECK(x.allFinite());
    CHECK_FALSE(x.hasNaN());
}
