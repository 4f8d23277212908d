// Tests of traad/autodiff/eigen.hpp: dual matrices and vectors in Eigen products, reductions,
// norms and dense solvers, against the same computations in doubles (values), the product
// rule / implicit differentiation (derivatives) and central finite differences.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <sstream>
#include <type_traits>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

namespace {

using traad::Dual;
using traad::seed;

template <class S, int R = Eigen::Dynamic, int C = Eigen::Dynamic>
using Mat = Eigen::Matrix<S, R, C>;
template <class S, int R = Eigen::Dynamic>
using Vec = Eigen::Matrix<S, R, 1>;

doctest::Approx approx(double x, double rel = 1e-12) {
    return doctest::Approx(x).epsilon(rel);
}

// A dual matrix from a value matrix and K derivative matrices.
template <int K, int R, int C>
Mat<Dual<double, K>, R, C> make_dual(const Mat<double, R, C>& value,
                                     const std::array<Mat<double, R, C>, static_cast<std::size_t>(K)>& derivative) {
    Mat<Dual<double, K>, R, C> m(value.rows(), value.cols());
    for (Eigen::Index i = 0; i < value.rows(); ++i) {
        for (Eigen::Index j = 0; j < value.cols(); ++j) {
            m(i, j) = Dual<double, K>(value(i, j));
            for (std::size_t k = 0; k < std::size_t(K); ++k) m(i, j).d[k] = derivative[k](i, j);
        }
    }
    return m;
}

template <class Derived>
Mat<double, Derived::RowsAtCompileTime, Derived::ColsAtCompileTime> values(const Eigen::MatrixBase<Derived>& m) {
    return m.unaryExpr([](const auto& x) { return x.v; });
}

template <class Derived>
Mat<double, Derived::RowsAtCompileTime, Derived::ColsAtCompileTime> derivatives(const Eigen::MatrixBase<Derived>& m,
                                                                                std::size_t k) {
    return m.unaryExpr([k](const auto& x) { return x.d[k]; });
}

Mat<double> random_matrix(Eigen::Index r, Eigen::Index c, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Mat<double> m(r, c);
    for (Eigen::Index i = 0; i < r; ++i)
        for (Eigen::Index j = 0; j < c; ++j) m(i, j) = u(rng);
    return m;
}

// Max-norm relative error, with an absolute floor of the tolerance itself.
bool near(const Mat<double>& a, const Mat<double>& b, double rel) {
    if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
    const double scale = std::max({1.0, a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff()});
    return (a - b).cwiseAbs().maxCoeff() <= rel * scale;
}

}  // namespace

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

// ---------------------------------------------------------------------------------------------
// Products
// ---------------------------------------------------------------------------------------------

TEST_CASE_TEMPLATE("eigen: matrix-vector product of duals, values and product rule", Size,
                   std::integral_constant<int, 4>, std::integral_constant<int, 40>) {
    constexpr int K = 3;
    using D = Dual<double, K>;
    const Eigen::Index n = Size::value;  // dual GEMM: 4 coefficient-based at run time, 40 blocked
    std::mt19937 rng(7);
    const Mat<double> Av = random_matrix(n, n, rng);
    const Vec<double> xv = random_matrix(n, 1, rng);
    std::array<Mat<double>, static_cast<std::size_t>(K)> Ad, xd;
    for (auto& m : Ad) m = random_matrix(n, n, rng);
    for (auto& m : xd) m = random_matrix(n, 1, rng);
    const Mat<D> A = make_dual<K>(Av, Ad);
    const Vec<D> x = make_dual<K>(Mat<double>(xv), xd);

    const Vec<D> y = A * x;
    CHECK(near(values(y), Av * xv, 1e-14));
    for (std::size_t k = 0; k < K; ++k) {
        CAPTURE(k);
        CHECK(near(derivatives(y, k), Ad[k] * xv + Av * xd[k], 1e-13));
    }

    // matrix-matrix (GEMM kernels for n = 40) and transposed products
    const Mat<D> AA = A * A.transpose();
    CHECK(near(values(AA), Av * Av.transpose(), 1e-13));
    for (std::size_t k = 0; k < K; ++k)
        CHECK(near(derivatives(AA, k), Ad[k] * Av.transpose() + Av * Ad[k].transpose(), 1e-13));
    const Vec<D> yt = A.transpose() * x;
    CHECK(near(derivatives(yt, 0), Ad[0].transpose() * xv + Av.transpose() * xd[0], 1e-13));

    // mixed dual/double products, both orders, against the all-dual product
    const Mat<double> B = random_matrix(n, n, rng);
    const Vec<double> z = random_matrix(n, 1, rng);
    const Mat<D> Bd = B.cast<D>();
    const Vec<D> zd = z.cast<D>();
    const Vec<D> Az = A * z, Bx = B * x;
    const Mat<D> AB = A * B, BA = B * A;
    const Vec<D> Az_ref = A * zd, Bx_ref = Bd * x;
    const Mat<D> AB_ref = A * Bd, BA_ref = Bd * A;
    for (std::size_t k = 0; k < K; ++k) {
        CHECK(near(derivatives(Az, k), Ad[k] * z, 1e-13));
        CHECK(near(derivatives(Bx, k), B * xd[k], 1e-13));
        CHECK(near(derivatives(AB, k), derivatives(AB_ref, k), 1e-13));
        CHECK(near(derivatives(BA, k), derivatives(BA_ref, k), 1e-13));
    }
    CHECK(near(values(Az), values(Az_ref), 1e-13));
    CHECK(near(values(Bx), values(Bx_ref), 1e-13));
    CHECK(near(values(AB), Av * B, 1e-13));
    CHECK(near(values(BA), B * Av, 1e-13));

    // accumulate and scale forms of the mixed products
    Vec<D> acc = Vec<D>::Zero(n);
    acc.noalias() += A * z;
    acc.noalias() -= 0.5 * (A * z);
    CHECK(near(derivatives(acc, 1), 0.5 * (Ad[1] * z), 1e-13));

    // Eigen's internal entry point dst += alpha * lhs * rhs of the redirected mixed products
    {
        using Gemv = Eigen::internal::generic_product_impl<Mat<D>, Vec<double>>;
        using Gemm = Eigen::internal::generic_product_impl<Mat<double>, Mat<D>>;
        Vec<D> gv = Az;
        Gemv::scaleAndAddTo(gv, A, z, D(2.0));
        Mat<D> gm = BA;
        Gemm::scaleAndAddTo(gm, B, A, D(-1.0));
        for (std::size_t k = 0; k < K; ++k) {
            CHECK(near(derivatives(gv, k), 3.0 * (Ad[k] * z), 1e-13));
            CHECK(near(derivatives(gm, k), Mat<double>::Zero(n, n), 1e-13));
        }
        CHECK(near(values(gv), 3.0 * values(Az), 1e-13));
    }

    // scalar multiples with double and int
    const Mat<D> A2 = A * 2.0, A2l = 2.0 * A, A2i = A * 2, Ah = A / 2.0;
    CHECK(near(derivatives(A2, 2), 2.0 * Ad[2], 1e-15));
    CHECK(near(derivatives(A2l, 2), 2.0 * Ad[2], 1e-15));
    CHECK(near(derivatives(A2i, 2), 2.0 * Ad[2], 1e-15));
    CHECK(near(derivatives(Ah, 2), 0.5 * Ad[2], 1e-15));
    const Mat<D> Ap = A + Bd, Am = A.array() * B.array();
    CHECK(near(derivatives(Ap, 0), Ad[0], 1e-15));
    CHECK(near(derivatives(Am, 0), Ad[0].cwiseProduct(B), 1e-15));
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

// ---------------------------------------------------------------------------------------------
// Solvers
// ---------------------------------------------------------------------------------------------

namespace {

// A(p) = A0 + p A1, b(p) = b0 + p b1 with A0 diagonally dominant.
struct LinearFamily {
    Mat<double> A0, A1;
    Vec<double> b0, b1;

    LinearFamily(Eigen::Index n, unsigned seed_value, bool symmetric) {
        std::mt19937 rng(seed_value);
        A0 = random_matrix(n, n, rng);
        A1 = random_matrix(n, n, rng);
        if (symmetric) {
            A0 = (A0 + A0.transpose()).eval();
            A1 = (A1 + A1.transpose()).eval();
        }
        A0.diagonal().array() += 2.0 * double(n);
        b0 = random_matrix(n, 1, rng);
        b1 = random_matrix(n, 1, rng);
    }
    template <class S>
    Mat<S> A(const S& p) const {
        return A0.cast<S>() + A1.cast<S>() * p;
    }
    template <class S>
    Vec<S> b(const S& p) const {
        return b0.cast<S>() + b1.cast<S>() * p;
    }
};

template <class Solve>
void check_solve(const char* name, const LinearFamily& fam, double p, const Solve& solve) {
    CAPTURE(name);
    using D = Dual<double, 1>;
    const Vec<D> x = solve(fam.A(seed<1>(p, 0)), fam.b(seed<1>(p, 0)));
    const Vec<double> xv = solve(fam.A(p), fam.b(p));
    CHECK(near(values(x), xv, 1e-13));
    // implicit differentiation: A x' = b1 − A1 x
    const Vec<double> closed = fam.A(p).lu().solve(fam.b1 - fam.A1 * xv);
    CHECK(near(derivatives(x, 0), closed, 1e-12));
    const double h = 1e-6;
    const Vec<double> fd = (solve(fam.A(p + h), fam.b(p + h)) - solve(fam.A(p - h), fam.b(p - h))) / (2.0 * h);
    CHECK(near(derivatives(x, 0), fd, 1e-7));
}

}  // namespace

TEST_CASE("eigen: dual linear solves A(p) x = b(p) differentiate through the factorisation") {
    const LinearFamily general(6, 3, false), spd(6, 5, true);
    for (const double p : {-0.4, 0.0, 0.7}) {
        CAPTURE(p);
        check_solve("partialPivLu", general, p,
                    [](const auto& A, const auto& b) { return decltype(b.eval())(A.partialPivLu().solve(b)); });
        check_solve("fullPivLu", general, p,
                    [](const auto& A, const auto& b) { return decltype(b.eval())(A.fullPivLu().solve(b)); });
        check_solve("householderQr", general, p,
                    [](const auto& A, const auto& b) { return decltype(b.eval())(A.householderQr().solve(b)); });
        check_solve("colPivHouseholderQr", general, p,
                    [](const auto& A, const auto& b) { return decltype(b.eval())(A.colPivHouseholderQr().solve(b)); });
        check_solve("llt", spd, p, [](const auto& A, const auto& b) { return decltype(b.eval())(A.llt().solve(b)); });
        check_solve("ldlt", spd, p, [](const auto& A, const auto& b) { return decltype(b.eval())(A.ldlt().solve(b)); });
        check_solve("inverse", general, p,
                    [](const auto& A, const auto& b) { return decltype(b.eval())(A.inverse() * b); });
    }
}

TEST_CASE("eigen: determinant and inverse derivatives (Jacobi's formula)") {
    using D = Dual<double, 1>;
    for (const Eigen::Index n : {Eigen::Index(3), Eigen::Index(5)}) {
        const LinearFamily fam(n, 17, false);
        const double p = 0.3;
        const Mat<D> A = fam.A(seed<1>(p, 0));
        const Mat<double> Av = fam.A(p);
        const Mat<double> Ainv = Av.inverse();
        const D det = A.determinant();
        CHECK(det.v == approx(Av.determinant(), 1e-12));
        CHECK(det.d[0] == approx(Av.determinant() * (Ainv * fam.A1).trace(), 1e-11));
        const double h = 1e-6;
        CHECK(det.d[0] == approx((fam.A(p + h).determinant() - fam.A(p - h).determinant()) / (2.0 * h), 1e-7));
        const Mat<D> inv = A.inverse();
        CHECK(near(derivatives(inv, 0), -Ainv * fam.A1 * Ainv, 1e-12));
    }
}

TEST_CASE("eigen: nested duals give second derivatives through a solve") {
    // f(p) = b·A(p)^{-1} b with A(p) = A0 + p A1 symmetric:
    //   f'' = 2 b·A^{-1} A1 A^{-1} A1 A^{-1} b
    using DD = Dual<Dual<double, 1>, 1>;
    const LinearFamily fam(5, 23, true);
    const double p = 0.2;
    const DD pp = seed<1>(seed<1>(p, 0), 0);
    const Mat<DD> A = fam.A(pp);
    const Vec<double> b = fam.b0;
    const Vec<DD> x = A.ldlt().solve(b.cast<DD>());
    const DD f = b.cast<DD>().dot(x);
    const Mat<double> Ainv = fam.A(p).inverse();
    const Vec<double> y = Ainv * b;
    CHECK(f.v.v == approx(b.dot(y), 1e-12));
    CHECK(f.v.d[0] == approx(-y.dot(fam.A1 * y), 1e-11));
    CHECK(f.d[0].v == approx(-y.dot(fam.A1 * y), 1e-11));
    CHECK(f.d[0].d[0] == approx(2.0 * y.dot(fam.A1 * Ainv * fam.A1 * y), 1e-11));
}
