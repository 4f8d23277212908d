// TrafficState: structure-of-arrays storage, the paper's interleaved layout, value validation.

#include <doctest/doctest.h>

#include <limits>

#include <Eigen/Core>

#include <traad/core/state.hpp>

TEST_CASE("TrafficState round-trips through the paper's interleaved layout") {
    traad::TrafficState<double> s({30.0, 20.0, 10.0}, {1.0, 2.0, 3.0});
    const Eigen::VectorXd q = s.to_interleaved();
    REQUIRE(q.size() == 6);
    CHECK(q[0] == 30.0);
    CHECK(q[1] == 1.0);
    CHECK(q[4] == 10.0);
    CHECK(q[5] == 3.0);
    const auto back = traad::TrafficState<double>::from_interleaved(q);
    CHECK(back.x == s.x);
    CHECK(back.v == s.v);
}

TEST_CASE("TrafficState rejects mismatched sizes and odd interleaved vectors") {
    CHECK_THROWS_AS(traad::TrafficState<double>({1.0, 2.0}, {1.0}), traad::InvalidArgument);
    Eigen::VectorXd odd(3);
    odd << 1, 2, 3;
    CHECK_THROWS_WITH_AS(traad::TrafficState<double>::from_interleaved(odd), doctest::Contains("even"),
                         traad::InvalidArgument);
}

TEST_CASE("validate_values names the offending vehicle and value") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    CHECK_THROWS_WITH_AS(traad::validate_values(traad::TrafficState<double>{}, "ctx"),
                         doctest::Contains("number of vehicles"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::validate_values(traad::TrafficState<double>({1.0, nan}, {0.0, 0.0}), "ctx"),
                         doctest::Contains("x[1]"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::validate_values(traad::TrafficState<double>({1.0, 0.0}, {inf, 0.0}), "ctx"),
                         doctest::Contains("v[0]"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::validate_values(traad::TrafficState<double>({1.0}, {-0.5}), "ctx"),
                         doctest::Contains("-0.5"), traad::InvalidArgument);
    CHECK_NOTHROW(traad::validate_values(traad::TrafficState<double>({1.0}, {0.0}), "ctx"));
}
