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
///
/// and the normal Z by the ziggurat method (Marsaglia & Tsang 2000, "The ziggurat method for
/// generating random variables", J. Stat. Softw. 5(8)) with 256 layers of equal area under
/// f(x) = exp(−x²/2), and the layer, the sign and the uniform taken from disjoint bits of one
/// word (Doornik 2005's remedy for the original's correlation between layer and value):
///
///     i = w mod 256,  sign = bit 8 of w,  x = U · x_i
///     x < x_{i+1}                 → return ±x                       (98.5 % of draws: one word)
///     i = 0 (the base strip)      → the tail beyond r: a = −ln(1 − U₁)/r, b = −ln(1 − U₂) until
///                                   2b > a², return ±(r + a)        (Marsaglia 1964)
///     else (the wedge)            → return ±x if f(x_i) + U₃ (f(x_{i+1}) − f(x_i)) < f(x), else draw again
///
/// with r = x_1 = 3.6541528853610088, the layers' area v = 4.92867323399·10⁻³, x_0 = v / f(r),
/// x_{i+1} = f⁻¹(f(x_i) + v / x_i) and x_256 = 0 (the table is computed once, on first use).
/// It replaced Box–Muller (a logarithm, a square root and a sine and cosine per pair of draws),
/// which took 38 % of a ring environment's step. The same seed gives the same numbers, draw
/// for draw (bit-identical with the same libm, which computes the table).
///
/// `derive_seed(base, k)` gives the k-th of a family of seeds from one base seed: the k-th
/// output of SplitMix64 started at `base` (mix(base + k γ) with the finaliser above), so
/// neighbouring k give unrelated streams.


#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <istream>
#include <ostream>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "traad/core/config.hpp"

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

/// The ziggurat's layer edges x_0 … x_256 and f(x_i) = exp(−x_i²/2) (EnvRandom's file comment).
struct ZigguratTable {
    double x[257];
    double f[257];
};

inline ZigguratTable make_ziggurat_table() {
    constexpr double r = 3.6541528853610088;
    constexpr double v = 4.92867323399e-3;
    ZigguratTable t{};
    const auto f = [](double x) { return std::exp(-0.5 * x * x); };
    t.x[0] = v / f(r);
    t.x[1] = r;
    for (int i = 1; i < 255; ++i) t.x[i + 1] = std::sqrt(-2.0 * std::log(f(t.x[i]) + v / t.x[i]));
    t.x[256] = 0.0;
    for (int i = 0; i < 257; ++i) t.f[i] = f(t.x[i]);
    t.f[0] = 0.0;  // the base strip's wedge is never used: its overflow goes to the tail
    return t;
}

inline const ZigguratTable& ziggurat_table() {
    static const ZigguratTable table = make_ziggurat_table();
    return table;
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
    void seed(std::uint64_t seed) { engine_.seed(seed); }

    /// U in [0, 1).
    double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
    /// lo + U (hi − lo), in [lo, hi) for lo < hi.
    double uniform(double lo, double hi) { return lo + uniform() * (hi - lo); }

    /// A standard normal draw Z ~ N(0, 1) (the ziggurat: file comment). The rectangle's case is
    /// inline; the others (1.5 % of draws) are a call.
    double normal() { return normal(detail::ziggurat_table()); }

    /// out[k] = scale · Z_k for k < n: n calls of `normal()`, draw for draw, as one call whose
    /// engine and rectangle case are inlined and whose table is looked up once (a step's noise).
    TRAAD_FLATTEN void normals(double* out, std::size_t n, double scale) {
        const detail::ZigguratTable& table = detail::ziggurat_table();
        for (std::size_t k = 0; k < n; ++k) out[k] = scale * normal(table);
    }

    /// The whole state (the engine) as text, for a checkpoint.
    void write(std::ostream& out) const { out << engine_; }
    /// Restores a state `write` produced; throws std::runtime_error if it cannot be read.
    void read(std::istream& in) {
        std::mt19937_64 engine;
        if (!(in >> engine)) throw std::runtime_error("traad: EnvRandom::read: not a generator state");
        engine_ = engine;
    }

private:
    double normal(const detail::ZigguratTable& table) {
        const std::uint64_t w = engine_();
        const std::size_t i = w & 0xffU;
        const std::uint64_t sign = (w & 0x100U) << 55;  // bit 8 to the sign bit: no branch to mispredict
        const double x = static_cast<double>(w >> 11) * 0x1.0p-53 * table.x[i];
        if (x < table.x[i + 1]) [[likely]]
            return with_sign(x, sign);
        return normal_outside_rectangle(i, x, sign);
    }

    // x >= 0 with the sign bit `sign` (0 or 2^63).
    static double with_sign(double x, std::uint64_t sign) noexcept {
        return std::bit_cast<double>(std::bit_cast<std::uint64_t>(x) | sign);
    }

    // The ziggurat's base strip beyond r (the tail) and the wedges; a rejected wedge draws anew.
    [[gnu::noinline]] double normal_outside_rectangle(std::size_t i, double x, std::uint64_t sign) {
        const detail::ZigguratTable& table = detail::ziggurat_table();
        if (i == 0) return with_sign(tail(table.x[1]), sign);
        const double y = table.f[i] + uniform() * (table.f[i + 1] - table.f[i]);
        if (y < std::exp(-0.5 * x * x)) return with_sign(x, sign);
        return normal();
    }

    // A draw from the normal's tail beyond r (> 0), by Marsaglia's (1964) exponential rejection.
    double tail(double r) {
        for (;;) {
            const double a = -std::log(1.0 - uniform()) / r;
            const double b = -std::log(1.0 - uniform());
            if (2.0 * b > a * a) return r + a;
        }
    }

    std::mt19937_64 engine_;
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
