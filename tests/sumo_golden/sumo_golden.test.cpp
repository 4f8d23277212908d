// SUMO agreement without SUMO: the committed traces of tests/sumo/golden/ (SUMO 1.15's FCD of
// each deterministic agreement case of tests/sumo/, written by `sumo_ring.py --golden`) replayed
// through the library — SUMO's IDM with its sub-stepped Euler (SumoIdm + SumoEuler) or SUMO's
// Krauss with the map step (Krauss + MapStep) on the same ring from the same initial state —
// and compared every 100 steps within the live test's tolerance, 1e-5 m and 1e-5 m/s. The live
// comparison (tests/sumo/, `ctest -L sumo`) needs SUMO; this one holds wherever the suite builds.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <map>
#include <numeric>
#include <utility>
#include <sstream>
#include <string>
#include <vector>

#include "traad/integrators/map_step.hpp"
#include "traad/integrators/sumo_euler.hpp"
#include "traad/models/krauss.hpp"
#include "traad/models/sumo_idm.hpp"
#include "traad/road/ring_road.hpp"
#include "traad/sim/simulation.hpp"

namespace {

constexpr double tolerance = 1e-5;  // m and m/s, as tests/sumo/CMakeLists.txt

// One golden file: its key,value header and its states by step (vehicles in the file's order).
struct Golden {
    std::map<std::string, std::string> keys;
    std::vector<std::string> ids;                               // in the file's order
    std::map<std::size_t, traad::TrafficState<double>> states;  // step -> state, front-most first

    double number(const std::string& key) const {
        const auto it = keys.find(key);
        REQUIRE_MESSAGE(it != keys.end(), "golden file lacks the key " << key);
        return std::stod(it->second);
    }
};

Golden read_golden(const std::string& name) {
    const std::string path = std::string(TRAAD_TESTS_DIR) + "/sumo/golden/" + name + ".csv";
    std::ifstream in(path);
    REQUIRE_MESSAGE(in.good(), "cannot open " << path);
    Golden g;
    std::string line;
    while (std::getline(in, line) && !line.empty()) {
        if (line[0] == '#') continue;
        const auto comma = line.find(',');
        REQUIRE(comma != std::string::npos);
        g.keys[line.substr(0, comma)] = line.substr(comma + 1);
    }
    REQUIRE(std::getline(in, line));
    REQUIRE(line == "t,id,x,v");
    const double dt = g.number("dt");
    std::map<std::string, std::size_t> index;
    while (std::getline(in, line)) {
        std::istringstream row(line);
        std::string t, id, x, v;
        REQUIRE(std::getline(row, t, ','));
        REQUIRE(std::getline(row, id, ','));
        REQUIRE(std::getline(row, x, ','));
        REQUIRE(std::getline(row, v));
        const auto step = static_cast<std::size_t>(std::llround(std::stod(t) / dt));
        if (step == 0) {
            index[id] = g.ids.size();
            g.ids.push_back(id);
        }
        REQUIRE_MESSAGE(index.count(id) == 1, "vehicle " << id << " is not in the initial state");
        auto& s = g.states[step];
        s.x.resize(g.ids.size());
        s.v.resize(g.ids.size());
        s.x[index[id]] = std::stod(x);
        s.v[index[id]] = std::stod(v);
    }
    // traad's order, as traad-sim puts it: front-most (largest initial x) first.
    const auto& start = g.states.at(0);
    std::vector<std::size_t> order(g.ids.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return start.x[a] > start.x[b]; });
    for (auto& [step, s] : g.states) {
        traad::TrafficState<double> sorted(order.size());
        for (std::size_t i = 0; i < order.size(); ++i) {
            sorted.x[i] = s.x[order[i]];
            sorted.v[i] = s.v[order[i]];
        }
        s = std::move(sorted);
    }
    return g;
}

// Runs `sim` to every step of the golden file and compares its state there.
template <class Sim>
void replay(Sim& sim, const Golden& g) {
    const auto steps = static_cast<std::size_t>(g.number("steps"));
    REQUIRE(g.states.size() == steps / static_cast<std::size_t>(g.number("every")) + 1);
    double max_dx = 0.0, max_dv = 0.0;
    for (std::size_t k = 1; k <= steps; ++k) {
        sim.step();
        const auto it = g.states.find(k);
        if (it == g.states.end()) continue;
        REQUIRE(it->second.size() == sim.state().size());
        for (std::size_t i = 0; i < sim.state().size(); ++i) {
            max_dx = std::max(max_dx, std::abs(sim.state().x[i] - it->second.x[i]));
            max_dv = std::max(max_dv, std::abs(sim.state().v[i] - it->second.v[i]));
        }
    }
    CHECK(max_dx <= tolerance);
    CHECK(max_dv <= tolerance);
    MESSAGE("max |x - x_SUMO| = " << max_dx << " m, max |v - v_SUMO| = " << max_dv << " m/s");
}

void check_idm(const std::string& name) {
    const Golden g = read_golden(name);
    REQUIRE(g.keys.at("model") == "idm");
    traad::SumoIdmParameters<> p;
    p.idm.desired_speed = g.number("v0");
    p.idm.time_headway = g.number("T");
    p.idm.max_acceleration = g.number("a");
    p.idm.comfortable_deceleration = g.number("b");
    p.idm.delta = g.number("delta");
    p.idm.min_gap = g.number("s0");
    p.idm.length = g.number("l");
    p.emergency_deceleration = g.number("be");
    p.max_speed = g.number("vmax");
    p.stepping = g.number("stepping");
    traad::Simulation sim{traad::SumoIdm<>{p}, traad::RingRoad{g.number("length")}, traad::SumoEuler{g.number("dt")},
                          g.states.at(0)};
    replay(sim, g);
}

void check_krauss(const std::string& name) {
    const Golden g = read_golden(name);
    REQUIRE(g.keys.at("model") == "krauss");
    auto p = traad::KraussParameters<>::deterministic();
    p.max_acceleration = g.number("a");
    p.deceleration = g.number("b");
    p.emergency_deceleration = g.number("be");
    p.tau = g.number("tau");
    p.min_gap = g.number("s0");
    p.length = g.number("l");
    p.max_speed = g.number("vmax");
    traad::Simulation sim{traad::Krauss<>{p}, traad::RingRoad{g.number("length")}, traad::MapStep{g.number("dt")},
                          g.states.at(0)};
    replay(sim, g);
}

}  // namespace

TEST_CASE("SUMO golden traces: SUMO's IDM (SumoEuler, K = 1 and 4 sub-steps; from rest, moving, dense)") {
    for (const char* name : {"idm_k1", "idm_k4", "idm_k1_moving", "idm_k4_dense_moving"}) {
        CAPTURE(name);
        check_idm(name);
    }
}

TEST_CASE("SUMO golden traces: SUMO's Krauss, sigma = 0 (MapStep; from rest, moving, dense, jammed)") {
    for (const char* name : {"krauss", "krauss_moving", "krauss_dense_moving", "krauss_jammed"}) {
        CAPTURE(name);
        check_krauss(name);
    }
}
