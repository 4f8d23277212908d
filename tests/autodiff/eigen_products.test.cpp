// Tests of traad/autodiff/eigen.hpp (see eigen.test.cpp): products of dual matrices and
// vectors, with each other and with double ones, against the same products in doubles and the
// product rule.
#include <doctest/doctest.h>

#include <array>
#include <cstddef>
#include <random>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_test_helpers.hpp"

using namespace eigen_test;

// ---------------------------------------------------------------------------------------------
// Products
// ---------------------------------------------------------------------------------------------

namespace eigen_test {

// All the products at size n (the matrices are dynamic: one instantiation serves every n).
void check_products(Eigen::Index n) {
    CAPTURE(n);
    constexpr int K = 3;
    using D = Dual<double, K>;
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

}  // namespace eigen_test

TEST_CASE("eigen: matrix-vector product of duals, values and product rule") {
    // dual GEMM: n = 4 is coefficient-based at run time, n = 40 goes through the blocked kernels
    check_products(4);
    check_products(40);
}
