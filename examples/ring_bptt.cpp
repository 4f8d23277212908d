// Backpropagation through time on FLOW's ring with the simulator's own gradient
// (traad/env/closed_loop.hpp): a linear state feedback a = wᵀo + b trained by gradient ascent on
// the return itself, ∂J/∂θ computed exactly through the closed loop (the humans' IDM, the noise as
// an input, the paper's gate, the ring's seam, the reward and the observation).
//
// Environment: the ring of the committed PPO policy (examples/policies/ring_ppo):
// RingEnv<DesiredVelocity> with the target at each ring's equilibrium speed, the gate at 0,
// 21 noisy IDM humans + 1 controlled vehicle, 750 warm-up steps, 3000 steps per episode.
//
//   ring_bptt --study [--out DIR]
//       The gradient of J = Σ_{k<T} r_k with respect to θ at θ₀ = (0, 0, 0, 0.2) (a = 0.2 m/s²:
//       the controlled vehicle creeps up to its leader; the gate brakes for it; at θ = 0 a vehicle
//       the warm-up left standing stays at the speed clip, where every derivative is 0) from the
//       start of episodes seeded 1 … 10, for horizons
//       T = 10 … 3000: ‖∂J/∂θ‖ per seed, and over the seeds its mean, standard deviation and
//       their ratio (how much one episode's gradient says about another's), into
//       DIR/bptt_horizon.csv (examples/plot_ring_bptt.py draws docs/img/ring_bptt_horizon.png).
//
//   ring_bptt [--episodes E] [--window T] [--lr A] [--clip C] [--hidden W] [--spread-weight K]
//             [--target-fraction F] [--out DIR]
//       Truncated BPTT from θ₀: episodes seeded 1, 2, …, E; each is cut into windows of T steps; after
//       each window θ takes one Adam step along ∂J_window/∂θ (its norm clipped at C) and the
//       episode goes on from where it stands. Writes DIR/ring_bptt.curve.csv (episode, return)
//       and DIR/ring_bptt.policy.txt, a policy file (a network without hidden layers, no
//       normalisation; with --hidden W, a tanh network 3 -> W -> W -> 1 trained the same way,
//       its first layers initialised small so it starts near θ₀) that traad-evaluate reads:
//           traad-evaluate --env ring --gate 0 --policy DIR/ring_bptt.policy.txt
//       --spread-weight κ > 0 trains on desired_velocity + κ R_spread instead (minus the speed
//       spread of the ring at each step, objectives/rewards.hpp), the quantity the evaluation's
//       spread pools over the episode. --target-fraction f sets desired_velocity's target to
//       f × the ring's equilibrium speed (1 by default).
//
// `--smoke` runs a few short episodes and horizons.

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include <traad/env/closed_loop.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/objectives/weighted_sum.hpp>
#include <traad/core/random.hpp>
#include <traad/rl/adam.hpp>
#include <traad/rl/deterministic_policy.hpp>
#include <traad/rl/policy_file.hpp>

namespace {

using Env = traad::RingEnv<traad::DesiredVelocity>;
// --spread-weight κ > 0: desired_velocity + κ R_spread (objectives/weighted_sum.hpp).
using SpreadEnv = traad::RingEnv<traad::WeightedSum<traad::DesiredVelocity, traad::SpeedSpread>>;

traad::RingScenario make_scenario(bool smoke) {
    traad::RingScenario sc;
    sc.env.gating = {true, 0.0};
    if (smoke) {
        sc.env.warmup_steps = 100;
        sc.env.horizon = 300;
    }
    return sc;
}

// θ₀ = (0, 0, 0, 0.2): a = 0.2 m/s² whatever the observation (file comment).
Eigen::VectorXd initial_theta() { return (Eigen::VectorXd(4) << 0.0, 0.0, 0.0, 0.2).finished(); }

struct Options {
    bool study = false;
    bool smoke = false;
    std::size_t episodes = 60;
    std::size_t window = 500;
    std::size_t hidden = 0;  // 0: the linear policy
    double lr = 0.01;
    double clip = 1.0;
    double spread_weight = 0.0;  // κ of desired_velocity + κ R_spread; 0: desired_velocity alone
    double target_fraction = 1.0;  // desired_velocity's target: this fraction of the ring's equilibrium speed
    std::string out = "out/bptt";
};

Options parse(int argc, char** argv) {
    Options o;
    for (int i = 1; i < argc; ++i) {
        const std::string_view arg = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "ring_bptt: %s needs a value\n", argv[i]);
                std::exit(2);
            }
            return argv[++i];
        };
        if (arg == "--study") o.study = true;
        else if (arg == "--smoke") o.smoke = true;
        else if (arg == "--episodes") o.episodes = std::stoul(value());
        else if (arg == "--window") o.window = std::stoul(value());
        else if (arg == "--lr") o.lr = std::stod(value());
        else if (arg == "--clip") o.clip = std::stod(value());
        else if (arg == "--hidden") o.hidden = std::stoul(value());
        else if (arg == "--spread-weight") o.spread_weight = std::stod(value());
        else if (arg == "--target-fraction") o.target_fraction = std::stod(value());
        else if (arg == "--out") o.out = value();
        else {
            std::fprintf(stderr, "usage: ring_bptt [--study] [--episodes E] [--window T] [--lr A] [--clip C] [--hidden W] [--spread-weight K]\n"
                         "                 [--target-fraction F] [--out DIR] [--smoke]\n");
            std::exit(2);
        }
    }
    if (o.window == 0 || o.episodes == 0 || !(o.lr > 0) || !(o.clip > 0) || !(o.spread_weight >= 0) ||
        !std::isfinite(o.spread_weight) || !(o.target_fraction > 0) || !std::isfinite(o.target_fraction)) {
        std::fprintf(stderr, "ring_bptt: --window and --episodes must be >= 1, --lr and --clip > 0, --spread-weight finite and >= 0, --target-fraction finite and > 0\n");
        std::exit(2);
    }
    return o;
}

template <class Env>
void study(const Options& o, Env env) {
    traad::ClosedLoop<Env> loop{env};
    const traad::LinearPolicy policy{initial_theta()};
    const std::vector<std::size_t> horizons =
        o.smoke ? std::vector<std::size_t>{10, 100} : std::vector<std::size_t>{10, 30, 100, 300, 1000, 3000};
    const std::size_t seeds = o.smoke ? 2 : 10;
    std::ofstream csv(o.out + "/bptt_horizon.csv");
    csv << "horizon,seed,return,gradient_norm\n";
    std::printf("%8s %14s %14s %10s\n", "T", "mean |dJ/dθ|", "std over seeds", "std/mean");
    for (std::size_t T : horizons) {
        std::vector<double> norms;
        for (std::size_t seed = 1; seed <= seeds; ++seed) {
            env.reset(seed);
            const double J = loop.run(policy, T, 1.0);
            Eigen::VectorXd g = Eigen::VectorXd::Zero(4);
            loop.gradient(policy, g);
            norms.push_back(g.norm());
            csv << T << ',' << seed << ',' << J << ',' << g.norm() << '\n';
        }
        double mean = 0.0, var = 0.0;
        for (double x : norms) mean += x / static_cast<double>(norms.size());
        for (double x : norms) var += (x - mean) * (x - mean) / static_cast<double>(norms.size() - 1);
        std::printf("%8zu %14.4g %14.4g %10.3f\n", T, mean, std::sqrt(var), std::sqrt(var) / mean);
    }
    std::printf("wrote %s/bptt_horizon.csv\n", o.out.c_str());
}

// The policy to train: a = wᵀo + b as a network without hidden layers (θ₀), or 3 -> W -> W -> 1
// with small random weights and the output bias at θ₀'s 0.2 m/s²; log σ = −1, no normalisation.
traad::DeterministicPolicy initial_policy(std::size_t hidden) {
    std::vector<std::size_t> sizes{3, 1};
    if (hidden > 0) sizes = {3, hidden, hidden, 1};
    traad::SavedPolicy saved{traad::GaussianPolicy{traad::Mlp{sizes}}, {}, false, traad::ObservationNormaliser{3}};
    if (hidden == 0) {
        saved.parameters = Eigen::VectorXd(5);
        saved.parameters << initial_theta(), -1.0;
    } else {
        traad::EnvRandom rng{1};
        saved.parameters = saved.policy.initial_parameters(rng, 0.01, -1.0);
        saved.parameters[static_cast<Eigen::Index>(saved.policy.mean_network().parameter_count()) - 1] = 0.2;
    }
    return traad::DeterministicPolicy{std::move(saved)};
}

template <class Env>
void train(const Options& o, Env env) {
    traad::ClosedLoop<Env> loop{env};
    traad::DeterministicPolicy policy = initial_policy(o.hidden);
    const auto P = static_cast<Eigen::Index>(policy.parameter_count());
    traad::Adam adam{policy.parameter_count(), traad::AdamSettings{o.lr}};
    const std::size_t episodes = o.smoke ? 2 : o.episodes;
    std::ofstream csv(o.out + "/ring_bptt.curve.csv");
    csv << "episode,return,gradient_steps\n";
    for (std::size_t e = 1; e <= episodes; ++e) {
        env.reset(e);
        double episode_return = 0.0;
        std::size_t updates = 0;
        Eigen::VectorXd g(P);
        while (env.running()) {
            episode_return += loop.run(policy, o.window, 1.0);
            g.setZero();
            loop.gradient(policy, g);
            if (const double norm = g.norm(); norm > o.clip) g *= o.clip / norm;
            adam.step(policy.parameters(), -g);  // ascent on J (log σ's gradient is 0: it stays)
            ++updates;
        }
        csv << e << ',' << episode_return << ',' << updates << '\n';
        std::printf("episode %3zu  return %9.2f  |theta| = %.4f\n", e, episode_return, policy.parameters().norm());
    }
    // The policy file: for the linear policy one layer 3 -> 1 (W column-major, then b), log σ = −1.
    traad::save_policy(std::filesystem::path(o.out) / "ring_bptt.policy.txt", policy.saved());
    std::printf("wrote %s/ring_bptt.curve.csv and %s/ring_bptt.policy.txt\n", o.out.c_str(), o.out.c_str());
}

}  // namespace

int main(int argc, char** argv) {
    const Options o = parse(argc, argv);
    std::filesystem::create_directories(o.out);
    const traad::RingScenario sc = make_scenario(o.smoke);
    const auto des = traad::DesiredVelocity::ring_equilibrium(o.target_fraction);
    if (o.spread_weight > 0.0) {
        const traad::WeightedSum<traad::DesiredVelocity, traad::SpeedSpread> reward{des, traad::SpeedSpread{}, o.spread_weight};
        o.study ? study(o, SpreadEnv{sc, reward}) : train(o, SpreadEnv{sc, reward});
    } else {
        o.study ? study(o, Env{sc, des}) : train(o, Env{sc, des});
    }
    return 0;
}
