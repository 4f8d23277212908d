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
// DIR/shac_horizon_study.csv. `--smoke` trains a few iterations on short episodes. The command
// line, the loop and the table are examples/shac_example.hpp's.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/random.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/rl/deterministic_policy.hpp>
#include <traad/rl/shac.hpp>

#include "shac_example.hpp"

namespace {

using Env = traad::RingEnv<traad::DesiredVelocity>;
using shac_example::Options;

Env make_env(bool smoke, bool idm_only) {
    traad::RingScenario sc;
    sc.env.gating = {true, idm_only ? std::numeric_limits<double>::infinity() : 0.0};
    if (smoke) {
        sc.env.warmup_steps = 100;
        sc.env.horizon = 200;
    }
    return Env{sc, traad::DesiredVelocity::ring_equilibrium()};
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
    Env env = make_env(o.smoke, false);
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
    Options defaults;
    defaults.steps = 240'000;  // a tenth of the committed PPO policy's 2.4 M
    defaults.horizon = 500;    // the paper's 32 collapses on the ring (docs/shac.md)
    defaults.lr = 1e-3;
    defaults.initial_action = 0.2;  // as ring_bptt: at a = 0 the warm-up's standing vehicle has no gradient
    defaults.gamma = 0.999;         // FLOW's ring
    defaults.eval_every = 5;
    const Options o = shac_example::parse(argc, argv, defaults, "ring_shac");
    if (o.study) {
        std::filesystem::create_directories(o.out);
        return study(o);
    }
    return shac_example::run(o, make_env, "ring");
}
