// Short-horizon actor-critic (SHAC, rl/shac.hpp) on FLOW's ring: the controlled vehicle's
// acceleration learned from the simulator's exact gradient over windows of h steps, bootstrapped
// by a critic, on B environments; or, with --bptt, BPTT over whole episodes (rl/episode_bptt.hpp).
//
// Environment: the ring of the committed PPO policy (examples/policies/ring_ppo): RingEnv with
// FLOW's desired_velocity at each ring's equilibrium speed, the gate at 0, 21 noisy IDM humans +
// 1 controlled vehicle, 750 warm-up steps, 3000 steps per episode.
//
//   ring_shac [--steps N] [--envs B] [--horizon H] [--lr A] [--critic-lr C] [--explore S]
//             [--initial-action U] [--gamma G] [--hidden W] [--eval-every K] [--seed s]
//             [--bptt | --no-critic | --study] [--compare POLICY]... [--out DIR] [--smoke]
//
// Defaults: N = 240 000, B = 8, H = 500, A = 10⁻³, C = 2·10⁻³, S = 0, U = 0.2 m/s², G = 0.999,
// W = 64 (two tanh layers, actor and critic), K = 5, s = 1; the rest SHAC's (rl/shac.hpp).
// Trains until N environment steps, evaluating the deterministic policy every
// K iterations on 2 selection episodes (seeds derive_seed(s + 2 000 000, k), apart from training
// and evaluation) and keeping the best; writes DIR/ring_shac.curve.csv (iteration, environment
// steps, wall seconds, training episode return, selection return, gradient norm, critic loss)
// and DIR/ring_shac.policy.txt (the best policy; traad-evaluate reads it:
//     traad-evaluate --env ring --gate 0 --policy DIR/ring_shac.policy.txt).
// Then prints a table on traad-evaluate's 10 held-out episodes (seeds derive_seed(10⁹, k)):
// IDM only, the untrained policy, the trained one and each --compare policy file (e.g.
// examples/policies/ring_ppo.policy.txt): mean speed, speed spread, fuel per km, the return of
// the desired-velocity reward and collisions. With --bptt the files are ring_bptt_episode.*;
// --no-critic is SHAC without the critic (truncated BPTT over the windows), ring_truncated_bptt.*.
// --study trains nothing: at the untrained actor, on 8 episodes (seeds derive_seed(s + 3 000 000,
// k)), it compares the gradient of the whole episode's return, g = ∂(Σ_{k<3000} γ^k r_k)/∂θ, with
// what windows of h steps see without a critic, g_h = Σ_windows ∂(Σ_{k<h} γ^k r_{w+k})/∂θ (the
// direction truncated BPTT and SHAC's reward part follow), for h = 32, 100, 500, 1000: the
// cosine of each episode's g_h with its g, the cosine of the episode means, and ‖g_h‖; into
// DIR/shac_horizon_study.csv. `--smoke` trains a few iterations on short episodes.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/episode_metrics.hpp>
#include <traad/env/random.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/rl/episode_bptt.hpp>
#include <traad/rl/policy_controller.hpp>
#include <traad/rl/policy_file.hpp>
#include <traad/rl/shac.hpp>

namespace {

using Env = traad::RingEnv<traad::DesiredVelocity>;

struct Options {
    std::size_t steps = 240'000;  // a tenth of the committed PPO policy's 2.4 M
    std::size_t envs = 8;
    std::size_t horizon = 500;    // the paper's 32 collapses on the ring (docs/shac.md)
    std::size_t hidden = 64;
    double lr = 1e-3;
    double critic_lr = 2e-3;
    double explore = 0.0;
    double initial_action = 0.2;  // as ring_bptt: at a = 0 the warm-up's standing vehicle has no gradient
    double gamma = 0.999;         // FLOW's ring
    std::size_t eval_every = 5;
    std::uint64_t seed = 1;
    bool bptt = false;
    bool no_critic = false;
    bool study = false;
    bool smoke = false;
    std::vector<std::string> compare;
    std::string out = "out/shac";
};

[[noreturn]] void usage() {
    std::fprintf(stderr,
                 "usage: ring_shac [--steps N] [--envs B] [--horizon H] [--lr A] [--critic-lr C] [--explore S]\n"
                 "                 [--initial-action U] [--gamma G] [--hidden W] [--eval-every K] [--seed s]\n"
                 "                 [--bptt | --no-critic | --study] [--compare POLICY]... [--out DIR] [--smoke]\n");
    std::exit(2);
}

Options parse(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string_view arg = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) usage();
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
        else usage();
    }
    if (o.eval_every == 0) usage();
    if (o.smoke) {  // episodes of 200 steps: windows of at most 50, 4 iterations
        o.horizon = std::min<std::size_t>(o.horizon, 50);
        o.steps = 2 * o.envs * (o.bptt ? 200 : o.horizon) * 2;
        o.eval_every = 2;
    }
    return o;
}

traad::RingScenario scenario(bool smoke, bool idm_only) {
    traad::RingScenario sc;
    sc.env.gating = {true, idm_only ? std::numeric_limits<double>::infinity() : 0.0};
    if (smoke) {
        sc.env.warmup_steps = 100;
        sc.env.horizon = 200;
    }
    return sc;
}

Env make_env(bool smoke, bool idm_only = false) {
    return Env{scenario(smoke, idm_only), traad::DesiredVelocity::ring_equilibrium()};
}

// The mean return of `policy` on `count` episodes from derive_seed(base, k).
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

template <class Controller>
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

template <class Learner>
int train(const Options& o, Learner& learner, const std::string& stem) {
    Env selection_env = make_env(o.smoke);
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
    Env env = make_env(o.smoke);
    Env baseline = make_env(o.smoke, true);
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

// The gradient of Σ_windows of `window` steps (window >= the horizon: the whole episode) of
// `actor` from the start of episode `seed`, into g.
void window_gradient(Env& env, const traad::DeterministicPolicy& actor, std::uint64_t seed, std::size_t window,
                     double gamma, Eigen::VectorXd& g) {
    traad::ClosedLoop<Env> loop{env};
    env.reset(seed);
    g.setZero();
    while (env.running()) {
        loop.run(actor, window, gamma);
        loop.gradient(actor, g);
    }
}

int study(const Options& o) {
    Env env = make_env(o.smoke);
    traad::ShacSettings s;
    s.actor_hidden = {o.hidden, o.hidden};
    s.initial_action = o.initial_action;
    s.seed = o.seed;
    const traad::Shac<Env> learner(env, s);  // only its untrained actor is used
    const traad::DeterministicPolicy& actor = learner.actor();
    const std::vector<std::size_t> windows = o.smoke ? std::vector<std::size_t>{32} : std::vector<std::size_t>{32, 100, 500, 1000};
    const std::size_t episodes = o.smoke ? 2 : 8;
    const auto P = static_cast<Eigen::Index>(actor.parameter_count());
    Eigen::VectorXd full(P), part(P), mean_full = Eigen::VectorXd::Zero(P);
    std::vector<Eigen::VectorXd> mean_part(windows.size(), Eigen::VectorXd::Zero(P));
    std::vector<double> mean_cosine(windows.size(), 0.0), mean_norm(windows.size(), 0.0);
    double mean_full_norm = 0.0;
    std::ofstream csv(o.out + "/shac_horizon_study.csv");
    csv << "episode,window,gradient_norm,cosine_with_episode_gradient\n";
    for (std::size_t e = 0; e < episodes; ++e) {
        const std::uint64_t seed = traad::EnvRandom::derive_seed(o.seed + 3'000'000, e);
        window_gradient(env, actor, seed, std::numeric_limits<std::size_t>::max() / 2, o.gamma, full);
        mean_full += full / static_cast<double>(episodes);
        mean_full_norm += full.norm() / static_cast<double>(episodes);
        csv << e << ",episode," << full.norm() << ",1\n";
        for (std::size_t w = 0; w < windows.size(); ++w) {
            window_gradient(env, actor, seed, windows[w], o.gamma, part);
            const double cosine = part.dot(full) / (part.norm() * full.norm());
            mean_part[w] += part / static_cast<double>(episodes);
            mean_cosine[w] += cosine / static_cast<double>(episodes);
            mean_norm[w] += part.norm() / static_cast<double>(episodes);
            csv << e << ',' << windows[w] << ',' << part.norm() << ',' << cosine << '\n';
        }
    }
    std::printf("untrained actor, %zu episodes, gamma %.3f: whole-episode mean |g| = %.4g\n", episodes, o.gamma, mean_full_norm);
    std::printf("%8s %12s %22s %26s\n", "window", "mean |g_h|", "mean cos(g_h, g)", "cos(mean g_h, mean g)");
    for (std::size_t w = 0; w < windows.size(); ++w)
        std::printf("%8zu %12.4g %22.3f %26.3f\n", windows[w], mean_norm[w], mean_cosine[w],
                    mean_part[w].dot(mean_full) / (mean_part[w].norm() * mean_full.norm()));
    std::printf("wrote %s/shac_horizon_study.csv\n", o.out.c_str());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    const Options o = parse(argc, argv);
    std::filesystem::create_directories(o.out);
    if (o.study) return study(o);
    const Env prototype = make_env(o.smoke);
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
        return train(o, learner, "ring_bptt_episode");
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
    return train(o, learner, o.no_critic ? "ring_truncated_bptt" : "ring_shac");
}
