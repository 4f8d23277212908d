// traad-evaluate: evaluates one controller of the controlled vehicle on held-out episodes of a
// traad environment against the IDM-only baseline, and prints one JSON object.
//
//   traad-evaluate --env ring|figure_eight (--policy FILE | --follower-stopper U)
//                  [--name NAME] [--episodes K] [--seed S] [--gate T] [--safe-speed]
//                  [--horizon H] [--threads N] [--json FILE] [--start half_spacing|flow]
//
// The controller is a traad policy file (rl/policy_file.hpp, driven by its mean action through
// PolicyController) or the FollowerStopper of Stern et al. 2018 with desired speed U m/s
// (env/follower_stopper.hpp). Episode k = 0..K−1 (default K = 10) starts from the seed
// EnvRandom::derive_seed(S, k) (default S = 1000000000, far from any training run's seeds).
// The baseline runs the same environment from the same seeds with the IDM expert driving the
// controlled vehicle (gating threshold +inf), as examples/figure_eight_rl.cpp's baseline does.
// `--gate T` turns on the paper's gating (threshold T m/s²), `--safe-speed` FLOW's safe-speed
// layer; `--horizon H` replaces the environment's horizon (ring 3000, figure-eight 1500 steps);
// the figure-eight's episodes start as FLOW's do (FigureEightStart::flow, the default; `--start
// half_spacing`: half a spacing off the crossing).
//
// The JSON object (env/episode_metrics.hpp's metrics, each the mean over the K episodes):
//
//   env, policy (its name), policy_file (or null), safety ("none", "gate", "safe_speed",
//   "gate+safe_speed"), gate (T, or null), horizon, start (the figure-eight's start, or null on
//   the ring), episodes, seeds,
//   mean_speed, mean_speed_idm                     m/s
//   speed_std, speed_std_idm                       m/s (all vehicle-steps of an episode pooled)
//   speed_std_reduction = 1 − speed_std / speed_std_idm      (positive = better)
//   fuel_per_km, fuel_per_km_idm                   gallons per vehicle-km
//   fuel_reduction = 1 − fuel_per_km / fuel_per_km_idm       (positive = better)
//   last_50s_mean_speed, last_50s_mean_speed_idm   m/s: the fleet over the last 50 s (500 steps of
//                                                  0.1 s) of an episode, or all of it if shorter
//   collisions, collisions_idm                     how many episodes ended in a collision
//
// Numbers are printed in the shortest form that reads back exactly; a non-finite one as null.
// `--threads N` runs the episodes on N threads (default 1); each episode has its own
// environments and controller and the means are taken in episode order, so the output does
// not depend on N.
//
// Exit status: 0 success; 2 bad input, with a message naming the flag or file: an unknown flag,
// a missing or bad value, a policy file that cannot be read or does not fit the environment, a
// JSON file that cannot be written (all found before any episode runs); 3 the run failed (a
// collision in the warm-up, a non-finite state).

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <vector>

#include <traad/env/episode_metrics.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/follower_stopper.hpp>
#include <traad/core/random.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/rl/policy_controller.hpp>
#include <traad/rl/policy_file.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

constexpr const char* kUsage =
    "usage: traad-evaluate --env ring|figure_eight (--policy FILE | --follower-stopper U)\n"
    "                      [--name NAME] [--episodes K] [--seed S] [--gate T] [--safe-speed]\n"
    "                      [--horizon H] [--threads N] [--json FILE] [--start half_spacing|flow]\n";

/// A bad command line (exit status 2).
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// A policy or JSON file that cannot be used (exit status 2, without the usage text).
struct FileError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

struct Options {
    std::string env;                       // ring | figure_eight
    std::optional<std::string> policy;     // --policy FILE
    std::optional<double> follower_stopper;  // --follower-stopper U, m/s
    std::string name;                      // --name (default: from the controller)
    std::size_t episodes = 10;
    std::uint64_t seed = 1'000'000'000;
    std::optional<double> gate;            // threshold, m/s²
    bool safe_speed = false;
    std::optional<std::size_t> horizon;    // steps (default: the environment's)
    std::size_t threads = 1;
    std::optional<std::string> json;       // --json FILE
    std::optional<std::string> start;      // --start half_spacing|flow (figure-eight only)
};

// ---------------------------------------------------------------------------------------------
// Command line
// ---------------------------------------------------------------------------------------------

double parse_number(std::string_view flag, std::string_view text, std::string_view expected) {
    double value = 0.0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc{} || end != text.data() + text.size() || !std::isfinite(value))
        throw UsageError(std::string(flag) + " '" + std::string(text) + "': expected " + std::string(expected));
    return value;
}

std::uint64_t parse_integer(std::string_view flag, std::string_view text, std::uint64_t min, std::string_view expected) {
    std::uint64_t value = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc{} || end != text.data() + text.size() || text.empty() || value < min)
        throw UsageError(std::string(flag) + " '" + std::string(text) + "': expected " + std::string(expected));
    return value;
}

// The shortest decimal form of x that reads back exactly (std::to_chars), e.g. 3, 2.5.
std::string shortest(double x) {
    char buffer[64];
    const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, x);
    return ec == std::errc{} ? std::string(buffer, end) : std::string("nan");
}

Options parse(int argc, char** argv) {
    Options o;
    bool seen_env = false;
    for (int k = 1; k < argc; ++k) {
        const std::string_view flag = argv[k];
        const auto value = [&]() -> std::string_view {
            if (k + 1 >= argc) throw UsageError(std::string(flag) + " needs a value");
            return argv[++k];
        };
        if (flag == "--env") {
            const std::string_view v = value();
            if (v != "ring" && v != "figure_eight")
                throw UsageError("--env '" + std::string(v) + "': expected ring or figure_eight");
            o.env = v;
            seen_env = true;
        } else if (flag == "--policy") {
            o.policy = std::string(value());
        } else if (flag == "--follower-stopper") {
            const double u = parse_number(flag, value(), "a finite desired speed U >= 0 in m/s");
            if (!(u >= 0.0)) throw UsageError("--follower-stopper '" + shortest(u) + "': expected a finite desired speed U >= 0 in m/s");
            o.follower_stopper = u;
        } else if (flag == "--name") {
            o.name = value();
            if (o.name.empty()) throw UsageError("--name: expected a non-empty name");
        } else if (flag == "--episodes") {
            o.episodes = static_cast<std::size_t>(parse_integer(flag, value(), 1, "a whole number of episodes >= 1"));
        } else if (flag == "--seed") {
            o.seed = parse_integer(flag, value(), 0, "a whole number in [0, 2^64)");
        } else if (flag == "--gate") {
            o.gate = parse_number(flag, value(), "a finite threshold in m/s^2");
        } else if (flag == "--safe-speed") {
            o.safe_speed = true;
        } else if (flag == "--horizon") {
            o.horizon = static_cast<std::size_t>(parse_integer(flag, value(), 1, "a whole number of steps >= 1"));
        } else if (flag == "--threads") {
            o.threads = static_cast<std::size_t>(parse_integer(flag, value(), 1, "a whole number of threads >= 1"));
        } else if (flag == "--start") {
            const std::string_view v = value();
            if (v != "half_spacing" && v != "flow")
                throw UsageError("--start '" + std::string(v) + "': expected half_spacing or flow");
            o.start = std::string(v);
        } else if (flag == "--json") {
            o.json = std::string(value());
            if (o.json->empty()) throw UsageError("--json: expected a file name");
        } else {
            throw UsageError("unknown option '" + std::string(flag) + "'");
        }
    }
    if (!seen_env) throw UsageError("--env is required (ring or figure_eight)");
    if (o.start && o.env != "figure_eight") throw UsageError("--start: only the figure-eight has a choice of start");
    if (o.policy.has_value() == o.follower_stopper.has_value())
        throw UsageError("give exactly one controller: --policy FILE or --follower-stopper U");
    if (o.name.empty()) {
        if (o.follower_stopper) {
            o.name = "follower_stopper_U" + shortest(*o.follower_stopper);
        } else {
            o.name = std::filesystem::path(*o.policy).filename().string();
            const std::string suffix = ".policy.txt";
            if (o.name.size() > suffix.size() && o.name.ends_with(suffix)) o.name.resize(o.name.size() - suffix.size());
        }
    }
    return o;
}

// ---------------------------------------------------------------------------------------------
// Evaluation
// ---------------------------------------------------------------------------------------------

// FLOW's safe-speed layer (EnvSettings::safe_speed), where this build of traad has it.
template <class Settings>
void enable_safe_speed(Settings& s) {
    if constexpr (requires { s.safe_speed.enabled = true; })
        s.safe_speed.enabled = true;
    else
        throw UsageError("--safe-speed: this build of traad has no safe-speed layer (EnvSettings::safe_speed)");
}

// The scenario of the command line; with `idm_only`, the IDM expert always drives.
template <class Scenario>
Scenario configure(Scenario sc, const Options& o, bool idm_only) {
    if (o.horizon) sc.env.horizon = *o.horizon;
    if (o.gate) sc.env.gating = {true, *o.gate};
    if (o.safe_speed) enable_safe_speed(sc.env);
    if (idm_only) sc.env.gating = {true, std::numeric_limits<double>::infinity()};
    return sc;
}

/// One run of one episode: run_episode's metrics and the fleet's mean speed over the last 50 s.
struct Run {
    traad::EpisodeMetrics metrics;
    double last_50s_mean_speed = 0.0;  // m/s
};

/// The controlled run and the baseline of one episode.
struct EpisodeResult {
    Run controlled;
    Run idm;
};

template <class Env, class Controller>
Run run(Env& env, std::uint64_t seed, Controller&& controller) {
    const auto tail = static_cast<std::size_t>(std::llround(50.0 / env.settings().dt));  // 500 steps of 0.1 s
    std::vector<double> fleet_speed;  // mean speed of the fleet after each step, m/s
    Run out;
    out.metrics = traad::run_episode(env, seed, controller, [&](const traad::StepResult& r) {
        double sum = 0.0;
        for (const double v : r.info.state.v) sum += v;
        fleet_speed.push_back(sum / static_cast<double>(r.info.state.size()));
    });
    const std::size_t first = fleet_speed.size() - std::min(tail, fleet_speed.size());
    double sum = 0.0;
    for (std::size_t k = first; k < fleet_speed.size(); ++k) sum += fleet_speed[k];
    out.last_50s_mean_speed = sum / static_cast<double>(fleet_speed.size() - first);
    return out;
}

/// The mean over the episodes of one run's numbers.
struct Summary {
    double mean_speed = 0.0, speed_std = 0.0, fuel_per_km = 0.0, last_50s_mean_speed = 0.0;
    std::size_t collisions = 0;
};

Summary summarise(const std::vector<EpisodeResult>& results, Run EpisodeResult::*which) {
    Summary s;
    const auto n = static_cast<double>(results.size());
    for (const EpisodeResult& e : results) {  // in episode order: independent of the thread count
        const Run& r = e.*which;
        s.mean_speed += r.metrics.mean_speed / n;
        s.speed_std += r.metrics.speed_std / n;
        s.fuel_per_km += r.metrics.gallons_per_km / n;
        s.last_50s_mean_speed += r.last_50s_mean_speed / n;
        s.collisions += r.metrics.collision ? 1 : 0;
    }
    return s;
}

template <class Env, class Scenario>
std::vector<EpisodeResult> evaluate(const Options& o, const Scenario& scenario,
                                    const std::optional<traad::SavedPolicy>& policy,
                                    const std::vector<std::uint64_t>& seeds) {
    const Scenario controlled_scenario = configure(scenario, o, false);
    const Scenario baseline_scenario = configure(scenario, o, true);
    if (policy) {
        const Env probe{controlled_scenario};
        if (policy->policy.observation_size() != probe.observation_size())
            throw FileError(*o.policy + ": the policy observes " + std::to_string(policy->policy.observation_size()) +
                            " values, the " + o.env + " environment gives " + std::to_string(probe.observation_size()));
        if (policy->policy.action_size() != 1)
            throw FileError(*o.policy + ": the policy has " + std::to_string(policy->policy.action_size()) +
                            " actions, expected 1 (one acceleration)");
    }

    std::vector<EpisodeResult> results(seeds.size());
    const std::size_t workers = std::min(o.threads, seeds.size());
    std::vector<std::exception_ptr> errors(workers);
    // Worker w runs episodes w, w + workers, …, each with its own environments and controller.
    const auto work = [&](std::size_t w) {
        try {
            Env env{controlled_scenario};
            Env baseline{baseline_scenario};
            std::optional<traad::PolicyController> learned;
            if (policy) learned.emplace(*policy);
            for (std::size_t k = w; k < seeds.size(); k += workers) {
                if (learned)
                    results[k].controlled = run(env, seeds[k], *learned);
                else
                    results[k].controlled = run(env, seeds[k], traad::FollowerStopper{env, *o.follower_stopper});
                results[k].idm = run(baseline, seeds[k], [](const traad::StepResult&) { return 0.0; });
            }
        } catch (...) {
            errors[w] = std::current_exception();
        }
    };
    if (workers == 1) {
        work(0);
    } else {
        std::vector<std::jthread> pool;
        pool.reserve(workers);
        for (std::size_t w = 0; w < workers; ++w) pool.emplace_back(work, w);
    }  // the jthreads join here
    for (const auto& e : errors)
        if (e) std::rethrow_exception(e);
    return results;
}

// ---------------------------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------------------------

std::string json_string(std::string_view s) {
    std::string out = "\"";
    for (const char c : s) {
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\t': out += "\\t"; break;
            case '\r': out += "\\r"; break;
            default:
                if (static_cast<unsigned char>(c) < 0x20) {
                    char escaped[8];
                    std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
                    out += escaped;
                } else {
                    out += c;
                }
        }
    }
    return out + "\"";
}

std::string json_number(double x) { return std::isfinite(x) ? shortest(x) : "null"; }

std::string to_json(const Options& o, std::size_t horizon, const std::vector<std::uint64_t>& seeds, const Summary& c,
                    const Summary& idm) {
    const std::string safety = o.gate && o.safe_speed ? "gate+safe_speed"
                               : o.gate               ? "gate"
                               : o.safe_speed         ? "safe_speed"
                                                      : "none";
    std::string seed_list;
    for (std::size_t k = 0; k < seeds.size(); ++k) seed_list += (k ? ", " : "") + std::to_string(seeds[k]);
    std::string j = "{\n";
    const auto field = [&](std::string_view key, const std::string& value, bool last = false) {
        j += "  " + json_string(key) + ": " + value + (last ? "\n" : ",\n");
    };
    field("env", json_string(o.env));
    field("policy", json_string(o.name));
    field("policy_file", o.policy ? json_string(*o.policy) : "null");
    field("safety", json_string(safety));
    field("gate", o.gate ? json_number(*o.gate) : "null");
    field("horizon", std::to_string(horizon));
    field("start", o.env == "figure_eight" ? json_string(o.start.value_or("flow")) : "null");
    field("episodes", std::to_string(seeds.size()));
    field("seeds", "[" + seed_list + "]");
    field("mean_speed", json_number(c.mean_speed));
    field("mean_speed_idm", json_number(idm.mean_speed));
    field("speed_std", json_number(c.speed_std));
    field("speed_std_idm", json_number(idm.speed_std));
    field("speed_std_reduction", json_number(1.0 - c.speed_std / idm.speed_std));
    field("fuel_per_km", json_number(c.fuel_per_km));
    field("fuel_per_km_idm", json_number(idm.fuel_per_km));
    field("fuel_reduction", json_number(1.0 - c.fuel_per_km / idm.fuel_per_km));
    field("last_50s_mean_speed", json_number(c.last_50s_mean_speed));
    field("last_50s_mean_speed_idm", json_number(idm.last_50s_mean_speed));
    field("collisions", std::to_string(c.collisions));
    field("collisions_idm", std::to_string(idm.collisions), true);
    return j + "}\n";
}

template <class Env, class Scenario>
std::string run_tool(const Options& o, const Scenario& scenario) {
    std::optional<traad::SavedPolicy> policy;
    if (o.policy) {
        try {
            policy = traad::load_policy(*o.policy);
        } catch (const std::exception& e) {  // name the file where the message does not
            const std::string message = e.what();
            throw FileError(message.find(*o.policy) == std::string::npos ? *o.policy + ": " + message : message);
        }
    }
    // Open the JSON file before the run, so that a bad path fails at once.
    std::ofstream json_file;
    if (o.json) {
        const std::filesystem::path path(*o.json);
        std::error_code ec;
        if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
        json_file.open(path);
        if (!json_file) throw FileError(*o.json + ": cannot write the JSON file");
    }
    std::vector<std::uint64_t> seeds(o.episodes);
    for (std::size_t k = 0; k < o.episodes; ++k) seeds[k] = traad::EnvRandom::derive_seed(o.seed, k);

    std::vector<EpisodeResult> results;
    try {
        results = evaluate<Env>(o, scenario, policy, seeds);
    } catch (...) {
        if (o.json) {  // no empty or partial JSON file is left behind
            json_file.close();
            std::error_code ec;
            std::filesystem::remove(*o.json, ec);
        }
        throw;
    }
    const std::size_t horizon = o.horizon.value_or(scenario.env.horizon);
    const std::string text =
        to_json(o, horizon, seeds, summarise(results, &EpisodeResult::controlled), summarise(results, &EpisodeResult::idm));
    if (o.json) {
        json_file << text;
        json_file.close();
        if (!json_file) throw FileError(*o.json + ": writing the JSON file failed");
    }
    return text;
}

}  // namespace

int main(int argc, char** argv) {
    for (int k = 1; k < argc; ++k) {
        const std::string_view arg = argv[k];
        if (arg == "-h" || arg == "--help") {
            std::printf("%s", kUsage);
            return 0;
        }
    }
    try {
        const Options o = parse(argc, argv);
        std::string text;
        if (o.env == "ring") {
            text = run_tool<traad::RingEnv<>>(o, traad::RingScenario{});
        } else {
            using Road = traad::FigureEight;
            traad::FigureEightScenario<Road> eight{Road{}};
            if (o.start == "half_spacing") eight.start = traad::FigureEightStart::half_spacing;
            text = run_tool<traad::FigureEightEnv<Road>>(o, eight);
        }
        std::fputs(text.c_str(), stdout);
    } catch (const UsageError& e) {
        std::fprintf(stderr, "traad-evaluate: %s\n%s", e.what(), kUsage);
        return 2;
    } catch (const FileError& e) {
        std::fprintf(stderr, "traad-evaluate: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "traad-evaluate: the evaluation failed: %s\n", e.what());
        return 3;
    }
    return 0;
}
