// The `traad._traad` extension module: the C++ core of the `traad` Python package
// (python/traad/ is the pure-Python layer on top). Its parts are bound in separate translation
// units so they compile in parallel: envs.cpp (environments, vector environments) and
// simulation.cpp (roads, models, integrators, step Jacobians, rollout gradients).
//
// traad's exceptions become Python exceptions carrying the C++ message: InvalidArgument ->
// traad.InvalidArgument (a ValueError), CollisionError -> traad.CollisionError and
// NumericalError -> traad.NumericalError (RuntimeErrors), std::logic_error -> RuntimeError.
#include <pybind11/pybind11.h>

#include "traad/core/errors.hpp"

namespace py = pybind11;

void bind_envs(py::module_& m);
void bind_simulation(py::module_& m);

PYBIND11_MODULE(_traad, m) {
    m.doc() = "traad: differentiable traffic simulation (C++ core)";
    py::register_exception<traad::InvalidArgument>(m, "InvalidArgument", PyExc_ValueError);
    py::register_exception<traad::CollisionError>(m, "CollisionError", PyExc_RuntimeError);
    py::register_exception<traad::NumericalError>(m, "NumericalError", PyExc_RuntimeError);
    bind_envs(m);
    bind_simulation(m);
}
