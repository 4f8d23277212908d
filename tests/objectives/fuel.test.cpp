// Fuel models: hand-computed values (FLOW's Tacoma fit and the sedan polynomial), the hand-derived
// partials against forward-mode duals and central differences away from the kinks, the tie rule
// at the kinks, and parameter validation.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/objectives/fuel.hpp>

namespace {

using D2 = traad::Dual<double, 2>;  // directions: v, a

static_assert(traad::FuelModel<traad::PowerDemandFuel>);
static_assert(traad::FuelModel<traad::PolynomialFuel>);

// The two arguments of the Tacoma fit's max(0, ·) (file comment of fuel.hpp), W.
std::pair<double, double> tacoma_terms(const traad::PowerDemandFuel& f, double v, double a) {
    const auto& p = f.parameters();
    const double A = p.mass * a * v + p.c[0] + p.c[1] * v + p.c[2] * v * v + p.c[3] * v * v * v;
    const double B = p.p1 * a + p.p3 * a * v;
    return {A, B};
}

// The sedan polynomial before the floor max(β0, ·), g/s.
double sedan_polynomial(const traad::PolynomialFuel& f, double v, double a) {
    const auto& p = f.parameters();
    const double ap = std::max(a, 0.0);
    return p.c[0] + p.c[1] * v + p.c[2] * v * v + p.c[3] * v * v * v + p.p[0] * a + p.p[1] * a * v +
           p.p[2] * a * v * v + p.q[0] * ap * ap + p.q[1] * ap * ap * v;
}

template <class Fuel>
void check_partials(const Fuel& fuel, double v, double a) {
    CAPTURE(v);
    CAPTURE(a);
    const traad::FuelPartials p = fuel.partials(v, a);
    const D2 g = fuel.gallons_per_second(traad::seed<2>(v, 0), traad::seed<2>(a, 1));
    const double scale = std::max({std::abs(p.d_speed), std::abs(p.d_acceleration), 1e-12});
    CHECK(p.gallons_per_second == doctest::Approx(g.v).epsilon(1e-14));
    CHECK(std::abs(p.d_speed - g.d[0]) <= 1e-12 * scale);
    CHECK(std::abs(p.d_acceleration - g.d[1]) <= 1e-12 * scale);
    const double h = 1e-6;
    const double fd_v = (fuel.gallons_per_second(v + h, a) - fuel.gallons_per_second(v - h, a)) / (2.0 * h);
    const double fd_a = (fuel.gallons_per_second(v, a + h) - fuel.gallons_per_second(v, a - h)) / (2.0 * h);
    CHECK(std::abs(p.d_speed - fd_v) <= 1e-6 * scale);
    CHECK(std::abs(p.d_acceleration - fd_a) <= 1e-6 * scale);
}

}  // namespace

TEST_CASE("Tacoma power-demand fit: hand-computed values in gallons per second") {
    const traad::PowerDemandFuel fuel{};
    // v = 10 m/s, a = 0.5 m/s²:
    //   A = 2041·0.5·10 + 3405.5481762 + 83.123929917·10 + 6.7650718327·100 + 0.7041355229·1000 = 15822.43018154 W
    //   B = 4598.7155·0.5 + 975.12719·0.5·10 = 7174.9937 W
    //   g = (A + B) / (15000 · 3600) = 22997.42388154 / 5.4e7 = 4.258782200285185e-4 gal/s
    CHECK(fuel.power(10.0, 0.5) == doctest::Approx(22997.42388154).epsilon(1e-13));
    CHECK(fuel.gallons_per_second(10.0, 0.5) == doctest::Approx(4.258782200285185e-4).epsilon(1e-13));
    // Idling (v = 0, a = 0): only c0 = 3405.5481762 W, 6.306570696666667e-5 gal/s (0.227 gal/h).
    CHECK(fuel.gallons_per_second(0.0, 0.0) == doctest::Approx(3405.5481762 / 5.4e7).epsilon(1e-14));
    CHECK(fuel.gallons_per_second(0.0, 0.0) * 3600.0 == doctest::Approx(0.2270365).epsilon(1e-6));
    // Braking at 8 m/s with a = −1 m/s²: A = −11463.98 W and B = −12399.73 W, both floored: fuel cut.
    const auto [A, B] = tacoma_terms(fuel, 8.0, -1.0);
    CHECK(A == doctest::Approx(-11463.978399446401));
    CHECK(B == doctest::Approx(-12399.73302));
    CHECK(fuel.gallons_per_second(8.0, -1.0) == 0.0);
    const auto p = fuel.partials(8.0, -1.0);
    CHECK(p.gallons_per_second == 0.0);
    CHECK(p.d_speed == 0.0);
    CHECK(p.d_acceleration == 0.0);
}

TEST_CASE("Sedan polynomial fit: hand-computed values in grams and gallons per second") {
    const traad::PolynomialFuel fuel{};
    // v = 10 m/s, a = 0.5 m/s²:
    //   f = 0.26765108 + 0.01247457·10 + 0 + 2.863176e-5·1000 + 0.02423704·0.5 + 0.06237034·0.5·10
    //       + 0.00196432·0.5·100 + 0 + 0.01889091·0.25·10 = 0.890442035 g/s
    //   g = 0.890442035 · 1.119 / 3600 = 2.767790658791667e-4 gal/s
    CHECK(fuel.grams_per_second(10.0, 0.5) == doctest::Approx(0.890442035).epsilon(1e-13));
    CHECK(fuel.gallons_per_second(10.0, 0.5) == doctest::Approx(2.767790658791667e-4).epsilon(1e-13));
    // Hard braking drives the polynomial below β0 = 0: the rate is the floor.
    CHECK(fuel.grams_per_second(10.0, -4.0) == 0.0);
    CHECK(fuel.partials(10.0, -4.0).d_acceleration == 0.0);
}

TEST_CASE("Fuel partials: analytic = dual (1e-12) = central differences (1e-6) away from the kinks") {
    const traad::PowerDemandFuel tacoma{};
    const traad::PolynomialFuel sedan{};
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> speed(0.0, 30.0), accel(-3.0, 3.0);
    int tacoma_checked = 0, sedan_checked = 0, tacoma_cut = 0, sedan_floored = 0;
    for (int k = 0; k < 400; ++k) {
        const double v = speed(rng), a = accel(rng);
        const auto [A, B] = tacoma_terms(tacoma, v, a);
        if (std::abs(A) > 50.0 && std::abs(B) > 50.0) {  // at least 1e-2 m/s² or m/s from a kink
            check_partials(tacoma, v, a);
            ++tacoma_checked;
            if (A < 0.0 && B < 0.0) ++tacoma_cut;
        }
        const double f = sedan_polynomial(sedan, v, a);
        if (std::abs(f - sedan.parameters().floor) > 1e-3 && std::abs(a) > 1e-3) {
            check_partials(sedan, v, a);
            ++sedan_checked;
            if (f < sedan.parameters().floor) ++sedan_floored;
        }
    }
    CHECK(tacoma_checked > 300);
    CHECK(tacoma_cut > 10);  // the floored branch is exercised, not only the smooth one
    CHECK(sedan_checked > 300);
    CHECK(sedan_floored > 10);
}

TEST_CASE("Fuel partials at the kinks follow the tie rule (the floor wins), as duals do") {
    const traad::PowerDemandFuel tacoma{};
    const traad::PolynomialFuel sedan{};
    for (double v : {0.0, 5.0, 20.0}) {
        CAPTURE(v);
        // a = 0: the Tacoma's correction B = 0 and the sedan's a₊ sit exactly on their kinks.
        for (const auto& [p, g] :
             {std::pair{tacoma.partials(v, 0.0), tacoma.gallons_per_second(traad::seed<2>(v, 0), traad::seed<2>(0.0, 1))},
              std::pair{sedan.partials(v, 0.0), sedan.gallons_per_second(traad::seed<2>(v, 0), traad::seed<2>(0.0, 1))}}) {
            CHECK(p.gallons_per_second == g.v);
            CHECK(p.d_speed == doctest::Approx(g.d[0]).epsilon(1e-13));
            CHECK(p.d_acceleration == doctest::Approx(g.d[1]).epsilon(1e-13));
        }
    }
    // The Tacoma's correction contributes p1 + p3 v to ∂P/∂a only for a > 0.
    const auto& par = tacoma.parameters();
    const double to_gal = 1.0 / (par.watts_per_gallon_per_hour * 3600.0);
    CHECK(tacoma.partials(5.0, 0.0).d_acceleration == doctest::Approx(par.mass * 5.0 * to_gal).epsilon(1e-14));
    CHECK(tacoma.partials(5.0, 1e-9).d_acceleration ==
          doctest::Approx((par.mass * 5.0 + par.p1 + par.p3 * 5.0) * to_gal).epsilon(1e-12));
}

TEST_CASE("Fuel model parameters are validated with the field named") {
    traad::PowerDemandParameters p;
    p.mass = -1.0;
    CHECK_THROWS_WITH_AS(traad::PowerDemandFuel{p}, doctest::Contains("mass"), traad::InvalidArgument);
    p = {};
    p.c[2] = std::nan("");
    CHECK_THROWS_WITH_AS(traad::PowerDemandFuel{p}, doctest::Contains("c[2]"), traad::InvalidArgument);
    p = {};
    p.watts_per_gallon_per_hour = 0.0;
    CHECK_THROWS_WITH_AS(traad::PowerDemandFuel{p}, doctest::Contains("watts_per_gallon_per_hour"),
                         traad::InvalidArgument);
    traad::PolynomialFuelParameters q;
    q.floor = -0.1;
    CHECK_THROWS_WITH_AS(traad::PolynomialFuel{q}, doctest::Contains("floor"), traad::InvalidArgument);
    q = {};
    q.q[1] = INFINITY;
    CHECK_THROWS_WITH_AS(traad::PolynomialFuel{q}, doctest::Contains("q[1]"), traad::InvalidArgument);
}
