// Phase 2 of the paper: distil a phase-1 acceleration teacher into a student that sees only its
// own vehicle's sensors (speed, gap, closing speed and their last k values), on FLOW's ring and
// figure-eight, and compare four ways of driving the controlled vehicle:
//
//   (1) IDM only           the controlled vehicle drives as its IDM expert
//   (2) baseline student   an MLP cloned from the IDM expert (the "autopilot")
//   (3) teacher            the phase-1 policy: loaded from a .policy.txt written by
//                          examples/figure_eight_rl, or, without a path, a short PPO run here
//   (4) TrAAD student      the MLP distilled from the teacher with DAgger and the gating mask
//
// Each is run for --seeds evaluation episodes (seeds no training episode used) and summarised by
// run_episode (env/episode_metrics.hpp): mean speed of all vehicles, fleet mpg and gallons per
// vehicle-km, the controlled vehicle's jerk, collisions, its minimum time headway; mean ± std
// over the seeds. (2)–(4) drive with the environment's gating (the expert's command wins where it
// brakes, --gate threshold), as in TrAAD.
//
//   traffic_aware_distill [--ring-teacher P] [--figure-eight-teacher P] [--seeds N] [--out DIR]
//                         [--teacher-steps N] [--iterations I] [--episodes E] [--gate G|none]
//                         [--env ring|figure_eight|both] [--ablation] [--ablation-dir D] [--ablation-seeds S]
//                         [--trace DIR] [--start half_spacing|flow] [--smoke]
//
// The figure-eight's episodes start as FLOW's do (FigureEightStart::flow, the default); --start
// half_spacing starts them half a spacing off the crossing, for a teacher trained from there.
//
// --ablation adds the paper's Table III: teachers trained here on the combined reward
// α R_vel + β R_mpg − λ J (objectives/rewards.hpp, `CombinedReward::paper()`, all three terms) and
// on each ablation (no R_vel, no R_mpg, no jerk), each distilled and evaluated the same way.
// With --ablation-dir D the teachers are instead loaded from D, as examples/figure_eight_rl
// writes them (D/<env>_<reward>_ppo_d0.00_s<seed>.best.policy.txt, or .policy.txt, for reward
// combined, no_velocity, no_fuel, no_jerk and seeds 1 … S, --ablation-seeds, default 3): one pair
// of rows per teacher, tagged with its seed.
//
// prints the table and writes DIR/traffic_aware_distill.csv (DIR = out/distill), plus the
// students (DIR/<env>_baseline.student.txt, DIR/<env>_<tag>_traad.student.txt) and an in-process teacher
// (DIR/<env>_<tag>_ppo_teacher.policy.txt). --smoke: short episodes, 2 seeds, tiny budgets (and
// --trace DIR/trace unless given).
//
// --trace T: for the first evaluation seed, the speed of every vehicle at every step of the
// baseline student's and the phase-1 TrAAD student's episodes (the same seed, so the same
// initial traffic), as T/<env>_baseline.trace.csv and T/<env>_traad.trace.csv with the columns
// t (simulated time, s, the warm-up included), vehicle, v (m/s), controlled (1 for the vehicle
// the student drives); examples/plot_traffic_aware_distill.py draws them.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include <traad/distill/behaviour_cloning.hpp>
#include <traad/distill/dagger.hpp>
#include <traad/distill/student.hpp>
#include <traad/distill/student_file.hpp>
#include <traad/distill/student_observation.hpp>
#include <traad/env/episode_metrics.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/rl/policy_controller.hpp>
#include <traad/rl/policy_file.hpp>
#include <traad/rl/ppo.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

struct Options {
    std::filesystem::path ring_teacher;          // empty: train a PPO teacher here
    std::filesystem::path figure_eight_teacher;  // empty: train a PPO teacher here
    std::string env = "both";
    std::size_t seeds = 10;                // evaluation episodes per method
    std::size_t teacher_steps = 61'440;    // in-process PPO budget: 30 iterations of 2048 steps
    std::size_t iterations = 4;            // DAgger iterations (the first: the teacher drives)
    std::size_t episodes = 2;              // DAgger episodes per iteration
    std::size_t horizon = 0;               // steps per episode (0: FLOW's)
    double gate = 0.0;                     // gating threshold, m/s² (NaN: no gating)
    std::filesystem::path out = "out/distill";
    std::filesystem::path trace;           // empty: no speed traces
    bool ablation = false;                 // also: teachers trained on CombinedReward variants
    std::filesystem::path ablation_dir;    // empty: train the ablation's teachers here
    std::size_t ablation_seeds = 3;        // teachers per variant loaded from ablation_dir
    std::optional<std::string> start;      // --start half_spacing|flow (default FLOW's)
    bool smoke = false;
};

[[noreturn]] void usage(const std::string& problem) {
    std::cerr << "traffic_aware_distill: " << problem << "\n"
              << "usage: traffic_aware_distill [--ring-teacher P] [--figure-eight-teacher P] [--seeds N]\n"
              << "         [--teacher-steps N] [--iterations I] [--episodes E] [--horizon H] [--gate G|none]\n"
              << "         [--env ring|figure_eight|both] [--out DIR] [--ablation] [--ablation-dir D]\n"
              << "         [--ablation-seeds S] [--trace DIR] [--start half_spacing|flow] [--smoke]\n";
    std::exit(2);
}

Options parse(int argc, char** argv) {
    Options o;
    // Options that take a value, by name; --smoke is the only flag.
    const auto count = [](std::size_t& field) { return [&field](const std::string& v) { field = std::stoull(v); }; };
    const auto text = [](auto& field) { return [&field](const std::string& v) { field = v; }; };
    const std::vector<std::pair<std::string_view, std::function<void(const std::string&)>>> takes_value = {
        {"--ring-teacher", text(o.ring_teacher)},
        {"--figure-eight-teacher", text(o.figure_eight_teacher)},
        {"--env", text(o.env)},
        {"--out", text(o.out)},
        {"--trace", text(o.trace)},
        {"--start", text(o.start)},
        {"--ablation-dir", text(o.ablation_dir)},
        {"--ablation-seeds", count(o.ablation_seeds)},
        {"--seeds", count(o.seeds)},
        {"--teacher-steps", count(o.teacher_steps)},
        {"--iterations", count(o.iterations)},
        {"--episodes", count(o.episodes)},
        {"--horizon", count(o.horizon)},
        {"--gate", [&o](const std::string& v) { o.gate = v == "none" ? std::nan("") : std::stod(v); }},
    };
    for (int k = 1; k < argc; ++k) {
        const std::string_view arg = argv[k];
        if (arg == "--smoke" || arg == "--ablation") {
            (arg == "--smoke" ? o.smoke : o.ablation) = true;
            continue;
        }
        const auto option = std::find_if(takes_value.begin(), takes_value.end(), [&](const auto& e) { return e.first == arg; });
        if (option == takes_value.end()) usage("unknown argument " + std::string(arg));
        if (k + 1 >= argc) usage(std::string(arg) + " needs a value");
        try {
            option->second(argv[++k]);
        } catch (const std::logic_error&) {
            usage("bad value for " + std::string(arg));
        }
    }
    if (o.env != "ring" && o.env != "figure_eight" && o.env != "both") usage("--env must be ring, figure_eight or both");
    if (o.seeds == 0) usage("--seeds must be at least 1");
    if (o.start && *o.start != "half_spacing" && *o.start != "flow") usage("--start must be half_spacing or flow");
    if (o.start && o.env == "ring") usage("--start needs the figure-eight (--env figure_eight or both)");
    if (o.ablation_seeds == 0) usage("--ablation-seeds must be at least 1");
    if (!o.ablation_dir.empty()) o.ablation = true;
    if (o.smoke) {
        o.seeds = 2;
        o.teacher_steps = 2048;
        o.iterations = 2;
        o.episodes = 1;
        o.horizon = 100;
        if (o.trace.empty()) o.trace = o.out / "trace";
    }
    return o;
}

// The environments with their own reward (R = void) or another objective R.
template <class R>
struct RingOfImpl { using type = traad::RingEnv<R>; };
template <>
struct RingOfImpl<void> { using type = traad::RingEnv<>; };
template <class R>
using RingOf = typename RingOfImpl<R>::type;
template <class R>
struct FigureEightOfImpl { using type = traad::FigureEightEnv<traad::FigureEight, R>; };
template <>
struct FigureEightOfImpl<void> { using type = traad::FigureEightEnv<traad::FigureEight>; };
template <class R>
using FigureEightOf = typename FigureEightOfImpl<R>::type;

// mean ± std (population) of one metric over the seeds where it is finite (the minimum time
// headway is +inf in an episode where the controlled vehicle never moves); NaN when none is.
struct Stat {
    double mean = 0.0;
    double std = 0.0;
};

Stat stat(const std::vector<traad::EpisodeMetrics>& runs, double traad::EpisodeMetrics::*field) {
    double n = 0.0, sum = 0.0, sum2 = 0.0;
    for (const auto& m : runs)
        if (std::isfinite(m.*field)) {
            n += 1.0;
            sum += m.*field;
            sum2 += m.*field * (m.*field);
        }
    if (n == 0.0) return {std::nan(""), std::nan("")};
    const double mean = sum / n;
    return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean))};
}

struct Row {
    std::string env;
    std::string method;
    std::vector<traad::EpisodeMetrics> runs;
};

// The scenario of a method: the controlled vehicle gated at `gate` (NaN: not gated) or, for
// IDM only, always driven by the expert.
template <class Scenario>
Scenario configure(Scenario sc, const Options& o, bool idm_only) {
    if (o.horizon > 0) sc.env.horizon = o.horizon;
    if (o.smoke) sc.env.warmup_steps = std::min<std::size_t>(sc.env.warmup_steps, 100);
    if (!std::isnan(o.gate)) sc.env.gating = {true, o.gate};
    if (idm_only) sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    return sc;
}

// Runs the evaluation seeds; with a non-empty `trace`, the first seed's episode also writes every
// vehicle's speed at every step there (t, vehicle, v, controlled).
template <class Env, class MakeController>
Row evaluate(const std::string& env_name, const std::string& method, Env& env, const Options& o,
             MakeController&& make_controller, const std::filesystem::path& trace = {}) {
    Row row{env_name, method, {}};
    for (std::size_t k = 0; k < o.seeds; ++k) {
        auto controller = make_controller();
        const std::uint64_t seed = traad::EnvRandom::derive_seed(1'000'000, k);
        if (k > 0 || trace.empty()) {
            row.runs.push_back(traad::run_episode(env, seed, controller));
            continue;
        }
        std::filesystem::create_directories(trace.parent_path());
        std::ofstream csv(trace);
        csv << "t,vehicle,v,controlled\n";
        const std::size_t c = env.settings().controlled;
        char line[96];
        row.runs.push_back(traad::run_episode(env, seed, controller, [&](const traad::StepResult& r) {
            for (std::size_t i = 0; i < r.info.state.size(); ++i) {
                std::snprintf(line, sizeof line, "%.2f,%zu,%.4f,%d\n", r.info.time, i, r.info.state.v[i], i == c ? 1 : 0);
                csv << line;
            }
        }));
        if (!csv) throw std::runtime_error("cannot write " + trace.string());
        std::printf("%s: %s, seed %zu: speed trace in %s\n", env_name.c_str(), method.c_str(), k, trace.string().c_str());
    }
    return row;
}

// The speed trace file of `method` ("baseline", "traad") in --trace's directory; empty without it.
std::filesystem::path trace_file(const Options& o, const std::string& env_name, const std::string& method) {
    return o.trace.empty() ? std::filesystem::path{} : o.trace / (env_name + "_" + method + ".trace.csv");
}

// What the students see: own speed, gap, closing speed and 3 previous readings (12 values).
const traad::StudentObservationSettings student_observation{3, 15.0, 50.0, 200.0};

traad::DaggerSettings dagger_settings(const Options& o, std::size_t iterations, std::uint64_t seed) {
    traad::DaggerSettings s;
    s.iterations = iterations;
    s.episodes_per_iteration = o.episodes;
    s.beta0 = 0.5;
    s.fit.epochs = o.smoke ? 3 : 30;
    s.fit.loss = traad::ImitationLoss::L1;
    s.seed = seed;
    return s;
}

// (1) IDM only and (2) the baseline student cloned from the IDM expert.
template <class Env, class Scenario>
std::vector<Row> baseline_rows(const std::string& name, const Scenario& scenario, const Options& o) {
    Env idm_env{configure(scenario, o, true)};
    Env env{configure(scenario, o, false)};
    std::vector<Row> rows;
    // (1) the expert drives (the action is ignored).
    rows.push_back(evaluate(name, "IDM only", idm_env, o, [] { return [](const traad::StepResult&) { return 0.0; }; }));

    // (2) cloned from the expert on expert-driven traffic: one DAgger iteration is behaviour cloning.
    traad::MlpStudent baseline(student_observation.size(), {32, 32}, 1);
    traad::StudentObservation sensor(student_observation);
    traad::DistillDataset data(student_observation.size());
    const auto expert = [&](const traad::StepResult&) { return idm_env.expert_action(); };
    traad::dagger(idm_env, expert, baseline, sensor, data, dagger_settings(o, 1, 7));
    std::printf("%s: baseline student cloned from the IDM expert on %zu states\n", name.c_str(), data.size());
    traad::save_student(o.out / (name + "_baseline.student.txt"), traad::SavedStudent{baseline, student_observation});
    rows.push_back(evaluate(name, "baseline student (IDM clone)", env, o,
                            [&] { return traad::StudentController(env, baseline, student_observation); },
                            trace_file(o, name, "baseline")));
    return rows;
}

// (3) the phase-1 teacher (loaded from `teacher_path`, or trained here on `reward`) and (4) the
// TrAAD student distilled from it with DAgger; `tag` names the rows and the files.
template <class Env, class Scenario, class Reward>
std::vector<Row> teacher_rows(const std::string& name, const std::string& tag, const Scenario& scenario,
                              const Reward& reward, const std::filesystem::path& teacher_path, const Options& o) {
    Env env{configure(scenario, o, false), reward};
    std::vector<Row> rows;
    std::string file_tag = tag;  // "no R_vel, seed 2" -> "no_R_vel_seed_2"
    file_tag.erase(std::remove(file_tag.begin(), file_tag.end(), ','), file_tag.end());
    std::replace(file_tag.begin(), file_tag.end(), ' ', '_');
    std::optional<traad::SavedPolicy> teacher;
    if (!teacher_path.empty()) {
        teacher = traad::load_policy(teacher_path);
        std::printf("%s: teacher loaded from %s\n", name.c_str(), teacher_path.string().c_str());
    } else {
        Env train_env{configure(scenario, o, false), reward};
        traad::PpoSettings s;
        s.common.total_steps = o.teacher_steps;
        s.common.steps_per_update = o.smoke ? 1024 : 2048;
        s.common.gamma = 0.999;
        s.common.gae_lambda = 0.97;
        s.common.seed = 3;
        traad::Ppo ppo(train_env, s);
        traad::train(ppo, [](const traad::IterationStats&) {});
        teacher = traad::snapshot(ppo);
        traad::save_policy(o.out / (name + "_" + file_tag + "_ppo_teacher.policy.txt"), *teacher);
        std::printf("%s: PPO teacher (%s) trained here for %zu steps\n", name.c_str(), tag.c_str(), o.teacher_steps);
    }
    if (teacher->policy.observation_size() != env.observation_size())
        throw std::runtime_error("the teacher for " + name + " observes " +
                                 std::to_string(teacher->policy.observation_size()) + " values, the environment gives " +
                                 std::to_string(env.observation_size()));
    rows.push_back(evaluate(name, "teacher (" + tag + ")", env, o, [&] { return traad::PolicyController(*teacher); }));

    // (4) DAgger from the teacher, its labels masked where the expert brakes.
    traad::MlpStudent student(student_observation.size(), {32, 32}, 2);
    traad::StudentObservation sensor(student_observation);
    traad::DistillDataset data(student_observation.size());
    traad::PolicyController label(*teacher);
    auto s = dagger_settings(o, o.iterations, 11);
    s.mask = traad::GatingMask::from(env.settings().gating);  // the gate `configure` set
    const auto report = traad::dagger(env, label, student, sensor, data, s);
    for (const auto& it : report)
        std::printf("%s (%s): DAgger iteration %zu: beta %.3f, student drove %.0f %% of %zu steps, on-policy |f - y| "
                    "%.4f m/s^2, teacher-supervised %.0f %%, |D| = %zu, fit loss %.4f\n",
                    name.c_str(), tag.c_str(), it.iteration, it.beta, 100.0 * it.student_share, it.steps,
                    it.disagreement, 100.0 * it.supervised_share, it.dataset_size, it.fit.last_epoch_loss);
    traad::save_student(o.out / (name + "_" + file_tag + "_traad.student.txt"), traad::SavedStudent{student, student_observation});
    rows.push_back(evaluate(name, "TrAAD student (" + tag + ")", env, o,
                            [&] { return traad::StudentController(env, student, student_observation); },
                            tag == "phase 1" ? trace_file(o, name, "traad") : std::filesystem::path{}));
    return rows;
}

// All rows of one environment: (1)–(4) with the environment's own reward, then, with
// --ablation, (3)–(4) for teachers trained on the paper's combined reward and its ablations.
template <template <class> class EnvOf, class Scenario>
void run_env(const std::string& name, const Scenario& scenario, const std::filesystem::path& teacher_path,
             const Options& o, std::vector<Row>& rows) {
    using DefaultEnv = EnvOf<void>;
    auto append = [&](std::vector<Row> r) { rows.insert(rows.end(), r.begin(), r.end()); };
    append(baseline_rows<DefaultEnv>(name, scenario, o));
    append(teacher_rows<DefaultEnv>(name, "phase 1", scenario, std::remove_cvref_t<decltype(std::declval<const DefaultEnv&>().reward())>{}, teacher_path, o));
    if (!o.ablation) return;
    using Combined = traad::CombinedReward<>;
    using CombinedEnv = EnvOf<Combined>;
    // tag, reward, and the name figure_eight_rl's --reward gives its files
    const std::tuple<const char*, Combined, const char*> variants[] = {
        {"R_comb", Combined::paper(), "combined"},
        {"no R_vel", Combined::no_velocity(), "no_velocity"},
        {"no R_mpg", Combined::no_fuel(), "no_fuel"},
        {"no jerk", Combined::no_jerk(), "no_jerk"},
    };
    const std::string file_env = name == "ring" ? "ring" : "figure_eight";
    for (const auto& [tag, reward, file] : variants) {
        if (o.ablation_dir.empty()) {
            append(teacher_rows<CombinedEnv>(name, tag, scenario, reward, {}, o));
            continue;
        }
        for (std::size_t seed = 1; seed <= o.ablation_seeds; ++seed) {
            const std::string stem = file_env + "_" + file + "_ppo_d0.00_s" + std::to_string(seed);
            std::filesystem::path path = o.ablation_dir / (stem + ".best.policy.txt");
            if (!std::filesystem::exists(path)) path = o.ablation_dir / (stem + ".policy.txt");
            if (!std::filesystem::exists(path))
                throw std::runtime_error("no ablation teacher " + (o.ablation_dir / stem).string() + "[.best].policy.txt");
            append(teacher_rows<CombinedEnv>(name, std::string(tag) + ", seed " + std::to_string(seed), scenario, reward,
                                             path, o));
        }
    }
}

void print_and_write(const std::vector<Row>& rows, const Options& o) {
    std::printf("\n%-13s %-29s %-15s %-15s %-19s %-17s %-9s %-15s\n", "env", "method", "mean v (m/s)", "mpg",
                "gal / veh-km", "jerk (m/s^2)", "coll.", "min THW (s)");
    const auto pm = [](const Stat& s, const char* format) {
        if (std::isnan(s.mean)) return std::string("n/a (never moved)");
        char buffer[64];
        std::snprintf(buffer, sizeof buffer, format, s.mean, s.std);
        return std::string(buffer);
    };
    const auto path = o.out / "traffic_aware_distill.csv";
    std::ofstream csv(path);
    csv << "env,method,seeds,mean_speed,mean_speed_std,mpg,mpg_std,gallons_per_km,gallons_per_km_std,jerk,jerk_std,"
           "collisions,min_time_headway,min_time_headway_std\n";
    for (const Row& r : rows) {
        std::size_t collisions = 0;
        for (const auto& m : r.runs) collisions += m.collision ? 1 : 0;
        const Stat v = stat(r.runs, &traad::EpisodeMetrics::mean_speed);
        const Stat mpg = stat(r.runs, &traad::EpisodeMetrics::mpg);
        const Stat gpk = stat(r.runs, &traad::EpisodeMetrics::gallons_per_km);
        const Stat jerk = stat(r.runs, &traad::EpisodeMetrics::mean_jerk);
        const Stat thw = stat(r.runs, &traad::EpisodeMetrics::min_time_headway);
        std::printf("%-13s %-29s %-15s %-15s %-19s %-17s %zu/%-7zu %-15s\n", r.env.c_str(), r.method.c_str(),
                    pm(v, "%.2f ± %.2f").c_str(), pm(mpg, "%.2f ± %.2f").c_str(), pm(gpk, "%.4f ± %.4f").c_str(),
                    pm(jerk, "%.4f ± %.4f").c_str(), collisions, r.runs.size(), pm(thw, "%.2f ± %.2f").c_str());
        char line[512];
        // The method is quoted: the ablation's tags hold a comma ("R_comb, seed 1").
        std::snprintf(line, sizeof line, "%s,\"%s\",%zu,%.6f,%.6f,%.6f,%.6f,%.8f,%.8f,%.6f,%.6f,%zu,%.6f,%.6f\n",
                      r.env.c_str(), r.method.c_str(), r.runs.size(), v.mean, v.std, mpg.mean, mpg.std, gpk.mean,
                      gpk.std, jerk.mean, jerk.std, collisions, thw.mean, thw.std);
        csv << line;
    }
    std::printf("\nwrote %s (mean and population std over %zu evaluation seeds)\n", path.string().c_str(), o.seeds);
}

}  // namespace

int main(int argc, char** argv) {
    const Options o = parse(argc, argv);
    std::filesystem::create_directories(o.out);
    std::vector<Row> rows;
    try {
        if (o.env != "figure_eight") run_env<RingOf>("ring", traad::RingScenario{}, o.ring_teacher, o, rows);
        if (o.env != "ring") {
            traad::FigureEightScenario<traad::FigureEight> eight{traad::FigureEight{}};
            if (o.start == "half_spacing") eight.start = traad::FigureEightStart::half_spacing;
            run_env<FigureEightOf>("figure-eight", eight, o.figure_eight_teacher, o, rows);
        }
    } catch (const std::exception& e) {
        std::cerr << "traffic_aware_distill: " << e.what() << "\n";
        return 1;
    }
    print_and_write(rows, o);
    return 0;
}
