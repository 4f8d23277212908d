// IDM: the hand-derived partials (in gap, speeds and every parameter) against forward-mode
// duals and central differences; free-road and equilibrium behaviour; parameter validation.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <traad/autodiff/dual.hpp>
#include <traad/models/idm.hpp>

namespace {

using traad::Idm;
using traad::IdmParameters;

struct Point {
    double v, v_lead, gap;
};

std::vector<Point> sample_points() {
    std::vector<Point> pts{{0.0, 0.0, 3.0}, {0.0, 5.0, 10.0}, {10.0, 0.0, 20.0}, {29.0, 31.0, 100.0},
                           {5.0, 4.99, 0.7}};
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> speed(0.0, 35.0), gap(0.5, 80.0);
    for (int k = 0; k < 40; ++k) pts.push_back({speed(rng), speed(rng), gap(rng)});
    return pts;
}

IdmParameters<> with_floor(bool floor) {
    auto p = IdmParameters<>::flow_highway();
    p.floor_interaction = floor;
    return p;
}

// Moves a sample off the floor's kink (I = 0) so central differences are valid there.
bool near_floor_kink(const IdmParameters<>& p, const Point& q) {
    const double i = q.v * p.time_headway + q.v * (q.v - q.v_lead) / (2.0 * std::sqrt(p.max_acceleration * p.comfortable_deceleration));
    return p.floor_interaction && std::abs(i) < 1e-4;
}

}  // namespace

TEST_CASE("IDM state partials: analytic = dual (1e-12) = central differences (1e-7)") {
    for (bool floor : {false, true}) {
        for (double delta : {4.0, 2.0, 3.0, 4.5}) {
            auto p = with_floor(floor);
            p.delta = delta;
            const Idm<> idm{p};
            for (const auto& q : sample_points()) {
                if (near_floor_kink(p, q)) continue;
                CAPTURE(floor);
                CAPTURE(delta);
                CAPTURE(q.v);
                CAPTURE(q.v_lead);
                CAPTURE(q.gap);
                using D = traad::Dual<double, 3>;
                const auto pa = idm.partials(q.v, q.v_lead, q.gap);
                const D a = idm.acceleration(traad::seed<3>(q.v, 1), traad::seed<3>(q.v_lead, 2), traad::seed<3>(q.gap, 0));
                const double scale = std::max(1.0, std::abs(pa.acceleration));
                CHECK(pa.acceleration == doctest::Approx(a.v).epsilon(1e-14));
                CHECK(std::abs(pa.d_gap - a.d[0]) <= 1e-12 * std::max(1.0, std::abs(a.d[0])));
                CHECK(std::abs(pa.d_speed - a.d[1]) <= 1e-12 * std::max(1.0, std::abs(a.d[1])));
                CHECK(std::abs(pa.d_leader_speed - a.d[2]) <= 1e-12 * std::max(1.0, std::abs(a.d[2])));

                const double h = 1e-6;
                const double fd_gap = (idm.acceleration(q.v, q.v_lead, q.gap + h) - idm.acceleration(q.v, q.v_lead, q.gap - h)) / (2 * h);
                const double fd_vl = (idm.acceleration(q.v, q.v_lead + h, q.gap) - idm.acceleration(q.v, q.v_lead - h, q.gap)) / (2 * h);
                CHECK(std::abs(pa.d_gap - fd_gap) <= 1e-7 * std::max(scale, std::abs(fd_gap)));
                CHECK(std::abs(pa.d_leader_speed - fd_vl) <= 1e-7 * std::max(scale, std::abs(fd_vl)));
                if (q.v > h) {  // one-sided at v = 0 (speeds are >= 0)
                    const double fd_v = (idm.acceleration(q.v + h, q.v_lead, q.gap) - idm.acceleration(q.v - h, q.v_lead, q.gap)) / (2 * h);
                    CHECK(std::abs(pa.d_speed - fd_v) <= 1e-7 * std::max(scale, std::abs(fd_v)));
                }
            }
        }
    }
}

TEST_CASE("IDM parameter partials: analytic = dual parameters (1e-12) = central differences") {
    using D = traad::Dual<double, 7>;
    for (bool floor : {false, true}) {
        const auto p = with_floor(floor);
        IdmParameters<D> pd;
        const std::array<double, 7> values{p.desired_speed, p.time_headway, p.max_acceleration,
                                           p.comfortable_deceleration, p.delta, p.min_gap, p.length};
        std::array<D*, 7> fields{&pd.desired_speed, &pd.time_headway, &pd.max_acceleration,
                                 &pd.comfortable_deceleration, &pd.delta, &pd.min_gap, &pd.length};
        for (int k = 0; k < 7; ++k) *fields[static_cast<std::size_t>(k)] = traad::seed<7>(values[static_cast<std::size_t>(k)], k);
        pd.floor_interaction = floor;
        const Idm<D> idm_dual{pd};
        const Idm<> idm{p};
        for (const auto& q : sample_points()) {
            if (near_floor_kink(p, q)) continue;
            CAPTURE(floor);
            CAPTURE(q.v);
            CAPTURE(q.gap);
            // The gap is spacing − l, so a dual length enters through the gap.
            const double spacing = q.gap + p.length;
            const D a = idm_dual.acceleration(D(q.v), D(q.v_lead), D(spacing) - pd.length);
            const auto d = idm.parameter_partials(q.v, q.v_lead, q.gap);
            for (std::size_t k = 0; k < 7; ++k) {
                CAPTURE(k);
                CHECK(std::abs(d[k] - a.d[k]) <= 1e-12 * std::max(1.0, std::abs(a.d[k])));
                // Central difference in parameter k.
                auto plus = p, minus = p;
                std::array<double*, 7> fp{&plus.desired_speed, &plus.time_headway, &plus.max_acceleration,
                                          &plus.comfortable_deceleration, &plus.delta, &plus.min_gap, &plus.length};
                std::array<double*, 7> fm{&minus.desired_speed, &minus.time_headway, &minus.max_acceleration,
                                          &minus.comfortable_deceleration, &minus.delta, &minus.min_gap, &minus.length};
                const double h = 1e-6 * std::max(1.0, values[k]);
                *fp[k] += h;
                *fm[k] -= h;
                const Idm<> ip{plus}, im{minus};
                const double fd = (ip.acceleration(q.v, q.v_lead, spacing - plus.length) -
                                   im.acceleration(q.v, q.v_lead, spacing - minus.length)) / (2 * h);
                CHECK(std::abs(d[k] - fd) <= 1e-6 * std::max(1.0, std::abs(fd)));
            }
        }
    }
}

TEST_CASE("IDM on a free road accelerates toward v0 and brakes above it") {
    const Idm<> idm{};
    const double inf = std::numeric_limits<double>::infinity();
    CHECK(idm.acceleration(0.0, 0.0, inf) == doctest::Approx(1.0));  // a at standstill
    CHECK(idm.acceleration(15.0, 15.0, inf) > 0.0);
    CHECK(idm.acceleration(30.0, 30.0, inf) == doctest::Approx(0.0));
    CHECK(idm.acceleration(35.0, 35.0, inf) < 0.0);
    // Integrated on a free road, the speed approaches v0 from below.
    double v = 0.0;
    for (int k = 0; k < 20000; ++k) v += 0.05 * idm.acceleration(v, v, inf);
    CHECK(v < 30.0);
    CHECK(v > 29.0);
}

TEST_CASE("IDM equilibrium: zero acceleration at s_e(v), and equilibrium_speed inverts it") {
    for (bool floor : {false, true}) {
        const Idm<> idm{with_floor(floor)};
        for (double v : {0.0, 1.0, 5.0, 12.0, 25.0, 29.0}) {
            const double se = idm.equilibrium_gap(v);
            CHECK(std::abs(idm.acceleration(v, v, se)) <= 1e-12);
            CHECK(idm.acceleration(v, v, 1.1 * se) > 0.0);
            CHECK(idm.acceleration(v, v, 0.9 * se) < 0.0);
            if (v > 0.0) CHECK(idm.equilibrium_speed(se) == doctest::Approx(v).epsilon(1e-12));
        }
    }
    const Idm<> idm{};
    CHECK(idm.equilibrium_speed(1.0) == 0.0);
    CHECK_THROWS_AS(idm.equilibrium_gap(30.0), traad::InvalidArgument);
    CHECK_THROWS_AS(idm.equilibrium_gap(-1.0), traad::InvalidArgument);
}

TEST_CASE("IDM rejects every non-positive or NaN parameter, naming it") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    using Field = double IdmParameters<>::*;
    const std::array<std::pair<Field, const char*>, 7> fields{{{&IdmParameters<>::desired_speed, "desired_speed"},
                                                               {&IdmParameters<>::time_headway, "time_headway"},
                                                               {&IdmParameters<>::max_acceleration, "max_acceleration"},
                                                               {&IdmParameters<>::comfortable_deceleration, "comfortable_deceleration"},
                                                               {&IdmParameters<>::delta, "delta"},
                                                               {&IdmParameters<>::min_gap, "min_gap"},
                                                               {&IdmParameters<>::length, "length"}}};
    for (const auto& [field, name] : fields) {
        for (double bad : {0.0, -1.0, nan, std::numeric_limits<double>::infinity()}) {
            CAPTURE(name);
            CAPTURE(bad);
            auto p = IdmParameters<>::flow_highway();
            p.*field = bad;
            CHECK_THROWS_WITH_AS(Idm<>{p}, doctest::Contains(name), traad::InvalidArgument);
        }
    }
    auto p = IdmParameters<>::flow_highway();
    p.delta = 0.5;  // finite and positive, but ∂a/∂v would be infinite at v = 0
    CHECK_THROWS_WITH_AS(Idm<>{p}, doctest::Contains(">= 1"), traad::InvalidArgument);
}

TEST_CASE("Treiber 2000 preset holds the published values") {
    const auto p = IdmParameters<>::treiber_2000();
    CHECK(p.desired_speed == doctest::Approx(120.0 / 3.6));
    CHECK(p.time_headway == 1.6);
    CHECK(p.max_acceleration == 0.73);
    CHECK(p.comfortable_deceleration == 1.67);
    CHECK_NOTHROW(Idm<>{p});
}

TEST_CASE("IDM hand values with a leader at a different speed: the closing term v dv / (2 sqrt(ab))") {
    // FLOW's highway set: v0 = 30, T = 1, a = 1, b = 1.5, δ = 4, s0 = 2. Independent arithmetic
    // (python3, decimal to 40 digits): 2√(ab) = 2√1.5 = 2.449489742783178, c = 1/(2√(ab)) =
    // 0.408248290463863, q = s*/s, r = v/v0.
    const Idm<> idm{};
    SUBCASE("closing in: v = 10, v_l = 6, s = 25") {
        // I = v T + v Δv c = 10 + 10·4·0.408248290463863 = 10 + 16.329931618554521 = 26.329931618554521
        // q = (2 + I)/25 = 1.1331972647421808,  r⁴ = (1/3)⁴ = 1/81 = 0.012345679012345679
        // a = 1 − 1/81 − q² = 1 − 0.012345679012345679 − 1.2841358... = −0.29648171983150594
        // ∂a/∂s   = 2 a q²/s                                   =  0.10273088326553282
        // ∂a/∂v   = −a δ r³/v0 − (2 a q/s)(T + (2v − v_l) c)   = −4/810 − 0.0906557811793744·(1 + 14c) = −0.61373500040435216
        // ∂a/∂v_l = (2 a q/s) v c = 0.0906557811793744·4.08248290463863 = 0.37010067687145673
        const auto p = idm.partials(10.0, 6.0, 25.0);
        CHECK(idm.acceleration(10.0, 6.0, 25.0) == doctest::Approx(-0.29648171983150594).epsilon(1e-14).scale(0.0));
        CHECK(p.acceleration == doctest::Approx(-0.29648171983150594).epsilon(1e-14).scale(0.0));
        CHECK(p.d_gap == doctest::Approx(0.10273088326553282).epsilon(1e-14).scale(0.0));
        CHECK(p.d_speed == doctest::Approx(-0.61373500040435216).epsilon(1e-14).scale(0.0));
        CHECK(p.d_leader_speed == doctest::Approx(0.37010067687145673).epsilon(1e-14).scale(0.0));
    }
    SUBCASE("a faster leader: v = 10, v_l = 14, s = 25, the paper's form and FLOW's floor") {
        // I = 10 − 16.329931618554521 = −6.329931618554521 < 0.
        // Paper's form: q = (2 + I)/25 = −0.17319726474218083, a = 1 − 1/81 − q² = 0.95765702847348125,
        //   ∂a/∂v_l = (2 a q/s) v c = −0.013855781179374466·4.08248290463863 = −0.056565989795209935.
        // Floored: I → 0, s* = s0 = 2, q = 0.08, a = 1 − 1/81 − 0.0064 = 0.98125432098765432, and
        //   ∂a/∂v_l = 0, ∂a/∂v = −4/810 = −0.0049382716049382716 (free term only).
        const auto p = idm.partials(10.0, 14.0, 25.0);
        CHECK(p.acceleration == doctest::Approx(0.95765702847348125).epsilon(1e-14).scale(0.0));
        CHECK(p.d_leader_speed == doctest::Approx(-0.056565989795209935).epsilon(1e-13).scale(0.0));
        const Idm<> floored{with_floor(true)};
        const auto f = floored.partials(10.0, 14.0, 25.0);
        CHECK(floored.acceleration(10.0, 14.0, 25.0) == doctest::Approx(0.98125432098765432).epsilon(1e-15).scale(0.0));
        CHECK(f.acceleration == doctest::Approx(0.98125432098765432).epsilon(1e-15).scale(0.0));
        CHECK(f.d_leader_speed == 0.0);
        CHECK(f.d_speed == doctest::Approx(-0.0049382716049382716).epsilon(1e-14).scale(0.0));
        CHECK(f.d_gap == doctest::Approx(2.0 * 0.08 * 0.08 / 25.0).epsilon(1e-14).scale(0.0));  // 0.000512
    }
    SUBCASE("v = 20, v_l = 15, s = 40") {
        // I = 20 + 20·5·c = 20 + 40.824829046386302 = 60.824829046386302, q = 62.8248.../40 = 1.5706207261596575
        // r⁴ = (2/3)⁴ = 16/81 = 0.19753086419753086,  a = 1 − 16/81 − q² = −1.6643803296398208
        CHECK(idm.acceleration(20.0, 15.0, 40.0) == doctest::Approx(-1.6643803296398208).epsilon(1e-14).scale(0.0));
        // Equal speeds give no closing term: I = v T = 20, q = 22/40 = 0.55, a = 1 − 16/81 − 0.3025.
        CHECK(idm.acceleration(20.0, 20.0, 40.0) == doctest::Approx(1.0 - 16.0 / 81.0 - 0.3025).epsilon(1e-15).scale(0.0));
    }
}
