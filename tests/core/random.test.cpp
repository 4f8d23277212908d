// The counter-based draws: a pure function of (seed, time, vehicle), in [0, 1), uniform by
// mean, variance and a 20-bin chi-square test, and with no visible correlation between
// neighbouring vehicles, steps or seeds. EnvRandom's ziggurat normal: its table, its moments,
// its distribution and its tail, and its checkpoint.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <traad/core/random.hpp>

TEST_CASE("uniform_draw is a pure function of (seed, time, vehicle) in [0, 1)") {
    const traad::VehicleContext ctx{12.3, 7};
    CHECK(traad::uniform_draw(5, ctx) == traad::uniform_draw(5, ctx));
    CHECK(traad::uniform_draw(5, ctx) != traad::uniform_draw(6, ctx));
    CHECK(traad::uniform_draw(5, ctx) != traad::uniform_draw(5, {12.3, 8}));
    CHECK(traad::uniform_draw(5, ctx) != traad::uniform_draw(5, {12.4, 7}));
    static_assert(traad::uniform_draw(1, {0.0, 0}) >= 0.0 && traad::uniform_draw(1, {0.0, 0}) < 1.0);
}

TEST_CASE("uniform_draw over steps and vehicles is uniform and uncorrelated") {
    constexpr int bins = 20;
    std::array<double, bins> count{};
    double sum = 0.0, sum2 = 0.0, lag_vehicle = 0.0, lag_step = 0.0, lag_seed = 0.0;
    std::size_t n = 0, outside = 0;
    const double dt = 0.1;
    for (int k = 0; k < 2000; ++k) {
        for (std::size_t i = 0; i < 50; ++i) {
            const double t = 0.0 + k * dt;
            const double u = traad::uniform_draw(2024, {t, i});
            if (!(u >= 0.0 && u < 1.0)) {
                ++outside;
                continue;
            }
            ++count[static_cast<std::size_t>(u * bins)];
            sum += u;
            sum2 += u * u;
            lag_vehicle += (u - 0.5) * (traad::uniform_draw(2024, {t, i + 1}) - 0.5);
            lag_step += (u - 0.5) * (traad::uniform_draw(2024, {t + dt, i}) - 0.5);
            lag_seed += (u - 0.5) * (traad::uniform_draw(2025, {t, i}) - 0.5);
            ++n;
        }
    }
    CHECK(outside == 0);
    const double N = static_cast<double>(n);
    // Within 4 standard errors: the mean of N uniforms has variance 1/(12 N); their variance
    // estimate has variance (μ4 − σ⁴)/N = (1/80 − 1/144)/N = 1/(180 N).
    CHECK(std::abs(sum / N - 0.5) <= 4.0 / std::sqrt(12.0 * N));
    CHECK(std::abs(sum2 / N - (sum / N) * (sum / N) - 1.0 / 12.0) <= 4.0 / std::sqrt(180.0 * N));
    double chi2 = 0.0;
    for (double c : count) chi2 += (c - N / bins) * (c - N / bins) / (N / bins);
    CHECK(chi2 < 43.8);  // the 0.1 % quantile of chi-square with 19 degrees of freedom
    // Correlations of neighbours: |r| < 4 standard errors (1 / sqrt(N)).
    const double bound = 4.0 / std::sqrt(N) / 12.0;
    CHECK(std::abs(lag_vehicle / N) < bound);
    CHECK(std::abs(lag_step / N) < bound);
    CHECK(std::abs(lag_seed / N) < bound);
}

TEST_CASE("EnvRandom::derive_seed is SplitMix64's sequence from the base seed") {
    // The first outputs of SplitMix64 seeded with 0 (Vigna's reference splitmix64.c):
    // 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f.
    static_assert(traad::EnvRandom::derive_seed(0, 0) == 0xe220a8397b1dcdafULL);
    static_assert(traad::EnvRandom::derive_seed(0, 1) == 0x6e789e6aa1b965f4ULL);
    static_assert(traad::EnvRandom::derive_seed(0, 2) == 0x06c45d188009454fULL);
    // Seeding at base is the same sequence shifted: state base + (k + 1) γ.
    constexpr std::uint64_t gamma = 0x9e3779b97f4a7c15ULL;
    CHECK(traad::EnvRandom::derive_seed(gamma, 0) == traad::EnvRandom::derive_seed(0, 1));
}

TEST_CASE("the ziggurat's table: equal-area layers from r to the top") {
    const traad::detail::ZigguratTable& t = traad::detail::ziggurat_table();
    const auto f = [](double x) { return std::exp(-0.5 * x * x); };
    // Every layer i >= 1 has area x_i (f(x_{i+1}) − f(x_i)) = v; the base strip x_0 f(r) = v
    // too (its rectangle up to r plus the tail, ∫_r^∞ f = √(π/2) erfc(r/√2)).
    const double v = t.x[0] * f(t.x[1]);
    CHECK(v == doctest::Approx(4.92867323399e-3).epsilon(1e-12));
    CHECK(t.x[1] * f(t.x[1]) + std::sqrt(std::numbers::pi / 2.0) * std::erfc(t.x[1] / std::sqrt(2.0)) ==
          doctest::Approx(v).epsilon(1e-9));
    for (int i = 1; i < 256; ++i) CHECK(t.x[i] * (f(t.x[i + 1]) - f(t.x[i])) == doctest::Approx(v).epsilon(1e-8));
    for (int i = 0; i < 256; ++i) CHECK(t.x[i] > t.x[i + 1]);
    CHECK(t.x[256] == 0.0);
}

TEST_CASE("EnvRandom::normal is a standard normal: moments, a 40-bin chi-square and the tail") {
    traad::EnvRandom rng(2024);
    constexpr int bins = 40;  // equal-probability bins of Φ over the whole line
    std::array<double, bins> count{};
    const std::size_t n = 400000;
    double sum = 0.0, sum2 = 0.0, sum4 = 0.0, lag = 0.0, previous = 0.0;
    std::size_t tail = 0, not_finite = 0;
    for (std::size_t k = 0; k < n; ++k) {
        const double z = rng.normal();
        if (!std::isfinite(z)) {
            ++not_finite;
            continue;
        }
        sum += z;
        sum2 += z * z;
        sum4 += z * z * z * z;
        lag += z * previous;
        previous = z;
        if (std::abs(z) > 3.6541528853610088) ++tail;
        const double phi = 0.5 * std::erfc(-z / std::sqrt(2.0));
        ++count[std::min(static_cast<std::size_t>(phi * bins), std::size_t{bins - 1})];
    }
    CHECK(not_finite == 0);
    const double N = static_cast<double>(n);
    // Within 4 standard errors: mean 0 (se 1/√N), variance 1 (se √(2/N)), E z⁴ = 3 (se √(96/N)).
    CHECK(std::abs(sum / N) < 4.0 / std::sqrt(N));
    CHECK(std::abs(sum2 / N - 1.0) < 4.0 * std::sqrt(2.0 / N));
    CHECK(std::abs(sum4 / N - 3.0) < 4.0 * std::sqrt(96.0 / N));
    CHECK(std::abs(lag / N) < 4.0 / std::sqrt(N));
    double chi2 = 0.0;
    for (double c : count) chi2 += (c - N / bins) * (c - N / bins) / (N / bins);
    CHECK(chi2 < 72.1);  // the 0.1 % quantile of chi-square with 39 degrees of freedom
    // The tail beyond r (drawn by the separate tail algorithm): P(|Z| > r) = erfc(r/√2) = 2.58e-4.
    const double p = std::erfc(3.6541528853610088 / std::sqrt(2.0));
    CHECK(std::abs(static_cast<double>(tail) - N * p) < 4.0 * std::sqrt(N * p));
}

TEST_CASE("EnvRandom: the same seed gives the same draws, and a checkpoint resumes them") {
    traad::EnvRandom a(7), b(7);
    for (int k = 0; k < 1000; ++k) REQUIRE(a.normal() == b.normal());
    std::stringstream saved;
    a.write(saved);
    std::vector<double> expected;
    for (int k = 0; k < 100; ++k) expected.push_back(a.normal());
    traad::EnvRandom c(99);
    c.read(saved);
    for (double z : expected) CHECK(c.normal() == z);
    std::stringstream garbage("not a state");
    CHECK_THROWS_AS(c.read(garbage), std::runtime_error);
}

TEST_CASE("EnvRandom::normals draws what as many calls of normal() draw, rejections included") {
    // 10^5 draws in runs of 0 … 40: about 1.5 % of them leave the rectangle (the wedges and the
    // tail draw further words), so every run length meets both paths many times.
    traad::EnvRandom batched(3), single(3);
    std::vector<double> out(41);
    std::size_t drawn = 0;
    for (std::size_t run = 0; drawn < 100000; run = (run + 7) % 41) {
        batched.normals(out.data(), run, 0.25);
        for (std::size_t k = 0; k < run; ++k) REQUIRE(out[k] == 0.25 * single.normal());
        drawn += run;
    }
    CHECK(batched.normal() == single.normal());  // the engines stand at the same place
}
