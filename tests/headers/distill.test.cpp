// The umbrella headers compile on their own, each first in its translation unit (the folder
// is not part of the unity build: tests/CMakeLists.txt). traad/distill.hpp includes
// traad/rl.hpp first, which includes traad/traad.hpp first, so this file checks all three.
#include <traad/distill.hpp>

#include <type_traits>

static_assert(std::is_class_v<traad::Ppo<traad::RingEnv<>>>);            // rl.hpp
static_assert(std::is_class_v<traad::Shac<traad::RingEnv<>>>);           // rl.hpp
static_assert(std::is_class_v<traad::MlpStudent>);                       // distill.hpp
static_assert(std::is_class_v<traad::StudentObservation>);               // distill.hpp
static_assert(std::is_class_v<traad::Simulation<traad::Idm<>, traad::RingRoad, traad::ExplicitEuler>>);  // traad.hpp
