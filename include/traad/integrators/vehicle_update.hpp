#pragma once
/// \file
/// What a single-stage integrator's per-vehicle update returns, and the one call the `Dual`
/// policy uses to invoke it.
///
/// A single-stage integrator (`single_stage == true`) computes the new state of vehicle i from
/// (x_i, v_i, spacing_i, v_L) alone: `vehicle_step(kernel, x, v, spacing, v_lead)`. One that
/// drives a stochastic model also needs the vehicle's `VehicleContext` (the key of its random
/// draws) and takes it as a sixth argument; `detail::call_vehicle_step` passes it exactly when
/// the integrator accepts it. `detail::advance_each_vehicle` is their generic `advance`: the
/// model's kernel for the step's dt, and the integrator's own `vehicle_loop` for kernels it has
/// one for (MapStep: Krauss's common branch), else the plain loop over `vehicle_step`.

#include <cstddef>
#include <type_traits>
#include <utility>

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

/// `model.with_kernel(dt, f)` (a kernel for this step's dt, e.g. SumoIdm's with its sub-step
/// count fixed at compile time) when the model offers it, else `model.with_kernel(f)`.
template <class Model, class F>
decltype(auto) with_step_kernel(const Model& model, double dt, F&& f) {
    if constexpr (requires { model.with_kernel(dt, f); })
        return model.with_kernel(dt, std::forward<F>(f));
    else
        return model.with_kernel(std::forward<F>(f));
}

/// One step of every vehicle from `in` at time t into `out` (which may alias `in`: the leaders
/// are gathered first): the generic `advance` of every single-stage integrator, for any scalar
/// S. For doubles, an integrator with a `vehicle_loop` for the step's kernel runs it; otherwise
/// `each_vehicle`, on plain arrays so the double case vectorises.
template <class Integrator, class Model, class Road, class S>
void advance_each_vehicle(const Integrator& g, const Model& model, const Road& road, const TrafficState<S>& in,
                          double t, TrafficState<S>& out, Leaders<S>& leaders) {
    require_consistent_sizes(in, "advance: in");  // before the road reads it (any road)
    road.leaders(in, t, leaders);
    const std::size_t n = in.size();
    out.resize(n);
    const S* x = in.x.data();
    const S* v = in.v.data();
    const S* spacing = leaders.spacing.data();
    const S* v_lead = leaders.v_lead.data();
    S* x_out = out.x.data();
    S* v_out = out.v.data();
    with_step_kernel(model, g.dt(), [&](const auto kernel) TRAAD_FLATTEN {
        if constexpr (std::is_same_v<S, double> &&
                      requires { g.vehicle_loop(kernel, n, t, x, v, spacing, v_lead, x_out, v_out); })
            g.vehicle_loop(kernel, n, t, x, v, spacing, v_lead, x_out, v_out);
        else
            each_vehicle(g, kernel, n, t, x, v, spacing, v_lead, x_out, v_out);
    });
}

}  // namespace detail
}  // namespace traad
