#pragma once
// A doctest::Approx with a relative tolerance given at the call: approx(x, 1e-9).

#include <doctest/doctest.h>

namespace traad::test {

inline doctest::Approx approx(double x, double rel = 1e-12) { return doctest::Approx(x).epsilon(rel); }

}  // namespace traad::test
