// PPO, TRPO, DiffPPO and DiffTRPO (rl/ppo.hpp, rl/trpo.hpp) each learn the target-speed task
// of support/rl_tasks.hpp within a bounded number of steps; runs are reproducible per seed.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "support/rl_tasks.hpp"
#include "traad/rl/ppo.hpp"
#include "traad/rl/trpo.hpp"

namespace {

// Mean of the last `k` finite returns of the curve.
double final_return(const std::vector<traad::IterationStats>& curve, std::size_t k) {
    double sum = 0.0;
    std::size_t n = 0;
    for (auto it = curve.rbegin(); it != curve.rend() && n < k; ++it)
        if (std::isfinite(it->mean_return)) {
            sum += it->mean_return;
            ++n;
        }
    return n > 0 ? sum / static_cast<double>(n) : std::nan("");
}

traad::OnPolicySettings common(bool diff, double delta) {
    traad::OnPolicySettings s;
    s.total_steps = 30'000;
    s.steps_per_update = 1000;
    s.hidden = {32, 32};
    s.seed = 3;
    s.enhancement.enabled = diff;
    s.enhancement.delta = delta;
    return s;
}

}  // namespace

TEST_CASE("PPO and DiffPPO learn to hold a target speed") {
    for (const bool diff : {false, true}) {
        CAPTURE(diff);
        auto env = traad::test::make_target_speed_env();
        traad::PpoSettings s;
        s.common = common(diff, 0.1);
        traad::Ppo ppo(env, s);
        const auto curve = traad::train(ppo);
        REQUIRE(curve.size() == 30);
        const double first = curve.front().mean_return;
        const double last = final_return(curve, 3);
        MESSAGE("PPO diff=" << diff << ": return " << first << " -> " << last);
        CHECK(first < 50.0);
        CHECK(last > 65.0);  // the do-nothing policy earns about 33, the best about 88
        if (diff) CHECK(curve.back().perturbed_samples > 0);
        else CHECK(curve.back().perturbed_samples == 0);
    }
}

TEST_CASE("TRPO and DiffTRPO learn to hold a target speed") {
    for (const bool diff : {false, true}) {
        CAPTURE(diff);
        auto env = traad::test::make_target_speed_env();
        traad::TrpoSettings s;
        s.common = common(diff, 0.2);
        traad::Trpo trpo(env, s);
        const auto curve = traad::train(trpo);
        const double first = curve.front().mean_return;
        const double last = final_return(curve, 3);
        MESSAGE("TRPO diff=" << diff << ": return " << first << " -> " << last);
        CHECK(first < 50.0);
        CHECK(last > 65.0);  // the do-nothing policy earns about 33, the best about 88
        for (const auto& it : curve) CHECK(it.approx_kl <= s.max_kl);
    }
}

TEST_CASE("a run is a function of its seed") {
    const auto run = [](std::uint64_t seed) {
        auto env = traad::test::make_target_speed_env();
        traad::PpoSettings s;
        s.common = common(true, 0.1);
        s.common.total_steps = 3000;
        s.common.seed = seed;
        s.common.normalize_observations = true;
        s.common.scale_rewards = true;
        traad::Ppo ppo(env, s);
        traad::train(ppo);
        return ppo.policy_parameters();
    };
    const auto a = run(5);
    CHECK(run(5) == a);  // bit for bit
    CHECK(run(6) != a);
}

TEST_CASE("a batched run is the same for any number of threads") {
    // Four environments split over the threads for the rollouts; minibatches of 250 samples cut
    // into gradient pieces of 64 (four, the last of 58) shared among the threads for the update.
    const auto run = [](std::size_t threads) {
        auto env = traad::test::make_target_speed_env();
        traad::PpoSettings s;
        s.common = common(true, 0.1);
        s.common.steps_per_update = 250;
        s.common.environments = 4;
        s.common.threads = threads;
        s.common.total_steps = 3000;
        s.common.normalize_observations = true;
        s.common.scale_rewards = true;
        s.minibatch_size = 250;
        s.gradient_chunk = 64;
        traad::Ppo ppo(env, s);
        const auto curve = traad::train(ppo);
        CHECK(curve.size() == 3);
        CHECK(curve.back().env_steps == 3000);
        return ppo.policy_parameters();
    };
    const auto one = run(1);
    CHECK(run(2) == one);  // bit for bit
    CHECK(run(3) == one);
}

TEST_CASE("a minibatch's gradient in pieces equals the gradient in one pass to rounding") {
    const auto run = [](std::size_t chunk) {
        auto env = traad::test::make_target_speed_env();
        traad::PpoSettings s;
        s.common = common(false, 0.1);
        s.common.total_steps = 1000;
        s.epochs = 1;
        s.minibatch_size = 500;
        s.gradient_chunk = chunk;
        traad::Ppo ppo(env, s);
        traad::train(ppo);
        return std::pair{ppo.policy_parameters(), ppo.critic_parameters()};
    };
    const auto whole = run(500);
    for (std::size_t chunk : {1u, 64u, 333u}) {
        CAPTURE(chunk);
        const auto pieces = run(chunk);
        CHECK((pieces.first - whole.first).cwiseAbs().maxCoeff() < 1e-12);  // two Adam steps from the same start
        CHECK((pieces.second - whole.second).cwiseAbs().maxCoeff() < 1e-12);
    }
}

TEST_CASE("learners reject bad settings before touching the environment") {
    auto env = traad::test::make_target_speed_env();
    traad::PpoSettings p;
    p.common.steps_per_update = 0;
    CHECK_THROWS_WITH_AS(traad::Ppo(env, p), doctest::Contains("steps_per_update"), traad::InvalidArgument);
    p = {};
    p.clip = -0.1;
    CHECK_THROWS_WITH_AS(traad::Ppo(env, p), doctest::Contains("clip"), traad::InvalidArgument);
    p = {};
    p.common.enhancement.enabled = true;
    p.common.enhancement.delta = 0.0;
    CHECK_THROWS_WITH_AS(traad::Ppo(env, p), doctest::Contains("enhancement.delta"), traad::InvalidArgument);
    traad::TrpoSettings t;
    t.backtrack = 1.0;
    CHECK_THROWS_WITH_AS(traad::Trpo(env, t), doctest::Contains("backtrack"), traad::InvalidArgument);
    t = {};
    t.common.total_steps = 10;
    CHECK_THROWS_WITH_AS(traad::Trpo(env, t), doctest::Contains("total_steps"), traad::InvalidArgument);
    t = {};
    t.common.environments = 4;
    t.common.total_steps = 3 * 2048 * 4 + 100;  // not whole iterations: said, not rounded
    CHECK_THROWS_WITH_AS(traad::Trpo(env, t), doctest::Contains("multiple of steps_per_update x environments = 8192"),
                         traad::InvalidArgument);
    t = {};
    t.common.environments = 0;
    CHECK_THROWS_WITH_AS(traad::Trpo(env, t), doctest::Contains("environments"), traad::InvalidArgument);
    CHECK_FALSE(env.running());
}
