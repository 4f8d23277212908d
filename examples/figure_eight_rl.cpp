// Phase 1 of the paper on FLOW's figure-eight: learn the controlled vehicle's acceleration with
// PPO or TRPO, plain or gradient-enhanced (DiffPPO / DiffTRPO, δ > 0), from one seed, then drive
// evaluation episodes with the learned mean action and compare the traffic with the IDM-only
// baseline (the controlled vehicle driving as its IDM expert).
//
//   figure_eight_rl --algo ppo|trpo --delta δ --seed s --steps n --out DIR [--env figure_eight|ring]
//                   [--gate T] [--reward flow|desired|combined|no_velocity|no_fuel|no_jerk] [--target V] [--normalize]
//                   [--gamma G] [--lambda L]
//
// --gate T turns on the paper's gating (the IDM expert's command is applied whenever it is below
// T m/s², T = 0: whenever it brakes); --reward picks FLOW's reward of the environment (default) or
// the paper's R_comb and its ablations; γ and λ default to FLOW's 0.999 and 0.97.
//
// writes DIR/<env>_<algo>_d<δ>_s<seed>.curve.csv (the learning curve, rl/progress.hpp),
// .policy.txt (the trained policy, rl/policy_file.hpp) and .eval.csv (one row of evaluation
// metrics, env/episode_metrics.hpp, averaged over 3 evaluation episodes whose seeds no training
// episode used). `--env ring` runs the same on FLOW's "stabilizing the ring".
// examples/figure_eight_rl.py runs the whole sweep of docs/reproduction.md and plots it.
// `--smoke` trains for 4096 steps with short episodes (the CTest smoke test).

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <string_view>

#include <traad/env/episode_metrics.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/rl/policy_controller.hpp>
#include <traad/rl/policy_file.hpp>
#include <traad/rl/ppo.hpp>
#include <traad/rl/progress.hpp>
#include <traad/rl/trpo.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

struct Options {
    std::string env = "figure_eight";
    std::string algo = "ppo";
    double delta = 0.0;  // 0: plain PPO / TRPO
    std::uint64_t seed = 1;
    std::size_t steps = 200'000;
    std::filesystem::path out = "out/rl";
    double gate = std::nan("");  // gating threshold, m/s² (NaN: no gating)
    std::string reward = "flow";  // flow | desired | combined | no_velocity | no_fuel | no_jerk
    double target = 5.0;          // --reward desired: FLOW's desired_velocity with this target, m/s
    double gamma = 0.999;  // FLOW's singleagent_figure_eight and singleagent_ring
    double lambda = 0.97;
    double log_std = 0.0;  // initial log σ of the policy
    bool normalize = false;
    bool smoke = false;
    bool quiet = false;
};

[[noreturn]] void usage(const std::string& problem) {
    std::cerr << "figure_eight_rl: " << problem << "\n"
              << "usage: figure_eight_rl [--env figure_eight|ring] [--algo ppo|trpo] [--delta D] [--seed S]\n"
              << "                       [--steps N] [--out DIR] [--gate T] [--normalize] [--gamma G] [--lambda L]\n"
              << "                       [--log-std S]\n"
              << "                       [--reward flow|desired|combined|no_velocity|no_fuel|no_jerk] [--target V] [--quiet] [--smoke]\n";
    std::exit(2);
}

Options parse(int argc, char** argv) {
    Options o;
    for (int k = 1; k < argc; ++k) {
        const std::string_view arg = argv[k];
        const auto value = [&]() -> std::string {
            if (k + 1 >= argc) usage(std::string(arg) + " needs a value");
            return argv[++k];
        };
        try {
            if (arg == "--env") o.env = value();
            else if (arg == "--algo") o.algo = value();
            else if (arg == "--delta") o.delta = std::stod(value());
            else if (arg == "--seed") o.seed = std::stoull(value());
            else if (arg == "--steps") o.steps = std::stoull(value());
            else if (arg == "--out") o.out = value();
            else if (arg == "--gate") o.gate = std::stod(value());
            else if (arg == "--normalize") o.normalize = true;
            else if (arg == "--log-std") o.log_std = std::stod(value());
            else if (arg == "--reward") o.reward = value();
            else if (arg == "--target") o.target = std::stod(value());
            else if (arg == "--gamma") o.gamma = std::stod(value());
            else if (arg == "--lambda") o.lambda = std::stod(value());
            else if (arg == "--quiet") o.quiet = true;
            else if (arg == "--smoke") o.smoke = true;
            else usage("unknown argument " + std::string(arg));
        } catch (const std::logic_error&) {
            usage("bad number after " + std::string(arg));
        }
    }
    if (o.env != "figure_eight" && o.env != "ring") usage("--env must be figure_eight or ring");
    if (o.algo != "ppo" && o.algo != "trpo") usage("--algo must be ppo or trpo");
    if (!(o.delta >= 0.0)) usage("--delta must be >= 0");
    if (o.reward != "flow" && o.reward != "desired" && o.reward != "combined" && o.reward != "no_velocity" && o.reward != "no_fuel" &&
        o.reward != "no_jerk")
        usage("--reward must be flow, desired, combined, no_velocity, no_fuel or no_jerk");
    if (!(o.target > 0.0)) usage("--target must be > 0");
    if (o.smoke) o.steps = 4096;
    return o;
}

// The environment of `--env`, with `horizon` steps per episode (0: FLOW's) and, when
// `idm_only`, the IDM expert always driving the controlled vehicle.
template <class Scenario>
Scenario configure(Scenario sc, std::size_t horizon, double gate, bool idm_only) {
    if (horizon > 0) sc.env.horizon = horizon;
    if (!std::isnan(gate)) sc.env.gating = {true, gate};
    if (idm_only) sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    return sc;
}

template <class Env, class Learner>
int train_and_evaluate(const Options& o, Learner& learner, Env& eval_env, Env& baseline_env) {
    const std::string stem = o.env + (o.reward == "flow" ? "" : "_" + o.reward) + "_" + o.algo + "_d" + std::to_string(o.delta).substr(0, 4) + "_s" +
                             std::to_string(o.seed);
    const std::string label = o.algo + (o.delta > 0.0 ? " diff d=" + std::to_string(o.delta).substr(0, 4) : "") +
                              " seed " + std::to_string(o.seed);
    traad::ProgressReporter progress(std::cout, label, o.steps, traad::ProgressReporter::stdout_is_terminal());
    const auto curve = traad::train(learner, [&](const traad::IterationStats& s) {
        if (!o.quiet) progress(s);
    });
    std::filesystem::create_directories(o.out);
    traad::write_curve_csv(o.out / (stem + ".curve.csv"), curve);
    const traad::SavedPolicy saved = traad::snapshot(learner);
    traad::save_policy(o.out / (stem + ".policy.txt"), saved);

    // Evaluation seeds lie far from the training episodes' (derive_seed(seed, k) for small k).
    traad::PolicyController controller(saved);
    traad::EpisodeMetrics learned{}, idm{};
    constexpr int episodes = 3;
    for (int k = 0; k < episodes; ++k) {
        const std::uint64_t seed = traad::EnvRandom::derive_seed(o.seed + 1'000'000, static_cast<std::uint64_t>(k));
        const auto a = traad::run_episode(eval_env, seed, controller);
        const auto b = traad::run_episode(baseline_env, seed, [](const traad::StepResult&) { return 0.0; });
        for (auto [sum, m] : {std::pair{&learned, &a}, std::pair{&idm, &b}}) {
            sum->mean_speed += m->mean_speed / episodes;
            sum->speed_std += m->speed_std / episodes;
            sum->mpg += m->mpg / episodes;
            sum->gallons_per_km += m->gallons_per_km / episodes;
            sum->mean_jerk += m->mean_jerk / episodes;
            sum->episode_return += m->episode_return / episodes;
            sum->collision = sum->collision || m->collision;
        }
    }
    std::ofstream eval(o.out / (stem + ".eval.csv"));
    eval << "env,algo,delta,seed,steps,mean_speed,speed_std,mpg,gallons_per_km,jerk,return,collision,"
            "idm_mean_speed,idm_speed_std,idm_mpg,idm_gallons_per_km,idm_return\n";
    char row[512];
    std::snprintf(row, sizeof row, "%s,%s,%g,%llu,%zu,%.6f,%.6f,%.6f,%.8f,%.6f,%.6f,%d,%.6f,%.6f,%.6f,%.8f,%.6f\n",
                  o.env.c_str(), o.algo.c_str(), o.delta, static_cast<unsigned long long>(o.seed), learner.core().env_steps(),
                  learned.mean_speed, learned.speed_std, learned.mpg, learned.gallons_per_km, learned.mean_jerk,
                  learned.episode_return, learned.collision ? 1 : 0, idm.mean_speed, idm.speed_std, idm.mpg,
                  idm.gallons_per_km, idm.episode_return);
    eval << row;
    std::printf("%s, %zu steps; evaluation over %d episodes (mean of the episodes):\n", label.c_str(),
                learner.core().env_steps(), episodes);
    std::printf("  %-28s %12s %14s\n", "", "IDM only", "trained vehicle");
    std::printf("  %-28s %12.3f %14.3f\n", "mean speed (m/s)", idm.mean_speed, learned.mean_speed);
    std::printf("  %-28s %12.3f %14.3f  (%+.1f %%)\n", "speed spread, std (m/s)", idm.speed_std, learned.speed_std,
                100.0 * (learned.speed_std / idm.speed_std - 1.0));
    std::printf("  %-28s %12.4f %14.4f  (%+.1f %%)\n", "fuel (gallons per vehicle-km)", idm.gallons_per_km,
                learned.gallons_per_km, 100.0 * (learned.gallons_per_km / idm.gallons_per_km - 1.0));
    std::printf("  %-28s %12s %14s\n", "collision", idm.collision ? "yes" : "no", learned.collision ? "yes" : "no");
    return 0;
}

template <class Env, class Scenario, class Reward>
int run(const Options& o, const Scenario& scenario, std::size_t horizon, const Reward& reward) {
    Env env{configure(scenario, horizon, o.gate, false), reward};
    Env eval_env{configure(scenario, horizon, o.gate, false), reward};
    Env baseline_env{configure(scenario, horizon, o.gate, true), reward};
    traad::OnPolicySettings common;
    common.total_steps = o.steps;
    common.seed = o.seed;
    common.normalize_observations = o.normalize;
    common.gamma = o.gamma;
    common.gae_lambda = o.lambda;
    common.initial_log_std = o.log_std;
    common.enhancement.enabled = o.delta > 0.0;
    common.enhancement.delta = o.delta > 0.0 ? o.delta : 0.1;
    if (o.smoke) common.steps_per_update = 1024;
    if (o.algo == "ppo") {
        traad::PpoSettings s;
        s.common = common;
        traad::Ppo learner(env, s);
        return train_and_evaluate(o, learner, eval_env, baseline_env);
    }
    traad::TrpoSettings s;
    s.common = common;
    traad::Trpo learner(env, s);
    return train_and_evaluate(o, learner, eval_env, baseline_env);
}

}  // namespace

int main(int argc, char** argv) {
    const Options o = parse(argc, argv);
    const std::size_t horizon = o.smoke ? 200 : 0;
    using Road = traad::FigureEight;
    const traad::FigureEightScenario<Road> eight{Road{}};
    if (o.reward == "flow") {
        if (o.env == "ring") return run<traad::RingEnv<>>(o, traad::RingScenario{}, horizon, traad::WaveAttenuationReward{});
        return run<traad::FigureEightEnv<Road>>(o, eight, horizon, traad::DesiredVelocity{});
    }
    if (o.reward == "desired") {
        const traad::DesiredVelocity reward{o.target};
        if (o.env == "ring") return run<traad::RingEnv<traad::DesiredVelocity>>(o, traad::RingScenario{}, horizon, reward);
        return run<traad::FigureEightEnv<Road>>(o, eight, horizon, reward);
    }
    // The paper's R_comb (α = β = 0.5, λ = 0.1, squared jerk) or one of its ablations.
    using Combined = traad::CombinedReward<>;
    const Combined reward = o.reward == "no_velocity" ? Combined::no_velocity()
                            : o.reward == "no_fuel"   ? Combined::no_fuel()
                            : o.reward == "no_jerk"   ? Combined::no_jerk()
                                                      : Combined::paper();
    if (o.env == "ring") return run<traad::RingEnv<Combined>>(o, traad::RingScenario{}, horizon, reward);
    return run<traad::FigureEightEnv<Road, Combined>>(o, eight, horizon, reward);
}
