// RingEnv: FLOW's defaults, the reset (ring length, bunching, warm-up), determinism per seed,
// the one-step gradients against duals, central differences and hand-derived values, the clip,
// the gating (FLOW's reward then still penalises the action), collisions, the horizon, bad
// input, agreement with a plain Simulation, and desired_velocity at each ring's equilibrium.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <vector>

#include <traad/env/ring_env.hpp>
#include <traad/env/traffic_env.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/sim/simulation.hpp>

#include "support/env_checks.hpp"

namespace {

static_assert(traad::Environment<traad::RingEnv<>>);
static_assert(traad::Scenario<traad::RingScenario>);

// A short ring episode: no warm-up unless asked, a smaller horizon.
traad::RingScenario short_ring(std::size_t warmup = 300, std::size_t horizon = 400) {
    traad::RingScenario sc;
    sc.env.warmup_steps = warmup;
    sc.env.horizon = horizon;
    return sc;
}

// A deterministic test policy: towards `target` (m/s) but never faster than the speed from
// which 0.8 m/s² stops 3 m short of the leader, plus a wobble, within the bounds.
double policy(const traad::StepResult& r, std::size_t k, double target = 4.0) {
    const double v = r.observation[0] * 15.0;
    const double gap = r.observation[2] * 270.0 - 5.0;
    const double v_safe = std::sqrt(1.6 * std::max(0.0, gap - 3.0));
    const double wobble = 0.3 * std::min(1.0, 0.5 * v_safe) * std::sin(0.7 * static_cast<double>(k));
    return std::clamp(std::min(target, v_safe) - v + wobble, -0.95, 0.95);
}

}  // namespace

TEST_CASE("RingEnv defaults are FLOW's stabilizing-the-ring settings") {
    const traad::RingEnv<> env;
    const auto& s = env.settings();
    CHECK(s.vehicles == 22);
    CHECK(s.controlled == 0);
    CHECK(s.dt == 0.1);
    CHECK(s.warmup_steps == 750);
    CHECK(s.horizon == 3000);
    CHECK(env.action_bounds().low == -1.0);
    CHECK(env.action_bounds().high == 1.0);
    CHECK(s.noise == 0.2);
    CHECK(s.idm.floor_interaction);
    CHECK(s.idm.desired_speed == 30.0);
    CHECK(env.observation_size() == 3);
    CHECK(env.scenario().length_min == 220.0);
    CHECK(env.scenario().length_max == 270.0);
    CHECK_FALSE(env.running());
}

TEST_CASE("Reset draws a whole-metre ring length in [220, 270], bunches the vehicles and warms up") {
    traad::RingEnv<> env{short_ring(0)};
    std::set<double> lengths;
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
        env.reset(seed);
        const double L = env.road().length();
        CHECK(L >= 220.0);
        CHECK(L <= 270.0);
        CHECK(L == std::floor(L));
        lengths.insert(L);
    }
    CHECK(lengths.size() > 15);  // the draw varies

    const auto& r = env.reset(7);
    const double L = env.road().length();
    const auto& s = env.state();
    const double inc = (L - 50.0) / 22.0;
    CHECK(s.x[0] == doctest::Approx(21.0 * inc));
    CHECK(s.x[21] == 0.0);
    CHECK(s.v[0] == 0.0);
    // FLOW's observation: v_c / 15, (v_L − v_c) / 15, spacing / 270; vehicle 0's leader is 21.
    CHECK(r.observation[0] == 0.0);
    CHECK(r.observation[1] == 0.0);
    CHECK(r.observation[2] == doctest::Approx((s.x[21] + L - s.x[0]) / 270.0));
    CHECK(r.observation[2] == doctest::Approx((inc + 50.0) / 270.0));

    traad::RingEnv<> warm{short_ring(750)};
    const auto& w = warm.reset(7);
    CHECK(w.info.time == doctest::Approx(75.0));
    CHECK(warm.road().length() == L);  // the same seed draws the same ring
    CHECK(warm.steps() == 0);
    CHECK(w.info.applied_action == warm.previous_command());
    CHECK(w.info.expert_action == warm.expert_action());
    double mean = 0.0;
    for (double v : warm.state().v) mean += v / 22.0;
    CHECK(mean > 1.0);  // traffic is moving after 75 s
}

TEST_CASE("Episodes are bit-identical for the same seed and actions, and differ between seeds") {
    traad::RingEnv<traad::CombinedReward<>> a{short_ring()}, b{short_ring()}, c{short_ring()};
    const auto* ra = &a.reset(11);
    const auto* rb = &b.reset(11);
    const auto* rc = &c.reset(12);
    CHECK(traad::test::same(*ra, *rb));
    CHECK_FALSE(traad::test::same(*ra, *rc));
    for (std::size_t k = 0; k < 200; ++k) {
        const double act = policy(*ra, k);
        ra = &a.step(act);
        rb = &b.step(act);
        REQUIRE(traad::test::same(*ra, *rb));
        rc = &c.step(policy(*rc, k));
        CHECK(rc->info.state.x != ra->info.state.x);
    }
    // A copy steps exactly like the original (it carries the random source).
    auto copy = a;
    CHECK(traad::test::same(copy.step(0.3), a.step(0.3)));
}

TEST_CASE("One-step gradients: analytic = dual transition = central differences, several rewards") {
    auto run = [](auto env) {
        const traad::StepResult* r = &env.reset(5);
        std::size_t reward_fd = 0, steps = 0;
        for (std::size_t k = 0; k < 120 && env.running(); ++k) {
            const double act = policy(*r, k);
            if (k % 4 == 0) {
                const auto g = traad::test::check_step_gradients(env, act);
                reward_fd += g.reward_fd;
                CHECK(g.entries_fd == g.entries);  // state and observation are smooth in a here
                ++steps;
            }
            r = &env.step(act);
        }
        CHECK(reward_fd >= steps - 2);  // central differences usable almost everywhere
    };
    run(traad::RingEnv<>{short_ring()});
    run(traad::RingEnv<traad::CombinedReward<>>{short_ring(), traad::CombinedReward<>::paper()});
    run(traad::RingEnv<traad::CombinedReward<traad::PolynomialFuel>>{
        short_ring(), traad::CombinedReward<traad::PolynomialFuel>(0.5, 0.5, 0.1, false)});
    run(traad::RingEnv<traad::DesiredVelocity>{short_ring(), traad::DesiredVelocity{20.0}});
    run(traad::RingEnv<traad::CombinedReward<>>{short_ring(), traad::CombinedReward<>::no_velocity()});
}

TEST_CASE("One-step gradients equal the hand-derived values on the ring") {
    traad::RingEnv<> env{short_ring()};
    env.reset(3);
    const double dt = 0.1, a = 0.4;
    const auto& r = env.step(a);
    REQUIRE(r.info.state.v[0] > 0.0);  // the speed clip is not active
    // ∂x'/∂a = 0 for everyone, ∂v'_c/∂a = dt, 0 for the humans.
    for (std::size_t i = 0; i < 22; ++i) {
        CHECK(r.d_state_d_action.x[i] == 0.0);
        CHECK(r.d_state_d_action.v[i] == (i == 0 ? dt : 0.0));
    }
    // o = [v_c/15, (v_L − v_c)/15, d_c/270]: ∂o/∂a = [dt/15, −dt/15, 0].
    CHECK(r.d_observation_d_action[0] == doctest::Approx(dt / 15.0).epsilon(1e-15));
    CHECK(r.d_observation_d_action[1] == doctest::Approx(-dt / 15.0).epsilon(1e-15));
    CHECK(r.d_observation_d_action[2] == 0.0);
    // r = 4 mean(v)/20 − 4|u|: ∂r/∂a = 4/(20·22) dt − 4 sign(a).
    CHECK(r.d_reward_d_action == doctest::Approx(4.0 / (20.0 * 22.0) * dt - 4.0).epsilon(1e-14));
}

TEST_CASE("Out-of-bounds actions are clipped and their gradient is zero; a bound itself keeps it") {
    traad::RingEnv<> env{short_ring()};
    env.reset(9);
    auto at_bound = env;
    auto inside = env;
    const auto& r = env.step(3.0);
    CHECK(r.info.action == 3.0);
    CHECK(r.info.applied_action == 1.0);
    CHECK(r.d_reward_d_action == 0.0);
    CHECK(r.d_state_d_action.v[0] == 0.0);
    CHECK(r.d_observation_d_action[0] == 0.0);
    const auto& b = at_bound.step(1.0);
    CHECK(b.info.applied_action == 1.0);
    CHECK(b.d_state_d_action.v[0] == 0.1);  // the tie keeps the action's derivative
    CHECK(r.info.state.x == b.info.state.x);  // clipped 3.0 and 1.0 give the same step
    CHECK(r.info.state.v == b.info.state.v);
    CHECK(r.reward == b.reward);
    const auto& lo = inside.step(-7.0);
    CHECK(lo.info.applied_action == -1.0);
    CHECK(lo.d_reward_d_action == 0.0);
}

TEST_CASE("Gating: the expert's braking command wins and the action's gradient is zero") {
    SUBCASE("threshold +inf: the expert always drives") {
        auto sc = short_ring();
        sc.env.gating = {true, std::numeric_limits<double>::infinity()};
        traad::RingEnv<traad::CombinedReward<>> env{sc};
        env.reset(4);
        for (int k = 0; k < 20; ++k) {
            const double expert = env.expert_action();
            const auto& r = env.step(0.9);
            CHECK(r.info.gated);
            CHECK(r.info.applied_action == expert);
            CHECK(r.info.expert_action == expert);
            CHECK(r.d_reward_d_action == 0.0);
            CHECK(r.d_state_d_action.v[0] == 0.0);
        }
    }
    SUBCASE("threshold 0: the action is used while the expert does not brake") {
        auto sc = short_ring();
        sc.env.gating = {true, 0.0};
        traad::RingEnv<> env{sc};
        const traad::StepResult* r = &env.reset(4);
        std::size_t gated = 0, free = 0;
        for (std::size_t k = 0; k < 400 && env.running(); ++k) {
            const double expert = env.expert_action();
            const double act = policy(*r, k, 9.0);  // too fast: the expert has to brake now and then
            if (k % 10 == 0) traad::test::check_step_gradients(env, act);
            r = &env.step(act);
            CHECK(r->info.gated == (expert < 0.0));
            if (r->info.gated) {
                ++gated;
                CHECK(r->info.applied_action == expert);
                // FLOW's reward still penalises the action: ∂r/∂a = −4 sign(a), nothing through v'.
                CHECK(r->d_reward_d_action == (act > 0.0 ? -4.0 : 4.0));
                CHECK(r->d_state_d_action.v[0] == 0.0);
            } else {
                ++free;
                CHECK(r->info.applied_action == act);
                CHECK(r->d_state_d_action.v[0] == 0.1);
            }
        }
        CHECK(gated > 10);  // both branches are exercised
        CHECK(free > 10);
    }
}

TEST_CASE("A collision terminates the episode with the flag, the vehicle, zero reward and gradient") {
    traad::RingEnv<> env{short_ring()};
    env.reset(2);
    const traad::StepResult* r = nullptr;
    std::size_t k = 0;
    for (; k < 2000 && env.running(); ++k) r = &env.step(1.0);  // full throttle into the leader
    REQUIRE(r != nullptr);
    CHECK(r->terminated);
    CHECK(r->info.collision);
    CHECK(r->info.collision_vehicle == 0);  // the controlled vehicle rear-ended vehicle 21
    CHECK(r->info.state.x[21] + env.road().length() - r->info.state.x[0] <= 5.0);
    CHECK(r->reward == 0.0);
    CHECK(r->d_reward_d_action == 0.0);
    CHECK_FALSE(env.running());
    CHECK_THROWS_AS(env.step(0.0), std::logic_error);
    env.reset(2);  // a new episode is fine
    CHECK(env.running());
}

TEST_CASE("The horizon truncates; bad actions and calls are rejected before anything changes") {
    traad::RingEnv<> env{short_ring(10, 5)};
    CHECK_THROWS_WITH_AS(env.step(0.0), doctest::Contains("call reset"), std::logic_error);
    env.reset(1);
    const auto before = env.state();
    const double t = env.time();
    for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()})
        CHECK_THROWS_WITH_AS(env.step(bad), doctest::Contains("action"), traad::InvalidArgument);
    CHECK(env.state().x == before.x);
    CHECK(env.state().v == before.v);
    CHECK(env.time() == t);
    for (int k = 0; k < 4; ++k) CHECK_FALSE(env.step(0.1).truncated);
    const auto& r = env.step(0.1);
    CHECK(r.truncated);
    CHECK_FALSE(r.terminated);
    CHECK(env.steps() == 5);
    CHECK(r.info.time == doctest::Approx(1.5));
    CHECK_FALSE(env.running());
}

TEST_CASE("Bad scenario settings are rejected with the field named") {
    auto bad = [](auto edit) {
        traad::RingScenario sc;
        edit(sc);
        return traad::RingEnv<>{sc};
    };
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.controlled = 22; }), doctest::Contains("controlled"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.dt = 0.0; }), doctest::Contains("dt"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.horizon = 0; }), doctest::Contains("horizon"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.action = {1.0, -1.0}; }), doctest::Contains("action.high"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.noise = -0.1; }), doctest::Contains("noise"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.gating.threshold = std::nan(""); }),
                         doctest::Contains("gating.threshold"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.idm.time_headway = -1.0; }), doctest::Contains("time_headway"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.length_max = 200.0; }), doctest::Contains("length_max"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.length_min = 220.2, s.length_max = 220.7; }),
                         doctest::Contains("whole metre"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.env.vehicles = 40; }), doctest::Contains("initial gap"),
                         traad::InvalidArgument);
}

TEST_CASE("Without noise and with the expert driving, the env is the library's plain IDM simulation") {
    auto sc = short_ring(0, 500);
    sc.env.noise = 0.0;
    sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    sc.whole_metres = false;
    traad::RingEnv<> env{sc};
    env.reset(21);
    traad::Simulation sim{traad::Idm<>{sc.env.idm}, env.road(), traad::ExplicitEuler{0.1}, env.state()};
    for (int k = 0; k < 500; ++k) {
        const auto& r = env.step(0.0);
        sim.step();
        REQUIRE(r.info.state.x == sim.state().x);
        REQUIRE(r.info.state.v == sim.state().v);
    }
}

TEST_CASE("Noise: seeded per environment, scaled by sqrt(dt), and absent at sigma = 0") {
    auto noisy = short_ring(0, 50), quiet = short_ring(0, 50);
    quiet.env.noise = 0.0;
    traad::RingEnv<> a{noisy}, b{quiet};
    // One step from the same standing start: without noise every human computes the same IDM
    // acceleration from the same spacing; with noise they differ by √dt σ ξ_i. Humans 2..21 (1 is
    // behind the bunching gap too) of 50 episodes: n = 1000 draws of x = s ξ, s = √0.1 · 0.2 =
    // 0.0632456 m/s². The mean square m = Σx²/n has E m = s² and Var m = 2 s⁴/n (E ξ⁴ = 3), so
    // RMS = √m has the standard error s/√(2n) = 0.0014142 (delta method) and the mean x̄ has
    // s/√n = 0.0020; each is checked within 4 standard errors (0.0057 and 0.0080, 9 % of s). A
    // scale off by 20 % is 9 standard errors away and fails; σ dt or σ without √dt are off by 3×.
    constexpr int episodes = 50;
    constexpr double s = 0.06324555320336759;  // √0.1 · 0.2
    double sum = 0.0, sum_sq = 0.0;
    int count = 0;
    for (int e = 0; e < episodes; ++e) {
        a.reset(8 + static_cast<std::uint64_t>(e));
        b.reset(8 + static_cast<std::uint64_t>(e));
        const auto& ra = a.step(0.0);
        const auto& rb = b.step(0.0);
        for (std::size_t i = 2; i < 22; ++i) {
            const double diff = (ra.info.state.v[i] - rb.info.state.v[i]) / 0.1;  // the noise, m/s²
            sum += diff;
            sum_sq += diff * diff;
            ++count;
            CHECK(rb.info.state.v[i] == doctest::Approx(rb.info.state.v[2]).epsilon(1e-12));
        }
    }
    const double n = static_cast<double>(count);
    REQUIRE(count == 1000);
    const double rms = std::sqrt(sum_sq / n);
    CHECK(std::abs(rms - s) <= 4.0 * s / std::sqrt(2.0 * n));
    CHECK(std::abs(sum / n) <= 4.0 * s / std::sqrt(n));
}

TEST_CASE("FLOW's ring reward penalises the policy's action, not the gate's command") {
    // Closing in on the leader: the expert brakes, the gate applies its command u_t = a_e, and
    // the reward is 4 mean(v')/20 − 4 |a| with the policy's a, not |u_t|.
    auto sc = short_ring();
    sc.env.gating = {true, 0.0};
    traad::RingEnv<> env{sc};
    const traad::StepResult* r = &env.reset(4);
    std::size_t checked = 0;
    for (std::size_t k = 0; k < 400 && env.running() && checked < 5; ++k) {
        const double act = policy(*r, k, 9.0);
        if (env.expert_action() < 0.0 && std::abs(act) > 0.05 && std::abs(env.expert_action() - act) > 0.1) {
            const auto g = traad::test::check_step_gradients(env, act);  // dual transition and central differences
            CHECK(g.reward_fd);
            r = &env.step(act);
            REQUIRE(r->info.gated);
            REQUIRE(r->info.applied_action == r->info.expert_action);
            double mean = 0.0;
            for (double v : r->info.state.v) mean += v / 22.0;
            CHECK(r->reward == doctest::Approx(4.0 * mean / 20.0 - 4.0 * std::abs(act)).epsilon(1e-14));
            CHECK(r->reward != doctest::Approx(4.0 * mean / 20.0 - 4.0 * std::abs(r->info.applied_action)));
            CHECK(r->d_reward_d_action == (act > 0.0 ? -4.0 : 4.0));
            ++checked;
        } else {
            r = &env.step(act);
        }
    }
    CHECK(checked == 5);
}

namespace {

// The ring with its vehicles evenly spaced at the uniform flow's speed (no bunching): the reset
// state is the equilibrium the reward's target is computed for.
struct UniformRing : traad::RingScenario {
    traad::TrafficState<double> initial_state(const traad::RingRoad& road, traad::EnvRandom&) const {
        const traad::Idm<> idm{env.idm};
        const double n = static_cast<double>(env.vehicles);
        return road.evenly_spaced(env.vehicles, idm.equilibrium_speed(road.length() / n - env.idm.length));
    }
};

}  // namespace

TEST_CASE("desired_velocity's target is each episode's ring equilibrium speed, set at reset") {
    static_assert(traad::Scenario<UniformRing>);
    UniformRing sc;
    sc.env.warmup_steps = 0;
    sc.env.horizon = 20;
    sc.env.noise = 0.0;
    sc.env.gating = {true, std::numeric_limits<double>::infinity()};  // the IDM drives: the flow stays uniform
    traad::TrafficEnv<UniformRing, traad::DesiredVelocity> env{sc, traad::DesiredVelocity::ring_equilibrium()};
    CHECK(std::isnan(env.reward().target()));
    const traad::Idm<> idm{sc.env.idm};
    CHECK(idm.equilibrium_speed(260.0 / 22.0 - 5.0) == doctest::Approx(4.815917477178446).epsilon(1e-12));
    std::set<double> targets;
    for (std::uint64_t seed : {1u, 2u, 3u}) {
        env.reset(seed);
        const double L = env.road().length();
        const double expected = idm.equilibrium_speed(L / 22.0 - 5.0);
        CAPTURE(L);
        CHECK(env.reward().target() == expected);
        targets.insert(env.reward().target());
        for (int k = 0; k < 20; ++k) {
            const auto& r = env.step(0.0);
            CHECK(r.reward == doctest::Approx(1.0).epsilon(1e-12));
            CHECK(r.reward <= 1.0);
        }
    }
    CHECK(targets.size() >= 2);  // different rings, different targets
    // A fixed target is not touched by the hook.
    traad::TrafficEnv<UniformRing, traad::DesiredVelocity> fixed{sc, traad::DesiredVelocity{20.0}};
    fixed.reset(1);
    CHECK(fixed.reward().target() == 20.0);
}
