#pragma once
/// \file
/// What a single-stage integrator's per-vehicle update returns, and the one call the `Dual`
/// policy uses to invoke it.
///
/// A single-stage integrator (`single_stage == true`) computes the new state of vehicle i from
/// (x_i, v_i, spacing_i, v_L) alone: `vehicle_step(kernel, x, v, spacing, v_lead)`. One that
/// drives a stochastic model also needs the vehicle's `VehicleContext` (the key of its random
/// draws) and takes it as a sixth argument; `detail::call_vehicle_step` passes it exactly when
/// the integrator accepts it.

#include "traad/core/random.hpp"

namespace traad {

/// The new position (m) and speed (m/s) of one vehicle.
template <class S>
struct VehicleUpdate {
    S x;
    S v;
};

namespace detail {

/// `g.vehicle_step(k, x, v, spacing, v_lead, ctx)` when g takes a context, else without it.
template <class Integrator, class Kernel, class S>
auto call_vehicle_step(const Integrator& g, const Kernel& k, const S& x, const S& v, const S& spacing,
                       const S& v_lead, const VehicleContext& ctx) {
    if constexpr (requires { g.vehicle_step(k, x, v, spacing, v_lead, ctx); })
        return g.vehicle_step(k, x, v, spacing, v_lead, ctx);
    else
        return g.vehicle_step(k, x, v, spacing, v_lead);
}

}  // namespace detail
}  // namespace traad
