// The scalar helpers added for the map models: min_of's tie rule (double and dual), and the
// integer-conversion floor and trunc against std::floor / std::trunc, with their clamps.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>

#include <traad/autodiff/dual.hpp>
#include <traad/core/math.hpp>

TEST_CASE("min_of keeps the first argument on a tie, derivatives included") {
    using D = traad::Dual<double, 2>;
    const D a = traad::seed<2>(1.0, 0), b = traad::seed<2>(1.0, 1);
    CHECK(traad::detail::min_of(a, b).d[0] == 1.0);
    CHECK(traad::detail::min_of(b, a).d[1] == 1.0);
    CHECK(traad::detail::min_of(2.0, 1.0) == 1.0);
    CHECK(traad::detail::min_of(traad::seed<2>(0.5, 1), a).d[1] == 1.0);
}

TEST_CASE("floor_clamped and trunc_clamped equal std::floor and std::trunc up to 2^52, and clamp beyond") {
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> wide(-1e6, 1e6), narrow(-3.0, 3.0);
    for (int k = 0; k < 20000; ++k) {
        const double x = k % 2 ? wide(rng) : narrow(rng);
        CHECK(traad::detail::floor_clamped(x) == std::floor(x));
        CHECK(traad::detail::trunc_clamped(x) == std::trunc(x));
    }
    for (double x : {0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 4503599627370495.5, -4503599627370495.5}) {
        CAPTURE(x);
        CHECK(traad::detail::floor_clamped(x) == std::floor(x));
        CHECK(traad::detail::trunc_clamped(x) == std::trunc(x));
    }
    const double big = traad::detail::max_fractional_double;
    CHECK(traad::detail::trunc_clamped(1e300) == big);
    CHECK(traad::detail::trunc_clamped(-1e300) == -big);
    CHECK(traad::detail::trunc_clamped(std::numeric_limits<double>::infinity()) == big);
    CHECK(traad::detail::trunc_clamped(std::numeric_limits<double>::quiet_NaN()) == big);
}
