#pragma once
// Helpers of the tests of traad/autodiff/eigen.hpp (eigen.test.cpp, eigen_products.test.cpp,
// eigen_solvers.test.cpp): dual matrices built from a value and K derivative matrices, their
// values and derivatives as double matrices, random matrices and a relative max-norm comparison.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <random>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "support/approx.hpp"

namespace eigen_test {

using traad::Dual;
using traad::seed;

template <class S, int R = Eigen::Dynamic, int C = Eigen::Dynamic>
using Mat = Eigen::Matrix<S, R, C>;
template <class S, int R = Eigen::Dynamic>
using Vec = Eigen::Matrix<S, R, 1>;

using traad::test::approx;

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

inline Mat<double> random_matrix(Eigen::Index r, Eigen::Index c, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Mat<double> m(r, c);
    for (Eigen::Index i = 0; i < r; ++i)
        for (Eigen::Index j = 0; j < c; ++j) m(i, j) = u(rng);
    return m;
}

// Max-norm relative error, with an absolute floor of the tolerance itself.
inline bool near(const Mat<double>& a, const Mat<double>& b, double rel) {
    if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
    const double scale = std::max({1.0, a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff()});
    return (a - b).cwiseAbs().maxCoeff() <= rel * scale;
}

}  // namespace eigen_test
