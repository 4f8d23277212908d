#pragma once
/// \file
/// Free step functions: one step of (model, road, integrator) from a state, with or without
/// its `StepJacobian` from a Jacobian policy, plus the collision check rollouts use.
///
///     traad::step(idm, ring, euler, state, t, next, leaders);                    // forward only
///     traad::step(idm, ring, euler, state, t, next, J, traad::jacobian::Dual{});  // and J
///
/// These do no validation beyond sizes (they are the hot path); `Simulation` and `Rollout`
/// validate once on entry and check for collisions after every step.

#include <cstddef>
#include <string>
#include <utility>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// One forward step from `in` at time t (s) into `out` (which may alias `in`).
template <class Model, class Road, class Integrator, class S>
void step(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<S>& in, double t,
          TrafficState<S>& out, Leaders<S>& workspace) {
    integrator.advance(model, road, in, t, out, workspace);
}

/// One step and its step Jacobian J, computed by `policy` (see jacobian/policies.hpp).
template <class Model, class Road, class Integrator, class Policy>
void step(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in, double t,
          TrafficState<double>& out, StepJacobian<double>& J, Policy&& policy) {
    std::forward<Policy>(policy)(model, road, integrator, in, t, out, J);
}

/// Throws CollisionError naming the first vehicle whose gap (spacing − length) is <= 0 at
/// time t, or NumericalError if a position or speed is not finite. `workspace` is scratch.
template <class Road>
void check_no_collision(const Road& road, const TrafficState<double>& s, double vehicle_length, double t,
                        Leaders<double>& workspace) {
    road.leaders(s, t, workspace);
    for (std::size_t i = 0; i < s.size(); ++i) {
        const double gap = workspace.spacing[i] - vehicle_length;
        if (!(gap > 0.0)) {
            if (!(std::isfinite(s.x[i]) && std::isfinite(s.v[i])))
                throw NumericalError("traad: non-finite state of vehicle " + std::to_string(i) + " at t = " +
                                     detail::format_number(t) + " s");
            throw CollisionError("traad: collision: gap of vehicle " + std::to_string(i) + " is " +
                                     detail::format_number(gap) + " m at t = " + detail::format_number(t) + " s",
                                 i, t);
        }
    }
}

}  // namespace traad
