#pragma once
/// \file
/// `SingleStage<Scheme, Kind>`: the one driver of every single-stage integrator (explicit and
/// semi-implicit Euler, ballistic, the map step). A scheme says only how one vehicle moves; the
/// driver does the rest — dt and its validation, the forward step for any scalar, the
/// hand-derived step Jacobian and the parameter Jacobian (docs/architecture.md, "Integrators").
///
/// A single-stage scheme moves vehicle i from its own (x, v) and the model's output m for it:
/// m = a(v, v_L, s) for an ODE model (m/s²), m = v'(v, v_L, s; dt, ctx) for a map model (m/s).
/// It derives from `SingleStage<Scheme, Kind>` (`using SingleStage::SingleStage;`), Kind being
/// `ModelKind::ode` or `ModelKind::map` (the models it accepts), and supplies
///
///   - `static constexpr const char* name` (error messages);
///   - `template <class S> static VehicleUpdate<S> update(const S& x, const S& v, const S& m,
///     double dt)`: the new position and speed, for any scalar S (double or a dual);
///   - optionally `static LocalPartials local_partials(double x, double v, double m, double dt)`:
///     `update`'s result and its partials X_v = ∂x'/∂v, X_m = ∂x'/∂m, V_v = ∂v'/∂v, V_m = ∂v'/∂m
///     (∂x'/∂x = 1 and ∂v'/∂x = 0 for every scheme). Without it, one dual pass through `update`
///     gives them (`detail::dual_local_partials`); tests/integrators/single_stage.test.cpp
///     checks every scheme's hand partials against that default;
///   - optionally `static constexpr bool uniform_position_rows = true` when x' = x + v dt, whose
///     position rows [1, dt | 0, 0] the step Jacobian then stores as two numbers;
///   - optionally `static VehicleBlocks blocks(double x, double v, const ModelPartials& p, double
///     dt)`: the update and its two 2×2 blocks written out from the model's partials, which the
///     driver then uses instead of the chain rule below (the same numbers with fewer selects:
///     explicit and semi-implicit Euler, whose clip zeroes a whole speed row). The test checks
///     them against the chain rule through `local_partials`.
///
/// The step Jacobian is the chain rule through m, with the model's partials m_s, m_v, m_vL
/// (hand-derived or by duals: models/derivatives.hpp) and ∂s/∂x_i = −1, ∂s/∂x_L = +1:
///
///     self   [1 − X_m m_s, X_v + X_m m_v;  −V_m m_s, V_v + V_m m_v]
///     leader [    X_m m_s,       X_m m_vL;   V_m m_s,       V_m m_vL]
///
/// and ∂(x', v')/∂θ = (X_m, V_m)·∂m/∂θ. A local partial that is exactly 0 contributes exactly 0
/// (a selected zero, not a product: at a gap of 0 the model's m_s is infinite and 0·∞ is NaN), so
/// a clipped speed's row is zero as the `Dual` policy finds it.
///
/// A model may state a precondition on the state (`model.check_speeds(state, context)`, SUMO's
/// IDM: no vehicle faster than its desired speed); `advance` and `advance_with_jacobian` call
/// it before anything changes. A map kernel may offer a batched fast path for doubles,
/// `next_speeds(count, first, t, dt, v, spacing, v_lead, speed)` for blocks of at most
/// `Kernel::speed_block` vehicles (Krauss with σ = 0: models/krauss.hpp); the forward step uses
/// it and gives the same bits as the per-vehicle loop.

#include <algorithm>
#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/autodiff/dual_arrays.hpp"
#include "traad/core/config.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/core/random.hpp"
#include "traad/core/state.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/models/concepts.hpp"
#include "traad/models/derivatives.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// The new position (m) and speed (m/s) of one vehicle.
template <class S>
struct VehicleUpdate {
    S x;
    S v;
};

/// One vehicle's update (x', v') from (x, v, m) and its local partials (SingleStage's file comment).
struct LocalPartials {
    double x;    ///< x', m
    double v;    ///< v', m/s
    double x_v;  ///< ∂x'/∂v, s
    double x_m;  ///< ∂x'/∂m (s² for an acceleration, s for a speed)
    double v_v;  ///< ∂v'/∂v
    double v_m;  ///< ∂v'/∂m (s for an acceleration, 1 for a speed)
};

/// The model's output m for one vehicle and its partials in gap, own speed and leader speed.
struct ModelPartials {
    double m;               ///< a (m/s²) or v' (m/s)
    double d_gap;           ///< ∂m/∂s
    double d_speed;         ///< ∂m/∂v
    double d_leader_speed;  ///< ∂m/∂v_L
};

/// One vehicle's update and its self and leader blocks (`StepJacobian`'s entries for row i).
struct VehicleBlocks {
    double x, v;                ///< x' (m), v' (m/s)
    double xx, xv, vx, vv;      ///< ∂(x', v')/∂(x_i, v_i)
    double lxx, lxv, lvx, lvv;  ///< ∂(x', v')/∂(x_L, v_L)
};

namespace detail {

/// `Scheme::update`'s value and local partials by one dual pass (directions v, m).
template <class Scheme>
LocalPartials dual_local_partials(double x, double v, double m, double dt) {
    using D = Dual<double, 2>;
    const auto next = Scheme::update(D(x), seed<2>(v, 0), seed<2>(m, 1), dt);
    return {next.x.v, next.v.v, next.x.d[0], next.x.d[1], next.v.d[0], next.v.d[1]};
}

/// The product of a local partial and a model partial, exactly 0 where the local one is 0.
inline double chain(double local, double model) { return local == 0.0 ? 0.0 : local * model; }

/// The blocks by the chain rule through m (file comment) from the local and the model's partials.
inline VehicleBlocks chain_rule_blocks(const LocalPartials& s, const ModelPartials& p) {
    const double v_s = chain(s.v_m, p.d_gap), x_s = chain(s.x_m, p.d_gap);
    return {s.x,
            s.v,
            1.0 - x_s,
            s.x_v + chain(s.x_m, p.d_speed),
            -v_s,
            s.v_v + chain(s.v_m, p.d_speed),
            x_s,
            chain(s.x_m, p.d_leader_speed),
            v_s,
            chain(s.v_m, p.d_leader_speed)};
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

/// A state array as the vehicle loops read and write it: a `std::vector`'s raw pointer (through
/// which the loop vectorises), or a `DualArrays` itself (gathered on reading, scattered by `store`).
template <class S>
const S* elements(const std::vector<S>& a) {
    return a.data();
}
template <class S>
S* elements(std::vector<S>& a) {
    return a.data();
}
template <class T, int K>
const DualArrays<T, K>& elements(const DualArrays<T, K>& a) {
    return a;
}
template <class T, int K>
DualArrays<T, K>& elements(DualArrays<T, K>& a) {
    return a;
}
template <class S>
void store(S* a, std::size_t i, const S& value) {
    a[i] = value;
}
template <class T, int K>
void store(DualArrays<T, K>& a, std::size_t i, const Dual<T, K>& value) {
    a.set(i, value);
}

/// The model's own precondition on a state (a `TrafficState` or a `DualArrayState`), when it has
/// one (SumoIdm's speed limit).
template <class Model, class State>
void check_model_state(const Model& model, const State& state, std::string_view context) {
    if constexpr (requires { model.check_speeds(state, context); }) model.check_speeds(state, context);
}

}  // namespace detail

/// The driver of a single-stage scheme (file comment): derive `Scheme` from
/// `SingleStage<Scheme, Kind>`.
template <class Scheme, ModelKind Kind>
class SingleStage {
public:
    /// The step Jacobian has the `StepJacobian` sparsity (own state and leader's only).
    static constexpr bool single_stage = true;

    /// Throws InvalidArgument unless dt is finite and > 0 (s).
    explicit SingleStage(double dt) : dt_(dt) { detail::require_positive(Scheme::name, "dt", dt); }
    double dt() const noexcept { return dt_; }

    /// The new position and speed of one vehicle from its position x, speed v, spacing to its
    /// leader, the leader's speed and its context (the key of a stochastic model's draws), for
    /// any scalar S (double or a dual). `advance` is this function applied to every vehicle; the
    /// `Dual` policy differentiates it.
    template <class Kernel, class S>
        requires(Kind == ModelKind::ode ? OdeKernel<Kernel> : MapKernel<Kernel>)
    VehicleUpdate<S> vehicle_step(const Kernel& kernel, const S& x, const S& v, const S& spacing, const S& v_lead,
                                  const VehicleContext& context) const {
        return Scheme::update(x, v, model_output(kernel, v, v_lead, S(spacing - kernel.length), context), dt_);
    }
    /// The same for an ODE model, which draws nothing (a map model's draws need the context).
    template <OdeKernel Kernel, class S>
        requires(Kind == ModelKind::ode)
    VehicleUpdate<S> vehicle_step(const Kernel& kernel, const S& x, const S& v, const S& spacing,
                                  const S& v_lead) const {
        return vehicle_step(kernel, x, v, spacing, v_lead, VehicleContext{0.0, 0});
    }

    /// One step from `in` at time t (s) into `out` (which may alias `in`), for any scalar S.
    /// `leaders` is scratch: on a `ChainRoad` the leaders are taken inside the vehicle loop and
    /// it is left as it was.
    template <class Model, class Road, class S>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void advance(const Model& model, const Road& road, const TrafficState<S>& in, double t, TrafficState<S>& out,
                 Leaders<S>& leaders) const {
        static_assert(std::is_same_v<promote_t<S, typename Model::Scalar>, S>,
                      "the state scalar must carry the model's scalar (use a dual state with dual parameters)");
        require_consistent_sizes(in, "advance: in");  // before the road reads it (any road)
        detail::check_model_state(model, in, Scheme::name);
        const std::size_t n = in.size();
        detail::with_step_kernel(model, dt_, [&](const auto kernel) TRAAD_FLATTEN {
            using Kernel = std::remove_cvref_t<decltype(kernel)>;
            constexpr bool batched = std::is_same_v<S, double> && has_batched_speeds<Kernel>;
            if constexpr (ChainRoad<Road> && !batched) {
                each_vehicle_of_chain(*this, kernel, road, in, t, out);
                return;
            }
            road.leaders(in, t, leaders);
            out.resize(n);
            const S* x = in.x.data();
            const S* v = in.v.data();
            const S* spacing = leaders.spacing.data();
            const S* v_lead = leaders.v_lead.data();
            if constexpr (batched)
                batched_speeds(kernel, n, t, x, v, spacing, v_lead, out.x.data(), out.v.data());
            else
                each_vehicle(*this, kernel, n, t, x, v, spacing, v_lead, out.x.data(), out.v.data());
        });
    }

    /// One step of a state of K-direction duals in structure-of-arrays form (`DualArrayState`) on
    /// a chain road, into `out` (which may alias `in`): the per-vehicle update of `advance`, each
    /// vehicle's duals gathered from the arrays into registers and its result scattered back, so
    /// the vehicle loop vectorises across vehicles (jacobian::ColouredDual's step on such roads).
    /// Gives the values and derivatives that `advance` gives on a `TrafficState` of the same duals.
    template <class Model, ChainRoad Road, int K>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void advance(const Model& model, const Road& road, const DualArrayState<K>& in, double t,
                 DualArrayState<K>& out) const {
        static_assert(std::is_same_v<typename Model::Scalar, double>,
                      "a DualArrayState carries the state's directions only: the model's parameters must be double");
        require_consistent_sizes(in, "advance: in");
        detail::check_model_state(model, in, Scheme::name);
        detail::with_step_kernel(model, dt_, [&](const auto kernel) TRAAD_FLATTEN {
            each_vehicle_of_chain(*this, kernel, road, in, t, out);
        });
    }

    /// The same step of a `DualArrayState` on a chain road, each vehicle's new duals handed to
    /// `sink(i, x'_i, v'_i)` instead of stored (vehicles N − 1 … 1, then 0, as `advance`
    /// stores them): jacobian::ColouredDual takes its Jacobian blocks from them inside the
    /// vehicle loop, rather than from K derivative rows written and read back. The sink is
    /// inlined into the loop; for the loop to vectorise it must not branch (select by masks,
    /// not `?:`) and should load 8-byte elements only.
    template <class Model, ChainRoad Road, int K, class Sink>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void advance_into(const Model& model, const Road& road, const DualArrayState<K>& in, double t,
                      const Sink sink) const {
        static_assert(std::is_same_v<typename Model::Scalar, double>,
                      "a DualArrayState carries the state's directions only: the model's parameters must be double");
        require_consistent_sizes(in, "advance_into: in");
        detail::check_model_state(model, in, Scheme::name);
        const std::size_t n = in.size();
        if (n == 0) return;
        using S = Dual<double, K>;
        const FrontLeader<S> front = road.front_leader(in, t);
        detail::with_step_kernel(model, dt_, [&](const auto kernel) TRAAD_FLATTEN {
            if (n >= whole_loop_below) {
                each_vehicle_of_chain(*this, kernel, in, t, front, sink);
                return;
            }
            // Few vehicles: all of them in one loop, vehicle 0 included (its leader selected by
            // mask from `front`, its predecessor read from the zero slot before each row), so
            // no scalar epilogue of up to 7 dual updates follows N − 1 followers; the masks
            // cost more than that epilogue from a few hundred vehicles on.
            const SingleStage g = *this;
            TRAAD_NO_LOOP_CARRIED_DEPENDENCE
            for (std::size_t j = 0; j < n; ++j) {
                const std::size_t i = n - 1 - j;
                const S xi = in.x[i], vi = in.v[i];
                const std::uint64_t is_front = detail::mask_of(i == 0);
                const S spacing = detail::select_dual(is_front, front.spacing, S(in.x.before(i) - xi));
                const S v_lead = detail::select_dual(is_front, front.v_lead, in.v.before(i));
                const auto next = g.vehicle_step(kernel, xi, vi, spacing, v_lead, VehicleContext{t, i});
                sink(i, next.x, next.v);
            }
        });
    }
    /// `advance_into` steps fewer vehicles than this in one loop with vehicle 0 masked in.
    static constexpr std::size_t whole_loop_below = 256;

    /// One step and its hand-derived step Jacobian (and, if `params` is given, ∂(x', v')/∂θ).
    template <class Model, class Road>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void advance_with_jacobian(const Model& model, const Road& road, const TrafficState<double>& in, double t,
                               TrafficState<double>& out, Leaders<double>& leaders, StepJacobian<double>& J,
                               ParameterJacobian<double>* params = nullptr) const {
        static_assert(std::is_same_v<typename Model::Scalar, double>, "analytic Jacobians need double parameters");
        require_consistent_sizes(in, "advance_with_jacobian: in");  // before anything reads it (any road)
        detail::check_model_state(model, in, Scheme::name);
        const std::size_t n = in.size();
        // On a chain road, out of place and without parameter rows (which read the leaders), the
        // leaders come inside the vehicle loop.
        const bool chain = ChainRoad<Road> && params == nullptr && n > 0 && &in != &out;
        FrontLeader<double> front{Leaders<double>::no_leader, 0.0, 0.0};
        if constexpr (ChainRoad<Road>) {
            if (chain) front = road.front_leader(in, t);
        }
        if (!chain) road.leaders(in, t, leaders);
        out.resize(n);
        if constexpr (position_rows_uniform())
            J.resize_uniform_position_rows(n, 1.0, dt_);  // x' = x + v dt: [1 dt | 0 0] for everyone
        else
            J.resize(n);
        if (!chain) std::copy(leaders.index.begin(), leaders.index.end(), J.leader.begin());
        detail::with_step_kernel(model, dt_, [&](const auto kernel) {
            if (chain) {
                chain_rows(kernel, n, t, dt_, in.x.data(), in.v.data(), front, J, out.x.data(), out.v.data());
                return;
            }
            // Before `out` is written (in may alias out).
            if (params) parameter_rows(model, kernel, t, in, leaders, *params);
            rows(kernel, 0, n, t, dt_, in.x.data(), in.v.data(),
                 LeaderArrays{leaders.spacing.data(), leaders.v_lead.data()},
                 JacobianRows(J, out.x.data(), out.v.data()));
        });
    }

    /// λ = J(s)ᵀ w for the step from `s` at time t on a chain road, without forming J: the
    /// vector-Jacobian product of `advance_with_jacobian`'s J, in the same bits as its
    /// `apply_transpose` on a ring or an open lane (up to the sign of a zero), computed in one
    /// vehicle loop (a rollout's backward pass, sim/rollout.hpp). `lead` is scratch (each
    /// vehicle's part of its leader's λ). `lambda` and `lead` must be states other than `s`, `w`
    /// and each other.
    template <class Model, ChainRoad Road>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void transpose_step(const Model& model, const Road& road, const TrafficState<double>& s, double t,
                        const TrafficState<double>& w, TrafficState<double>& lambda, TrafficState<double>& lead) const {
        check_transpose(model, s, w, lambda, lead, "transpose_step", "transpose_step: s");
        if (s.size() == 0) {
            lambda.resize(0);
            return;
        }
        transpose_rows<false>(model, road, s, t, w, w, lambda, lead);
        join_transposed_parts(lambda, lead);
    }

    /// `transpose_step` with the cotangents in two parts, as a backward pass chains them:
    /// w_i = w_own_i + w_lead_{i+1} (w_lead holds N + 1 entries), and the result likewise in `own`
    /// (N) and `lead` (N + 1). Adding the leaders' parts as the next step reads them saves
    /// `transpose_step`'s second pass over λ (20 % of a 100-step backward pass,
    /// bench/rollout_gradient); `join_transposed_parts` gives λ. On a ring or an open lane the
    /// result is `transpose_step`'s bit for bit (up to the sign of a zero: x + 0 for x = −0). The
    /// four outputs' states must differ from each other and from the inputs.
    template <class Model, ChainRoad Road>
        requires(Kind == ModelKind::ode ? OdeModel<Model> : MapModel<Model>)
    void transpose_step_in_parts(const Model& model, const Road& road, const TrafficState<double>& s, double t,
                                 const TrafficState<double>& w_own, const TrafficState<double>& w_lead,
                                 TrafficState<double>& own, TrafficState<double>& lead) const {
        check_transpose(model, s, w_own, own, lead, "transpose_step_in_parts", "transpose_step_in_parts: s");
        const std::size_t n = s.size();
        if (w_lead.x.size() != n + 1 || w_lead.v.size() != n + 1)
            detail::throw_invalid("transpose_step_in_parts", "w_lead.size()", static_cast<double>(w_lead.x.size()),
                                  "the number of vehicles + 1 (" + std::to_string(n + 1) + ")");
        if (&own == &w_lead || &lead == &w_lead)
            throw InvalidArgument("transpose_step_in_parts: own and lead must be states other than w_lead");
        if (n == 0) {
            own.resize(0);
            lead.resize(1);
            lead.x[0] = lead.v[0] = 0.0;
            return;
        }
        transpose_rows<true>(model, road, s, t, w_own, w_lead, own, lead);
    }

    /// λ from its two parts (`transpose_step_in_parts`): own_i += lead_{i+1}. Throws
    /// InvalidArgument unless `lead` holds one entry more than `own`.
    static void join_transposed_parts(TrafficState<double>& own, const TrafficState<double>& lead) {
        const std::size_t n = own.size();
        if (own.v.size() != n || lead.x.size() != n + 1 || lead.v.size() != n + 1)
            detail::throw_invalid("join_transposed_parts", "lead.size()", static_cast<double>(lead.x.size()),
                                  "the number of vehicles + 1 (" + std::to_string(n + 1) + ")");
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t i = 0; i < n; ++i) {
            own.x[i] += lead.x[i + 1];
            own.v[i] += lead.v[i + 1];
        }
    }

    /// One vehicle's update and blocks from the model's output and partials: the scheme's own
    /// `blocks`, else the chain rule through its local partials (file comment).
    static VehicleBlocks vehicle_blocks(double x, double v, const ModelPartials& p, double dt) {
        if constexpr (has_blocks)
            return Scheme::blocks(x, v, p, dt);
        else
            return detail::chain_rule_blocks(local(x, v, p.m, dt), p);
    }

private:
    // Whether the scheme declares x' = x + v dt (its `uniform_position_rows`).
    static constexpr bool position_rows_uniform() {
        if constexpr (requires { Scheme::uniform_position_rows; })
            return Scheme::uniform_position_rows;
        else
            return false;
    }

    template <class Kernel, class S>
    S model_output(const Kernel& kernel, const S& v, const S& v_lead, const S& gap,
                   const VehicleContext& context) const {
        if constexpr (Kind == ModelKind::ode)
            return kernel.acceleration(v, v_lead, gap);
        else
            return kernel.next_speed(v, v_lead, gap, dt_, context);
    }

    // m and its partials in gap, own speed and leader speed (doubles).
    template <class Kernel>
    static ModelPartials model_partials(const Kernel& kernel, double v, double v_lead, double gap, double dt,
                                        const VehicleContext& context) {
        if constexpr (Kind == ModelKind::ode) {
            const auto p = acceleration_partials(kernel, v, v_lead, gap);
            return {p.acceleration, p.d_gap, p.d_speed, p.d_leader_speed};
        } else {
            const auto p = speed_partials(kernel, v, v_lead, gap, dt, context);
            return {p.speed, p.d_gap, p.d_speed, p.d_leader_speed};
        }
    }

    // A kernel with the batched speeds of the map step's fast path (file comment).
    template <class Kernel>
    static constexpr bool has_batched_speeds =
        requires(const Kernel& k, std::size_t n, double t, const double* in, double* out) {
            Kernel::speed_block;
            k.next_speeds(n, n, t, t, in, in, in, out);
        };

    // The scheme's written-out blocks, when it has them.
    static constexpr bool has_blocks = requires(const ModelPartials& p) { Scheme::blocks(0.0, 0.0, p, 0.0); };

    static LocalPartials local(double x, double v, double m, double dt) {
        if constexpr (requires { Scheme::local_partials(x, v, m, dt); })
            return Scheme::local_partials(x, v, m, dt);
        else
            return detail::dual_local_partials<Scheme>(x, v, m, dt);
    }

    // Vehicles 0..n−1 through `vehicle_step` on plain arrays (x_out may be x, v_out may be v). The
    // integrator and the kernel are copies: read through a reference, their constants could alias
    // the output arrays and would be reloaded, not hoisted, in every iteration.
    template <class Kernel, class S>
    static void each_vehicle(const SingleStage g, const Kernel kernel, std::size_t n, double t, const S* x,
                             const S* v, const S* spacing, const S* v_lead, S* x_out, S* v_out) {
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t i = 0; i < n; ++i) {
            const auto next = g.vehicle_step(kernel, x[i], v[i], spacing[i], v_lead[i], VehicleContext{t, i});
            x_out[i] = next.x;
            v_out[i] = next.v;
        }
    }

    // The same on a chain road, for a `TrafficState` or a `DualArrayState`: vehicles N − 1 … 1
    // behind their predecessor, then vehicle 0 behind the road's `front_leader` (read first).
    // Backwards, so that in place every vehicle reads its leader's start state before the
    // leader's own update overwrites it; the spacing is formed as the road's `leaders` form it,
    // so the bits are those of `each_vehicle`.
    template <class Kernel, class Road, class State>
    static void each_vehicle_of_chain(const SingleStage g, const Kernel kernel, const Road& road, const State& in,
                                      double t, State& out) {
        using S = state_scalar_t<State>;
        const std::size_t n = in.size();
        if (n == 0) {
            out.resize(0);
            return;
        }
        const FrontLeader<S> front = road.front_leader(in, t);  // before `out` is written
        out.resize(n);
        auto&& x_out = detail::elements(out.x);  // auto&&: a DualArrays is referred to, not copied
        auto&& v_out = detail::elements(out.v);
        each_vehicle_of_chain(g, kernel, in, t, front, [&](std::size_t i, const S& x_next, const S& v_next) {
            detail::store(x_out, i, x_next);
            detail::store(v_out, i, v_next);
        });
    }
    // The loop of `each_vehicle_of_chain` for n = in.size() >= 1, each vehicle's new position
    // and speed handed to sink(i, x'_i, v'_i).
    template <class Kernel, class State, class Sink>
    static void each_vehicle_of_chain(const SingleStage g, const Kernel kernel, const State& in, double t,
                                      const FrontLeader<state_scalar_t<State>>& front, const Sink& sink) {
        using S = state_scalar_t<State>;
        const std::size_t n = in.size();
        auto&& x = detail::elements(in.x);
        auto&& v = detail::elements(in.v);
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t j = 1; j < n; ++j) {
            const std::size_t i = n - j;
            const auto next = g.vehicle_step(kernel, S(x[i]), S(v[i]), S(x[i - 1] - x[i]), S(v[i - 1]), VehicleContext{t, i});
            sink(i, next.x, next.v);
        }
        const auto first = g.vehicle_step(kernel, S(x[0]), S(v[0]), front.spacing, front.v_lead, VehicleContext{t, 0});
        sink(0, first.x, first.v);
    }

    // The map kernel's batched speeds, a block at a time, then the scheme's update: a block's
    // inputs are all read before its outputs are written, so x_out may be x and v_out may be v.
    template <class Kernel>
    void batched_speeds(const Kernel kernel, std::size_t n, double t, const double* x, const double* v,
                        const double* spacing, const double* v_lead, double* x_out, double* v_out) const {
        constexpr std::size_t block = Kernel::speed_block;
        std::array<double, block> m;
        const double dt = dt_;
        for (std::size_t begin = 0; begin < n; begin += block) {
            const std::size_t count = std::min(block, n - begin);
            kernel.next_speeds(count, begin, t, dt, v + begin, spacing + begin, v_lead + begin, m.data());
            TRAAD_NO_LOOP_CARRIED_DEPENDENCE
            for (std::size_t j = 0; j < count; ++j) {
                const auto next = Scheme::update(x[begin + j], v[begin + j], m[j], dt);
                x_out[begin + j] = next.x;
                v_out[begin + j] = next.v;
            }
        }
    }

    // ∂(x', v')/∂θ = (X_m, V_m)·∂m/∂θ for every vehicle.
    template <class Model, class Kernel>
    void parameter_rows(const Model& model, const Kernel& kernel, double t, const TrafficState<double>& in,
                        const Leaders<double>& leaders, ParameterJacobian<double>& params) const {
        const std::size_t n = in.size();
        params.resize(n, Model::num_parameters);
        const double dt = dt_;
        with_parameter_kernel(model, kernel, [&](const auto pk) {
            for (std::size_t i = 0; i < n; ++i) {
                const auto ri = static_cast<Eigen::Index>(i);
                const double v = in.v[i], v_lead = leaders.v_lead[i];
                const double gap = leaders.spacing[i] - kernel.length;
                const VehicleContext context{t, i};
                const LocalPartials s = local(in.x[i], v, model_output(kernel, v, v_lead, gap, context), dt);
                if (s.x_m == 0.0 && s.v_m == 0.0) {  // the update does not depend on m here (a clip)
                    params.dx.row(ri).setZero();
                    params.dv.row(ri).setZero();
                    continue;
                }
                const auto d = [&] {
                    if constexpr (Kind == ModelKind::ode)
                        return pk.parameter_partials(v, v_lead, gap);
                    else
                        return pk.parameter_partials(v, v_lead, gap, dt, context);
                }();
                for (std::size_t k = 0; k < d.size(); ++k) {
                    const auto rk = static_cast<Eigen::Index>(k);
                    params.dx(ri, rk) = detail::chain(s.x_m, d[k]);
                    params.dv(ri, rk) = detail::chain(s.v_m, d[k]);
                }
            }
        });
    }

    // Where `rows` reads vehicle i's spacing and leader speed: arrays (the road's leaders pass), or
    // the predecessor's state on a chain road (i >= 1), formed as the road's `leaders` form it.
    struct LeaderArrays {
        const double* spacing;
        const double* v_lead;
        std::pair<double, double> operator()(std::size_t i) const { return {spacing[i], v_lead[i]}; }
    };
    struct Predecessors {
        const double* x;
        const double* v;
        std::pair<double, double> operator()(std::size_t i) const { return {x[i - 1] - x[i], v[i - 1]}; }
    };

    // What `rows` does with vehicle i's update and blocks: `JacobianRows` writes them into J and
    // the next state; `TransposedRows` applies them to a cotangent w instead (λ = Jᵀw, never
    // forming J): vehicle i's own part into λ_i and its leader's part into `lead` at index i, which
    // `transpose_step` then adds to λ of the leader.
    struct JacobianRows {
        double *vx, *vv, *lvx, *lvv;
        StepJacobian<double>::PositionRows pos;
        double *x_out, *v_out;

        JacobianRows(StepJacobian<double>& J, double* x_next, double* v_next)
            : vx(J.vx.data()), vv(J.vv.data()), lvx(J.lvx.data()), lvv(J.lvv.data()), pos{}, x_out(x_next),
              v_out(v_next) {
            if constexpr (!position_rows_uniform()) pos = J.position_rows();
        }
        void operator()(std::size_t i, const VehicleBlocks& b) const {
            vx[i] = b.vx;
            vv[i] = b.vv;
            lvx[i] = b.lvx;
            lvv[i] = b.lvv;
            if constexpr (!position_rows_uniform()) {
                pos.xx[i] = b.xx;
                pos.xv[i] = b.xv;
                pos.lxx[i] = b.lxx;
                pos.lxv[i] = b.lxv;
            }
            x_out[i] = b.x;
            v_out[i] = b.v;
        }
    };
    // The cotangent w of vehicle i: w_i, or with InParts w_own_i + w_lead_{i+1}
    // (`transpose_step_in_parts`); the sums in the order of StepJacobian::apply_transpose, so
    // both give the same bits. Vehicle i's own part goes to λ_i, its leader's to lead_i.
    template <bool InParts>
    struct TransposedRows {
        const double *wx, *wv, *wlx, *wlv;  // wlx, wlv: read only with InParts
        double *lambda_x, *lambda_v, *lead_x, *lead_v;

        void operator()(std::size_t i, const VehicleBlocks& b) const {
            double cx = wx[i], cv = wv[i];
            if constexpr (InParts) {
                cx += wlx[i + 1];
                cv += wlv[i + 1];
            }
            lambda_x[i] = b.xx * cx + b.vx * cv;
            lambda_v[i] = b.xv * cx + b.vv * cv;
            if constexpr (position_rows_uniform()) {  // no leader entries in the position rows
                lead_x[i] = b.lvx * cv;
                lead_v[i] = b.lvv * cv;
            } else {
                lead_x[i] = b.lxx * cx + b.lvx * cv;
                lead_v[i] = b.lxv * cx + b.lvv * cv;
            }
        }
    };

    // The checks of both transposes, before anything is written.
    template <class Model>
    static void check_transpose(const Model& model, const TrafficState<double>& s, const TrafficState<double>& w,
                                const TrafficState<double>& lambda, const TrafficState<double>& lead,
                                const char* context, const char* state_context) {
        static_assert(std::is_same_v<typename Model::Scalar, double>, "analytic Jacobians need double parameters");
        require_consistent_sizes(s, state_context);
        detail::check_model_state(model, s, Scheme::name);
        const std::size_t n = s.size();
        if (w.x.size() != n || w.v.size() != n)
            detail::throw_invalid(context, "w.size()", static_cast<double>(w.x.size()),
                                  "the number of vehicles (" + std::to_string(n) + "), as many speeds");
        if (&lambda == &w || &lambda == &s || &lead == &w || &lead == &s || &lead == &lambda)
            throw InvalidArgument(std::string(context) +
                                  ": lambda and lead must be states other than s, w and each other");
    }

    // For n = s.size() >= 1, with w = w_own + shift(w_lead) (`TransposedRows`; w_lead is
    // not read without InParts): `lambda` and `lead` sized N and N + 1, each vehicle's own part
    // of λ into `lambda` and its leader's part into `lead`, then lead_N, the part of vehicle
    // N − 1's λ from vehicle 0 behind it across a ring's seam (0 on an open lane), so that
    // λ_i = lambda_i + lead_{i+1} for every i.
    template <bool InParts, class Model, class Road>
    void transpose_rows(const Model& model, const Road& road, const TrafficState<double>& s, double t,
                        const TrafficState<double>& w_own, const TrafficState<double>& w_lead,
                        TrafficState<double>& lambda, TrafficState<double>& lead) const {
        const std::size_t n = s.size();
        lambda.resize(n);
        lead.resize(n + 1);
        const TransposedRows<InParts> sink{w_own.x.data(),  w_own.v.data(),  w_lead.x.data(), w_lead.v.data(),
                                           lambda.x.data(), lambda.v.data(), lead.x.data(),   lead.v.data()};
        const FrontLeader<double> front = road.front_leader(s, t);
        detail::with_step_kernel(model, dt_, [&](const auto kernel) {
            chain_rows(kernel, n, t, dt_, s.x.data(), s.v.data(), front, sink);
        });
        const bool seam_last = front.index == static_cast<int>(n) - 1;
        lead.x[n] = seam_last ? lead.x[0] : 0.0;
        lead.v[n] = seam_last ? lead.v[0] : 0.0;
        if (front.index >= 0 && !seam_last) {  // any other chain road with a front leader
            lambda.x[front.index] += lead.x[0];
            lambda.v[front.index] += lead.v[0];
        }
    }

    // The blocks of vehicles [first, last) (file comment), each handed to `sink`. Every array is
    // read or written at index i only (x_out may be x, v_out may be v, with `LeaderArrays`), so
    // the loop has no loop-carried dependence. Flattened: with the scheme's and the model's
    // partials inlined the loop vectorises (Ballistic's did not otherwise, at half the speed).
    template <class Kernel, class LeaderOf, class Sink>
    TRAAD_FLATTEN static void rows(const Kernel kernel, std::size_t first, std::size_t last, double t, double dt,
                                   const double* x, const double* v, const LeaderOf leader_of, const Sink sink) {
        const double len = kernel.length;
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t i = first; i < last; ++i) {
            const auto [spacing, v_lead] = leader_of(i);
            const ModelPartials p = model_partials(kernel, v[i], v_lead, spacing - len, dt, VehicleContext{t, i});
            sink(i, vehicle_blocks(x[i], v[i], p, dt));
        }
    }

    // `rows` on a chain road, out of place (the loop vectorises only forwards, which in place
    // would read updated leaders): vehicles 1 … N − 1 behind their predecessors, vehicle 0 behind
    // `front`, and J.leader (i − 1, the front's index for vehicle 0).
    template <class Kernel, class Sink>
    static void chain_rows(const Kernel kernel, std::size_t n, double t, double dt, const double* x, const double* v,
                           const FrontLeader<double>& front, const Sink sink) {
        rows(kernel, 1, n, t, dt, x, v, Predecessors{x, v}, sink);
        rows(kernel, 0, 1, t, dt, x, v, LeaderArrays{&front.spacing, &front.v_lead}, sink);
    }
    template <class Kernel>
    static void chain_rows(const Kernel kernel, std::size_t n, double t, double dt, const double* x, const double* v,
                           const FrontLeader<double>& front, StepJacobian<double>& J, double* x_out, double* v_out) {
        chain_rows(kernel, n, t, dt, x, v, front, JacobianRows(J, x_out, v_out));
        int* leader = J.leader.data();
        leader[0] = front.index;
        // An int counter: the loop then fills 16 indices per AVX-512 store (with a size_t one,
        // GCC narrows 8 at a time; 12 % of an N = 64 step Jacobian, bench/limits).
        const int count = static_cast<int>(n);
        for (int i = 1; i < count; ++i) leader[i] = i - 1;
    }

    double dt_;
};

}  // namespace traad
