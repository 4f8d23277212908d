// env/ring_vector_env.hpp compiles on its own (first in its translation unit; the folder is not
// part of the unity build), and it is the vector that `VectorEnv<RingEnv<…>>` names.
#include <traad/env/ring_vector_env.hpp>

#include <type_traits>

static_assert(std::is_base_of_v<traad::detail::VectorEnvBase, traad::VectorEnv<traad::RingEnv<>>>);
