#pragma once
/// \file
/// Deprecated: `EnvRandom` and `shuffle_indices` now live in `traad/core/random.hpp`, with the
/// rest of traad's randomness. This header forwards there for one release.

#include "traad/core/random.hpp"
