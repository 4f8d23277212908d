// Phase 1 of the paper on FLOW's figure-eight: learn the controlled vehicle's acceleration with
// PPO or TRPO, plain or gradient-enhanced (DiffPPO / DiffTRPO, δ > 0), from one seed, then drive
// evaluation episodes with the learned mean action and compare the traffic with the IDM-only
// baseline (the controlled vehicle driving as its IDM expert).
//
//   figure_eight_rl --algo ppo|trpo --delta δ --seed s --steps n --out DIR [--env figure_eight|ring]
//                   [--gate T] [--reward flow|desired|desired_eq|combined|no_velocity|no_fuel|no_jerk] [--target V] [--normalize]
//                   [--gamma G] [--lambda L] [--preset flow] [--envs B] [--threads P] [--rollout T]
//                   [--hidden 32,32,32] [--epochs E] [--minibatch M] [--lr X] [--entropy C]
//                   [--eval-every K] [--eval-episodes N] [--uphill] [--safe-speed] [--scale-rewards]
//                   [--checkpoint-every K] [--resume] [--patience K] [--start half_spacing|flow]
//
// --envs B steps B environments in lockstep (VectorEnv) on --threads P threads, --rollout T steps
// each per iteration (T·B samples); --preset flow is FLOW's example trainers' setting: 20 rollouts
// of one whole episode per iteration (B = 20, T = the horizon), γ = 0.999, hidden [32, 32, 32],
// minibatch 4096, rewards scaled, and λ = 1 (Monte Carlo advantages; FLOW's λ = 0.97 lets the
// ring's policy collapse here, docs/reproduction.md) — flags after it override it. --eval-every K evaluates the mean
// action every K iterations on --eval-episodes held-out episodes and keeps the best policy by
// mean return as .best.policy.txt beside the last one (.policy.txt); the final evaluation
// (.eval.csv) then uses the best one. --uphill draws DiffPPO/DiffTRPO's offsets along ∂r/∂a.
// --checkpoint-every K writes DIR/<stem>.checkpoint.txt (rl/checkpoint.hpp; rollouts must be
// whole episodes, as the preset's) with the curve and the best policy so far every K iterations;
// --resume continues a stopped run from it exactly; --patience K stops after K evaluations
// without a better selection return.
// The figure-eight's episodes start as FLOW's do (FigureEightStart::flow: the vehicles L/N apart
// from the foot of straight A, the controlled vehicle 63.6 m before the crossing); --start
// half_spacing starts them half a spacing off the crossing instead (FigureEightStart::half_spacing,
// the runs' stems then end their environment with "_half_spacing"; --start flow is the default).
// --safe-speed adds FLOW's safety layer (the command capped so that the controlled vehicle
// stays at or below the safe speed behind its leader), with or without the gate.
//
// --gate T turns on the paper's gating (the IDM expert's command is applied whenever it is below
// T m/s², T = 0: whenever it brakes); --reward picks FLOW's reward of the environment (default) or
// the paper's R_comb and its ablations; γ and λ default to FLOW's 0.999 and 0.97.
//
// writes DIR/<env>_<algo>_d<δ>_s<seed>.curve.csv (the learning curve, rl/progress.hpp),
// .policy.txt (the trained policy, rl/policy_file.hpp) and .eval.csv (one row of evaluation
// metrics, env/episode_metrics.hpp, averaged over 3 evaluation episodes whose seeds no training
// episode used, with the safety layers of the run). `--env ring` runs the same on FLOW's "stabilizing the ring".
// examples/figure_eight_rl.py runs the whole sweep of docs/reproduction.md and plots it.
// `--smoke` trains two iterations of 1024 steps per environment with short episodes (the CTest
// smoke test).

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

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
    std::size_t steps = 204'800;  // 100 iterations of 2048 steps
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
    std::size_t envs = 1;
    std::size_t threads = 1;
    std::size_t rollout = 2048;  // T, steps per environment per iteration
    std::vector<std::size_t> hidden = {64, 64};
    std::size_t epochs = 10;
    std::size_t minibatch = 64;
    double lr = 3e-4;
    double entropy = 0.0;
    std::size_t eval_every = 0;  // iterations (0: no evaluation during training)
    std::size_t eval_episodes = 4;
    bool uphill = false;
    bool preset_flow = false;
    std::size_t checkpoint_every = 0;  // iterations (0: no checkpoints)
    bool resume = false;               // continue from DIR/<stem>.checkpoint.txt when it exists
    std::size_t patience = 0;          // stop after this many evaluations without a better one (0: never)
    bool scale_rewards = false;  // rewards divided by the std of the discounted return (normalisation.hpp)
    bool safe_speed = false;  // FLOW's safety layer: the command capped at the safe speed behind the leader
    std::optional<std::string> start;  // --start half_spacing|flow (the figure-eight only; default FLOW's)
};

std::vector<std::size_t> parse_widths(const std::string& text) {
    std::vector<std::size_t> widths;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        widths.push_back(std::stoul(text.substr(at, comma - at)));
        at = comma + 1;
    }
    return widths;
}

[[noreturn]] void usage(const std::string& problem) {
    std::cerr << "figure_eight_rl: " << problem << "\n"
              << "usage: figure_eight_rl [--env figure_eight|ring] [--algo ppo|trpo] [--delta D] [--seed S]\n"
              << "                       [--steps N] [--out DIR] [--gate T] [--normalize] [--gamma G] [--lambda L]\n"
              << "                       [--log-std S] [--preset flow] [--envs B] [--threads P] [--rollout T]\n"
              << "                       [--hidden W1,W2,..] [--epochs E] [--minibatch M] [--lr X] [--entropy C]\n"
              << "                       [--eval-every K] [--eval-episodes N] [--uphill] [--safe-speed] [--scale-rewards]\n"
              << "                       [--checkpoint-every K] [--resume] [--patience K] [--start half_spacing|flow]\n"
              << "                       [--reward flow|desired|desired_eq|combined|no_velocity|no_fuel|no_jerk] [--target V] [--quiet] [--smoke]\n";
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
            else if (arg == "--preset") {
                if (value() != "flow") usage("--preset must be flow");
                o.preset_flow = true;
                o.gamma = 0.999;
                o.lambda = 1.0;  // as tuned: with λ = 0.97 or 0.995 the ring's policy collapses (docs/reproduction.md)
                o.envs = 20;
                o.rollout = 0;  // the horizon, set once the environment is known
                o.hidden = {32, 32, 32};
                o.minibatch = 4096;
                o.scale_rewards = true;  // returns of O(1000) over 3000-step episodes: the critic fits scaled ones
            }
            else if (arg == "--envs") o.envs = std::stoull(value());
            else if (arg == "--threads") o.threads = std::stoull(value());
            else if (arg == "--rollout") o.rollout = std::stoull(value());
            else if (arg == "--hidden") o.hidden = parse_widths(value());
            else if (arg == "--epochs") o.epochs = std::stoull(value());
            else if (arg == "--minibatch") o.minibatch = std::stoull(value());
            else if (arg == "--lr") o.lr = std::stod(value());
            else if (arg == "--entropy") o.entropy = std::stod(value());
            else if (arg == "--eval-every") o.eval_every = std::stoull(value());
            else if (arg == "--eval-episodes") o.eval_episodes = std::stoull(value());
            else if (arg == "--uphill") o.uphill = true;
            else if (arg == "--safe-speed") o.safe_speed = true;
            else if (arg == "--start") o.start = value();
            else if (arg == "--scale-rewards") o.scale_rewards = true;
            else if (arg == "--checkpoint-every") o.checkpoint_every = std::stoull(value());
            else if (arg == "--resume") o.resume = true;
            else if (arg == "--patience") o.patience = std::stoull(value());
            else usage("unknown argument " + std::string(arg));
        } catch (const std::logic_error&) {
            usage("bad number after " + std::string(arg));
        }
    }
    if (o.env != "figure_eight" && o.env != "ring") usage("--env must be figure_eight or ring");
    if (o.algo != "ppo" && o.algo != "trpo") usage("--algo must be ppo or trpo");
    if (o.start && *o.start != "half_spacing" && *o.start != "flow") usage("--start must be half_spacing or flow");
    if (o.start && o.env != "figure_eight") usage("--start needs --env figure_eight");
    if (!(o.delta >= 0.0)) usage("--delta must be >= 0");
    if (o.reward != "flow" && o.reward != "desired" && o.reward != "desired_eq" && o.reward != "combined" && o.reward != "no_velocity" && o.reward != "no_fuel" &&
        o.reward != "no_jerk")
        usage("--reward must be flow, desired, desired_eq, combined, no_velocity, no_fuel or no_jerk");
    if (!(o.target > 0.0)) usage("--target must be > 0");
    if (o.envs == 0 || o.threads == 0) usage("--envs and --threads must be >= 1");
    if (o.eval_every > 0 && o.eval_episodes == 0) usage("--eval-episodes must be >= 1");
    if (o.smoke) {
        o.envs = std::min<std::size_t>(o.envs, 2);
        o.rollout = 1024;
        o.steps = 2 * o.envs * o.rollout;
    }
    return o;
}

// The environment of `--env`, with `horizon` steps per episode (0: FLOW's) and, when
// `idm_only`, the IDM expert always driving the controlled vehicle.
template <class Scenario>
Scenario configure(Scenario sc, std::size_t horizon, double gate, bool safe_speed, bool idm_only) {
    if (horizon > 0) sc.env.horizon = horizon;
    if (!std::isnan(gate)) sc.env.gating = {true, gate};
    sc.env.safe_speed.enabled = safe_speed;
    if (idm_only) sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    return sc;
}

template <class Env, class Learner>
int train_and_evaluate(const Options& o, Learner& learner, Env& eval_env, Env& baseline_env) {
    const std::string stem = o.env + (o.start == "half_spacing" ? "_half_spacing" : "") + (o.reward == "flow" ? "" : "_" + o.reward) +
                             "_" + o.algo + "_d" +
                             std::to_string(o.delta).substr(0, 4) + (o.uphill ? "_up" : "") + "_s" + std::to_string(o.seed);
    const std::string label = o.algo + (o.delta > 0.0 ? " diff d=" + std::to_string(o.delta).substr(0, 4) : "") +
                              (o.uphill ? " uphill" : "") + " seed " + std::to_string(o.seed);
    traad::ProgressReporter progress(std::cout, label, o.steps, traad::ProgressReporter::stdout_is_terminal());
    // Selection episodes (for the best policy) and the final evaluation's use different seeds,
    // both far from the training episodes'.
    double best_score = -std::numeric_limits<double>::infinity();
    std::size_t best_iteration = 0;
    std::optional<traad::SavedPolicy> best;
    std::filesystem::create_directories(o.out);
    const std::filesystem::path checkpoint = o.out / (stem + ".checkpoint.txt");
    const std::filesystem::path best_file = o.out / (stem + ".best.policy.txt");
    const std::filesystem::path best_score_file = o.out / (stem + ".best.txt");
    const std::filesystem::path curve_file = o.out / (stem + ".curve.csv");
    std::vector<std::string> earlier_rows;  // the curve before the checkpoint a resumed run starts from
    if (o.resume && std::filesystem::exists(checkpoint)) {
        learner.load_checkpoint(checkpoint);
        const std::size_t resumed_at = learner.core().env_steps() / learner.core().real_samples();
        std::ifstream in(curve_file);
        std::string row;
        std::getline(in, row);  // the header
        while (std::getline(in, row))
            if (std::stoull(row.substr(0, row.find(','))) <= resumed_at) earlier_rows.push_back(row);
        if (std::ifstream scores(best_score_file); scores >> best_iteration >> best_score) best = traad::load_policy(best_file);
        std::printf("resumed from %s at iteration %zu (%zu steps)\n", checkpoint.c_str(), resumed_at, learner.core().env_steps());
    }
    // The curve file: the rows before a resume, then this run's.
    const auto write_curve = [&](const std::vector<traad::IterationStats>& rows) {
        traad::write_curve_csv(curve_file, rows);
        if (earlier_rows.empty()) return;
        std::ifstream in(curve_file);
        std::string header, row;
        std::getline(in, header);
        std::vector<std::string> lines = earlier_rows;
        while (std::getline(in, row)) lines.push_back(row);
        in.close();
        std::ofstream out(curve_file);
        out << header << '\n';
        for (const auto& line : lines) out << line << '\n';
    };
    std::vector<traad::IterationStats> curve;
    std::size_t stale = 0;  // evaluations since the last better one
    traad::train(learner, [&](const traad::IterationStats& s) {
        curve.push_back(s);
        if (!o.quiet) progress(s);
        bool go_on = true;
        if (o.eval_every > 0 && s.iteration % o.eval_every == 0) {
            traad::PolicyController candidate(traad::snapshot(learner));
            double score = 0.0;
            for (std::size_t k = 0; k < o.eval_episodes; ++k)
                score += traad::run_episode(eval_env, traad::EnvRandom::derive_seed(o.seed + 2'000'000, k), candidate).episode_return;
            score /= static_cast<double>(o.eval_episodes);
            if (!o.quiet) std::printf("  evaluation at iteration %zu: mean return %.3f%s\n", s.iteration, score, score > best_score ? " (best)" : "");
            if (score > best_score) {
                best_score = score;
                best_iteration = s.iteration;
                best = candidate.policy();
                stale = 0;
            } else if (o.patience > 0 && ++stale >= o.patience) {
                std::printf("stopping early: %zu evaluations without a better one (best: iteration %zu)\n", stale, best_iteration);
                go_on = false;
            }
        }
        if (o.checkpoint_every > 0 && s.iteration % o.checkpoint_every == 0) {
            try {
                learner.save_checkpoint(checkpoint);
                write_curve(curve);
                if (best) {
                    traad::save_policy(best_file, *best);
                    std::ofstream(best_score_file) << best_iteration << ' ' << std::setprecision(17) << best_score << '\n';
                }
            } catch (const std::logic_error& e) {
                std::printf("  no checkpoint at iteration %zu: %s\n", s.iteration, e.what());
            }
        }
        return go_on;
    });
    write_curve(curve);
    const traad::SavedPolicy last = traad::snapshot(learner);
    traad::save_policy(o.out / (stem + ".policy.txt"), last);
    if (best) {
        traad::save_policy(best_file, *best);
        std::printf("best policy: iteration %zu (selection return %.3f) -> %s\n", best_iteration, best_score,
                    (o.out / (stem + ".best.policy.txt")).c_str());
    }
    const traad::SavedPolicy& saved = best ? *best : last;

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
            "idm_mean_speed,idm_speed_std,idm_mpg,idm_gallons_per_km,idm_return,safety\n";
    // The safety layers the run used (the same on the IDM-only baseline).
    const std::string gate = std::isnan(o.gate) ? "" : "gate " + std::to_string(o.gate).substr(0, 4);
    const std::string safety = gate.empty() && !o.safe_speed ? "none"
                               : gate.empty()                 ? "safe_speed"
                               : o.safe_speed                 ? gate + " + safe_speed"
                                                              : gate;
    char row[512];
    std::snprintf(row, sizeof row, "%s,%s,%g,%llu,%zu,%.6f,%.6f,%.6f,%.8f,%.6f,%.6f,%d,%.6f,%.6f,%.6f,%.8f,%.6f,%s\n",
                  o.env.c_str(), o.algo.c_str(), o.delta, static_cast<unsigned long long>(o.seed), learner.core().env_steps(),
                  learned.mean_speed, learned.speed_std, learned.mpg, learned.gallons_per_km, learned.mean_jerk,
                  learned.episode_return, learned.collision ? 1 : 0, idm.mean_speed, idm.speed_std, idm.mpg,
                  idm.gallons_per_km, idm.episode_return, safety.c_str());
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
    Env env{configure(scenario, horizon, o.gate, o.safe_speed, false), reward};
    Env eval_env{configure(scenario, horizon, o.gate, o.safe_speed, false), reward};
    Env baseline_env{configure(scenario, horizon, o.gate, o.safe_speed, true), reward};
    traad::OnPolicySettings common;
    common.total_steps = o.steps;
    common.environments = o.envs;
    common.threads = o.threads;
    common.steps_per_update = o.rollout > 0 ? o.rollout : env.settings().horizon;
    common.hidden = o.hidden;
    if (o.uphill) common.enhancement.direction = traad::SampleEnhancement::Direction::AlongRewardGradient;
    common.seed = o.seed;
    common.normalise_observations = o.normalize;
    common.scale_rewards = o.scale_rewards;
    common.gamma = o.gamma;
    common.gae_lambda = o.lambda;
    common.initial_log_std = o.log_std;
    common.enhancement.enabled = o.delta > 0.0;
    common.enhancement.delta = o.delta > 0.0 ? o.delta : 0.1;
    try {
        if (o.algo == "ppo") {
            traad::PpoSettings s;
            s.common = common;
            s.epochs = o.epochs;
            s.minibatch_size = o.minibatch;
            s.learning_rate = o.lr;
            s.entropy_coefficient = o.entropy;
            traad::Ppo learner(env, s);
            return train_and_evaluate(o, learner, eval_env, baseline_env);
        }
        traad::TrpoSettings s;
        s.common = common;
        traad::Trpo learner(env, s);
        return train_and_evaluate(o, learner, eval_env, baseline_env);
    } catch (const traad::InvalidArgument& e) {
        usage(e.what());  // e.g. --steps that is not whole iterations
    }
}

}  // namespace

int main(int argc, char** argv) {
    const Options o = parse(argc, argv);
    const std::size_t horizon = o.smoke ? 200 : 0;
    using Road = traad::FigureEight;
    traad::FigureEightScenario<Road> eight{Road{}};
    if (o.start == "half_spacing") eight.start = traad::FigureEightStart::half_spacing;
    if (o.reward == "flow") {
        if (o.env == "ring") return run<traad::RingEnv<>>(o, traad::RingScenario{}, horizon, traad::WaveAttenuationReward{});
        return run<traad::FigureEightEnv<Road>>(o, eight, horizon, traad::DesiredVelocity{});
    }
    if (o.reward == "desired" || o.reward == "desired_eq") {
        // desired_eq: the target is each episode's equilibrium speed (the ring's varies with its length).
        const traad::DesiredVelocity reward =
            o.reward == "desired_eq" ? traad::DesiredVelocity::ring_equilibrium() : traad::DesiredVelocity{o.target};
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
