// The Householder QR solvers (plain and column-pivoting) for the dual linear-solve test of
// eigen_solvers.test.cpp (eigen_solve_checks.hpp). No test case here: only the checks that test
// case calls, in a file of their own so that the dual factorisations compile in parallel.
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_solve_checks.hpp"

namespace eigen_test {

void check_householder_qr(const LinearFamily& fam, double p) {
    check_solve("householderQr", fam, p,
                [](const auto& A, const auto& b) { return decltype(b.eval())(A.householderQr().solve(b)); });
}

void check_col_piv_householder_qr(const LinearFamily& fam, double p) {
    check_solve("colPivHouseholderQr", fam, p,
                [](const auto& A, const auto& b) { return decltype(b.eval())(A.colPivHouseholderQr().solve(b)); });
}

}  // namespace eigen_test
