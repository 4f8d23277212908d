// The LU solvers (partial and full pivoting), the inverse and the Cholesky solvers (LLT, LDLT)
// for the dual linear-solve test of eigen_solvers.test.cpp (eigen_solve_checks.hpp). No test
// case here: only the checks that test case calls, in a file of their own so that the dual
// factorisations compile in parallel (the QR solvers are in eigen_solve_qr.test.cpp).
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_solve_checks.hpp"

namespace eigen_test {

void check_partial_piv_lu(const LinearFamily& fam, double p) {
    check_solve("partialPivLu", fam, p,
                [](const auto& A, const auto& b) { return decltype(b.eval())(A.partialPivLu().solve(b)); });
}

void check_full_piv_lu(const LinearFamily& fam, double p) {
    check_solve("fullPivLu", fam, p,
                [](const auto& A, const auto& b) { return decltype(b.eval())(A.fullPivLu().solve(b)); });
}

void check_inverse(const LinearFamily& fam, double p) {
    check_solve("inverse", fam, p, [](const auto& A, const auto& b) { return decltype(b.eval())(A.inverse() * b); });
}

void check_llt(const LinearFamily& fam, double p) {
    check_solve("llt", fam, p, [](const auto& A, const auto& b) { return decltype(b.eval())(A.llt().solve(b)); });
}

void check_ldlt(const LinearFamily& fam, double p) {
    check_solve("ldlt", fam, p, [](const auto& A, const auto& b) { return decltype(b.eval())(A.ldlt().solve(b)); });
}

}  // namespace eigen_test
