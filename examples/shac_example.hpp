#pragma once
// What examples/ring_shac.cpp and examples/figure_eight_shac.cpp share: the command line, the
// training loop (SHAC, SHAC without critic, or episode BPTT; the deterministic policy evaluated
// every K iterations on 2 selection episodes, seeds derive_seed(s + 2 000 000, k), the best kept),
// the curve CSV and the policy file, and the table on traad-evaluate's 10 held-out episodes
// (seeds derive_seed(10⁹, k)): IDM only, the untrained policy, the trained one and each
// --compare policy file: mean speed, speed spread, fuel per km, return, collisions.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <traad/env/episode_metrics.hpp>
#include <traad/env/random.hpp>
#include <traad/rl/episode_bptt.hpp>
#include <traad/rl/policy_controller.hpp>
#include <traad/rl/policy_file.hpp>
#include <traad/rl/shac.hpp>

namespace shac_example {

struct Options {
    std::size_t steps = 100'000;
    std::size_t envs = 8;
    std::size_t horizon = 32;
    std::size_t hidden = 64;
    double lr = 2e-3;
    double critic_lr = 2e-3;
    double explore = 0.0;
    double initial_action = 0.0;
    double gamma = 0.99;
    std::size_t eval_every = 20;
    std::uint64_t seed = 1;
    bool bptt = false;
    bool no_critic = false;
    bool study = false;
    bool smoke = false;
    std::vector<std::string> compare;
    std::string out = "out/shac";
};

[[noreturn]] inline void usage(const char* program) {
    std::fprintf(stderr,
                 "usage: %s [--steps N] [--envs B] [--horizon H] [--lr A] [--critic-lr C] [--explore S]\n"
                 "         [--initial-action U] [--gamma G] [--hidden W] [--eval-every K] [--seed s]\n"
                 "         [--bptt | --no-critic | --study] [--compare POLICY]... [--out DIR] [--smoke]\n",
                 program);
    std::exit(2);
}

/// The command line over the program's defaults `o`.
inline Options parse(int argc, char** argv, Options o, const char* program) {
    for (int i = 1; i < argc; ++i) {
        const std::string_view arg = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) usage(program);
            return argv[++i];
        };
        if (arg == "--steps") o.steps = std::stoul(value());
        else if (arg == "--envs") o.envs = std::stoul(value());
        else if (arg == "--horizon") o.horizon = std::stoul(value());
        else if (arg == "--hidden") o.hidden = std::stoul(value());
        else if (arg == "--lr") o.lr = std::stod(value());
        else if (arg == "--critic-lr") o.critic_lr = std::stod(value());
        else if (arg == "--explore") o.explore = std::stod(value());
        else if (arg == "--initial-action") o.initial_action = std::stod(value());
        else if (arg == "--gamma") o.gamma = std::stod(value());
        else if (arg == "--eval-every") o.eval_every = std::stoul(value());
        else if (arg == "--seed") o.seed = std::stoull(value());
        else if (arg == "--bptt") o.bptt = true;
        else if (arg == "--no-critic") o.no_critic = true;
        else if (arg == "--study") o.study = true;
        else if (arg == "--compare") o.compare.push_back(value());
        else if (arg == "--out") o.out = value();
        else if (arg == "--smoke") o.smoke = true;
        else usage(program);
    }
    if (o.eval_every == 0) usage(program);
    if (o.smoke) {  // episodes of 200 steps: windows of at most 50, 4 iterations
        o.horizon = std::min<std::size_t>(o.horizon, 50);
        o.steps = 2 * o.envs * (o.bptt ? 200 : o.horizon) * 2;
        o.eval_every = 2;
    }
    return o;
}


// The mean return of `policy` on `count` episodes from derive_seed(base, k).
template <class Env>
double selection_return(Env& env, const traad::SavedPolicy& policy, std::uint64_t base, std::size_t count) {
    traad::PolicyController controller{policy};
    double sum = 0.0;
    for (std::size_t k = 0; k < count; ++k)
        sum += traad::run_episode(env, traad::EnvRandom::derive_seed(base, k), controller).episode_return;
    return sum / static_cast<double>(count);
}

struct Row {
    std::string name;
    double mean_speed = 0.0, speed_std = 0.0, fuel = 0.0, episode_return = 0.0;
    std::size_t collisions = 0;
};

template <class Env, class Controller>
Row evaluate(const std::string& name, Env& env, Controller&& controller, std::size_t episodes) {
    Row r{name};
    for (std::size_t k = 0; k < episodes; ++k) {
        const traad::EpisodeMetrics m =
            traad::run_episode(env, traad::EnvRandom::derive_seed(1'000'000'000, k), controller);
        const auto n = static_cast<double>(episodes);
        r.mean_speed += m.mean_speed / n;
        r.speed_std += m.speed_std / n;
        r.fuel += m.gallons_per_km / n;
        r.episode_return += m.episode_return / n;
        r.collisions += m.collision ? 1 : 0;
    }
    return r;
}

template <class Learner, class MakeEnv>
int train(const Options& o, Learner& learner, const std::string& stem, const MakeEnv& make_env) {
    auto selection_env = make_env(o.smoke, false);
    const traad::SavedPolicy untrained = learner.policy();
    traad::SavedPolicy best = untrained;
    double best_return = -std::numeric_limits<double>::infinity();
    const std::size_t selection_episodes = o.smoke ? 1 : 2;
    std::ofstream csv(o.out + "/" + stem + ".curve.csv");
    csv.precision(10);
    csv << "iteration,env_steps,seconds,mean_return,selection_return,gradient_norm,critic_loss\n";
    const auto start = std::chrono::steady_clock::now();
    while (learner.env_steps() < o.steps) {
        const traad::ShacIterationStats st = learner.iterate();
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        double selection = std::nan("");
        if (st.iteration % o.eval_every == 0 || learner.env_steps() >= o.steps) {
            selection = selection_return(selection_env, learner.policy(), o.seed + 2'000'000, selection_episodes);
            if (selection > best_return) {
                best_return = selection;
                best = learner.policy();
            }
            std::printf("iteration %5zu  steps %8zu  %6.1f s  selection return %8.2f  |grad| %.3g  critic loss %.3g\n",
                        st.iteration, st.env_steps, seconds, selection, st.gradient_norm, st.critic_loss);
        }
        csv << st.iteration << ',' << st.env_steps << ',' << seconds << ',' << st.mean_return << ',' << selection << ','
            << st.gradient_norm << ',' << st.critic_loss << '\n';
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    traad::save_policy(std::filesystem::path(o.out) / (stem + ".policy.txt"), best);
    std::printf("trained %zu environment steps in %.1f s; best selection return %.2f; wrote %s/%s.policy.txt\n",
                learner.env_steps(), seconds, best_return, o.out.c_str(), stem.c_str());

    const std::size_t episodes = o.smoke ? 1 : 10;
    auto env = make_env(o.smoke, false);
    auto baseline = make_env(o.smoke, true);
    std::vector<Row> rows;
    rows.push_back(evaluate("IDM only", baseline, [](const traad::StepResult&) { return 0.0; }, episodes));
    rows.push_back(evaluate("untrained", env, traad::PolicyController{untrained}, episodes));
    rows.push_back(evaluate("trained " + stem, env, traad::PolicyController{best}, episodes));
    for (const std::string& path : o.compare)
        rows.push_back(evaluate(std::filesystem::path(path).filename().string(), env,
                                traad::PolicyController{traad::load_policy(path)}, episodes));
    std::printf("\nheld-out episodes: %zu (seeds derive_seed(1e9, k), traad-evaluate's)\n", episodes);
    std::printf("%-28s %10s %10s %9s %12s %9s %9s %10s\n", "controller", "speed m/s", "spread", "spread -", "fuel gal/km",
                "fuel -", "return", "collisions");
    for (const Row& r : rows)
        std::printf("%-28s %10.3f %10.3f %8.1f%% %12.5f %8.1f%% %9.1f %10zu\n", r.name.c_str(), r.mean_speed, r.speed_std,
                    100.0 * (1.0 - r.speed_std / rows[0].speed_std), r.fuel, 100.0 * (1.0 - r.fuel / rows[0].fuel),
                    r.episode_return, r.collisions);
    return 0;
}


/// Trains the learner the options ask for on `make_env(smoke, idm_only)`'s environment; the
/// files are named <name>_shac, <name>_truncated_bptt (--no-critic) or <name>_bptt_episode (--bptt).
template <class MakeEnv>
int run(const Options& o, const MakeEnv& make_env, const std::string& name) {
    using Env = decltype(make_env(false, false));
    std::filesystem::create_directories(o.out);
    const Env prototype = make_env(o.smoke, false);
    if (o.bptt) {
        traad::EpisodeBpttSettings s;
        s.environments = o.envs;
        s.gamma = o.gamma;
        s.actor_hidden = {o.hidden, o.hidden};
        s.learning_rate = o.lr;
        s.exploration_std = o.explore;
        s.initial_action = o.initial_action;
        s.seed = o.seed;
        traad::EpisodeBptt<Env> learner(prototype, s);
        return train(o, learner, name + "_bptt_episode", make_env);
    }
    traad::ShacSettings s;
    s.environments = o.envs;
    s.horizon = o.horizon;
    s.gamma = o.gamma;
    s.actor_hidden = {o.hidden, o.hidden};
    s.critic_hidden = {o.hidden, o.hidden};
    s.actor_learning_rate = o.lr;
    s.critic_learning_rate = o.critic_lr;
    s.exploration_std = o.explore;
    s.initial_action = o.initial_action;
    s.critic = !o.no_critic;
    s.seed = o.seed;
    traad::Shac<Env> learner(prototype, s);
    return train(o, learner, name + (o.no_critic ? "_truncated_bptt" : "_shac"), make_env);
}

}  // namespace shac_example
