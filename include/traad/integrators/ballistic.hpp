#pragma once
/// \file
/// The ballistic update (Treiber & Kanagaraj 2015) for an ODE car-following model: constant
/// acceleration over the step, with the stop inside the step resolved exactly:
///
///     regular (v + a dt >= 0):  v' = v + a dt,   x' = x + v dt + ½ a dt²
///     stop    (v + a dt <  0):  v' = 0,          x' = x − v² / (2a)
///
/// A vehicle that would reverse inside the step instead stops where it reaches v = 0 (at time
/// −v/a into the step) and stays there. Both branches give the same x' and v' at v + a dt = 0,
/// so the update is continuous; its derivative jumps there, and the tie takes the regular
/// branch (the stop rule is a strict "<", as in the paper). Speeds are >= 0, so the stop branch
/// has a < 0 and x' is finite; a standing vehicle that brakes (v = 0, a < 0) keeps x' = x.
///
/// Step Jacobian, with a_s, a_v, a_vL the model's partials (∂a/∂x_i = −a_s, ∂a/∂x_L = +a_s).
/// Regular branch:
///
///     self   [1 − ½dt² a_s, dt + ½dt² a_v;  −dt a_s, 1 + dt a_v]
///     leader [    ½dt² a_s,      ½dt² a_vL;   dt a_s,     dt a_vL]      ∂(x', v')/∂θ = (½dt², dt)·∂a/∂θ
///
/// Stop branch: v' = 0 gives a zero v-row; x' = x − v²/(2a) depends on v directly and on a,
/// with ∂x'/∂a = v²/(2a²) =: q, so
///
///     self   [1 − q a_s, −v/a + q a_v;  0, 0]     leader [q a_s, q a_vL;  0, 0]     ∂x'/∂θ = q ∂a/∂θ
///
/// At v = 0 (q = 0, v/a = 0) this is [1, 0; 0, 0]: the standing vehicle's position is fixed.
///
/// The scheme is its update and the local partials (∂x'/∂v, ∂x'/∂a; ∂v'/∂v, ∂v'/∂a) =
/// (dt, ½dt²; 1, dt) regular and (−v/a, q; 0, 0) stopped; `SingleStage`
/// (integrators/single_stage.hpp) drives it: the forward step for any scalar (the Dual policy
/// runs the very same code; `in` and `out` may be the same object) and the blocks above.

#include "traad/autodiff/dual.hpp"
#include "traad/integrators/single_stage.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// The ballistic update (constant acceleration over the step, exact stop); `dt` in seconds.
class Ballistic : public SingleStage<Ballistic, ModelKind::ode> {
public:
    static constexpr const char* name = "Ballistic";

    using SingleStage::SingleStage;

    /// The regular or the stop branch (file comment), for any scalar S (double or a dual).
    template <class S>
    static VehicleUpdate<S> update(const S& x, const S& v, const S& a, double dt) {
        const S v_new = v + a * dt;
        if (value_of(v_new) < 0.0) return {x - v * v / (2.0 * a), S(0.0)};  // stops inside the step
        return {x + v * dt + (0.5 * dt * dt) * a, v_new};
    }

    /// The update and its local partials, branch-free (the loop over vehicles vectorises).
    static LocalPartials local_partials(double x, double v, double a, double dt) {
        const double half_dt2 = 0.5 * dt * dt;
        const double v_new = v + a * dt;
        const bool stop = v_new < 0.0;
        // Stop branch: x' = x − v²/(2a); its sensitivity to a is q = v²/(2a²). `a` is < 0 whenever
        // `stop` holds, so the division is safe; the regular branch divides by 1 instead, so no
        // lane ever forms 0/0.
        const double a_safe = stop ? a : 1.0;
        return {stop ? x - v * v / (2.0 * a_safe) : x + v * dt + half_dt2 * a,
                stop ? 0.0 : v_new,
                stop ? -v / a_safe : dt,
                stop ? v * v / (2.0 * a_safe * a_safe) : half_dt2,
                stop ? 0.0 : 1.0,
                stop ? 0.0 : dt};
    }
};

}  // namespace traad
