#pragma once
/// \file
/// Semi-implicit (symplectic) Euler for an ODE car-following model, SUMO's default update:
/// the speed first, clipped at 0, then the position with the *new* speed:
///
///     v'_i = max(0, v_i + a_i dt),     x'_i = x_i + v'_i dt,     a_i = a(v_i, v_L, s_i)
///
/// Its step Jacobian follows from x' = x + dt·v': the x-row is [1, 0] plus dt times the v-row.
/// On unclipped rows (v_i + a_i dt > 0), with a_s, a_v, a_vL the model's partials,
///
///     self   [1 − dt² a_s, dt (1 + dt a_v);  −dt a_s, 1 + dt a_v]
///     leader [    dt² a_s,        dt² a_vL;   dt a_s,     dt a_vL]
///
/// and ∂(x', v')/∂θ = (dt², dt)·∂a/∂θ. Where the clip is active (v_i + a_i dt <= 0, ties
/// included, as in ExplicitEuler) v' = 0 and x' = x: the v-row and the parameter rows are
/// zero and the x-row is [1, 0] on itself, nothing on the leader.
///
/// The scheme is its update and these local partials; `SingleStage` (integrators/single_stage.hpp)
/// drives it: the forward step for any scalar (the Dual policy runs the very same code; `in` and
/// `out` may be the same object) and the blocks above by the chain rule through a.

#include "traad/core/math.hpp"
#include "traad/integrators/single_stage.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// Semi-implicit Euler (speed first, then position with the new speed); `dt` in seconds.
class SemiImplicitEuler : public SingleStage<SemiImplicitEuler, ModelKind::ode> {
public:
    static constexpr const char* name = "SemiImplicitEuler";

    using SingleStage::SingleStage;

    /// v' = max(0, v + a dt), x' = x + v' dt, for any scalar S (double or a dual).
    template <class S>
    static VehicleUpdate<S> update(const S& x, const S& v, const S& a, double dt) {
        const S v_new = detail::clip_at_zero(S(v + a * dt));  // ties clipped, NaN kept
        return {x + v_new * dt, v_new};
    }

    /// The update and (∂v'/∂v, ∂v'/∂a) = (1, dt) (0 where clipped), ∂x'/∂· = dt ∂v'/∂·.
    static LocalPartials local_partials(double x, double v, double a, double dt) {
        const auto next = update(x, v, a, dt);
        const bool live = !(v + a * dt <= 0.0);
        const double v_v = live ? 1.0 : 0.0, v_a = live ? dt : 0.0;
        return {next.x, next.v, dt * v_v, dt * v_a, v_v, v_a};
    }

    /// The update and the blocks above written out: the v-row with one select per entry on the
    /// clip (0·∞ at a gap of 0 would be NaN), the x-row as [1, 0] + dt · v-row.
    static VehicleBlocks blocks(double x, double v, const ModelPartials& p, double dt) {
        const double v_new = v + p.m * dt;
        const bool live = !(v_new <= 0.0);
        const double vx = live ? -dt * p.d_gap : 0.0;
        const double vv = live ? 1.0 + dt * p.d_speed : 0.0;
        const double lvx = live ? dt * p.d_gap : 0.0;
        const double lvv = live ? dt * p.d_leader_speed : 0.0;
        const double v_next = live ? v_new : 0.0;
        return {x + v_next * dt, v_next, 1.0 + dt * vx, dt * vv, vx, vv, dt * lvx, dt * lvv, lvx, lvv};
    }
};

}  // namespace traad
