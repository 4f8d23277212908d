// Reverse mode through a figure-eight rollout, where the effective leaders (real, projected,
// stop line) change from step to step: the chained-VJP gradient with respect to the initial
// state and the seven IDM parameters equals forward-mode duals pushed through the same rollout.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/sim/rollout.hpp>

namespace {

constexpr int kDirections = 9;  // 2 state directions + 7 parameters
using D = traad::Dual<double, kDirections>;

traad::IdmParameters<D> seeded(const traad::IdmParameters<>& p) {
    traad::IdmParameters<D> d;
    d.desired_speed = traad::seed<kDirections>(p.desired_speed, 2);
    d.time_headway = traad::seed<kDirections>(p.time_headway, 3);
    d.max_acceleration = traad::seed<kDirections>(p.max_acceleration, 4);
    d.comfortable_deceleration = traad::seed<kDirections>(p.comfortable_deceleration, 5);
    d.delta = traad::seed<kDirections>(p.delta, 6);
    d.min_gap = traad::seed<kDirections>(p.min_gap, 7);
    d.length = traad::seed<kDirections>(p.length, 8);
    d.floor_interaction = p.floor_interaction;
    return d;
}

// Objective: Σ over every state of the mean speed, plus the sum of the final positions.
void check_gradients(const traad::FigureEight& road, const traad::TrafficState<double>& s0, std::size_t steps,
                     bool floor) {
    const double dt = 0.1;
    auto p = traad::IdmParameters<>::flow_highway();
    p.floor_interaction = floor;
    const std::size_t n = s0.size();
    traad::RolloutOptions store;  // keep J_k: the test compares their leader graphs step by step
    store.store_jacobians = true;
    traad::Rollout rollout{traad::Idm<>{p}, road, traad::ExplicitEuler{dt}, store};
    rollout.run(s0, steps);
    const auto grad = rollout.gradient_of_sum(
        [&](std::size_t k, const traad::TrafficState<double>&, traad::TrafficState<double>& g) {
            for (std::size_t i = 0; i < n; ++i) {
                g.v[i] += 1.0 / static_cast<double>(n);
                if (k == steps) g.x[i] += 1.0;
            }
        });

    traad::TrafficState<D> s(n), next;
    std::array<traad::TrafficState<double>, 2> u{traad::TrafficState<double>(n), traad::TrafficState<double>(n)};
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
    const traad::Idm<D> idm{seeded(p)};
    const traad::ExplicitEuler euler{dt};
    traad::Leaders<D> ws;
    auto mean_speed = [&](const traad::TrafficState<D>& st) {
        D m{};
        for (const auto& v : st.v) m += v;
        return m / static_cast<double>(n);
    };
    D objective = mean_speed(s);
    std::size_t graph_changes = 0, virtual_rows = 0;
    for (std::size_t k = 0; k < steps; ++k) {
        euler.advance(idm, road, s, rollout.time(k), next, ws);
        // The dual rollout takes the same leaders as the recorded one, step by step.
        REQUIRE(ws.index == rollout.jacobians()[k].leader);
        if (k > 0 && rollout.jacobians()[k].leader != rollout.jacobians()[k - 1].leader) ++graph_changes;
        for (std::size_t i = 0; i < n; ++i)
            virtual_rows += ws.index[i] != static_cast<int>(i == 0 ? n - 1 : i - 1);
        std::swap(s, next);
        objective += mean_speed(s);
    }
    for (const auto& x : s.x) objective += x;
    MESSAGE(steps << " steps: " << graph_changes << " leader-graph changes, " << virtual_rows
                  << " rows with a virtual leader or a stop line");
    CHECK(graph_changes >= 10);
    CHECK(virtual_rows > 0);

    for (std::size_t d = 0; d < 2; ++d) {
        double directional = 0.0;
        for (std::size_t i = 0; i < n; ++i)
            directional += grad.initial_state.x[i] * u[d].x[i] + grad.initial_state.v[i] * u[d].v[i];
        const double ref = objective.d[d];
        CHECK(std::abs(directional - ref) <= 1e-10 * std::max(1.0, std::abs(ref)));
    }
    for (int k = 0; k < 7; ++k) {
        CAPTURE(k);
        const double ref = objective.d[static_cast<std::size_t>(2 + k)];
        CHECK(std::abs(grad.parameters[k] - ref) <= 1e-10 * std::max(1.0, std::abs(ref)));
    }
}

}  // namespace

TEST_CASE("Rollout VJP gradient = forward-mode dual gradient on the figure-eight, leaders changing") {
    const traad::FigureEight road;
    for (bool floor : {false, true}) {
        CAPTURE(floor);
        auto s0 = road.evenly_spaced(14, 0.0);
        for (std::size_t i = 0; i < s0.size(); ++i) s0.x[i] += 0.4 * std::sin(1.7 * static_cast<double>(i));
        check_gradients(road, s0, 400, floor);
    }
    auto moving = road.evenly_spaced(9, 6.0);
    moving.v[4] = 0.0;
    check_gradients(road, moving, 300, false);
}
