#pragma once
/// \file
/// Counter-based random draws for stochastic per-vehicle updates (Krauss's dawdling).
///
/// A draw is a pure function of (seed, time, vehicle index), not the state of a generator:
///
///     h = mix(seed),  h = mix(h ⊕ bits(t)),  h = mix(h ⊕ i),   U = ⌊h / 2¹¹⌋ · 2⁻⁵³ ∈ [0, 1)
///
/// with `mix` the SplitMix64 finaliser (Steele, Lea & Flood 2014; the seeding function of
/// Vigna's xoshiro generators) and bits(t) the IEEE-754 bit pattern of the time t (s). Hence
/// the same seed gives bit-identical draws whatever the order in which vehicles are evaluated,
/// however many times a step is re-evaluated (finite differences, dual passes, Jacobian
/// policies) and on any number of threads. Time is the key because rollouts compute it as
/// t0 + k·dt: a run from the same t0 with the same dt and seed repeats its draws exactly.
/// The draws are for simulation, not for cryptography.

#include <bit>
#include <cstddef>
#include <cstdint>

namespace traad {

/// Which vehicle, at which time, a per-vehicle update is computed for: the key of its random
/// draws. Deterministic models ignore it.
struct VehicleContext {
    double time;          ///< t of the step's start state, s
    std::size_t vehicle;  ///< index of the vehicle in the state (0 = front-most)
};

namespace detail {

/// The SplitMix64 output function: a bijection on 64-bit words with full avalanche.
constexpr std::uint64_t splitmix64(std::uint64_t z) noexcept {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

}  // namespace detail

/// The uniform draw in [0, 1) of `context.vehicle` at `context.time` for `seed` (file comment).
constexpr double uniform_draw(std::uint64_t seed, const VehicleContext& context) noexcept {
    std::uint64_t h = detail::splitmix64(seed);
    h = detail::splitmix64(h ^ std::bit_cast<std::uint64_t>(context.time));
    h = detail::splitmix64(h ^ static_cast<std::uint64_t>(context.vehicle));
    return static_cast<double>(h >> 11) * 0x1.0p-53;
}

}  // namespace traad
