// Which IDM parameter moves the mean speed and the stop-and-go wave amplitude most?
//
// 22 IDM vehicles on the Sugiyama ring (260 m) start in equilibrium with vehicle 0 moved 1 m
// forward; over the next T = 240 s the uniform flow breaks up into a growing wave (the smooth
// model starts to reverse at about 316 s, which CVODES would report). For two objectives
//
//     mean speed      Φ_v = (1/T) ∫_0^T v̄ dt                    (m/s)
//     wave amplitude  Φ_w = var(v(T)) = (1/N) Σ (v_i(T) − v̄(T))²   (m²/s²)
//
// it prints dΦ/dθ for the seven IDM parameters from forward sensitivities (CVodeSensInit, 7
// directions) and from the adjoint method (one backward solve for all of them), their relative
// difference, and the elasticity (θ/Φ) dΦ/dθ — the % change of Φ per % change of θ, which makes
// parameters with different units comparable. The adjoint also gives every vehicle's own
// sensitivity; the vehicles whose own time headway matters most are listed.
//
// Writes out/parameter_sensitivity.csv (objective, parameter, value, forward, adjoint,
// relative_difference, elasticity) and out/parameter_sensitivity_vehicles.csv (vehicle,
// d wave amplitude / d own T). `--smoke` uses T = 60 s.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string_view>
#include <vector>

#include <traad/integrators/cvodes.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/ring_road.hpp>

namespace {

constexpr std::array<const char*, 7> kNames{"v0 (desired speed)", "T (time headway)",  "a (max acceleration)",
                                            "b (comfortable decel.)", "delta (exponent)", "s0 (minimum gap)",
                                            "l (vehicle length)"};
constexpr std::array<const char*, 7> kKeys{"v0", "T", "a", "b", "delta", "s0", "l"};

struct Row {
    double forward, adjoint;
};

}  // namespace

int main(int argc, char** argv) {
    const bool smoke = argc > 1 && std::string_view(argv[1]) == "--smoke";
    const double horizon = smoke ? 60.0 : 240.0;  // s
    const std::size_t vehicles = 22;

    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    const auto& p = idm.parameters();
    const std::array<double, 7> theta{p.desired_speed, p.time_headway,  p.max_acceleration, p.comfortable_deceleration,
                                      p.delta,         p.min_gap,       p.length};
    auto initial = ring.evenly_spaced(vehicles, idm.equilibrium_speed(ring.length() / vehicles - idm.length()));
    initial.x[0] += 1.0;

    traad::CvodesOptions options;
    options.rtol = options.atol = 1e-9;
    traad::Cvodes cvodes{idm, ring, options};

    const auto mean_speed = traad::MeanSpeedObjective::time_averaged(horizon);
    const auto amplitude = traad::SpeedVarianceObjective::at_end();
    const auto all = traad::SensitivityDirections::all_parameters(7);

    const auto fwd_v = cvodes.forward_gradient(initial, 0.0, horizon, all, mean_speed);
    const auto adj_v = cvodes.adjoint_gradient(initial, 0.0, horizon, mean_speed);
    const auto fwd_w = cvodes.forward_gradient(initial, 0.0, horizon, all, amplitude);
    const auto adj_w = cvodes.adjoint_gradient(initial, 0.0, horizon, amplitude, /*per_vehicle_parameters=*/true);

    std::printf("22 IDM vehicles on a 260 m ring, vehicle 0 moved 1 m, horizon %.0f s, CVODES BDF rtol = atol = 1e-9\n",
                horizon);
    std::printf("mean speed Phi_v = %.6f m/s, wave amplitude Phi_w = var v(T) = %.6f m^2/s^2 (std %.4f m/s)\n\n",
                adj_v.objective, adj_w.objective, std::sqrt(adj_w.objective));

    std::filesystem::create_directories("out");
    std::ofstream csv("out/parameter_sensitivity.csv");
    csv << "objective,parameter,value,forward,adjoint,relative_difference,elasticity\n";
    csv.precision(12);

    auto table = [&](const char* title, const char* key, const traad::ForwardGradient& f, const traad::AdjointGradient& a) {
        std::printf("%s\n", title);
        std::printf("  %-24s %10s %16s %16s %10s %12s\n", "parameter", "value", "forward dPhi/dp", "adjoint dPhi/dp",
                    "rel. diff", "elasticity");
        std::size_t top = 0;
        std::array<double, 7> elasticity{};
        for (std::size_t k = 0; k < 7; ++k) {
            const auto ki = static_cast<Eigen::Index>(k);
            const double fw = f.gradient[ki], ad = a.parameters[ki];
            const double rel = std::abs(fw - ad) / std::max(std::abs(fw), 1e-300);
            elasticity[k] = theta[k] / a.objective * ad;
            if (std::abs(elasticity[k]) > std::abs(elasticity[top])) top = k;
            std::printf("  %-24s %10.4g %16.8e %16.8e %10.1e %12.4f\n", kNames[k], theta[k], fw, ad, rel, elasticity[k]);
            csv << key << ',' << kKeys[k] << ',' << theta[k] << ',' << fw << ',' << ad << ',' << rel << ','
                << elasticity[k] << '\n';
        }
        std::printf("  -> %s moves it most: +1%% in it changes the objective by %+.3f%%\n\n", kNames[top], elasticity[top]);
    };
    table("Mean speed (time-averaged over the horizon)", "mean_speed", fwd_v, adj_v);
    table("Wave amplitude (speed variance at the end)", "wave_amplitude", fwd_w, adj_w);

    // Every vehicle's own time headway, from the same adjoint solve.
    const Eigen::Index T = static_cast<Eigen::Index>(traad::IdmParameter::time_headway);
    std::vector<std::size_t> order(vehicles);
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) {
        return std::abs(adj_w.vehicle_parameters(static_cast<Eigen::Index>(i), T)) >
               std::abs(adj_w.vehicle_parameters(static_cast<Eigen::Index>(j), T));
    });
    std::printf("Vehicles whose own time headway moves the wave amplitude most (adjoint, d var / d T_i):\n");
    for (std::size_t k = 0; k < 5; ++k)
        std::printf("  vehicle %2zu  %+.6e m^2/s^3\n", order[k], adj_w.vehicle_parameters(static_cast<Eigen::Index>(order[k]), T));
    std::ofstream per_vehicle("out/parameter_sensitivity_vehicles.csv");
    per_vehicle << "vehicle,d_wave_amplitude_d_own_T\n";
    per_vehicle.precision(12);
    for (std::size_t i = 0; i < vehicles; ++i)
        per_vehicle << i << ',' << adj_w.vehicle_parameters(static_cast<Eigen::Index>(i), T) << '\n';

    std::printf("\nwork: forward sensitivities %ld + %ld steps, adjoint %ld forward + %ld backward steps\n",
                fwd_v.solution.stats.steps, fwd_w.solution.stats.steps, adj_w.forward.steps, adj_w.backward.steps);
    std::printf("wrote out/parameter_sensitivity.csv and out/parameter_sensitivity_vehicles.csv\n");
    return 0;
}
