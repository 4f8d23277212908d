#pragma once
/// \file
/// traad's randomness, in one place: counter-based draws for stochastic per-vehicle updates
/// (Krauss's dawdling), and `EnvRandom`, the seeded generator of an environment and a learner.
///
/// **Counter-based draws.** A draw is a pure function of (seed, time, vehicle index), not the state of a generator:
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
///
/// **`EnvRandom`**: the random source of one environment — the human drivers' acceleration noise,
/// the ring length of an episode, a lane's leader profile, a network's initial weights, a
/// minibatch order. A 64-bit Mersenne Twister (its output
/// sequence is fixed by the C++ standard) with the uniform and Gaussian draws computed here,
/// not by `<random>`'s distributions, whose algorithms differ between standard libraries:
///
///     U = ⌊w / 2¹¹⌋ · 2⁻⁵³ ∈ [0, 1)                     (w: the next 64-bit output)
///     Z = √(−2 ln(1 − U₁)) cos(2π U₂),  Z' = √(−2 ln(1 − U₁)) sin(2π U₂)   (Box–Muller)
///
/// Z' is kept and returned by the next `normal()`. The same seed gives the same numbers, draw
/// for draw (bit-identical with the same libm); 1 − U₁ ∈ (0, 1], so the logarithm is finite.
///
/// `derive_seed(base, k)` gives the k-th of a family of seeds from one base seed: the k-th
/// output of SplitMix64 started at `base` (mix(base + k γ) with the finaliser above), so
/// neighbouring k give unrelated streams.


#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <istream>
#include <numbers>
#include <ostream>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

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

/// Seeded uniform and standard-normal draws (file comment).
class EnvRandom {
public:
    explicit EnvRandom(std::uint64_t seed = 0) : engine_(seed) {}

    /// The k-th seed of the family of `base`: SplitMix64's output at state base + (k + 1) γ.
    static constexpr std::uint64_t derive_seed(std::uint64_t base, std::uint64_t k) noexcept {
        return detail::splitmix64(base + k * 0x9e3779b97f4a7c15ULL);
    }

    /// Restarts the sequence from `seed`.
    void seed(std::uint64_t seed) {
        engine_.seed(seed);
        has_spare_ = false;
    }

    /// U in [0, 1).
    double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
    /// lo + U (hi − lo), in [lo, hi) for lo < hi.
    double uniform(double lo, double hi) { return lo + uniform() * (hi - lo); }

    /// A standard normal draw Z ~ N(0, 1).
    double normal() {
        if (has_spare_) {
            has_spare_ = false;
            return spare_;
        }
        const double radius = std::sqrt(-2.0 * std::log(1.0 - uniform()));
        const double angle = 2.0 * std::numbers::pi * uniform();
        spare_ = radius * std::sin(angle);
        has_spare_ = true;
        return radius * std::cos(angle);
    }

    /// The whole state (the engine, the kept second normal draw) as text, for a checkpoint.
    void write(std::ostream& out) const {
        char spare[32];
        std::snprintf(spare, sizeof spare, "%.17g", spare_);
        out << (has_spare_ ? 1 : 0) << ' ' << spare << ' ' << engine_;
    }
    /// Restores a state `write` produced; throws std::runtime_error if it cannot be read.
    void read(std::istream& in) {
        int has = 0;
        double spare = 0.0;
        std::mt19937_64 engine;
        if (!(in >> has >> spare >> engine) || (has != 0 && has != 1))
            throw std::runtime_error("traad: EnvRandom::read: not a generator state");
        engine_ = engine;
        has_spare_ = has == 1;
        spare_ = spare;
    }

private:
    std::mt19937_64 engine_;
    bool has_spare_ = false;
    double spare_ = 0.0;
};

/// Shuffles `v` in place by Fisher–Yates with `rng` (reproducible, independent of <random>):
/// minibatch orders of PPO, TRPO and behaviour cloning.
inline void shuffle_indices(std::vector<std::size_t>& v, EnvRandom& rng) {
    for (std::size_t i = v.size(); i > 1; --i) {
        const auto j = static_cast<std::size_t>(rng.uniform() * static_cast<double>(i));
        std::swap(v[i - 1], v[std::min(j, i - 1)]);  // uniform() < 1, so j < i; the min is a guard
    }
}

}  // namespace traad
