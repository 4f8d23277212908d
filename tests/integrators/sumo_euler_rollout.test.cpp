// SumoEuler with SumoIdm (see sumo_euler.test.cpp): Rollout gradients (state and the seven IDM
// parameters) against forward-mode duals through the same rollout, with 1 and 4 sub-steps, on
// the ring and the figure-eight. A file of its own for compile time.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/models/sumo_idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/rollout.hpp>

#include "support/sumo_parameters.hpp"

namespace {

using traad::SumoEuler;
using traad::SumoIdm;
using traad::SumoIdmParameters;
using traad::TrafficState;

using traad::test::flow_with;

constexpr int kDirections = 9;
using D = traad::Dual<double, kDirections>;

template <class Road>
void check_rollout(const Road& road, const TrafficState<double>& s0, std::size_t steps, double stepping,
                   bool libm_power = false) {
    const double dt = 0.1;
    auto p = flow_with(stepping);
    p.libm_power = libm_power;
    const std::size_t n = s0.size();
    traad::RolloutOptions store;  // keep J_k: the test compares their leader graphs step by step
    store.store_jacobians = true;
    traad::Rollout rollout{SumoIdm<>{p}, road, SumoEuler{dt}, store};
    rollout.run(s0, steps);
    const auto grad = rollout.gradient_of_sum(
        [&](std::size_t k, const TrafficState<double>&, TrafficState<double>& g) {
            for (std::size_t i = 0; i < n; ++i) {
                g.v[i] += 1.0 / static_cast<double>(n);
                if (k == steps) g.x[i] += 1.0;
            }
        });

    SumoIdmParameters<D> q;
    q.idm.desired_speed = traad::seed<kDirections>(p.idm.desired_speed, 2);
    q.idm.time_headway = traad::seed<kDirections>(p.idm.time_headway, 3);
    q.idm.max_acceleration = traad::seed<kDirections>(p.idm.max_acceleration, 4);
    q.idm.comfortable_deceleration = traad::seed<kDirections>(p.idm.comfortable_deceleration, 5);
    q.idm.delta = traad::seed<kDirections>(p.idm.delta, 6);
    q.idm.min_gap = traad::seed<kDirections>(p.idm.min_gap, 7);
    q.idm.length = traad::seed<kDirections>(p.idm.length, 8);
    q.emergency_deceleration = p.emergency_deceleration;
    q.max_speed = p.max_speed;
    q.stepping = p.stepping;
    q.libm_power = p.libm_power;
    const SumoIdm<D> model{q};

    std::array<TrafficState<double>, 2> u{TrafficState<double>(n), TrafficState<double>(n)};
    TrafficState<D> s(n), next;
    for (std::size_t i = 0; i < n; ++i) {
        u[0].x[i] = std::sin(1.0 + static_cast<double>(i));
        u[0].v[i] = std::cos(2.0 * static_cast<double>(i));
        u[1].v[i] = (i % 3 == 0) ? 1.0 : -0.5;
        s.x[i] = D(s0.x[i]);
        s.v[i] = D(s0.v[i]);
        for (std::size_t d = 0; d < 2; ++d) {
            s.x[i].d[d] = u[d].x[i];
            s.v[i].d[d] = u[d].v[i];
        }
    }
    traad::Leaders<D> ws;
    auto mean_speed = [&](const TrafficState<D>& st) {
        D m{};
        for (const auto& v : st.v) m += v;
        return m / static_cast<double>(n);
    };
    D objective = mean_speed(s);
    for (std::size_t k = 0; k < steps; ++k) {
        SumoEuler{dt}.advance(model, road, s, rollout.time(k), next, ws);
        road.leaders(s, rollout.time(k), ws);  // the step's scratch (a chain road leaves it unfilled)
        REQUIRE(ws.index == rollout.jacobians()[k].leader);
        std::swap(s, next);
        objective += mean_speed(s);
    }
    for (const auto& x : s.x) objective += x;
    for (std::size_t d = 0; d < 2; ++d) {
        double directional = 0.0;
        for (std::size_t i = 0; i < n; ++i)
            directional += grad.initial_state.x[i] * u[d].x[i] + grad.initial_state.v[i] * u[d].v[i];
        CHECK(std::abs(directional - objective.d[d]) <= 1e-10 * std::max(1.0, std::abs(objective.d[d])));
    }
    for (int k = 0; k < 7; ++k) {
        CAPTURE(k);
        const double ref = objective.d[static_cast<std::size_t>(2 + k)];
        CHECK(std::abs(grad.parameters[k] - ref) <= 1e-10 * std::max(1.0, std::abs(ref)));
    }
}

}  // namespace

TEST_CASE("Rollout VJP gradient = forward-mode duals with SumoEuler, on the ring and the figure-eight") {
    const traad::RingRoad ring{260.0};
    for (double stepping : {0.25, 0.025}) {
        CAPTURE(stepping);
        auto s0 = ring.evenly_spaced(22, 0.0);
        for (std::size_t i = 0; i < s0.size(); ++i) s0.x[i] += 0.3 * std::sin(static_cast<double>(i));
        check_rollout(ring, s0, 300, stepping);
        const traad::FigureEight road;
        auto f0 = road.evenly_spaced(14, 2.0);
        for (std::size_t i = 0; i < f0.size(); ++i) f0.x[i] += 0.4 * std::sin(1.7 * static_cast<double>(i));
        check_rollout(road, f0, 300, stepping);
        check_rollout(ring, s0, 300, stepping, true);  // std::pow's power
    }
}
