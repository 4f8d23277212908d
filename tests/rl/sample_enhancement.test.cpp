// The gradient sample enhancement (rl/sample_enhancement.hpp, OnPolicyCore::build_batch): the
// perturbed samples respect the bound δ, repeat their real state, carry π_old's log-probability
// of the perturbed action, and their advantages follow the documented formulas — checked
// against an independent recomputation from the rollout and, for the first-order reward, against
// real steps of the environment with the perturbed action.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "support/rl_tasks.hpp"
#include "traad/rl/on_policy.hpp"
#include "traad/rl/sample_enhancement.hpp"

namespace {

traad::OnPolicySettings settings(traad::SampleEnhancement::Advantage mode, double lambda) {
    traad::OnPolicySettings s;
    s.total_steps = 400;
    s.steps_per_update = 200;
    s.hidden = {8};
    s.gae_lambda = lambda;
    s.enhancement.enabled = true;
    s.enhancement.delta = 0.05;
    s.enhancement.samples_per_experience = 2;
    s.enhancement.advantage = mode;
    return s;
}

}  // namespace

TEST_CASE("offsets lie within the bound; along sign(dr/da) they share its sign") {
    traad::SampleEnhancement e;
    e.enabled = true;
    e.delta = 0.2;
    CHECK(e.max_offset(0.1) == doctest::Approx(2.0));
    CHECK(e.max_offset(0.0) == 0.0);
    const double inf = std::numeric_limits<double>::infinity();
    CHECK(e.offset(2.0, -inf, inf, 5.0, 0.0) == -2.0);
    CHECK(e.offset(2.0, -inf, inf, 5.0, 0.75) == doctest::Approx(1.0));
    // Near the bounds, ã = a + ε stays inside: a = 0.5 in [−1, 1] leaves ε in [−1.5, 0.5].
    CHECK(e.offset(2.0, -1.5, 0.5, 5.0, 0.0) == -1.5);
    CHECK(e.offset(2.0, -1.5, 0.5, 5.0, 0.999) == doctest::Approx(0.498));  // −1.5 + 0.999 · 2
    CHECK(e.offset(2.0, 0.0, 0.5, 5.0, 0.0) == 0.0);                        // a at the lower bound
    e.direction = traad::SampleEnhancement::Direction::AlongRewardGradient;
    CHECK(e.offset(2.0, -inf, inf, -5.0, 0.75) == doctest::Approx(-1.5));
    CHECK(e.offset(2.0, -inf, inf, 3.0, 0.75) == doctest::Approx(1.5));
    CHECK(e.offset(2.0, -1.5, 0.5, 3.0, 0.5) == doctest::Approx(0.25));  // uphill, capped at high − a = 0.5
    CHECK(e.offset(2.0, -1.5, 0.5, -3.0, 0.5) == doctest::Approx(-0.75));
    e.samples_per_experience = 0;
    CHECK_THROWS_AS(e.validate("test"), traad::InvalidArgument);
}

TEST_CASE("perturbed samples: bound, state, log-probability and the corrected-GAE advantage") {
    auto env = traad::test::make_target_speed_env();
    traad::OnPolicyCore core(env, settings(traad::SampleEnhancement::Advantage::CorrectedGae, 0.95), "test");
    traad::IterationStats stats;
    core.collect(stats);
    const traad::RolloutBuffer& b = core.buffer();
    const Eigen::Index t = 200;
    const Eigen::Index m = b.batch_actions.cols();
    CHECK(stats.perturbed_samples == static_cast<std::size_t>(m - t));
    CHECK(m - t > 300);  // almost every step is unclipped: two twins each
    CHECK(b.critic_samples == 200u);

    // Recompute every perturbed sample from its source, found by its (unique) state column.
    traad::MlpWorkspace ws;
    const Eigen::MatrixXd v_all = core.critic().forward(core.critic_parameters(), b.batch_observations, ws);
    Eigen::VectorXd log_prob(m);
    core.policy().log_prob(core.policy_parameters(), b.batch_observations, b.batch_actions, ws, log_prob);
    CHECK((log_prob - b.batch_log_probs).cwiseAbs().maxCoeff() < 1e-12);
    std::size_t checked = 0;
    Eigen::Index source = 0;
    for (Eigen::Index j = t; j < m; ++j) {
        while (b.batch_observations.col(j) != b.observations.col(source)) ++source;
        REQUIRE(source < t);
        const double eps = b.batch_actions(0, j) - b.actions(0, source);
        CHECK(std::abs(eps) * b.state_gradient_norms(source) <= 0.05 * (1 + 1e-12));
        CHECK(b.batch_actions(0, j) >= env.action_bounds().low);  // ã inside the bounds
        CHECK(b.batch_actions(0, j) <= env.action_bounds().high);
        Eigen::MatrixXd next = b.next_observations.col(source) + eps * b.next_observation_gradients.col(source);
        const double v_next = core.critic().forward(core.critic_parameters(), next, ws)(0, 0);
        const double gamma = b.terminated[static_cast<std::size_t>(source)] ? 0.0 : 0.99;
        const double expected = b.advantages(source) + eps * b.reward_gradients(source) +
                                gamma * (v_next - b.next_values(source));
        CHECK(b.batch_advantages(j) == doctest::Approx(expected).epsilon(1e-12));
        CHECK(b.batch_returns(j) == doctest::Approx(expected + b.values(source)).epsilon(1e-12));
        ++checked;
    }
    CHECK(checked == static_cast<std::size_t>(m - t));
}

TEST_CASE("with lambda = 0 the corrected GAE and the one-step TD advantages coincide") {
    auto env_a = traad::test::make_target_speed_env();
    auto env_b = traad::test::make_target_speed_env();
    traad::OnPolicyCore a(env_a, settings(traad::SampleEnhancement::Advantage::CorrectedGae, 0.0), "test");
    traad::OnPolicyCore b(env_b, settings(traad::SampleEnhancement::Advantage::OneStepTd, 0.0), "test");
    traad::IterationStats sa, sb;
    a.collect(sa);
    b.collect(sb);
    REQUIRE(a.buffer().batch_advantages.size() == b.buffer().batch_advantages.size());
    CHECK((a.buffer().batch_advantages - b.buffer().batch_advantages).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("the first-order perturbed reward matches a real step with the perturbed action") {
    // r̃ = r + ε ∂r/∂a is what build_batch adds to the advantage; check it against the
    // environment stepped with a + ε from a copy of the same state (error O(ε²)).
    auto env = traad::test::make_target_speed_env();
    env.reset(4);
    for (int k = 0; k < 5; ++k) env.step(-1.0);
    for (const double eps : {0.1, 0.01}) {
        auto real = env;
        auto perturbed = env;
        const auto& r = real.step(-0.5);
        const double linear = r.reward + eps * r.d_reward_d_action;
        const double actual = perturbed.step(-0.5 + eps).reward;
        CHECK(std::abs(linear - actual) <= 10 * eps * eps * std::abs(r.d_reward_d_action) + 1e-12);
    }
}
