#pragma once
/// \file
/// The contracts car-following models meet (C++20 concepts; the tables are in docs/concepts.md).
///
/// An *ODE model* gives an acceleration a(v, v_l, s) that an integrator turns into a step.
/// Its `with_kernel(f)` calls `f(k)` with a cheap-to-copy kernel `k` offering
/// `k.acceleration(v, v_l, s)`, `k.partials(v, v_l, s)` (an `AccelerationPartials`) and
/// `k.parameter_partials(v, v_l, s)`; hot loops run inside `with_kernel`.

#include <concepts>
#include <cstddef>

#include "traad/autodiff/dual.hpp"
#include "traad/models/idm.hpp"

namespace traad {

/// A continuous-time car-following model: acceleration (m/s²) from speed, leader speed, gap.
template <class M>
concept OdeModel = requires(const M& m, double v) {
    typename M::Scalar;
    { M::num_parameters } -> std::convertible_to<std::size_t>;
    m.length();
    m.acceleration(v, v, v);
    m.partials(v, v, v);
    m.parameter_partials(v, v, v);
};

}  // namespace traad
