// SumoIdm: SUMO 1.15's IDM speed map. The formula written out independently here for one
// sub-step and for K sub-steps (bit for bit, with either power), SUMO's sub-step count, the
// correctly rounded x⁴ (exact cases, __float128) and `libm_power`, the step kernels with K fixed
// at 1..4 against the run-time one, each branch of the speed finalisation, the hand-derived
// derivatives against forward-mode duals (state and all seven parameters, 1e-12) and against
// central differences (1e-6), for K = 1, 3, 4 and both powers, and parameter validation.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include <traad/autodiff/dual.hpp>
#include <traad/models/concepts.hpp>
#include <traad/models/sumo_idm.hpp>

namespace {

using traad::SumoIdm;
using traad::SumoIdmParameters;

constexpr double kDt = 0.1;

SumoIdmParameters<> with_stepping(double stepping) {
    auto p = SumoIdmParameters<>::flow();
    p.stepping = stepping;
    return p;
}

int substeps(const SumoIdm<>& m, double dt) {
    return m.with_kernel([&](const auto& k) { return k.substeps(dt); });
}

// One IDM sub-step of SUMO's loop, written from the formula (docs/validation.md), for K = 1.
double sumo_reference_k1(double v, double vl, double gap, double v0, double T, double a, double b, double s0,
                         bool follow) {
    const double tsab = 2.0 * std::sqrt(a * b);
    double s = std::max(0.0, v * T + v * (v - vl) / tsab) + (follow ? s0 : 0.0);
    gap = std::max(0.001, gap);
    const double acc = a * (1.0 - std::pow(v / v0, 4.0) - (s * s) / (gap * gap));
    return std::max(0.0, v + acc * kDt);
}

// x^4 as the model takes it: std::pow (libm_power) or the correctly rounded x⁴.
double power4(double x, bool libm) { return libm ? std::pow(x, 4.0) : traad::detail::quartic_rounded(x); }

// SUMO's loop with K sub-steps at run time, written from the formula (docs/validation.md).
double sumo_reference_loop(double u, double vl, double gap, int K, double dt, double v0, double T, double a,
                           double b, double g0, bool libm) {
    const double tsab = 2.0 * std::sqrt(a * b);
    for (int k = 0; k < K; ++k) {
        const double s = std::max(0.0, u * T + u * (u - vl) / tsab) + g0;
        gap = std::max(0.001, gap);
        const double acc = a * (1.0 - power4(u / v0, libm) - (s * s) / (gap * gap));
        u = std::max(0.0, u + acc * dt / K);
        gap = gap - std::max(0.0, (u - vl) * dt / K);
    }
    return std::max(0.0, u);
}

double finalised_reference(double v, double follow, double free, double v0, double a, double b, double be,
                           double vmax) {
    const double vpos = std::min(follow, free);
    const double D = std::max(b, std::min(be, 1.5));
    const double vmin = std::min(std::max(v - D * kDt, 0.0), std::max(vpos, std::max(v - be * kDt, 0.0)));
    const double vmx = std::min({v + (v0 - v) / kDt * kDt, std::min(v + a * kDt, vmax), vpos});
    return std::max(vmin, vmx);
}

}  // namespace

TEST_CASE("SumoIdm: SUMO's sub-step count K = max(1, int(dt/stepping + 0.5))") {
    CHECK(substeps(SumoIdm<>{with_stepping(0.25)}, 0.1) == 1);
    CHECK(substeps(SumoIdm<>{with_stepping(0.025)}, 0.1) == 4);
    CHECK(substeps(SumoIdm<>{with_stepping(0.04)}, 0.1) == 3);   // 2.5 + 0.5
    CHECK(substeps(SumoIdm<>{with_stepping(0.25)}, 1.0) == 4);   // 4.0 + 0.5
    CHECK(substeps(SumoIdm<>{with_stepping(0.3)}, 0.1) == 1);
    CHECK(substeps(SumoIdm<>{with_stepping(1e-300)}, 1.0) > 0);  // saturates, no overflow
}

TEST_CASE("SumoIdm: with K = 1 the speed map is the formula, follow, free and finalisation") {
    const SumoIdm<> m{with_stepping(0.25)};
    const auto& p = m.parameters();
    const double v0 = 30.0, T = 1.0, a = 1.0, b = 1.5, s0 = 2.0;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    for (int k = 0; k < 2000; ++k) {
        const double v = 29.0 * U(rng), vl = 29.0 * U(rng), gap = 0.5 + 60.0 * U(rng) * U(rng);
        const double follow = sumo_reference_k1(v, vl, gap, v0, T, a, b, s0, true);
        const double free = sumo_reference_k1(v, v0, 1e6, v0, T, a, b, s0, false);
        const double expected = finalised_reference(v, follow, free, v0, a, b, p.emergency_deceleration, p.max_speed);
        CHECK(m.next_speed(v, vl, gap, kDt) == doctest::Approx(expected).epsilon(1e-14));
    }
}

TEST_CASE("SumoIdm: the δ = 4 power is x⁴ correctly rounded, within 1 ulp of std::pow") {
    using traad::detail::quartic_rounded;
    // Few mantissa bits (m < 2^13): x⁴ is a double, and the plain product is exact.
    for (int m = 1; m < 8192; m += 7)
        for (int e : {-60, -20, -13, -1, 0, 3, 40}) {
            const double x = std::ldexp(static_cast<double>(m), e);
            REQUIRE(quartic_rounded(x) == x * x * x * x);
            REQUIRE(quartic_rounded(-x) == x * x * x * x);
        }
    CHECK(quartic_rounded(0.0) == 0.0);
    CHECK(quartic_rounded(1.0) == 1.0);
    CHECK(quartic_rounded(1e80) == std::numeric_limits<double>::infinity());  // overflow
    CHECK(std::isnan(quartic_rounded(std::nan(""))));
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> U(0.0, 1.2);
    int misrounded_by_pow = 0;
    for (int k = 0; k < 400000; ++k) {
        double x = U(rng);
        if (k % 3 == 1) x = std::ldexp(x, -static_cast<int>(rng() % 200));  // small magnitudes
        const double q = quartic_rounded(x);
        // Dekker's split gives the fma's bits (the path a target without fma takes).
        const double hi = x * x;
        REQUIRE(traad::detail::square_error_split(x, hi) == std::fma(x, x, -hi));
        REQUIRE(traad::detail::square_error_split(hi, hi * hi) == std::fma(hi, hi, -(hi * hi)));
#if defined(__GNUC__) && !defined(__clang__) && defined(__SIZEOF_FLOAT128__)
        const __float128 X = x;
        REQUIRE(q == static_cast<double>(X * X * X * X));  // 113-bit products, then rounded once to double
#endif
        const double p = std::pow(x, 4.0);
        REQUIRE((q == p || q == std::nextafter(p, 0.0) || q == std::nextafter(p, 2.0)));
        misrounded_by_pow += q != p;
    }
    CAPTURE(misrounded_by_pow);
    CHECK(misrounded_by_pow < 400000 / 200);  // glibc 2.36: about 0.08 %
}

TEST_CASE("SumoIdm: every path takes the same power; libm_power gives std::pow's bits") {
    for (bool libm : {false, true}) {
        CAPTURE(libm);
        auto p = SumoIdmParameters<>::flow();
        p.libm_power = libm;
        const SumoIdm<> m{p};
        std::mt19937_64 rng(9);
        std::uniform_real_distribution<double> U(0.0, 1.2);
        for (int k = 0; k < 20000; ++k) {
            const double x = U(rng);
            const double expected = power4(x, libm);
            REQUIRE(m.with_kernel([&](const auto& kn) { return kn.power(x); }) == expected);
            REQUIRE(m.with_kernel(kDt, [&](const auto& kn) { return kn.power(x); }) == expected);
            REQUIRE(m.with_kernel(kDt, [&](const auto& kn) { return kn.power(traad::Dual<double, 1>(x, {1.0})).v; }) ==
                    expected);
        }
    }
    // δ ≠ 4 always takes std::pow.
    auto p = SumoIdmParameters<>::flow();
    p.idm.delta = 3.5;
    const SumoIdm<> m{p};
    CHECK(m.with_kernel(kDt, [](const auto& kn) { return kn.power(0.7); }) == std::pow(0.7, 3.5));
    CHECK(m.with_kernel(kDt, [](const auto& kn) { return kn.fixed_substeps; }) == 0);
}

TEST_CASE("SumoIdm: K sub-steps are the formula's, bit for bit, and the fixed-K kernels the run-time one's") {
    // stepping -> K at dt = 0.1: 0.25 -> 1, 0.05 -> 2, 0.04 -> 3, 0.025 -> 4, 0.01 -> 10 (run-time K)
    const std::array<std::pair<double, int>, 5> cases{{{0.25, 1}, {0.05, 2}, {0.04, 3}, {0.025, 4}, {0.01, 10}}};
    for (bool libm : {false, true}) {
        for (const auto& [stepping, K] : cases) {
            CAPTURE(libm);
            CAPTURE(K);
            auto p = with_stepping(stepping);
            p.libm_power = libm;
            p.emergency_deceleration = 4.0;
            const SumoIdm<> m{p};
            REQUIRE(substeps(m, kDt) == K);
            const int fixed = m.with_kernel(kDt, [](const auto& kn) { return kn.fixed_substeps; });
            CHECK(fixed == (libm || K > 4 ? 0 : K));
            std::mt19937_64 rng(17 + static_cast<unsigned>(K));
            std::uniform_real_distribution<double> U(0.0, 1.0);
            for (int k = 0; k < 3000; ++k) {
                const double v = (k % 9 == 0) ? 0.0 : 30.0 * U(rng);
                const double vl = (k % 11 == 0) ? 0.0 : 30.0 * U(rng);
                const double gap = (k % 13 == 0) ? std::numeric_limits<double>::infinity()
                                                 : 0.0005 + 60.0 * U(rng) * U(rng);
                const double generic = m.next_speed(v, vl, gap, kDt);
                const double step = m.with_kernel(kDt, [&](const auto& kn) { return kn.next_speed(v, vl, gap, kDt); });
                REQUIRE(step == generic);
                const double follow = std::isinf(gap)
                                          ? std::numeric_limits<double>::infinity()
                                          : sumo_reference_loop(v, vl, gap, K, kDt, 30.0, 1.0, 1.0, 1.5, 2.0, libm);
                const double free = sumo_reference_loop(v, 30.0, 1e6, K, kDt, 30.0, 1.0, 1.0, 1.5, 0.0, libm);
                REQUIRE(generic == finalised_reference(v, follow, free, 30.0, 1.0, 1.5, 4.0, p.max_speed));
                // The hand-derived derivatives of the step kernel are the run-time kernel's.
                const auto hg = m.derivatives(v, vl, gap, kDt, true);
                const auto hs = m.with_kernel(kDt, [&](const auto& kn) { return kn.derivatives(v, vl, gap, kDt, true); });
                REQUIRE(hs.speed == hg.speed);
                REQUIRE(hs.d_gap == hg.d_gap);
                REQUIRE(hs.d_speed == hg.d_speed);
                REQUIRE(hs.d_leader_speed == hg.d_leader_speed);
                REQUIRE(hs.d_parameters == hg.d_parameters);
            }
        }
    }
}

TEST_CASE("SumoIdm: each branch of the finalisation") {
    const SumoIdm<> m{};
    // Far behind its leader a vehicle accelerates as on a free road (less than a dt).
    const double v = 10.0;
    const double far = m.next_speed(v, 10.0, 1e4, kDt);
    CHECK(far > v);
    CHECK(far < v + kDt * 1.0);
    // The speed limit: a vehicle at v0 on a free road stays at v0 (the loop's free speed is v0).
    CHECK(m.next_speed(30.0, 30.0, 1e4, kDt) <= 30.0);
    // Emergency: a stopped leader 3 m ahead of a vehicle at 20 m/s: SUMO brakes at b_e, no harder.
    CHECK(m.next_speed(20.0, 0.0, 3.0, kDt) == doctest::Approx(20.0 - 9.0 * kDt).epsilon(1e-15));
    auto strong = SumoIdmParameters<>::flow();
    strong.emergency_deceleration = 300.0;
    CHECK(SumoIdm<>{strong}.next_speed(20.0, 0.0, 3.0, kDt) == 0.0);  // then the loop's clip at 0
    // A standing vehicle behind a standing leader at s0 stays put.
    CHECK(m.next_speed(0.0, 0.0, 2.0, kDt) == 0.0);
    // The speed cap v_max below v + a dt.
    auto capped = SumoIdmParameters<>::flow();
    capped.max_speed = 10.05;
    CHECK(SumoIdm<>{capped}.next_speed(10.0, 10.0, 1e4, kDt) == 10.05);
    // The gap floor: a (non-physical) gap below 0.001 m acts as 0.001 m.
    CHECK(m.next_speed(3.0, 3.0, 1e-6, kDt) == m.next_speed(3.0, 3.0, 0.001, kDt));
}

TEST_CASE("SumoIdm: hand-derived derivatives = forward-mode duals (state and parameters), K = 1, 3, 4") {
    using D3 = traad::Dual<double, 3>;
    using D7 = traad::Dual<double, 7>;
    for (const auto& [stepping, libm] : {std::pair{0.25, false}, std::pair{0.04, false}, std::pair{0.025, false},
                                         std::pair{0.25, true}, std::pair{0.025, true}}) {
        CAPTURE(stepping);
        CAPTURE(libm);
        auto p = with_stepping(stepping);
        p.emergency_deceleration = 4.0;  // so the emergency branch shows up in the sample
        p.libm_power = libm;
        const SumoIdm<> m{p};
        SumoIdmParameters<D7> q;
        q.idm.desired_speed = traad::seed<7>(p.idm.desired_speed, 0);
        q.idm.time_headway = traad::seed<7>(p.idm.time_headway, 1);
        q.idm.max_acceleration = traad::seed<7>(p.idm.max_acceleration, 2);
        q.idm.comfortable_deceleration = traad::seed<7>(p.idm.comfortable_deceleration, 3);
        q.idm.delta = traad::seed<7>(p.idm.delta, 4);
        q.idm.min_gap = traad::seed<7>(p.idm.min_gap, 5);
        q.idm.length = traad::seed<7>(p.idm.length, 6);
        q.emergency_deceleration = p.emergency_deceleration;
        q.max_speed = p.max_speed;
        q.stepping = p.stepping;
        q.libm_power = p.libm_power;
        const SumoIdm<D7> md{q};
        std::mt19937_64 rng(11);
        std::uniform_real_distribution<double> U(0.0, 1.0);
        int emergency = 0, clipped = 0;
        for (int k = 0; k < 3000; ++k) {
            const double v = (k % 9 == 0) ? 0.0 : 29.0 * U(rng);
            const double vl = (k % 11 == 0) ? 0.0 : 29.0 * U(rng);
            const double gap = 0.0005 + 50.0 * U(rng) * U(rng);
            const auto h = m.derivatives(v, vl, gap, kDt, true);
            const auto d = m.next_speed(D3(v, {1.0, 0.0, 0.0}), D3(vl, {0.0, 1.0, 0.0}), D3(gap, {0.0, 0.0, 1.0}), kDt);
            REQUIRE(h.speed == d.v);  // bit-identical values
            REQUIRE(h.speed == m.next_speed(v, vl, gap, kDt));
            // The step's kernel (K fixed for δ = 4 without libm_power) differentiates the same.
            const auto ds = m.with_kernel(kDt, [&](const auto& kn) {
                return kn.next_speed(D3(v, {1.0, 0.0, 0.0}), D3(vl, {0.0, 1.0, 0.0}), D3(gap, {0.0, 0.0, 1.0}), kDt);
            });
            REQUIRE(ds.v == d.v);
            CHECK(ds.d == d.d);
            const double scale = std::max({1.0, std::abs(d.d[0]), std::abs(d.d[1]), std::abs(d.d[2])});
            CHECK(std::abs(h.d_speed - d.d[0]) <= 1e-12 * scale);
            CHECK(std::abs(h.d_leader_speed - d.d[1]) <= 1e-12 * scale);
            CHECK(std::abs(h.d_gap - d.d[2]) <= 1e-12 * scale);
            // Parameters: a dual model, the spacing given so that spacing − l is the gap.
            const D7 spacing(gap + p.idm.length, {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0});
            const auto dp = md.next_speed(D7(v), D7(vl), D7(spacing - md.length()), kDt);
            const auto dps = md.with_kernel(kDt, [&](const auto& kn) {
                return kn.next_speed(D7(v), D7(vl), D7(spacing - md.length()), kDt);
            });
            REQUIRE(dps.v == dp.v);  // (gap + l) − l need not be gap: compare the two dual paths
            for (std::size_t j = 0; j < 7; ++j) {
                CAPTURE(j);
                CHECK(std::abs(h.d_parameters[j] - dp.d[j]) <= 1e-12 * std::max(1.0, std::abs(dp.d[j])));
                CHECK(dps.d[j] == dp.d[j]);
            }
            emergency += h.speed == std::max(v - 4.0 * kDt, 0.0) && v > 0.4;
            clipped += h.speed == 0.0 && v > 0.0;
        }
        CHECK(emergency > 0);
        CHECK(clipped > 0);
    }
}

TEST_CASE("SumoIdm: hand-derived derivatives = central differences away from the kinks") {
    for (const auto& [stepping, libm] :
         {std::pair{0.25, false}, std::pair{0.025, false}, std::pair{0.25, true}, std::pair{0.025, true}}) {
        CAPTURE(stepping);
        CAPTURE(libm);
        auto p = with_stepping(stepping);
        p.libm_power = libm;
        const SumoIdm<> m{p};
        std::mt19937_64 rng(3);
        std::uniform_real_distribution<double> U(0.0, 1.0);
        int checked = 0;
        for (int k = 0; k < 2000; ++k) {
            const double v = 0.5 + 25.0 * U(rng), vl = 25.0 * U(rng), gap = 1.0 + 40.0 * U(rng);
            const auto h = m.derivatives(v, vl, gap, kDt, false);
            const double e = 1e-6;
            auto fd = [&](int which) {
                auto f = [&](double s) {
                    return m.next_speed(which == 0 ? v + s : v, which == 1 ? vl + s : vl, which == 2 ? gap + s : gap, kDt);
                };
                return (f(e) - f(-e)) / (2 * e);
            };
            // Skip inputs whose stencil straddles a kink: the one-sided slopes then differ.
            auto smooth = [&](int which) {
                auto f = [&](double s) {
                    return m.next_speed(which == 0 ? v + s : v, which == 1 ? vl + s : vl, which == 2 ? gap + s : gap, kDt);
                };
                const double left = (f(0.0) - f(-e)) / e, right = (f(e) - f(0.0)) / e;
                return std::abs(left - right) <= 1e-5 * std::max(1.0, std::abs(left));
            };
            if (!(smooth(0) && smooth(1) && smooth(2))) continue;
            ++checked;
            CHECK(h.d_speed == doctest::Approx(fd(0)).epsilon(1e-6).scale(1.0));
            CHECK(h.d_leader_speed == doctest::Approx(fd(1)).epsilon(1e-6).scale(1.0));
            CHECK(h.d_gap == doctest::Approx(fd(2)).epsilon(1e-6).scale(1.0));
        }
        CHECK(checked > 1500);
    }
}

TEST_CASE("SumoIdm: parameter validation, presets, and not an ODE model") {
    static_assert(!traad::OdeModel<SumoIdm<>>, "a speed map is not an ODE model: ExplicitEuler refuses it");
    auto p = SumoIdmParameters<>::flow();
    p.idm.desired_speed = 0.0005;
    CHECK_THROWS_WITH_AS(SumoIdm<>{p}, doctest::Contains("desired_speed"), traad::InvalidArgument);
    p = SumoIdmParameters<>::flow();
    p.idm.delta = 0.5;
    CHECK_THROWS_WITH_AS(SumoIdm<>{p}, doctest::Contains("delta"), traad::InvalidArgument);
    p = SumoIdmParameters<>::flow();
    p.stepping = 0.0;
    CHECK_THROWS_WITH_AS(SumoIdm<>{p}, doctest::Contains("stepping"), traad::InvalidArgument);
    p = SumoIdmParameters<>::flow();
    p.emergency_deceleration = -1.0;
    CHECK_THROWS_WITH_AS(SumoIdm<>{p}, doctest::Contains("emergency_deceleration"), traad::InvalidArgument);
    p = SumoIdmParameters<>::flow();
    p.max_speed = std::nan("");
    CHECK_THROWS_WITH_AS(SumoIdm<>{p}, doctest::Contains("max_speed"), traad::InvalidArgument);
    const auto s = SumoIdmParameters<>::sumo_passenger();
    CHECK(s.idm.max_acceleration == 2.6);
    CHECK(s.idm.comfortable_deceleration == 4.5);
    CHECK(s.idm.min_gap == 2.5);
    CHECK_NOTHROW(SumoIdm<>{s});
    // Faster than v0: refused (SUMO's braking branch there depends on its lane layout).
    const SumoIdm<> m{};
    CHECK_THROWS_WITH_AS(m.check_speeds(traad::TrafficState<double>({10.0, 0.0}, {5.0, 30.5}), "ctx"),
                         doctest::Contains("v[1]"), traad::InvalidArgument);
    CHECK_NOTHROW(m.check_speeds(traad::TrafficState<double>({10.0, 0.0}, {5.0, 30.0}), "ctx"));
}
