// env/vector_env_base.hpp compiles on its own (first in its translation unit; the folder is not
// part of the unity build). env/ring_vector_env.hpp has its own file.
#include <traad/env/vector_env_base.hpp>

#include <type_traits>

static_assert(std::is_class_v<traad::detail::VectorEnvBase>);
