// Convergence study of the IDM integrators: explicit Euler, semi-implicit Euler, ballistic and
// RK4 on a smooth scenario, against RK4 with a 16 times smaller step than the finest one.
//
// Scenario: 10 IDM vehicles (FLOW's highway parameters) on a 250 m ring, started at the
// equilibrium speed with vehicle 0 moved 4 m forward and vehicle 3 at 80 % of that speed,
// run for 20 s. Speeds stay far from 0 (the minimum is printed), so no scheme clips or stops:
// the errors show each scheme's order. For each dt the table gives the largest position and
// speed error at t = 20 s over the vehicles, and the observed order log2(e(2 dt) / e(dt)).
//
// Prints the table of docs/integrators.md; `--smoke` runs the three coarsest steps only.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <string_view>
#include <vector>

#include <traad/core/state.hpp>
#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/rk4.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>

namespace {

constexpr double kHorizon = 20.0;  // s

struct Run {
    traad::TrafficState<double> final_state;
    double min_speed;
};

template <class Integrator>
Run simulate(const Integrator& integrator) {
    const traad::RingRoad ring{250.0};
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(10, idm.equilibrium_speed(250.0 / 10.0 - idm.length()));
    s.x[0] += 4.0;
    s.v[3] *= 0.8;
    traad::Simulation sim{idm, ring, integrator, s};
    double min_speed = 1e300;
    const auto steps = static_cast<std::size_t>(std::llround(kHorizon / integrator.dt()));
    sim.run(steps, [&](const traad::TrafficState<double>& st, double) {
        min_speed = std::min(min_speed, *std::min_element(st.v.begin(), st.v.end()));
    });
    return {sim.state(), min_speed};
}

struct Error {
    double position, speed;
};

Error error_of(const traad::TrafficState<double>& s, const traad::TrafficState<double>& ref) {
    Error e{0.0, 0.0};
    for (std::size_t i = 0; i < s.size(); ++i) {
        e.position = std::max(e.position, std::abs(s.x[i] - ref.x[i]));
        e.speed = std::max(e.speed, std::abs(s.v[i] - ref.v[i]));
    }
    return e;
}

template <class Integrator>
double study(const char* name, const std::vector<double>& dts, const traad::TrafficState<double>& ref) {
    double min_speed = 1e300;
    Error previous{0.0, 0.0};
    for (std::size_t k = 0; k < dts.size(); ++k) {
        const Run run = simulate(Integrator{dts[k]});
        min_speed = std::min(min_speed, run.min_speed);
        const Error e = error_of(run.final_state, ref);
        if (k == 0)
            std::printf("| %-18s | %6.4f | %10.3e |       | %10.3e |       |\n", name, dts[k], e.position, e.speed);
        else
            std::printf("| %-18s | %6.4f | %10.3e | %5.2f | %10.3e | %5.2f |\n", name, dts[k], e.position,
                        std::log2(previous.position / e.position), e.speed, std::log2(previous.speed / e.speed));
        previous = e;
    }
    return min_speed;
}

}  // namespace

int main(int argc, char** argv) {
    const bool smoke = argc > 1 && std::string_view(argv[1]) == "--smoke";
    std::vector<double> dts{0.4, 0.2, 0.1, 0.05, 0.025};
    if (smoke) dts.resize(3);
    const double dt_ref = dts.back() / 16.0;
    const Run reference = simulate(traad::Rk4{dt_ref});

    std::printf("10 IDM vehicles on a 250 m ring, t = %.0f s; reference: RK4 with dt = %g s\n\n", kHorizon, dt_ref);
    std::printf("| scheme             | dt [s] | position error [m] | order | speed error [m/s] | order |\n");
    std::printf("|--------------------|--------|------------|-------|------------|-------|\n");
    double min_speed = reference.min_speed;
    min_speed = std::min(min_speed, study<traad::ExplicitEuler>("ExplicitEuler", dts, reference.final_state));
    min_speed = std::min(min_speed, study<traad::SemiImplicitEuler>("SemiImplicitEuler", dts, reference.final_state));
    min_speed = std::min(min_speed, study<traad::Ballistic>("Ballistic", dts, reference.final_state));
    min_speed = std::min(min_speed, study<traad::Rk4>("Rk4", dts, reference.final_state));
    std::printf("\nsmallest speed in any run: %.3f m/s (no clipping, no stops)\n", min_speed);
    return min_speed > 0.0 ? 0 : 1;
}
