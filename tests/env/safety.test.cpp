// The safe-speed layer (FLOW's "obey safe speed", EnvSettings::safe_speed): the cap where it is
// active (closing fast on a slow leader: u < clip(a), v' = Krauss's safe speed, zero gradients),
// the gradients against duals and central differences along an episode, an always-accelerating
// controller that collides without the layer and not with it (ring, lane, figure-eight), and
// bad settings named.

#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <limits>

#include <traad/env/figure_eight_env.hpp>
#include <traad/env/lane_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/env/traffic_env.hpp>
#include <traad/models/krauss.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/road/figure_eight.hpp>

#include "support/env_checks.hpp"

namespace {

// A 260 m ring with the 22 vehicles evenly spaced at 2 m/s (gaps 6.8 m), except the controlled
// vehicle 0, which closes in on its leader at 10 m/s.
struct ClosingRing : traad::RingScenario {
    ClosingRing() {
        length_min = length_max = 260.0;
        env.warmup_steps = 0;
        env.horizon = 50;
        env.safe_speed.enabled = true;
    }
    traad::TrafficState<double> initial_state(const traad::RingRoad& road, traad::EnvRandom&) const {
        auto s = road.evenly_spaced(env.vehicles, 2.0);
        s.v[0] = 10.0;
        return s;
    }
};

// SUMO's safe speed with FLOW's b = 4.5 m/s², τ = 1 s, s0 = 2.5 m (an independent instance).
double krauss_safe_speed(double gap, double v_lead, double dt) {
    auto p = traad::KraussParameters<>::deterministic();
    p.deceleration = p.emergency_deceleration = 4.5;
    p.tau = 1.0;
    p.min_gap = 2.5;
    return traad::Krauss<>{p}.safe_speed(gap, v_lead, dt);
}

// Drives `env` with the constant action `a` until the episode ends; true if it collided. With
// the layer on, checks every step's speed against the safe speed before it.
template <class Env>
bool collides_at_full_throttle(Env env, std::uint64_t seed, double a) {
    const traad::StepResult* r = &env.reset(seed);
    const std::size_t c = env.settings().controlled;
    while (env.running()) {
        const double cap = env.safe_speed();
        r = &env.step(a);
        if (env.settings().safe_speed.enabled) REQUIRE(r->info.state.v[c] <= cap + 1e-12);
    }
    return r->info.collision;
}

}  // namespace

TEST_CASE("Where the cap is active: u < clip(a), v' is the safe speed, and the action's gradients are zero") {
    traad::TrafficEnv<ClosingRing, traad::CombinedReward<>> env{ClosingRing{}};
    env.reset(1);
    const double dt = 0.1;
    const double v_safe = env.safe_speed();
    CHECK(v_safe == krauss_safe_speed(env.leaders().spacing[0] - 5.0, env.leaders().v_lead[0], dt));
    REQUIRE(v_safe < 10.0 - 1.0 * dt);  // even a = −1 is too fast
    REQUIRE(v_safe > 0.0);

    const auto g = traad::test::check_step_gradients(env, 0.5);  // duals and central differences: zero too
    CHECK(g.reward_fd);
    CHECK(g.entries_fd == g.entries);
    const auto& r = env.step(0.5);
    CHECK(r.info.capped);
    CHECK_FALSE(r.info.gated);
    CHECK(r.info.applied_action == doctest::Approx((v_safe - 10.0) / dt).epsilon(1e-14));
    CHECK(r.info.applied_action < -1.0);  // below every action in the bounds
    CHECK(r.info.state.v[0] == doctest::Approx(v_safe).epsilon(1e-14));
    CHECK(r.d_reward_d_action == 0.0);
    for (std::size_t i = 0; i < 22; ++i) {
        CHECK(r.d_state_d_action.x[i] == 0.0);
        CHECK(r.d_state_d_action.v[i] == 0.0);
    }
    for (const double d : r.d_observation_d_action) CHECK(d == 0.0);

    // FLOW's ring reward sees the (clipped) action, not the capped command: only −4 sign(a) remains.
    traad::TrafficEnv<ClosingRing, traad::WaveAttenuationReward> flow{ClosingRing{}};
    flow.reset(1);
    const auto& f = flow.step(0.5);
    CHECK(f.info.capped);
    CHECK(f.d_reward_d_action == -4.0);

    // Without the layer the same step is not capped and v' = v + a dt.
    ClosingRing off;
    off.env.safe_speed.enabled = false;
    traad::TrafficEnv<ClosingRing, traad::CombinedReward<>> free{off};
    free.reset(1);
    CHECK(free.safe_speed() == std::numeric_limits<double>::infinity());
    const auto& u = free.step(0.5);
    CHECK_FALSE(u.info.capped);
    CHECK(u.info.state.v[0] == 10.0 + 0.5 * dt);
}

TEST_CASE("Along an episode with the layer: gradients = dual transition = central differences, zero where capped") {
    auto sc = traad::RingScenario{};
    sc.env.warmup_steps = 300;
    sc.env.horizon = 300;
    sc.env.safe_speed.enabled = true;
    traad::RingEnv<traad::CombinedReward<>> env{sc};
    env.reset(2);
    std::size_t capped = 0, free = 0;
    for (std::size_t k = 0; k < 300 && env.running(); ++k) {
        const double act = 0.9 * std::sin(0.05 * static_cast<double>(k));  // phases of throttle and braking
        if (k % 5 == 0) traad::test::check_step_gradients(env, act);
        const auto& r = env.step(act);
        if (r.info.capped) {
            ++capped;
            CHECK(r.d_reward_d_action == 0.0);
            CHECK(r.d_state_d_action.v[0] == 0.0);
            CHECK(r.info.applied_action < act);
        } else {
            ++free;
            CHECK(r.info.applied_action == act);
            CHECK(r.d_state_d_action.v[0] == 0.1);
        }
    }
    CHECK(capped > 10);  // both branches are exercised
    CHECK(free > 10);
}

TEST_CASE("Full throttle without the gate: collides without the layer, never with it (ring, lane, figure-eight)") {
    auto ring = traad::RingScenario{};
    ring.env.warmup_steps = 300;
    ring.env.horizon = 600;
    CHECK(collides_at_full_throttle(traad::RingEnv<>{ring}, 2, 1.0));
    ring.env.safe_speed.enabled = true;
    CHECK_FALSE(collides_at_full_throttle(traad::RingEnv<>{ring}, 2, 1.0));

    auto lane = traad::LaneScenario{};
    lane.env.horizon = 300;
    CHECK(collides_at_full_throttle(traad::LaneEnv<>{lane}, 3, 3.0));
    lane.env.safe_speed.enabled = true;
    CHECK_FALSE(collides_at_full_throttle(traad::LaneEnv<>{lane}, 3, 3.0));

    auto eight = traad::FigureEightScenario<traad::FigureEight>{traad::FigureEight{}};
    eight.env.horizon = 600;
    CHECK(collides_at_full_throttle(traad::FigureEightEnv<traad::FigureEight>{eight}, 4, 3.0));
    eight.env.safe_speed.enabled = true;
    CHECK_FALSE(collides_at_full_throttle(traad::FigureEightEnv<traad::FigureEight>{eight}, 4, 3.0));
}

TEST_CASE("Bad safe-speed settings are rejected naming the field") {
    auto bad = [](auto edit) {
        traad::RingScenario sc;
        edit(sc.env.safe_speed);
        return traad::RingEnv<>{sc};
    };
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (double v : {0.0, -4.5, nan, inf}) {
        CAPTURE(v);
        CHECK_THROWS_WITH_AS(bad([v](auto& s) { s.decel = v; }), doctest::Contains("safe_speed.decel"),
                             traad::InvalidArgument);
        CHECK_THROWS_WITH_AS(bad([v](auto& s) { s.tau = v; }), doctest::Contains("safe_speed.tau"),
                             traad::InvalidArgument);
    }
    for (double v : {-0.1, nan, inf}) {
        CAPTURE(v);
        CHECK_THROWS_WITH_AS(bad([v](auto& s) { s.min_gap = v; }), doctest::Contains("safe_speed.min_gap"),
                             traad::InvalidArgument);
    }
    // Checked whether the layer is on or not; FLOW's defaults are valid.
    CHECK_THROWS_WITH_AS(bad([](auto& s) { s.enabled = true, s.tau = 0.0; }), doctest::Contains("safe_speed.tau"),
                         traad::InvalidArgument);
    const traad::SafeSpeed flow{};
    CHECK_FALSE(flow.enabled);
    CHECK(flow.decel == 4.5);
    CHECK(flow.tau == 1.0);
    CHECK(flow.min_gap == 2.5);
    CHECK_NOTHROW(bad([](auto& s) { s.enabled = true; }));
}
