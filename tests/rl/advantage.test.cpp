// GAE (rl/advantage.hpp) on a hand-computed rollout with a termination and a truncation, exactly.
#include <doctest/doctest.h>

#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/rl/advantage.hpp"

TEST_CASE("GAE stops at a termination, bootstraps a truncation and the rollout's end: exact hand values") {
    // Steps 0-1: episode 1, terminated at step 1. Steps 2-3: episode 2, truncated at step 3.
    // Step 4: episode 3 runs past the rollout. Every number is a dyadic fraction, so the
    // arithmetic below is exact in double precision and the comparison is ==.
    Eigen::VectorXd r(5), v(5), vn(5), a(5);
    r << 1.0, 2.0, 0.5, -1.0, 3.0;
    v << 0.25, 0.5, 0.75, 1.0, 1.25;
    vn << 0.5, 8.0, 1.0, 1.5, 2.0;  // V(s'_1) = 8 must be ignored (terminated)
    const std::vector<unsigned char> term{0, 1, 0, 0, 0};
    const std::vector<unsigned char> end{0, 1, 0, 1, 0};
    traad::generalized_advantages(r, v, vn, term, end, 0.5, 0.5, a);
    // δ4 = 3 + 0.5·2 − 1.25 = 2.75                  A4 = δ4 = 2.75 (the rollout's end bootstraps in δ)
    // δ3 = −1 + 0.5·1.5 − 1 = −1.25                 A3 = δ3 = −1.25 (truncated: no carry from step 4)
    // δ2 = 0.5 + 0.5·1 − 0.75 = 0.25                A2 = 0.25 + 0.25·(−1.25) = −0.0625
    // δ1 = 2 + 0 − 0.5 = 1.5 (terminated)           A1 = 1.5
    // δ0 = 1 + 0.5·0.5 − 0.25 = 1                   A0 = 1 + 0.25·1.5 = 1.375
    CHECK(a(4) == 2.75);
    CHECK(a(3) == -1.25);
    CHECK(a(2) == -0.0625);
    CHECK(a(1) == 1.5);
    CHECK(a(0) == 1.375);
}

TEST_CASE("GAE with lambda 1 is the discounted return minus the value; bad input throws") {
    Eigen::VectorXd r(3), v(3), vn(3), a(3);
    r << 1.0, 1.0, 1.0;
    v << 0.0, 0.0, 0.0;
    vn << 0.0, 0.0, 5.0;
    const std::vector<unsigned char> none(3, 0);
    traad::generalized_advantages(r, v, vn, none, none, 0.5, 1.0, a);
    CHECK(a(0) == 1.0 + 0.5 + 0.25 + 0.125 * 5.0);  // 2.375, exact (dyadic)
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn.head(2), none, none, 0.5, 1.0, a), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn, none, none, 1.5, 1.0, a), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn, none, none, 0.5, -0.1, a), traad::InvalidArgument);
}
