#pragma once
/// \file
/// The contracts car-following models meet (C++20 concepts; the tables are in docs/concepts.md).
///
/// A model is its dynamics and nothing else. Its `with_kernel(f)` calls `f(k)` with a
/// cheap-to-copy kernel `k` holding the model's constants (`k.length`, m) and one function
/// templated on the scalar S (double or a dual):
///
///   - an *ODE model* (IDM, OVM): `k.acceleration(v, v_l, s)`, a = f(v, v_l, s) in m/s², which
///     an integrator turns into a step;
///   - a *map model* (Krauss, Newell, Gipps): `k.next_speed(v, v_l, s, dt, ctx)`, the next speed
///     v' = f(v, v_l, s; dt) in m/s, which `MapStep` pairs with x' = x + v' dt; `ctx` (a
///     `VehicleContext`) keys the random draws of a stochastic model.
///
/// Partials in the state and in the parameters are not part of the contract: the integrators
/// get them from `models/derivatives.hpp`, by forward-mode duals through that one function
/// unless the kernel adds hand-derived `partials` / `parameter_partials` (an override, checked
/// against the dual default by tests/support/override_check.hpp). The two concepts exclude
/// each other (an ODE kernel has no `next_speed`, a map kernel no `acceleration`), so an
/// ODE-only integrator refuses a map model at compile time and vice versa.

#include <concepts>
#include <cstddef>
#include <type_traits>

#include "traad/core/random.hpp"

namespace traad {

/// The acceleration of one vehicle and its partials (m/s², and per m, per m/s).
template <class S>
struct AccelerationPartials {
    S acceleration;    ///< a, m/s²
    S d_gap;           ///< ∂a/∂s, 1/s²
    S d_speed;         ///< ∂a/∂v, 1/s
    S d_leader_speed;  ///< ∂a/∂v_l, 1/s
};

/// The next speed of one vehicle and its partials (m/s, and per m, dimensionless).
template <class S>
struct SpeedPartials {
    S speed;           ///< v', m/s
    S d_gap;           ///< ∂v'/∂s, 1/s
    S d_speed;         ///< ∂v'/∂v
    S d_leader_speed;  ///< ∂v'/∂v_l
};

/// An ODE model's kernel: its length and a(v, v_l, s) (m/s²) for any scalar.
template <class K>
concept OdeKernel = requires(const K& k, double v, const VehicleContext& ctx) {
    k.length;
    k.acceleration(v, v, v);
    requires !requires { k.next_speed(v, v, v, v, ctx); };
};

/// A map model's kernel: its length and v'(v, v_l, s, dt, ctx) (m/s) for any scalar.
template <class K>
concept MapKernel = requires(const K& k, double v, const VehicleContext& ctx) {
    k.length;
    k.next_speed(v, v, v, v, ctx);
    requires !requires { k.acceleration(v, v, v); };
};

namespace detail {

// What `with_kernel` hands out, as a type the concepts can compare: std::true_type when every
// kernel of the model meets the concept. Declared with its result type, so that deducing
// `with_kernel`'s result instantiates nothing of the kernel.
template <bool Ode>
struct KernelProbe {
    template <class K>
    constexpr std::bool_constant<Ode ? OdeKernel<K> : MapKernel<K>> operator()(const K&) const {
        return {};
    }
};

// A model whose kernels are ODE kernels (Ode) or map kernels.
template <class M, bool Ode>
concept ModelWithKernel = requires(const M& m) {
    typename M::Scalar;
    { M::num_parameters } -> std::convertible_to<std::size_t>;
    m.length();
    { m.with_kernel(KernelProbe<Ode>{}) } -> std::same_as<std::true_type>;
};

}  // namespace detail

/// Which of the two kinds a model is: an ODE model (an acceleration) or a map model (a next speed).
enum class ModelKind { ode, map };

/// A continuous-time car-following model: acceleration (m/s²) from speed, leader speed, gap.
template <class M>
concept OdeModel = detail::ModelWithKernel<M, true>;

/// A discrete-time car-following model: the next speed (m/s) from speed, leader speed, gap,
/// the time step (s) and the vehicle's context (the key of its random draws).
template <class M>
concept MapModel = detail::ModelWithKernel<M, false>;

}  // namespace traad
