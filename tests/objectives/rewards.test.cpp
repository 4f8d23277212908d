// Objectives: hand-computed values, every hand-derived gradient (speeds, accelerations, command,
// previous command, action) against forward-mode duals and central differences (the speed spread
// and weighted sums of objectives too), the kink rules,
// FLOW's counting convention in R_mpg, the paper's weights and ablations, FLOW's ring reward on
// the action (not the command), desired_velocity's episode hook, and input validation.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <random>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/objectives/fuel.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/objectives/weighted_sum.hpp>

namespace {

using D1 = traad::Dual<double, 1>;

static_assert(traad::Objective<traad::MeanSpeed>);
static_assert(traad::Objective<traad::MilesPerGallon<traad::PowerDemandFuel>>);
static_assert(traad::Objective<traad::MilesPerGallon<traad::PolynomialFuel>>);
static_assert(traad::Objective<traad::JerkPenalty>);
static_assert(traad::Objective<traad::CombinedReward<>>);
static_assert(traad::Objective<traad::DesiredVelocity>);
static_assert(traad::Objective<traad::WaveAttenuationReward>);
static_assert(traad::EpisodeAware<traad::DesiredVelocity>);
static_assert(!traad::EpisodeAware<traad::WaveAttenuationReward>);
static_assert(!traad::EpisodeAware<traad::CombinedReward<>>);
static_assert(traad::Objective<traad::SpeedSpread>);
static_assert(!traad::EpisodeAware<traad::SpeedSpread>);
using SmoothDesired = traad::WeightedSum<traad::DesiredVelocity, traad::SpeedSpread>;
static_assert(traad::Objective<SmoothDesired>);
static_assert(traad::EpisodeAware<SmoothDesired>);
static_assert(!traad::EpisodeAware<traad::WeightedSum<traad::MeanSpeed, traad::SpeedSpread>>);

// Inputs in one flat vector: v_0..v_{N-1}, ā_0..ā_{N-1}, u_t, u_{t-1}, a_t.
struct Inputs {
    std::vector<double> v, a;
    double u = 0.0, u_prev = 0.0, act = 0.0;

    std::size_t size() const { return 2 * v.size() + 3; }
    double& operator[](std::size_t k) {
        const std::size_t n = v.size();
        if (k < n) return v[k];
        if (k < 2 * n) return a[k - n];
        return k == 2 * n ? u : (k == 2 * n + 1 ? u_prev : act);
    }
    traad::RewardInput<double> view() const { return {v, a, u, u_prev, act}; }
};

// The gradient entry k of g in the flat layout of Inputs.
double entry(const traad::RewardGradient& g, std::size_t k) {
    const std::size_t n = g.d_speed.size();
    if (k < n) return g.d_speed[k];
    if (k < 2 * n) return g.d_acceleration[k - n];
    return k == 2 * n ? g.d_command : (k == 2 * n + 1 ? g.d_previous_command : g.d_action);
}

// ∂R/∂input_k by a dual with input k seeded.
template <class R>
double dual_derivative(const R& r, const Inputs& in, std::size_t k) {
    const std::size_t n = in.v.size();
    std::vector<D1> v(n), a(n);
    for (std::size_t i = 0; i < n; ++i) {
        v[i] = D1(in.v[i]);
        a[i] = D1(in.a[i]);
    }
    D1 u(in.u), up(in.u_prev), act(in.act);
    if (k < n) v[k].d[0] = 1.0;
    else if (k < 2 * n) a[k - n].d[0] = 1.0;
    else if (k == 2 * n) u.d[0] = 1.0;
    else if (k == 2 * n + 1) up.d[0] = 1.0;
    else act.d[0] = 1.0;
    const traad::RewardInput<D1> din{std::span<const D1>(v), std::span<const D1>(a), u, up, act};
    const D1 out = r.value(din);
    REQUIRE(out.v == doctest::Approx(r.value(in.view())).epsilon(1e-15));
    return out.d[0];
}

template <class R>
double central_difference(const R& r, Inputs in, std::size_t k, double h = 1e-6) {
    const double x = in[k];
    in[k] = x + h;
    const double up = r.value(in.view());
    in[k] = x - h;
    const double down = r.value(in.view());
    return (up - down) / (2.0 * h);
}

// Analytic = dual (1e-12) = central differences (1e-6), relative to the largest entry.
template <class R>
void check_gradient(const R& r, const Inputs& in) {
    traad::RewardGradient g;
    const double value = traad::value_and_gradient(r, in.view(), g);
    CHECK(value == doctest::Approx(r.value(in.view())).epsilon(1e-14));
    double scale = 1e-12;
    for (std::size_t k = 0; k < in.size(); ++k) scale = std::max(scale, std::abs(entry(g, k)));
    for (std::size_t k = 0; k < in.size(); ++k) {
        CAPTURE(k);
        CHECK(std::abs(entry(g, k) - dual_derivative(r, in, k)) <= 1e-12 * scale);
        CHECK(std::abs(entry(g, k) - central_difference(r, in, k)) <= 1e-6 * scale);
    }
}

// The Tacoma fit's max(0, ·) arguments are both at least `margin` W away from 0.
bool tacoma_smooth(double v, double a, double margin = 50.0) {
    const traad::PowerDemandParameters p;
    const double A = p.mass * a * v + p.c[0] + p.c[1] * v + p.c[2] * v * v + p.c[3] * v * v * v;
    const double B = p.p1 * a + p.p3 * a * v;
    return std::abs(A) > margin && std::abs(B) > margin;
}

// N vehicles with speeds in [1, 25] m/s and accelerations in [−2.5, 1.5] m/s², redrawn until the
// Tacoma fit is smooth at every vehicle, so central differences are valid; some vehicles brake
// hard enough that their fuel is cut (g = 0), so R_mpg's counting is exercised.
Inputs random_inputs(std::size_t n, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> speed(1.0, 25.0), accel(-2.5, 1.5), command(-3.0, 3.0);
    Inputs in;
    in.v.resize(n);
    in.a.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        do {
            in.v[i] = speed(rng);
            in.a[i] = accel(rng);
        } while (!tacoma_smooth(in.v[i], in.a[i]));
    }
    in.u = command(rng);
    in.u_prev = command(rng);
    in.act = command(rng);
    return in;
}

}  // namespace

TEST_CASE("Every objective's gradient: analytic = dual = central differences") {
    const traad::MilesPerGallon<traad::PowerDemandFuel> mpg_tacoma{};
    const traad::MilesPerGallon<traad::PolynomialFuel> mpg_sedan{};
    std::size_t cut = 0;
    for (std::size_t n : {1u, 2u, 7u, 22u}) {
        for (unsigned seed = 1; seed <= 3; ++seed) {
            CAPTURE(n);
            CAPTURE(seed);
            const Inputs in = random_inputs(n, seed + 10 * static_cast<unsigned>(n));
            for (std::size_t i = 0; i < n; ++i) cut += mpg_tacoma.fuel.gallons_per_second(in.v[i], in.a[i]) == 0.0;
            check_gradient(traad::MeanSpeed{}, in);
            check_gradient(mpg_tacoma, in);
            check_gradient(mpg_sedan, in);
            check_gradient(traad::JerkPenalty{true}, in);
            check_gradient(traad::JerkPenalty{false}, in);
            check_gradient(traad::CombinedReward<>::paper(), in);
            check_gradient(traad::CombinedReward<>::no_velocity(), in);
            check_gradient(traad::CombinedReward<>::no_fuel(), in);
            check_gradient(traad::CombinedReward<>::no_jerk(), in);
            check_gradient(traad::CombinedReward<traad::PolynomialFuel>(0.3, 0.7, 0.2, false), in);
            check_gradient(traad::DesiredVelocity{}, in);
            check_gradient(traad::DesiredVelocity{8.0}, in);
            check_gradient(traad::WaveAttenuationReward{}, in);
            auto equilibrium = traad::DesiredVelocity::ring_equilibrium();
            equilibrium.begin_episode({6.5});
            check_gradient(equilibrium, in);
            if (n > 1) check_gradient(traad::SpeedSpread{}, in);  // one vehicle: σ = 0, the kink
            check_gradient(SmoothDesired{equilibrium, traad::SpeedSpread{}, 0.7}, in);
            check_gradient(traad::WeightedSum{traad::MeanSpeed{}, traad::JerkPenalty{true}, -0.25}, in);
        }
    }
    CHECK(cut > 0);  // some vehicles are excluded from R_mpg
}

TEST_CASE("R_vel and R_mpg: hand-computed values and FLOW's counting convention") {
    const std::vector<double> v{10.0, 20.0}, a{0.0, 0.0};
    CHECK(traad::MeanSpeed{}.value(traad::RewardInput<double>{v, a, 0.0, 0.0}) == 15.0);

    // Cruising at 10 m/s: g = (3405.5481762 + 831.23929917 + 676.50718327 + 704.1355229) / 5.4e7
    //   = 5617.43018154 / 5.4e7 = 1.0402648484e-4 gal/s; 10 / g / 1609 = 59.74478909983936 mpg.
    const traad::MilesPerGallon<> mpg{};
    const std::vector<double> cruise_v{10.0}, cruise_a{0.0};
    const double one = mpg.value(traad::RewardInput<double>{cruise_v, cruise_a, 0.0, 0.0});
    CHECK(one == doctest::Approx(10.0 / (5617.43018154 / 5.4e7) / 1609.0).epsilon(1e-13));
    CHECK(one == doctest::Approx(59.74478909983936).epsilon(1e-14));
    // A second vehicle braking at −1 m/s² from 8 m/s burns no fuel: it does not count (M = 1),
    // so R_mpg is unchanged, and its gradient entries are zero.
    const std::vector<double> two_v{10.0, 8.0}, two_a{0.0, -1.0};
    const traad::RewardInput<double> two{two_v, two_a, 0.0, 0.0};
    CHECK(mpg.value(two) == doctest::Approx(one).epsilon(1e-15));
    traad::RewardGradient g;
    traad::value_and_gradient(mpg, two, g);
    CHECK(g.d_speed[1] == 0.0);
    CHECK(g.d_acceleration[1] == 0.0);
    // Nobody burns fuel: R_mpg = 0 with a zero gradient.
    const std::vector<double> none_v{8.0}, none_a{-1.0};
    CHECK(traad::value_and_gradient(mpg, traad::RewardInput<double>{none_v, none_a, 0.0, 0.0}, g) == 0.0);
    CHECK(g.d_speed[0] == 0.0);
}

TEST_CASE("The mpg gradient is in gallons: it matches the value's scale (no ml/s factor)") {
    // d R_mpg / d v at cruise = (1/g − v g_v / g²) / 1609; a gallon/ml mix-up would be off by
    // 3785 / 0.000264172 ≈ 1.4e7.
    const traad::MilesPerGallon<> mpg{};
    const std::vector<double> v{12.0}, a{0.3};
    traad::RewardGradient g;
    const double r = traad::value_and_gradient(mpg, traad::RewardInput<double>{v, a, 0.0, 0.0}, g);
    const auto f = mpg.fuel.partials(12.0, 0.3);
    CHECK(r == doctest::Approx(12.0 / f.gallons_per_second / 1609.0).epsilon(1e-14));
    CHECK(g.d_speed[0] == doctest::Approx((1.0 / f.gallons_per_second -
                                           12.0 * f.d_speed / (f.gallons_per_second * f.gallons_per_second)) /
                                          1609.0)
                              .epsilon(1e-13));
    CHECK(std::abs(g.d_speed[0]) < std::abs(r));  // of the order of R_mpg per m/s, not 1e7 times it
}

TEST_CASE("Combined reward: the paper's weights, the ablations and the jerk forms") {
    const std::vector<double> v{10.0, 12.0}, a{0.2, 0.1};
    const traad::RewardInput<double> in{v, a, 0.5, -0.5};
    const double r_vel = 11.0;
    const double r_mpg = traad::MilesPerGallon<>{}.value(in);
    const auto paper = traad::CombinedReward<>::paper();
    CHECK(paper.alpha() == 0.5);
    CHECK(paper.beta() == 0.5);
    CHECK(paper.lambda() == 0.1);
    CHECK(paper.jerk().squared);
    CHECK(paper.value(in) == doctest::Approx(0.5 * r_vel + 0.5 * r_mpg - 0.1 * 1.0).epsilon(1e-14));
    CHECK(traad::CombinedReward<>::no_velocity().value(in) == doctest::Approx(0.5 * r_mpg - 0.1).epsilon(1e-14));
    CHECK(traad::CombinedReward<>::no_fuel().value(in) == doctest::Approx(0.5 * r_vel - 0.1).epsilon(1e-14));
    CHECK(traad::CombinedReward<>::no_jerk().value(in) == doctest::Approx(0.5 * r_vel + 0.5 * r_mpg).epsilon(1e-14));
    // |Δu| and Δu² for Δu = 0.5 − (−0.5) = 1 and Δu = 2.
    CHECK(traad::JerkPenalty{true}.value(in) == 1.0);
    CHECK(traad::JerkPenalty{false}.value(in) == 1.0);
    const traad::RewardInput<double> in2{v, a, 1.5, -0.5};
    CHECK(traad::JerkPenalty{true}.value(in2) == 4.0);
    CHECK(traad::JerkPenalty{false}.value(in2) == 2.0);
}

TEST_CASE("FLOW's rewards: hand-computed values") {
    // Ring: 4 · mean(v) / 20 − 4 |a_t| with mean 5 m/s and a_t = −0.5: 1 − 2 = −1, whatever the
    // applied command u_t (FLOW penalises the RL action).
    const std::vector<double> v{4.0, 6.0}, a{0.0, 0.0};
    const traad::WaveAttenuationReward ring{};
    CHECK(ring.value(traad::RewardInput<double>{v, a, 0.0, 0.0, -0.5}) == doctest::Approx(-1.0));
    CHECK(ring.value(traad::RewardInput<double>{v, a, 2.0, 0.0, -0.5}) == doctest::Approx(-1.0));
    CHECK(ring.value(traad::RewardInput<double>{v, a, -0.5, 0.0}) == doctest::Approx(1.0));  // a_t = 0
    traad::RewardGradient g;
    traad::value_and_gradient(ring, traad::RewardInput<double>{v, a, -3.0, 0.7, 0.25}, g);
    CHECK(g.d_action == -4.0);
    CHECK(g.d_command == 0.0);
    // The jerk penalty stays on the command: the action does not enter it.
    traad::value_and_gradient(traad::JerkPenalty{true}, traad::RewardInput<double>{v, a, -3.0, 0.7, 0.25}, g);
    CHECK(g.d_command == doctest::Approx(2.0 * (-3.7)));
    CHECK(g.d_action == 0.0);
    // desired_velocity with v* = 20: ‖v* 1‖ = 20√2, ‖v − v*‖ = √(16² + 14²) = √452.
    const double expected = (20.0 * std::sqrt(2.0) - std::sqrt(452.0)) / (20.0 * std::sqrt(2.0));
    CHECK(traad::DesiredVelocity{}.value(traad::RewardInput<double>{v, a, 0.0, 0.0}) ==
          doctest::Approx(expected).epsilon(1e-14));
}

TEST_CASE("Kinks: zero derivative at |0|, at v = v* and where desired_velocity is clipped") {
    traad::RewardGradient g;
    const std::vector<double> at_target{20.0, 20.0}, zero{0.0, 0.0};
    const traad::DesiredVelocity des{};
    const traad::RewardInput<double> top{at_target, zero, 0.0, 0.0};
    CHECK(traad::value_and_gradient(des, top, g) == 1.0);
    CHECK(g.d_speed[0] == 0.0);
    // Duals at the norm's kink stay finite (no NaN from sqrt at 0) and agree.
    const std::vector<D1> dv{traad::seed<1>(20.0, 0), D1(20.0)}, da{D1(0.0), D1(0.0)};
    const D1 r = des.value(traad::RewardInput<D1>{dv, da, D1(0.0), D1(0.0)});
    CHECK(r.v == 1.0);
    CHECK(r.d[0] == 0.0);
    // Far from the target the reward is clipped at 0 and so is its gradient (ties included).
    const std::vector<double> far{80.0, 80.0};
    CHECK(traad::value_and_gradient(des, traad::RewardInput<double>{far, zero, 0.0, 0.0}, g) == 0.0);
    CHECK(g.d_speed[0] == 0.0);
    // |u| and |u − u_prev| at 0.
    CHECK(traad::value_and_gradient(traad::WaveAttenuationReward{}, traad::RewardInput<double>{zero, zero, 0.0, 0.0},
                                    g) == 0.0);
    CHECK(g.d_action == 0.0);
    traad::value_and_gradient(traad::JerkPenalty{false}, traad::RewardInput<double>{zero, zero, 0.7, 0.7}, g);
    CHECK(g.d_command == 0.0);
    CHECK(g.d_previous_command == 0.0);
}

TEST_CASE("desired_velocity at the ring's equilibrium: the episode hook sets the target") {
    auto des = traad::DesiredVelocity::ring_equilibrium();
    CHECK(des.follows_equilibrium());
    CHECK(std::isnan(des.target()));
    const std::vector<double> v{5.0, 5.0}, a{0.0, 0.0};
    // No target before the first episode.
    CHECK_THROWS_WITH_AS(des.value(traad::RewardInput<double>{v, a}), doctest::Contains("no target yet"),
                         std::logic_error);
    des.begin_episode({5.0});
    CHECK(des.target() == 5.0);
    CHECK(des.value(traad::RewardInput<double>{v, a}) == 1.0);
    // A bad speed is rejected naming it, and the target stays.
    for (double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()})
        CHECK_THROWS_WITH_AS(des.begin_episode({bad}), doctest::Contains("equilibrium_speed"), traad::InvalidArgument);
    CHECK(des.target() == 5.0);
    // A fraction of the equilibrium speed.
    auto slower = traad::DesiredVelocity::ring_equilibrium(0.8);
    slower.begin_episode({5.0});
    CHECK(slower.target() == doctest::Approx(4.0).epsilon(1e-15));
    for (double bad : {0.0, -0.5, std::numeric_limits<double>::infinity()})
        CHECK_THROWS_WITH_AS(traad::DesiredVelocity::ring_equilibrium(bad), doctest::Contains("fraction"),
                             traad::InvalidArgument);
    // A fixed target ignores the hook.
    traad::DesiredVelocity fixed{20.0};
    CHECK_FALSE(fixed.follows_equilibrium());
    fixed.begin_episode({5.0});
    CHECK(fixed.target() == 20.0);
}

TEST_CASE("Bad input and bad weights are rejected with the field named") {
    CHECK_THROWS_WITH_AS(traad::CombinedReward<>(-0.5, 0.5, 0.1), doctest::Contains("alpha"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::CombinedReward<>(0.5, NAN, 0.1), doctest::Contains("beta"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::CombinedReward<>(0.5, 0.5, INFINITY), doctest::Contains("lambda"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::DesiredVelocity{0.0}, doctest::Contains("target"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::WaveAttenuationReward(4.0, 0.0), doctest::Contains("reference_speed"),
                         traad::InvalidArgument);
    const std::vector<double> v{1.0, 2.0}, a{0.0}, empty;
    traad::RewardGradient g;
    CHECK_THROWS_WITH_AS(traad::MeanSpeed{}.value(traad::RewardInput<double>{v, a, 0.0, 0.0}),
                         doctest::Contains("acceleration.size()"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::MeanSpeed{}.value(traad::RewardInput<double>{empty, empty, 0.0, 0.0}),
                         doctest::Contains("at least 1 vehicle"), traad::InvalidArgument);
    const std::vector<double> a2{0.0, 0.0};
    g.reset(1);
    CHECK_THROWS_WITH_AS(traad::MeanSpeed{}.add_gradient(traad::RewardInput<double>{v, a2, 0.0, 0.0}, 1.0, g),
                         doctest::Contains("gradient size"), traad::InvalidArgument);
}

TEST_CASE("R_spread: minus the speed spread, its kink at equal speeds; WeightedSum adds and forwards the hook") {
    const std::vector<double> v{1.0, 3.0, 2.0, 2.0}, a(4, 0.0), equal{4.0, 4.0, 4.0};
    traad::RewardGradient g;
    // σ² = (1 + 1 + 0 + 0) / 4.
    CHECK(traad::value_and_gradient(traad::SpeedSpread{}, traad::RewardInput<double>{v, a}, g) ==
          doctest::Approx(-std::sqrt(0.5)).epsilon(1e-15));
    CHECK(g.d_speed[0] == doctest::Approx(1.0 / (4.0 * std::sqrt(0.5))).epsilon(1e-15));  // slower than the mean: up
    CHECK(g.d_speed[2] == 0.0);
    // Equal speeds: R = 0 with zero derivative, also for duals (no NaN from sqrt at 0).
    const std::vector<double> a3(3, 0.0);
    CHECK(traad::value_and_gradient(traad::SpeedSpread{}, traad::RewardInput<double>{equal, a3}, g) == 0.0);
    CHECK(g.d_speed[0] == 0.0);
    const std::vector<D1> dv{traad::seed<1>(4.0, 0), D1(4.0), D1(4.0)}, da(3, D1(0.0));
    const D1 r = traad::SpeedSpread{}.value(traad::RewardInput<D1>{dv, da, D1(0.0), D1(0.0)});
    CHECK(r.v == 0.0);
    CHECK(r.d[0] == 0.0);

    // The sum: R_des + κ R_spread, value and hook.
    SmoothDesired sum{traad::DesiredVelocity::ring_equilibrium(), traad::SpeedSpread{}, 0.5};
    CHECK(sum.weight() == 0.5);
    CHECK_THROWS_AS(sum.value(traad::RewardInput<double>{v, a}), std::logic_error);  // no target yet
    sum.begin_episode({2.0});
    CHECK(sum.first().target() == 2.0);
    const double expected = traad::DesiredVelocity{2.0}.value(traad::RewardInput<double>{v, a}) - 0.5 * std::sqrt(0.5);
    CHECK(sum.value(traad::RewardInput<double>{v, a}) == doctest::Approx(expected).epsilon(1e-15));
    // A refused episode changes neither part; a bad weight is named.
    CHECK_THROWS_WITH_AS(sum.begin_episode({-1.0}), doctest::Contains("equilibrium_speed"), traad::InvalidArgument);
    CHECK(sum.first().target() == 2.0);
    for (double bad : {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()})
        CHECK_THROWS_WITH_AS((traad::WeightedSum{traad::MeanSpeed{}, traad::SpeedSpread{}, bad}), doctest::Contains("weight"),
                             traad::InvalidArgument);
    const std::vector<double> empty;
    CHECK_THROWS_WITH_AS(traad::SpeedSpread{}.value(traad::RewardInput<double>{empty, empty}),
                         doctest::Contains("at least 1 vehicle"), traad::InvalidArgument);
}
