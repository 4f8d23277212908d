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

#include <cstddef>

#include "traad/core/config.hpp"
#include "traad/core/random.hpp"
#include "traad/core/state.hpp"
#include "traad/road/leaders.hpp"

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

/// `g.vehicle_step` for vehicles 0..n−1 on plain arrays (x_out may be x, v_out may be v), at
/// time t. The integrator and the kernel are copies: read through a reference, their constants
/// could alias the output arrays and would be reloaded, not hoisted, in every iteration.
template <class Integrator, class Kernel, class S>
void each_vehicle(const Integrator g, const Kernel kernel, std::size_t n, double t, const S* x, const S* v,
                  const S* spacing, const S* v_lead, S* x_out, S* v_out) {
    TRAAD_NO_LOOP_CARRIED_DEPENDENCE
    for (std::size_t i = 0; i < n; ++i) {
        const auto next = call_vehicle_step(g, kernel, x[i], v[i], spacing[i], v_lead[i], VehicleContext{t, i});
        x_out[i] = next.x;
        v_out[i] = next.v;
    }
}

/// One step of every vehicle by `g.vehicle_step` from `in` at time t into `out` (which may alias
/// `in`: the leaders are gathered first): the generic `advance` of every single-stage
/// integrator, for any scalar S. The loop runs on plain arrays so the double case vectorises.
template <class Integrator, class Model, class Road, class S>
void advance_each_vehicle(const Integrator& g, const Model& model, const Road& road, const TrafficState<S>& in,
                          double t, TrafficState<S>& out, Leaders<S>& leaders) {
    road.leaders(in, t, leaders);
    const std::size_t n = in.size();
    out.resize(n);
    model.with_kernel([&](const auto kernel) TRAAD_FLATTEN {
        each_vehicle(g, kernel, n, t, in.x.data(), in.v.data(), leaders.spacing.data(), leaders.v_lead.data(),
                     out.x.data(), out.v.data());
    });
}

}  // namespace detail
}  // namespace traad
