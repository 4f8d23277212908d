// Checkpoints (rl/checkpoint.hpp, Ppo/Trpo::save_checkpoint, load_checkpoint): a run stopped
// after k iterations and resumed from its checkpoint in a new learner ends bit-identical to the
// run that did not stop, for DiffPPO and DiffTRPO with normalisation and reward scaling on;
// checkpoints need whole-episode rollouts; bad files are rejected before the learner changes;
// a callback returning false stops training early.
#include <doctest/doctest.h>

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "support/rl_tasks.hpp"
#include "traad/rl/ppo.hpp"
#include "traad/rl/trpo.hpp"

namespace {

// Rollouts of whole episodes: T = the target-speed task's horizon (100 steps), 3 environments.
traad::OnPolicySettings whole_episodes() {
    traad::OnPolicySettings s;
    s.total_steps = 1800;  // 6 iterations of 3 x 100
    s.steps_per_update = 100;
    s.environments = 3;
    s.threads = 2;
    s.hidden = {16, 16};
    s.seed = 9;
    s.normalize_observations = true;
    s.scale_rewards = true;
    s.enhancement.enabled = true;
    s.enhancement.delta = 0.1;
    return s;
}

std::filesystem::path temp_file(const std::string& name) {
    return std::filesystem::temp_directory_path() / ("traad_checkpoint_" + name);
}

template <class Learner, class Settings>
void check_resume_is_exact(const Settings& settings, const std::string& name) {
    const auto env = traad::test::make_target_speed_env();
    Learner straight(env, settings);
    traad::train(straight);
    REQUIRE(straight.core().env_steps() == 1800);

    const auto path = temp_file(name);
    {
        Learner first(env, settings);
        for (int k = 0; k < 3; ++k) first.iterate();
        first.save_checkpoint(path);
    }
    Learner resumed(env, settings);
    resumed.load_checkpoint(path);
    CHECK(resumed.core().env_steps() == 900);
    const auto rest = traad::train(resumed);
    CHECK(rest.size() == 3);
    CHECK(rest.front().iteration == 4);
    CHECK(resumed.policy_parameters() == straight.policy_parameters());  // bit for bit
    CHECK(resumed.critic_parameters() == straight.critic_parameters());
    CHECK(resumed.normalizer().statistics().mean() == straight.normalizer().statistics().mean());
    std::filesystem::remove(path);
}

}  // namespace

TEST_CASE("a run resumed from its checkpoint continues exactly (DiffPPO, DiffTRPO)") {
    traad::PpoSettings p;
    p.common = whole_episodes();
    p.minibatch_size = 100;
    p.gradient_chunk = 40;
    check_resume_is_exact<traad::Ppo<traad::test::TargetSpeedEnv>>(p, "ppo.txt");
    traad::TrpoSettings t;
    t.common = whole_episodes();
    check_resume_is_exact<traad::Trpo<traad::test::TargetSpeedEnv>>(t, "trpo.txt");
}

TEST_CASE("checkpoints need whole-episode rollouts; bad files leave the learner unchanged") {
    const auto env = traad::test::make_target_speed_env();
    traad::PpoSettings p;
    p.common = whole_episodes();
    p.common.steps_per_update = 150;  // episodes of 100 steps end inside the rollouts
    p.common.total_steps = 4500;
    traad::Ppo partial(env, p);
    partial.iterate();
    CHECK_THROWS_WITH_AS(partial.save_checkpoint(temp_file("partial.txt")), doctest::Contains("horizon"), std::logic_error);

    p.common = whole_episodes();
    traad::Ppo learner(env, p);
    learner.iterate();
    const auto path = temp_file("good.txt");
    learner.save_checkpoint(path);
    const auto before = learner.policy_parameters();

    traad::PpoSettings other = p;
    other.common.environments = 2;
    other.common.total_steps = 1200;
    traad::Ppo two(env, other);
    const auto two_before = two.policy_parameters();
    CHECK_THROWS_WITH_AS(two.load_checkpoint(path), doctest::Contains("environments"), traad::CheckpointError);
    CHECK(two.policy_parameters() == two_before);

    std::string text;
    {
        std::ifstream in(path);
        text.assign(std::istreambuf_iterator<char>(in), {});
    }
    const auto truncated = temp_file("truncated.txt");
    std::ofstream(truncated) << text.substr(0, text.size() / 2);
    CHECK_THROWS_WITH_AS(learner.load_checkpoint(truncated), doctest::Contains("end"), traad::CheckpointError);
    const auto bad_magic = temp_file("magic.txt");
    std::ofstream(bad_magic) << "traad-policy 1\n" << text;
    CHECK_THROWS_WITH_AS(learner.load_checkpoint(bad_magic), doctest::Contains("traad-checkpoint 1"), traad::CheckpointError);
    CHECK(learner.policy_parameters() == before);
    for (const auto& f : {path, truncated, bad_magic}) std::filesystem::remove(f);
}

TEST_CASE("a callback that returns false stops training early") {
    const auto env = traad::test::make_target_speed_env();
    traad::PpoSettings p;
    p.common = whole_episodes();
    traad::Ppo learner(env, p);
    const auto curve = traad::train(learner, [](const traad::IterationStats& s) { return s.iteration < 2; });
    CHECK(curve.size() == 2);
    CHECK(learner.core().env_steps() == 600);
}
