// Tests of traad/autodiff/eigen.hpp (see eigen.test.cpp): dense solvers, the determinant and
// the inverse of dual matrices against implicit differentiation, Jacobi's formula and central
// differences, and nested duals through a solve. The solvers' checks of the first test case are
// compiled in eigen_solve_lu_llt.test.cpp and eigen_solve_qr.test.cpp.
#include <doctest/doctest.h>

#include <random>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_solve_checks.hpp"
#include "eigen_test_helpers.hpp"

using namespace eigen_test;

// ---------------------------------------------------------------------------------------------
// Solvers
// ---------------------------------------------------------------------------------------------

TEST_CASE("eigen: dual linear solves A(p) x = b(p) differentiate through the factorisation") {
    const LinearFamily general(6, 3, false), spd(6, 5, true);
    for (const double p : {-0.4, 0.0, 0.7}) {
        CAPTURE(p);
        check_partial_piv_lu(general, p);
        check_full_piv_lu(general, p);
        check_householder_qr(general, p);
        check_col_piv_householder_qr(general, p);
        check_llt(spd, p);
        check_ldlt(spd, p);
        check_inverse(general, p);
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
