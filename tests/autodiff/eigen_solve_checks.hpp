#pragma once
// The linear family A(p) x = b(p) of the solver tests of traad/autodiff/eigen.hpp
// (eigen_solvers.test.cpp) and the check of one dense solver on it. Each solver's check is
// compiled outside the test case's file (eigen_solve_lu_llt.test.cpp, eigen_solve_qr.test.cpp):
// the dual factorisations are the heaviest code of the suite, and apart they compile in parallel.

#include <doctest/doctest.h>

#include <random>

#include <Eigen/Dense>

#include "traad/autodiff/eigen.hpp"

#include "eigen_test_helpers.hpp"

namespace eigen_test {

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

// The solver under test runs on duals only; the references (the value, the implicit derivative
// and the central difference) come from one double LU, so each solver is instantiated once.
template <class Solve>
void check_solve(const char* name, const LinearFamily& fam, double p, const Solve& solve) {
    CAPTURE(name);
    using D = Dual<double, 1>;
    const Vec<D> x = solve(fam.A(seed<1>(p, 0)), fam.b(seed<1>(p, 0)));
    const auto reference = [&](double q) { return Vec<double>(fam.A(q).partialPivLu().solve(fam.b(q))); };
    const Vec<double> xv = reference(p);
    CHECK(near(values(x), xv, 1e-13));
    // implicit differentiation: A x' = b1 − A1 x
    const Vec<double> closed = fam.A(p).partialPivLu().solve(fam.b1 - fam.A1 * xv);
    CHECK(near(derivatives(x, 0), closed, 1e-12));
    const double h = 1e-6;
    const Vec<double> fd = (reference(p + h) - reference(p - h)) / (2.0 * h);
    CHECK(near(derivatives(x, 0), fd, 1e-7));
}


// One solver on `fam` at p (check_solve with that solver's name and lambda).
void check_partial_piv_lu(const LinearFamily& fam, double p);
void check_full_piv_lu(const LinearFamily& fam, double p);
void check_inverse(const LinearFamily& fam, double p);
void check_householder_qr(const LinearFamily& fam, double p);
void check_col_piv_householder_qr(const LinearFamily& fam, double p);
void check_llt(const LinearFamily& fam, double p);
void check_ldlt(const LinearFamily& fam, double p);

}  // namespace eigen_test
