// DualArrays and DualArrayState (autodiff/dual_arrays.hpp): each component of N duals in a row of
// its own, gathered and scattered by index; resizing keeps capacity; mismatched sizes are refused.

#include <doctest/doctest.h>

#include <cstddef>

#include <traad/autodiff/dual.hpp>
#include <traad/autodiff/dual_arrays.hpp>
#include <traad/core/errors.hpp>

TEST_CASE("DualArrays stores each component of its duals in a row of its own") {
    using D = traad::Dual<double, 3>;
    traad::DualArrays<double, 3> a(4);
    CHECK(a.size() == 4);
    for (std::size_t i = 0; i < 4; ++i) {  // a new array is all zeros
        CHECK(a[i].v == 0.0);
        for (std::size_t k = 0; k < 3; ++k) CHECK(a[i].d[k] == 0.0);
    }
    for (std::size_t i = 0; i < 4; ++i) {
        const double u = static_cast<double>(i);
        a.set(i, D(10.0 + u, {u, 2.0 * u, -u}));
    }
    // The rows, each contiguous: the values, then direction k's derivatives.
    for (std::size_t i = 0; i < 4; ++i) {
        const double u = static_cast<double>(i);
        CHECK(a.value()[i] == 10.0 + u);
        CHECK(a.derivative(0)[i] == u);
        CHECK(a.derivative(1)[i] == 2.0 * u);
        CHECK(a.derivative(2)[i] == -u);
        CHECK(a.derivative(1) - a.derivative(0) >= 4);  // rows of N that do not overlap
        CHECK(a.derivative(0) - a.value() == a.derivative(1) - a.derivative(0));
    }
    // before(i) is dual i − 1, and the zeros for i = 0 (the slot before each row).
    CHECK(a.before(2).v == a[1].v);
    CHECK(a.before(2).d[2] == a[1].d[2]);
    CHECK(a.before(0).v == 0.0);
    for (std::size_t k = 0; k < 3; ++k) CHECK(a.before(0).d[k] == 0.0);
    // N = 512 doubles is 4 KiB: the rows are padded so that they do not start 4 KiB apart.
    traad::DualArrays<double, 3> wide(512);
    CHECK((wide.derivative(0) - wide.value()) * static_cast<std::ptrdiff_t>(sizeof(double)) % 4096 != 0);
    // Writing a row changes what the gather reads, and nothing else.
    a.derivative(2)[1] = 7.5;
    const D g = a[1];
    CHECK(g.v == 11.0);
    CHECK(g.d[0] == 1.0);
    CHECK(g.d[1] == 2.0);
    CHECK(g.d[2] == 7.5);
    CHECK(a[2].d[2] == -2.0);

    // Resizing to the same N keeps the contents; to a smaller N it reuses the storage.
    const double* before = a.value();
    a.resize(4);
    CHECK(a[3].v == 13.0);
    a.resize(2);
    CHECK(a.size() == 2);
    CHECK(a.value() == before);
    CHECK(a.derivative(0) - before >= 2);  // direction 0's row after the 2 values
    CHECK(a.derivative(1) - a.derivative(0) == a.derivative(0) - before);
}

TEST_CASE("DualArrayState sizes both arrays together and refuses mismatched ones") {
    traad::DualArrayState<2> s;
    s.resize(5);
    CHECK(s.size() == 5);
    CHECK(s.v.size() == 5);
    CHECK_NOTHROW(traad::require_consistent_sizes(s, "test"));
    s.v.resize(4);  // x and v are public: a caller can resize one alone
    CHECK_THROWS_AS(traad::require_consistent_sizes(s, "test"), traad::InvalidArgument);
    CHECK_THROWS_WITH(traad::require_consistent_sizes(s, "test"), doctest::Contains("state.v.size()"));
}
