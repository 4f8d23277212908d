#pragma once
/// \file
/// Everything in traad that needs no compiled dependency (only Eigen). SUNDIALS-based pieces
/// come with their own headers and the `traad::cvodes` target.

#include "traad/autodiff/dual.hpp"
#include "traad/autodiff/eigen.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/core/state.hpp"
#include "traad/integrators/explicit_euler.hpp"
#include "traad/jacobian/colouring.hpp"
#include "traad/jacobian/policies.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/models/concepts.hpp"
#include "traad/models/idm.hpp"
#include "traad/road/leaders.hpp"
#include "traad/road/open_lane.hpp"
#include "traad/road/ring_road.hpp"
#include "traad/sim/rollout.hpp"
#include "traad/sim/simulation.hpp"
#include "traad/sim/step.hpp"
