// GAE (rl/advantage.hpp) on a hand-computed rollout with a termination and a truncation.
#include <doctest/doctest.h>

#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/rl/advantage.hpp"

TEST_CASE("GAE stops at a termination, bootstraps a truncation and the rollout's end") {
    // Steps 0-1: episode 1, terminated at step 1. Steps 2-3: episode 2, truncated at step 3.
    // Step 4: episode 3 continues past the rollout.
    Eigen::VectorXd r(5), v(5), vn(5), a(5);
    r << 1.0, 2.0, 0.5, -1.0, 3.0;
    v << 0.2, 0.4, 0.6, 0.8, 1.0;
    vn << 0.4, 9.0, 0.8, 1.5, 2.0;  // V(s'_1) = 9 must be ignored (terminated)
    const std::vector<unsigned char> term{0, 1, 0, 0, 0};
    const std::vector<unsigned char> end{0, 1, 0, 1, 0};
    const double g = 0.9, l = 0.8;
    traad::generalized_advantages(r, v, vn, term, end, g, l, a);
    const double d4 = 3.0 + g * 2.0 - 1.0;
    const double d3 = -1.0 + g * 1.5 - 0.8;  // bootstrapped from the truncated episode's last state
    const double d2 = 0.5 + g * 0.8 - 0.6;
    const double d1 = 2.0 - 0.4;
    const double d0 = 1.0 + g * 0.4 - 0.2;
    CHECK(a(4) == doctest::Approx(d4));
    CHECK(a(3) == doctest::Approx(d3));
    CHECK(a(2) == doctest::Approx(d2 + g * l * d3));
    CHECK(a(1) == doctest::Approx(d1));
    CHECK(a(0) == doctest::Approx(d0 + g * l * d1));
}

TEST_CASE("GAE with lambda 1 is the discounted return minus the value; bad input throws") {
    Eigen::VectorXd r(3), v(3), vn(3), a(3);
    r << 1.0, 1.0, 1.0;
    v << 0.0, 0.0, 0.0;
    vn << 0.0, 0.0, 5.0;
    const std::vector<unsigned char> none(3, 0);
    traad::generalized_advantages(r, v, vn, none, none, 0.5, 1.0, a);
    CHECK(a(0) == doctest::Approx(1.0 + 0.5 + 0.25 + 0.125 * 5.0));
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn.head(2), none, none, 0.5, 1.0, a), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn, none, none, 1.5, 1.0, a), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::generalized_advantages(r, v, vn, none, none, 0.5, -0.1, a), traad::InvalidArgument);
}
