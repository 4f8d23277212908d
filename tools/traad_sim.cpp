// traad-sim: runs a traffic scenario described in a small text file and writes its trace (or a
// summary) as CSV. The format is documented in docs/traad-sim.md.
//
//   traad-sim SCENARIO [-i INITIAL.csv] [-o OUTPUT]
//
// SCENARIO holds `key = value` lines (# starts a comment): the road, the model and its
// parameters (or a preset), the integrator (explicit Euler, or SUMO's semi-implicit update with
// SUMO's IDM; for SUMO's Krauss, a map model, the map step x' = x + v' dt), dt, the number of
// steps, the seed and the initial state (a CSV `id,x,v` or an evenly spaced start). The trace has one row per vehicle and step, `t,id,x,v,a`, with every
// number printed with %.17g (exact round trip); `a` is the acceleration realised over the step
// that ends at t, (v(t) − v(t − dt))/dt, as in SUMO's FCD output (0 at t = 0).
//
// Exit status: 0 success, 1 bad scenario or initial state (the message names the file, the line
// and the field), 2 bad command line, 3 the run failed (a collision or a non-finite state).

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <exception>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <traad/core/errors.hpp>
#include <traad/core/state.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/models/sumo_idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Bad input: the message already names the file, line and field.
struct InputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

std::string where(const std::string& file, std::size_t line) { return file + ":" + std::to_string(line) + ": "; }

std::string trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) return {};
    const auto last = s.find_last_not_of(" \t\r");
    return std::string(s.substr(first, last - first + 1));
}

std::optional<double> to_double(const std::string& s) {
    double value = 0.0;
    const char* end = s.data() + s.size();
    const auto [ptr, ec] = std::from_chars(s.data(), end, value);
    if (ec != std::errc{} || ptr != end) return std::nullopt;
    return value;
}

// ---------------------------------------------------------------------------------------------
// The scenario file
// ---------------------------------------------------------------------------------------------

struct Entry {
    std::string value;
    std::size_t line;
};

/// The keys a scenario may set, with where each applies (checked after reading).
const std::set<std::string>& known_keys() {
    static const std::set<std::string> keys{
        "road",          "length",          "radius",        "crossing_length",        "model",
        "preset",        "desired_speed",   "time_headway",  "max_acceleration",       "comfortable_deceleration",
        "delta",         "min_gap",         "vehicle_length", "floor_interaction",     "integrator",
        "dt",            "steps",           "seed",          "stepping",               "emergency_deceleration",
        "max_speed",     "output",          "initial",       "vehicles",               "initial_speed",
        "position_noise", "sigma",         "libm_power"};
    return keys;
}

class ScenarioFile {
public:
    explicit ScenarioFile(std::string path) : path_(std::move(path)) {
        std::ifstream in(path_);
        if (!in) throw InputError(path_ + ": cannot open the scenario file");
        std::string raw;
        std::size_t line = 0;
        while (std::getline(in, raw)) {
            ++line;
            const std::string text = trim(std::string_view(raw).substr(0, raw.find('#')));
            if (text.empty()) continue;
            const auto eq = text.find('=');
            if (eq == std::string::npos)
                throw InputError(where(path_, line) + "expected `key = value`, got '" + text + "'");
            const std::string key = trim(std::string_view(text).substr(0, eq));
            const std::string value = trim(std::string_view(text).substr(eq + 1));
            if (key.empty()) throw InputError(where(path_, line) + "missing key before '='");
            if (!known_keys().count(key)) throw InputError(where(path_, line) + "unknown key '" + key + "'");
            if (value.empty()) throw InputError(where(path_, line) + key + ": missing value");
            const auto [it, fresh] = entries_.emplace(key, Entry{value, line});
            if (!fresh)
                throw InputError(where(path_, line) + key + ": set twice (first on line " +
                                 std::to_string(it->second.line) + ")");
        }
    }

    const std::string& path() const noexcept { return path_; }
    bool has(const std::string& key) const { return entries_.count(key) != 0; }

    /// Throws unless `key` is absent: it does not apply to this scenario.
    void forbid(const std::string& key, const std::string& why) const {
        const auto it = entries_.find(key);
        if (it != entries_.end()) throw InputError(where(path_, it->second.line) + key + ": " + why);
    }

    std::string word(const std::string& key, const std::vector<std::string>& allowed, const std::string& fallback) const {
        const auto it = entries_.find(key);
        if (it == entries_.end()) {
            if (fallback.empty()) throw InputError(path_ + ": " + key + ": missing (one of " + join(allowed) + ")");
            return fallback;
        }
        if (std::find(allowed.begin(), allowed.end(), it->second.value) == allowed.end())
            throw InputError(where(path_, it->second.line) + key + " = '" + it->second.value + "': expected one of " +
                             join(allowed));
        return it->second.value;
    }

    /// A number with a check; `fallback` when absent (nullopt: the key is required).
    double number(const std::string& key, std::optional<double> fallback, const char* rule) const {
        const auto it = entries_.find(key);
        if (it == entries_.end()) {
            if (!fallback) throw InputError(path_ + ": " + key + ": missing (" + rule + ")");
            return *fallback;
        }
        const auto v = to_double(it->second.value);
        if (!v || !satisfies(*v, rule))
            throw InputError(where(path_, it->second.line) + key + " = '" + it->second.value + "': expected " + rule);
        return *v;
    }

    /// A non-negative integer (steps, vehicles, seed).
    unsigned long long count(const std::string& key, std::optional<unsigned long long> fallback) const {
        const auto it = entries_.find(key);
        if (it == entries_.end()) {
            if (!fallback) throw InputError(path_ + ": " + key + ": missing (an integer >= 0)");
            return *fallback;
        }
        unsigned long long value = 0;
        const std::string& s = it->second.value;
        const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
        if (ec != std::errc{} || ptr != s.data() + s.size())
            throw InputError(where(path_, it->second.line) + key + " = '" + s + "': expected an integer >= 0");
        return value;
    }

    bool flag(const std::string& key, bool fallback) const {
        const auto it = entries_.find(key);
        if (it == entries_.end()) return fallback;
        if (it->second.value == "true") return true;
        if (it->second.value == "false") return false;
        throw InputError(where(path_, it->second.line) + key + " = '" + it->second.value + "': expected true or false");
    }

    /// The raw value (a path), or empty when absent.
    std::string text(const std::string& key) const {
        const auto it = entries_.find(key);
        return it == entries_.end() ? std::string{} : it->second.value;
    }

private:
    static bool satisfies(double v, std::string_view rule) {
        if (!std::isfinite(v)) return false;
        if (rule == "a finite number > 0") return v > 0.0;
        if (rule == "a finite number >= 0") return v >= 0.0;
        if (rule == "a finite number >= 1") return v >= 1.0;
        if (rule == "a finite number >= 0.001") return v >= 0.001;
        if (rule == "a number in [0, 1]") return v >= 0.0 && v <= 1.0;
        return true;
    }
    static std::string join(const std::vector<std::string>& words) {
        std::string out;
        for (std::size_t i = 0; i < words.size(); ++i) out += (i ? ", " : "") + words[i];
        return out;
    }

    std::string path_;
    std::map<std::string, Entry> entries_;
};

constexpr const char* kPositive = "a finite number > 0";
constexpr const char* kNonNegative = "a finite number >= 0";

// ---------------------------------------------------------------------------------------------
// The initial state
// ---------------------------------------------------------------------------------------------

struct Vehicle {
    std::string id;
    double x;
    double v;
};

std::vector<Vehicle> read_initial(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw InputError(path + ": cannot open the initial state");
    std::string raw;
    std::size_t line = 0;
    bool header = false;
    std::vector<Vehicle> out;
    std::set<std::string> ids;
    while (std::getline(in, raw)) {
        ++line;
        const std::string text = trim(raw);
        if (text.empty()) continue;
        std::vector<std::string> fields;
        std::stringstream ss(text);
        std::string f;
        while (std::getline(ss, f, ',')) fields.push_back(trim(f));
        if (!text.empty() && text.back() == ',') fields.emplace_back();
        if (!header) {
            if (fields != std::vector<std::string>{"id", "x", "v"})
                throw InputError(where(path, line) + "expected the header `id,x,v`, got '" + text + "'");
            header = true;
            continue;
        }
        if (fields.size() != 3)
            throw InputError(where(path, line) + "expected 3 fields `id,x,v`, got " + std::to_string(fields.size()));
        if (fields[0].empty()) throw InputError(where(path, line) + "id: empty");
        if (!ids.insert(fields[0]).second) throw InputError(where(path, line) + "id = '" + fields[0] + "': duplicate");
        const auto x = to_double(fields[1]);
        if (!x || !std::isfinite(*x))
            throw InputError(where(path, line) + "x = '" + fields[1] + "': expected a finite position (m)");
        const auto v = to_double(fields[2]);
        if (!v || !std::isfinite(*v) || *v < 0.0)
            throw InputError(where(path, line) + "v = '" + fields[2] + "': expected a finite speed >= 0 (m/s)");
        out.push_back({fields[0], *x, *v});
    }
    if (!header) throw InputError(path + ": empty (expected the header `id,x,v` and one row per vehicle)");
    if (out.empty()) throw InputError(path + ": no vehicles");
    // traad's order: front-most (largest x) first; equal positions are an overlap, left to validate.
    std::stable_sort(out.begin(), out.end(), [](const Vehicle& a, const Vehicle& b) { return a.x > b.x; });
    return out;
}

// ---------------------------------------------------------------------------------------------
// Output
// ---------------------------------------------------------------------------------------------

class Output {
public:
    explicit Output(const std::string& path) {
        if (path.empty() || path == "-") {
            file_ = stdout;
        } else {
            file_ = std::fopen(path.c_str(), "w");
            if (!file_) throw InputError(path + ": cannot open for writing");
            owned_ = true;
        }
        std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
    }
    ~Output() {
        if (owned_) std::fclose(file_);
    }
    Output(const Output&) = delete;
    Output& operator=(const Output&) = delete;
    std::FILE* get() const noexcept { return file_; }
    /// Flushes and reports a write error (a full disk) as an exception.
    void finish(const std::string& what) {
        if (std::fflush(file_) != 0 || std::ferror(file_)) throw std::runtime_error("writing " + what + " failed");
    }

private:
    std::FILE* file_ = nullptr;
    bool owned_ = false;
};

struct RunSettings {
    std::size_t steps;
    bool trace;
    std::vector<std::string> ids;  // in traad's order
    std::string output;            // path, or empty / "-" for stdout
};

// Runs the simulation and writes the trace or the summary. Throws InvalidArgument for an
// invalid initial state (before the output is opened) and CollisionError / NumericalError.
template <class Model, class Road, class Integrator>
void run(const Model& model, const Road& road, const Integrator& integrator, traad::TrafficState<double> initial,
         const RunSettings& settings) {
    traad::Simulation sim{model, road, integrator, std::move(initial)};
    Output out(settings.output);
    const std::size_t n = sim.state().size();
    const double dt = integrator.dt();
    const double length = traad::value_of(model.length());
    std::vector<double> previous = sim.state().v;
    std::FILE* f = out.get();
    double speed_sum = 0.0, min_gap = std::numeric_limits<double>::infinity();
    traad::Leaders<double> leaders;
    auto record = [&](const traad::TrafficState<double>& s, double t, bool first) {
        if (settings.trace) {
            for (std::size_t i = 0; i < n; ++i) {
                const double a = first ? 0.0 : (s.v[i] - previous[i]) / dt;
                std::fprintf(f, "%.17g,%s,%.17g,%.17g,%.17g\n", t, settings.ids[i].c_str(), s.x[i], s.v[i], a);
            }
        } else {
            road.leaders(s, t, leaders);
            for (std::size_t i = 0; i < n; ++i) {
                speed_sum += s.v[i];
                min_gap = std::min(min_gap, leaders.spacing[i] - length);
            }
        }
        previous = s.v;
    };
    if (settings.trace) std::fputs("t,id,x,v,a\n", f);
    record(sim.state(), sim.time(), true);
    for (std::size_t k = 0; k < settings.steps; ++k) {
        sim.step();
        record(sim.state(), sim.time(), false);
    }
    if (!settings.trace) {
        const auto& s = sim.state();
        const double mean = std::accumulate(s.v.begin(), s.v.end(), 0.0) / static_cast<double>(n);
        double var = 0.0;
        for (double v : s.v) var += (v - mean) * (v - mean);
        std::fprintf(f, "key,value\n");
        std::fprintf(f, "vehicles,%zu\n", n);
        std::fprintf(f, "steps,%zu\n", settings.steps);
        std::fprintf(f, "t_end,%.17g\n", sim.time());
        std::fprintf(f, "mean_speed,%.17g\n", speed_sum / (static_cast<double>(n) * static_cast<double>(settings.steps + 1)));
        std::fprintf(f, "final_mean_speed,%.17g\n", mean);
        std::fprintf(f, "final_speed_std,%.17g\n", std::sqrt(var / static_cast<double>(n)));
        std::fprintf(f, "min_gap,%.17g\n", min_gap);
    }
    out.finish(settings.output.empty() ? "the output" : settings.output);
}

// ---------------------------------------------------------------------------------------------
// The scenario → library objects
// ---------------------------------------------------------------------------------------------

struct Scenario {
    std::string road, model, integrator, output;
    traad::IdmParameters<> idm;
    traad::SumoIdmParameters<> sumo;
    traad::KraussParameters<> krauss;
    double dt;
    std::size_t steps;
    unsigned long long seed;
};

// SUMO's Krauss (model = krauss): the SUMO passenger type, every value overridable. It is a
// map model, so its update is the map step x' = x + v' dt (integrator = map, or sumo: the same).
void read_krauss(const ScenarioFile& f, Scenario& s) {
    f.word("preset", {"sumo"}, "sumo");
    for (const char* key : {"desired_speed", "delta", "floor_interaction", "stepping", "libm_power"})
        f.forbid(key, "only with model = idm (Krauss's speed limit is max_speed)");
    auto& k = s.krauss;
    k.max_acceleration = f.number("max_acceleration", k.max_acceleration, kPositive);
    k.deceleration = f.number("comfortable_deceleration", k.deceleration, kPositive);
    k.emergency_deceleration = f.number("emergency_deceleration", k.emergency_deceleration, kPositive);
    k.sigma = f.number("sigma", k.sigma, "a number in [0, 1]");
    k.tau = f.number("time_headway", k.tau, kPositive);
    k.min_gap = f.number("min_gap", k.min_gap, kNonNegative);
    k.length = f.number("vehicle_length", k.length, kPositive);
    k.max_speed = f.number("max_speed", k.max_speed, kPositive);
    const traad::Krauss<> check{k};  // b_e >= b: InvalidArgument naming the field
}

void read_idm(const ScenarioFile& f, Scenario& s) {
    f.forbid("sigma", "only with model = krauss");
    const std::string preset = f.word("preset", {"flow", "sumo", "treiber2000"}, "flow");
    if (preset == "sumo") s.sumo = traad::SumoIdmParameters<>::sumo_passenger();
    if (preset == "treiber2000") s.sumo.idm = traad::IdmParameters<>::treiber_2000();
    auto& p = s.sumo.idm;
    p.desired_speed = f.number("desired_speed", p.desired_speed, s.integrator == "sumo" ? "a finite number >= 0.001" : kPositive);
    p.time_headway = f.number("time_headway", p.time_headway, kPositive);
    p.max_acceleration = f.number("max_acceleration", p.max_acceleration, kPositive);
    p.comfortable_deceleration = f.number("comfortable_deceleration", p.comfortable_deceleration, kPositive);
    p.delta = f.number("delta", p.delta, "a finite number >= 1");
    p.min_gap = f.number("min_gap", p.min_gap, kPositive);
    p.length = f.number("vehicle_length", p.length, kPositive);
    if (s.integrator == "sumo") {
        f.forbid("floor_interaction", "SUMO's IDM always floors s* (integrator = sumo)");
        s.sumo.stepping = f.number("stepping", s.sumo.stepping, kPositive);
        s.sumo.emergency_deceleration = f.number("emergency_deceleration", s.sumo.emergency_deceleration, kPositive);
        s.sumo.max_speed = f.number("max_speed", s.sumo.max_speed, kPositive);
        s.sumo.libm_power = f.flag("libm_power", s.sumo.libm_power);
    } else {
        for (const char* key : {"stepping", "emergency_deceleration", "max_speed", "libm_power"})
            f.forbid(key, "only with integrator = sumo");
        p.floor_interaction = f.flag("floor_interaction", false);
    }
    s.idm = p;
}

Scenario read_scenario(const ScenarioFile& f) {
    Scenario s;
    s.road = f.word("road", {"lane", "ring", "figure_eight"}, "");
    s.model = f.word("model", {"idm", "krauss"}, "idm");
    s.output = f.word("output", {"trace", "summary"}, "trace");
    if (s.model == "krauss") {
        s.integrator = f.word("integrator", {"map", "sumo"}, "map");
        read_krauss(f, s);
    } else {
        s.integrator = f.word("integrator", {"euler", "sumo"}, "euler");
        read_idm(f, s);
    }
    s.dt = f.number("dt", std::nullopt, kPositive);
    s.steps = static_cast<std::size_t>(f.count("steps", std::nullopt));
    s.seed = f.count("seed", 1);
    s.krauss.seed = s.seed;
    if (s.road != "ring") f.forbid("length", "only with road = ring (a figure_eight has radius and crossing_length)");
    if (s.road != "figure_eight")
        for (const char* key : {"radius", "crossing_length"}) f.forbid(key, "only with road = figure_eight");
    return s;
}

traad::TrafficState<double> to_state(const std::vector<Vehicle>& vehicles, std::vector<std::string>& ids) {
    traad::TrafficState<double> s(vehicles.size());
    ids.clear();
    for (std::size_t i = 0; i < vehicles.size(); ++i) {
        s.x[i] = vehicles[i].x;
        s.v[i] = vehicles[i].v;
        ids.push_back(vehicles[i].id);
    }
    return s;
}

// The initial state: the CSV from the command line, the scenario's `initial` file (relative to
// the scenario), or `initial = evenly_spaced` with vehicles, initial_speed and position_noise.
template <class Road>
traad::TrafficState<double> initial_state(const ScenarioFile& f, const Scenario& sc, const Road& road,
                                          const std::string& cli_initial, std::vector<std::string>& ids) {
    const std::string initial = cli_initial.empty() ? f.text("initial") : std::string{};
    const bool generated = cli_initial.empty() && initial == "evenly_spaced";
    if (f.text("initial") != "evenly_spaced")
        for (const char* key : {"vehicles", "initial_speed", "position_noise"})
            f.forbid(key, "only with initial = evenly_spaced");
    if (!generated) {
        std::string path = cli_initial;
        if (path.empty()) {
            if (initial.empty())
                throw InputError(f.path() + ": initial: missing (a CSV `id,x,v`, or evenly_spaced; or pass -i FILE)");
            const auto slash = f.path().find_last_of('/');
            path = (initial.front() == '/' || slash == std::string::npos) ? initial
                                                                         : f.path().substr(0, slash + 1) + initial;
        }
        return to_state(read_initial(path), ids);
    }
    if constexpr (std::is_same_v<Road, traad::OpenLane>) {
        throw InputError(f.path() + ": initial = evenly_spaced: only on a ring or a figure_eight (give a CSV for a lane)");
    } else {
        const auto n = static_cast<std::size_t>(f.count("vehicles", std::nullopt));
        if (n == 0) throw InputError(f.path() + ": vehicles = 0: expected at least 1");
        auto s = road.evenly_spaced(n, f.number("initial_speed", 0.0, kNonNegative));
        const double noise = f.number("position_noise", 0.0, kNonNegative);
        std::mt19937_64 rng(sc.seed);
        std::uniform_real_distribution<double> shift(-noise, noise);
        for (std::size_t i = 0; i < n; ++i) {
            if (noise > 0.0) s.x[i] += shift(rng);
            ids.push_back(std::to_string(i));
        }
        return s;
    }
}

template <class Road>
void run_on(const ScenarioFile& f, const Scenario& sc, const Road& road, const std::string& cli_initial,
            const std::string& output) {
    RunSettings settings{sc.steps, sc.output == "trace", {}, output};
    auto initial = initial_state(f, sc, road, cli_initial, settings.ids);
    try {
        if (sc.model == "krauss") {
            run(traad::Krauss<>{sc.krauss}, road, traad::MapStep{sc.dt}, std::move(initial), settings);
        } else if (sc.integrator == "sumo") {
            const traad::SumoIdm<> model{sc.sumo};
            model.check_speeds(initial, "initial state");
            run(model, road, traad::SumoEuler{sc.dt}, std::move(initial), settings);
        } else {
            run(traad::Idm<>{sc.idm}, road, traad::ExplicitEuler{sc.dt}, std::move(initial), settings);
        }
    } catch (const traad::InvalidArgument& e) {
        // The library numbers vehicles front-most first; name them by their ids.
        std::string ids;
        for (std::size_t i = 0; i < settings.ids.size() && i < 8; ++i)
            ids += (i ? ", " : "") + std::to_string(i) + " = '" + settings.ids[i] + "'";
        if (settings.ids.size() > 8) ids += ", ...";
        throw InputError(std::string(e.what()) + " [vehicles front-most first: " + ids + "]");
    }
}

int usage(const char* why) {
    std::fprintf(stderr,
                 "traad-sim: %s\n"
                 "usage: traad-sim SCENARIO [-i INITIAL.csv] [-o OUTPUT]   (docs/traad-sim.md)\n",
                 why);
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    std::string scenario, initial, output;
    for (int k = 1; k < argc; ++k) {
        const std::string arg = argv[k];
        if (arg == "-h" || arg == "--help") {
            std::printf("usage: traad-sim SCENARIO [-i INITIAL.csv] [-o OUTPUT]   (docs/traad-sim.md)\n");
            return 0;
        }
        if (arg == "-i" || arg == "-o") {
            if (k + 1 >= argc) return usage((arg + " needs a file name").c_str());
            (arg == "-i" ? initial : output) = argv[++k];
        } else if (!arg.empty() && arg.front() == '-') {
            return usage(("unknown option " + arg).c_str());
        } else if (scenario.empty()) {
            scenario = arg;
        } else {
            return usage("more than one scenario file");
        }
    }
    if (scenario.empty()) return usage("no scenario file");
    try {
        const ScenarioFile file(scenario);
        const Scenario sc = read_scenario(file);
        traad::FigureEightSettings fe;
        if (sc.road == "figure_eight") {
            fe.radius = file.number("radius", fe.radius, kPositive);
            fe.crossing_length = file.number("crossing_length", fe.crossing_length, kNonNegative);
            fe.vehicle_length = sc.model == "krauss" ? sc.krauss.length : sc.idm.length;
        }
        const double ring_length = sc.road == "ring" ? file.number("length", std::nullopt, kPositive) : 0.0;
        if (sc.road == "lane") run_on(file, sc, traad::OpenLane{}, initial, output);
        if (sc.road == "ring") run_on(file, sc, traad::RingRoad{ring_length}, initial, output);
        if (sc.road == "figure_eight") run_on(file, sc, traad::FigureEight{fe}, initial, output);
    } catch (const InputError& e) {
        std::fprintf(stderr, "traad-sim: %s\n", e.what());
        return 1;
    } catch (const traad::InvalidArgument& e) {
        std::fprintf(stderr, "traad-sim: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "traad-sim: %s\n", e.what());
        return 3;
    }
    return 0;
}
