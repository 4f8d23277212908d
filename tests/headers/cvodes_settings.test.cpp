// integrators/cvodes_settings.hpp compiles on its own and without SUNDIALS (this folder links
// traad::traad only, and is not part of the unity build): the options, counters and results
// of the CVODES solver are usable where SUNDIALS is not installed.
#include <traad/integrators/cvodes_settings.hpp>

#include <type_traits>

static_assert(std::is_class_v<traad::CvodesOptions>);
static_assert(std::is_class_v<traad::AdjointGradient>);
static_assert(std::is_base_of_v<traad::NumericalError, traad::NegativeSpeedError>);
