// The error helpers every validation goes through: the message names the context, the field,
// the value (full precision) and what was expected; finite/positive checks reject NaN and inf.

#include <doctest/doctest.h>

#include <limits>
#include <string>

#include <traad/core/config.hpp>
#include <traad/core/errors.hpp>

TEST_CASE("throw_invalid formats context, field, value and expectation") {
    try {
        traad::detail::throw_invalid("Ctx", "field", 0.1, "a finite value > 0");
        FAIL("expected an exception");
    } catch (const traad::InvalidArgument& e) {
        CHECK(std::string(e.what()) == "Ctx: field = 0.10000000000000001, expected a finite value > 0");
    }
}

TEST_CASE("require_positive, require_non_negative and require_finite reject what they should") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    for (double bad : {0.0, -1.0, nan, inf}) CHECK_THROWS_AS(traad::detail::require_positive("c", "f", bad), traad::InvalidArgument);
    for (double bad : {-1e-300, nan, inf}) CHECK_THROWS_AS(traad::detail::require_non_negative("c", "f", bad), traad::InvalidArgument);
    for (double bad : {nan, inf, -inf}) CHECK_THROWS_AS(traad::detail::require_finite("c", "f", bad), traad::InvalidArgument);
    CHECK_NOTHROW(traad::detail::require_positive("c", "f", 1e-300));
    CHECK_NOTHROW(traad::detail::require_non_negative("c", "f", 0.0));
    CHECK_NOTHROW(traad::detail::require_finite("c", "f", -1e300));
}

TEST_CASE("CollisionError carries the vehicle and the time") {
    const traad::CollisionError e("msg", 7, 2.5);
    CHECK(e.vehicle() == 7);
    CHECK(e.time() == 2.5);
    CHECK(std::string(e.what()) == "msg");
}

TEST_CASE("The loop hint compiles in front of a loop") {
    double a[4] = {1, 2, 3, 4};
    TRAAD_NO_LOOP_CARRIED_DEPENDENCE
    for (double& x : a) x *= 2.0;
    CHECK(a[3] == 8.0);
}
