#pragma once
// Random but valid traffic states for tests: ordered positions, positive gaps, speeds in a
// range, some vehicles standing still, and (optionally) some vehicles whose Euler step is
// clearly clipped. States are kept away from the clip's kink so finite differences are valid.

#include <cmath>
#include <cstddef>
#include <random>
#include <vector>

#include <traad/core/state.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

namespace traad::test {

struct Scenario {
    TrafficState<double> state;
    double ring_length;  // the length that closes the ring with the drawn seam gap, m
};

// N vehicles with bumper-to-bumper gaps uniform in [gap_min, gap_max] (m), speeds uniform in
// [0, v_max] (m/s), about one in `standing_every` vehicles at speed 0.
inline Scenario random_scenario(std::size_t n, unsigned seed, double length = 5.0, double gap_min = 1.0,
                                double gap_max = 40.0, double v_max = 25.0, std::size_t standing_every = 5) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> gap(gap_min, gap_max), speed(0.0, v_max);
    Scenario sc{TrafficState<double>(n), 0.0};
    double x = 1000.0;
    for (std::size_t i = 0; i < n; ++i) {
        sc.state.x[i] = x;
        sc.state.v[i] = (standing_every > 0 && i % standing_every == standing_every - 1) ? 0.0 : speed(rng);
        x -= length + gap(rng);
    }
    // The seam: the ring closes with one more drawn gap behind the last vehicle.
    sc.ring_length = sc.state.x[0] - x;
    return sc;
}

// Moves every speed whose Euler step v + a dt (any ODE model) lands within `margin` of the clip at 0 away from
// it, so the kink is never inside a finite-difference stencil. Returns how many steps are
// clipped (v + a dt < 0) after the adjustment.
template <class Road, class Model>
std::size_t keep_away_from_clip(TrafficState<double>& s, const Road& road, const Model& model, double dt,
                                double margin = 1e-3) {
    Leaders<double> l;
    std::size_t clipped = 0;
    for (int sweep = 0; sweep < 20; ++sweep) {
        road.leaders(s, 0.0, l);
        bool changed = false;
        clipped = 0;
        for (std::size_t i = 0; i < s.size(); ++i) {
            const double a = model.with_kernel(
                [&](const auto& k) { return k.acceleration(s.v[i], l.v_lead[i], l.spacing[i] - k.length); });
            const double vn = s.v[i] + a * dt;
            if (std::abs(vn) < margin) {
                s.v[i] += 4.0 * margin;
                changed = true;
            }
            if (vn < 0.0) ++clipped;
        }
        if (!changed) break;
    }
    return clipped;
}

// Largest absolute entry of a matrix, at least 1 (the scale for relative comparisons).
template <class M>
double scale_of(const M& m) {
    return std::max(1.0, m.cwiseAbs().maxCoeff());
}

// A led lane whose leader brakes to a stop and pulls away again, and four followers on it
// (the CVODES tests: events, sensitivities through the stop).
inline OpenLane braking_lane() {
    return OpenLane{LeaderProfile{60.0, 1.0, {15.0, 12.0, 6.0, 0.0, 0.0, 3.0, 8.0}}};
}
inline TrafficState<double> braking_lane_start() {
    return TrafficState<double>({40.0, 20.0, 0.0, -20.0}, {15.0, 15.0, 14.0, 15.0});
}

}  // namespace traad::test
