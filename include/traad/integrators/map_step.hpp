#pragma once
/// \file
/// `MapStep`: the position update that pairs with a map model (a discrete speed-update model:
/// Krauss, Newell). The model gives the next speed, the step moves the vehicle with it, as
/// SUMO does by default:
///
///     v'_i = f(v_i, v_L, s_i; dt),     x'_i = x_i + v'_i dt
///
/// With f_s, f_v, f_vL the model's partials (∂s_i/∂x_i = −1, ∂s_i/∂x_L = +1) the step Jacobian
/// is, like semi-implicit Euler's, an x-row equal to [1, 0] plus dt times the v-row:
///
///     self   [1 − dt f_s, dt f_v;  −f_s, f_v]       leader [dt f_s, dt f_vL;  f_s, f_vL]
///
/// and ∂(x', v')/∂θ = (dt, 1)·∂f/∂θ. A map model's speed is already >= 0 (its floor is part of
/// f), so the step adds no clip of its own; the kinks of f are the model's (docs/models.md).
///
/// A stochastic model (Krauss with σ > 0) draws its randomness from the vehicle's
/// `VehicleContext` {t, i}, which `vehicle_step` passes on: every evaluation of the same step —
/// forward, dual, finite-difference — sees the same draws.
///
/// SUMO's default update is this step (`MSVehicle::executeMove` with the semi-implicit position
/// rule, `--step-method.ballistic` off): `SumoEuler` is another name for `MapStep`, and SUMO's
/// IDM (`SumoIdm`, models/sumo_idm.hpp) is a map model like Krauss. The scheme is its update and
/// the local partials (∂x'/∂v, ∂x'/∂v'_f; ∂v'/∂v, ∂v'/∂v'_f) = (0, dt; 0, 1); `SingleStage`
/// (integrators/single_stage.hpp) drives it, with a kernel's batched `next_speeds` when it has
/// one (Krauss with σ = 0).

#include "traad/integrators/single_stage.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// The position update x' = x + v' dt for a map model's next speed v'; `dt` in seconds.
class MapStep : public SingleStage<MapStep, ModelKind::map> {
public:
    static constexpr const char* name = "MapStep";

    using SingleStage::SingleStage;

    /// v' = the model's next speed, x' = x + v' dt, for any scalar S (double or a dual).
    template <class S>
    static VehicleUpdate<S> update(const S& x, const S&, const S& v_next, double dt) {
        return {S(x + v_next * dt), v_next};
    }

    /// The update and its local partials: x' moves with v' only.
    static LocalPartials local_partials(double x, double v, double v_next, double dt) {
        const auto next = update(x, v, v_next, dt);
        return {next.x, next.v, 0.0, dt, 0.0, 1.0};
    }
};

/// SUMO's default update for a speed-map model: the map step (file comment).
using SumoEuler = MapStep;

}  // namespace traad
