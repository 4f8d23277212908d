#pragma once
/// \file
/// The contracts car-following models meet (C++20 concepts; the tables are in docs/concepts.md).
///
/// An *ODE model* gives an acceleration a(v, v_l, s) that an integrator turns into a step.
/// Its `with_kernel(f)` calls `f(k)` with a cheap-to-copy kernel `k` offering
/// `k.acceleration(v, v_l, s)`, `k.partials(v, v_l, s)` (an `AccelerationPartials`) and
/// `k.parameter_partials(v, v_l, s)`; hot loops run inside `with_kernel`.
///
/// A *map model* (a discrete speed-update model: Krauss, Newell) gives the next speed itself,
/// v' = f(v, v_l, s; dt), which `MapStep` pairs with a position update. Its kernel offers
/// `k.next_speed(v, v_l, s, dt, ctx)`, `k.partials(v, v_l, s, dt, ctx)` (a `SpeedPartials`) and
/// `k.parameter_partials(v, v_l, s, dt, ctx)`, where `ctx` (a `VehicleContext`) keys the random
/// draws of a stochastic model. The two concepts exclude each other (an ODE model has no
/// `next_speed`, a map model no `acceleration`), so an ODE-only integrator refuses a map model
/// at compile time and vice versa.

#include <concepts>
#include <cstddef>

#include "traad/autodiff/dual.hpp"
#include "traad/core/random.hpp"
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

/// The next speed of one vehicle and its partials (m/s, and per m, dimensionless).
template <class S>
struct SpeedPartials {
    S speed;           ///< v', m/s
    S d_gap;           ///< ∂v'/∂s, 1/s
    S d_speed;         ///< ∂v'/∂v
    S d_leader_speed;  ///< ∂v'/∂v_l
};

/// A discrete-time car-following model: the next speed (m/s) from speed, leader speed, gap,
/// the time step (s) and the vehicle's context (the key of its random draws).
template <class M>
concept MapModel = requires(const M& m, double v, const VehicleContext& ctx) {
    typename M::Scalar;
    { M::num_parameters } -> std::convertible_to<std::size_t>;
    m.length();
    m.next_speed(v, v, v, v, ctx);
    m.partials(v, v, v, v, ctx);
    m.parameter_partials(v, v, v, v, ctx);
};

}  // namespace traad
