#pragma once
/// \file
/// The paper's explicit Euler step for an ODE car-following model, with the speed clipped at 0:
///
///     x'_i = x_i + v_i dt,     v'_i = max(0, v_i + a_i dt),   a_i = a(v_i, v_L, s_i)
///
/// Its step Jacobian (docs/jacobians.md) is I + dt·J_f on unclipped rows; where the clip is
/// active (v_i + a_i dt <= 0, ties included) the v'-row is exactly zero, as in the paper, even
/// where the model's partials are infinite (a gap of exactly 0: a = −∞, clipped), so `Analytic`
/// and `Dual` agree there. A NaN acceleration is not clipped: v' (and its row) is NaN, for the
/// step checks of `Simulation` and `Rollout` to report (`check_no_collision`):
///
///     self   [1, dt; −dt ∂a/∂s, 1 + dt ∂a/∂v]      leader [0, 0; dt ∂a/∂s, dt ∂a/∂v_L]
///
/// The scheme is its update and these local partials; `SingleStage` (integrators/single_stage.hpp)
/// drives it: the forward step for any scalar (the Dual policy runs the very same code; `in` and
/// `out` may be the same object) and the blocks above by the chain rule through a.

#include "traad/core/math.hpp"
#include "traad/integrators/single_stage.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// Explicit (forward) Euler with the speed clipped at zero; `dt` in seconds.
class ExplicitEuler : public SingleStage<ExplicitEuler, ModelKind::ode> {
public:
    static constexpr const char* name = "ExplicitEuler";
    /// x' = x + v dt: the position rows are [1, dt | 0, 0] for every vehicle.
    static constexpr bool uniform_position_rows = true;

    using SingleStage::SingleStage;

    /// x' = x + v dt, v' = max(0, v + a dt), for any scalar S (double or a dual).
    template <class S>
    static VehicleUpdate<S> update(const S& x, const S& v, const S& a, double dt) {
        // S(...) and S(0.0), never S{}: expression-template scalars (Eigen's AutoDiffScalar) must
        // not leak out, and their default constructor leaves the value uninitialised.
        return {S(x + v * dt), detail::clip_at_zero(S(v + a * dt))};  // ties clipped, NaN kept
    }

    /// The update and ∂x'/∂v = dt, ∂x'/∂a = 0, (∂v'/∂v, ∂v'/∂a) = (1, dt), or 0 where clipped.
    static LocalPartials local_partials(double x, double v, double a, double dt) {
        const auto next = update(x, v, a, dt);
        const bool live = !(v + a * dt <= 0.0);  // the clip (ties clipped, NaN kept: detail::clip_at_zero)
        return {next.x, next.v, dt, 0.0, live ? 1.0 : 0.0, live ? dt : 0.0};
    }

    /// The update and the blocks above written out: one select per entry on the clip.
    static VehicleBlocks blocks(double x, double v, const ModelPartials& p, double dt) {
        const double v_new = v + p.m * dt;
        // The clip: v' = max(0, v_new), ties clipped, a NaN kept (`detail::clip_at_zero`).
        // Clipped entries are selected, not multiplied by 0: 0·∞ (a gap of 0) would be NaN.
        const bool live = !(v_new <= 0.0);
        return {x + v * dt,
                live ? v_new : 0.0,
                1.0,
                dt,
                live ? -dt * p.d_gap : 0.0,
                live ? 1.0 + dt * p.d_speed : 0.0,
                0.0,
                0.0,
                live ? dt * p.d_gap : 0.0,
                live ? dt * p.d_leader_speed : 0.0};
    }
};

}  // namespace traad
