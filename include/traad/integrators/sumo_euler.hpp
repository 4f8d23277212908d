#pragma once
/// \file
/// `SumoEuler`: SUMO's default update for a speed-map model (its `MSVehicle::executeMove` with
/// the semi-implicit Euler position rule, `--step-method.ballistic` off). Every vehicle's new
/// speed comes from the model, computed from the previous step's state (a synchronous update),
/// then the position moves with the *new* speed,
///
///     v'_i = F(v_i, v_L, s_i; dt),    x'_i = x_i + v'_i dt,
///
/// which is the map step: `SumoEuler` is another name for `MapStep` (integrators/map_step.hpp).
/// SUMO's IDM (`SumoIdm`, models/sumo_idm.hpp) is a map model whose kernel for the step's dt
/// (`with_kernel(dt, f)`, its sub-step count fixed at compile time so the loop over vehicles
/// vectorises) has hand-derived partials (the chain rule through its sub-steps); the `Dual`
/// policy differentiates `vehicle_step` instead, so the two are independent. Both `advance` and
/// `advance_with_jacobian` first ask the model to `check_speeds` (throwing before anything
/// changes).

#include "traad/integrators/map_step.hpp"
