#pragma once
// A small classical RK4 reference for the car-following ODE, generic over the scalar (double or
// traad::Dual), with a per-vehicle acceleration so tests can give each vehicle its own
// (dual-seeded) model copy:
//
//     ẋ_i = v_i,   v̇_i = accel(i, v_i, v_L, spacing_i),   q̇ = g(state)   (q: an integral cost)
//
// Time is t0 + k·dt (no accumulation). Used to check the CVODES integrator, its forward
// sensitivities (through duals) and its adjoint gradients.

#include <cstddef>

#include <traad/core/state.hpp>
#include <traad/road/leaders.hpp>

namespace traad::test {

template <class S, class Road, class Accel>
void rk4_rhs(const Road& road, const TrafficState<S>& s, double t, TrafficState<S>& d, Leaders<S>& leaders,
             Accel& accel) {
    road.leaders(s, t, leaders);
    d.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        d.x[i] = s.v[i];
        d.v[i] = accel(i, s.v[i], leaders.v_lead[i], leaders.spacing[i]);
    }
}

// Advances `s` (in place) by `steps` RK4 steps of size dt from t0 and returns ∫ g(s(t)) dt over
// the same interval (RK4 on the augmented system, so it is 4th-order accurate too).
template <class S, class Road, class Accel, class Integrand>
S rk4_rollout(const Road& road, TrafficState<S>& s, double t0, double dt, std::size_t steps, Accel accel,
              Integrand g) {
    const std::size_t n = s.size();
    TrafficState<S> k1, k2, k3, k4, tmp;
    Leaders<S> leaders;
    S integral{};
    auto stage = [&](const TrafficState<S>& k, double h) {
        tmp.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            tmp.x[i] = s.x[i] + h * k.x[i];
            tmp.v[i] = s.v[i] + h * k.v[i];
        }
    };
    for (std::size_t k = 0; k < steps; ++k) {
        const double t = t0 + static_cast<double>(k) * dt;
        rk4_rhs(road, s, t, k1, leaders, accel);
        const S g1 = g(s);
        stage(k1, 0.5 * dt);
        rk4_rhs(road, tmp, t + 0.5 * dt, k2, leaders, accel);
        const S g2 = g(tmp);
        stage(k2, 0.5 * dt);
        rk4_rhs(road, tmp, t + 0.5 * dt, k3, leaders, accel);
        const S g3 = g(tmp);
        stage(k3, dt);
        rk4_rhs(road, tmp, t + dt, k4, leaders, accel);
        const S g4 = g(tmp);
        for (std::size_t i = 0; i < n; ++i) {
            s.x[i] = s.x[i] + (dt / 6.0) * (k1.x[i] + 2.0 * k2.x[i] + 2.0 * k3.x[i] + k4.x[i]);
            s.v[i] = s.v[i] + (dt / 6.0) * (k1.v[i] + 2.0 * k2.v[i] + 2.0 * k3.v[i] + k4.v[i]);
        }
        integral = integral + (dt / 6.0) * (g1 + 2.0 * g2 + 2.0 * g3 + g4);
    }
    return integral;
}

}  // namespace traad::test
