// TrafficEnv with humans that are not IDM drivers: a ring scenario whose `human_model()` is the
// optimal velocity model (models/ovm.hpp, partials by duals only). The humans follow the OVM
// under the environment's explicit Euler, the expert of the gate is the OVM, and every gradient
// the environment returns — one step's dr/da and ds'/da, and the closed loop's ∂J/∂θ by reverse
// mode through the OVM humans — agrees with duals and central differences.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/env/vector_env.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/ovm.hpp>

#include "closed_loop_checks.hpp"
#include "env_checks.hpp"

namespace {

// The FLOW ring with OVM humans (Bando et al.'s constants, their 5 m vehicles): stop-and-go
// traffic at this density, without the IDM's collision-free floor, so the episodes are short.
struct OvmRing : traad::RingScenario {
    OvmRing() {
        env.warmup_steps = 100;
        env.horizon = 300;
    }
    traad::Ovm<> human_model() const { return traad::Ovm<>{}; }
};

using OvmRingEnv = traad::TrafficEnv<OvmRing, traad::WaveAttenuationReward>;
static_assert(std::is_same_v<OvmRingEnv::Human, traad::Ovm<>>);
static_assert(std::is_same_v<traad::RingEnv<>::Human, traad::Idm<>>, "IDM humans by default");
static_assert(traad::Environment<OvmRingEnv>);

}  // namespace

TEST_CASE("TrafficEnv with OVM humans: the humans step by explicit Euler on the OVM, the OVM gates") {
    traad::RingScenario plain;
    OvmRing ovm_ring;
    ovm_ring.env.noise = 0.0;  // the humans' steps are then exactly the integrator's
    ovm_ring.env.gating = {true, 0.0};
    OvmRingEnv env{ovm_ring};
    env.reset(3);
    const traad::Ovm<> ovm{};
    const traad::ExplicitEuler euler{ovm_ring.env.dt};
    std::size_t gated = 0;
    for (int k = 0; k < 60 && env.running(); ++k) {
        const traad::TrafficState<double> before = env.state();
        traad::Leaders<double> leaders;
        env.road().leaders(before, 0.0, leaders);
        const auto& r = env.step(0.6 * std::sin(0.3 * k));
        const auto& after = env.state();
        ovm.with_kernel([&](const auto kernel) {
            for (std::size_t i = 0; i < before.size(); ++i) {
                if (i == ovm_ring.env.controlled) continue;
                const auto next = euler.vehicle_step(kernel, before.x[i], before.v[i], leaders.spacing[i],
                                                     leaders.v_lead[i]);
                CHECK(after.v[i] == next.v);
                CHECK(std::fmod(after.x[i] - next.x, env.road().length()) == doctest::Approx(0.0));
            }
            const std::size_t c = ovm_ring.env.controlled;
            CHECK(r.info.expert_action == kernel.acceleration(before.v[c], leaders.v_lead[c], leaders.spacing[c] - ovm.length()));
        });
        gated += r.info.gated ? 1 : 0;
    }
    CHECK(gated > 0);  // the OVM expert braked for the controlled vehicle at least once
    CHECK(std::isnan(env.episode_start(env.road()).equilibrium_speed));  // the OVM has no equilibrium_speed
    // So a reward that follows the equilibrium speed refuses the episode, naming it.
    traad::TrafficEnv<OvmRing, traad::DesiredVelocity> equilibrium{OvmRing{}, traad::DesiredVelocity::ring_equilibrium()};
    CHECK_THROWS_WITH_AS(equilibrium.reset(1), doctest::Contains("equilibrium_speed"), traad::InvalidArgument);
    CHECK_FALSE(equilibrium.running());
    CHECK(traad::RingEnv<>{plain}.settings().idm.length == 5.0);
}

TEST_CASE("TrafficEnv with OVM humans: dr/da and ds'/da = duals = central differences") {
    OvmRingEnv env{OvmRing{}};
    env.reset(5);
    int usable = 0;
    for (int k = 0; k < 40 && env.running(); ++k) {
        const double a = 0.7 * std::sin(0.45 * k);
        const auto check = traad::test::check_step_gradients(env, a);
        usable += check.reward_fd ? 1 : 0;
        env.step(a);
    }
    CHECK(usable > 20);
}

TEST_CASE("ClosedLoop through OVM humans: reverse mode = forward duals = central differences") {
    OvmRingEnv env{OvmRing{}};
    env.reset(8);
    const traad::LinearPolicy policy{(Eigen::VectorXd(4) << -0.1, 0.8, 0.3, 0.05).finished()};
    closed_loop_checks::DualRun dual;
    closed_loop_checks::check_three_ways(env, policy, 120, 0.99, {0, 1, 2, 3}, dual);
}

TEST_CASE("VectorEnv of OVM-human rings (the generic vector) steps each ring as it steps alone") {
    traad::VectorEnv<OvmRingEnv> vec{OvmRingEnv{OvmRing{}}, 3, 40, 1};
    vec.reset();
    std::vector<OvmRingEnv> alone;
    for (std::size_t b = 0; b < 3; ++b) {
        alone.emplace_back(OvmRing{});
        alone.back().reset(vec.episode_seed(b, 0));
    }
    Eigen::VectorXd actions(3);
    for (int k = 0; k < 50; ++k) {
        for (Eigen::Index b = 0; b < 3; ++b) actions[b] = 0.5 * std::cos(0.2 * k + static_cast<double>(b));
        vec.step(actions);
        for (std::size_t b = 0; b < 3; ++b) {
            if (!alone[b].running()) continue;
            const auto& r = alone[b].step(actions[static_cast<Eigen::Index>(b)]);
            CHECK(vec.rewards()[static_cast<Eigen::Index>(b)] == r.reward);
            if (alone[b].running()) CHECK(vec.state(b).v == alone[b].state().v);
        }
    }
}
