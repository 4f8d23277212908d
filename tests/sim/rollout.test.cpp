// Reverse mode through a rollout (chained VJPs) against forward-mode duals through the same
// rollout, for the initial state and all seven IDM parameters, and against central differences.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/ballistic.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/semi_implicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/objectives/trajectory.hpp>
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

// Objective: Σ over every state of the mean speed, plus the sum of final speeds.
template <class Road>
void check_gradients(const Road& road, const traad::TrafficState<double>& s0, std::size_t steps, double dt,
                     bool floor) {
    auto p = traad::IdmParameters<>::flow_highway();
    p.floor_interaction = floor;
    const std::size_t n = s0.size();
    auto objective_gradient = [&](std::size_t k, const traad::TrafficState<double>&, traad::TrafficState<double>& g) {
        for (std::size_t i = 0; i < n; ++i) g.v[i] += 1.0 / static_cast<double>(n) + (k == steps ? 1.0 : 0.0);
    };
    traad::Rollout rollout{traad::Idm<>{p}, road, traad::ExplicitEuler{dt}};
    rollout.run(s0, steps);
    const auto grad = rollout.gradient_of_sum(objective_gradient);

    // Storing the Jacobians instead of recomputing them gives bit-identical gradients.
    traad::RolloutOptions store;
    store.store_jacobians = true;
    traad::Rollout stored{traad::Idm<>{p}, road, traad::ExplicitEuler{dt}, store};
    stored.run(s0, steps);
    const auto grad_stored = stored.gradient_of_sum(objective_gradient);
    CHECK(grad_stored.initial_state.x == grad.initial_state.x);
    CHECK(grad_stored.initial_state.v == grad.initial_state.v);
    CHECK(grad_stored.parameters == grad.parameters);

    // Forward mode: two state directions u0, u1 and the seven parameters.
    traad::TrafficState<D> s(n), next;
    std::array<traad::TrafficState<double>, 2> u{traad::TrafficState<double>(n), traad::TrafficState<double>(n)};
    for (std::size_t i = 0; i < n; ++i) {
        u[0].x[i] = std::sin(1.0 + static_cast<double>(i));
        u[0].v[i] = std::cos(2.0 * static_cast<double>(i));
        u[1].v[i] = (i % 3 == 0) ? 1.0 : -0.5;
        s.x[i] = D(s0.x[i]);
        s.v[i] = D(s0.v[i]);
        for (int d = 0; d < 2; ++d) {
            s.x[i].d[static_cast<std::size_t>(d)] = u[static_cast<std::size_t>(d)].x[i];
            s.v[i].d[static_cast<std::size_t>(d)] = u[static_cast<std::size_t>(d)].v[i];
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
    for (std::size_t k = 0; k < steps; ++k) {
        euler.advance(idm, road, s, static_cast<double>(k) * dt, next, ws);
        std::swap(s, next);
        objective += mean_speed(s);
    }
    for (const auto& v : s.v) objective += v;

    for (int d = 0; d < 2; ++d) {
        double directional = 0.0;
        for (std::size_t i = 0; i < n; ++i)
            directional += grad.initial_state.x[i] * u[static_cast<std::size_t>(d)].x[i] +
                           grad.initial_state.v[i] * u[static_cast<std::size_t>(d)].v[i];
        const double ref = objective.d[static_cast<std::size_t>(d)];
        CHECK(std::abs(directional - ref) <= 1e-10 * std::max(1.0, std::abs(ref)));
    }
    for (int k = 0; k < 7; ++k) {
        CAPTURE(k);
        const double ref = objective.d[static_cast<std::size_t>(2 + k)];
        CHECK(std::abs(grad.parameters[k] - ref) <= 1e-10 * std::max(1.0, std::abs(ref)));
    }

    // Third opinion on one parameter (the time headway T) by central differences.
    auto objective_at = [&](double headway) {
        auto q = p;
        q.time_headway = headway;
        traad::Rollout r{traad::Idm<>{q}, road, traad::ExplicitEuler{dt}};
        r.run(s0, steps);
        double f = 0.0;
        for (const auto& st : r.states()) f += std::accumulate(st.v.begin(), st.v.end(), 0.0) / static_cast<double>(n);
        return f + std::accumulate(r.states().back().v.begin(), r.states().back().v.end(), 0.0);
    };
    const double h = 1e-6;
    const double fd = (objective_at(p.time_headway + h) - objective_at(p.time_headway - h)) / (2 * h);
    CHECK(std::abs(grad.parameters[1] - fd) <= 1e-5 * std::max(1.0, std::abs(fd)));
}

}  // namespace

TEST_CASE("Rollout VJP gradient = forward-mode dual gradient on the ring (state and parameters)") {
    const traad::RingRoad ring{260.0};
    for (bool floor : {false, true}) {
        auto s0 = ring.evenly_spaced(22, 6.0);
        s0.x[3] += 2.0;
        s0.v[7] = 0.0;  // a standing vehicle
        check_gradients(ring, s0, 200, 0.1, floor);
    }
    // An odd ring, and a single vehicle following itself.
    check_gradients(ring, ring.evenly_spaced(7, 3.0), 100, 0.1, false);
    check_gradients(traad::RingRoad{40.0}, traad::RingRoad{40.0}.evenly_spaced(1, 1.0), 50, 0.1, false);
}

TEST_CASE("Rollout VJP gradient = dual gradient on an open lane behind a braking leader") {
    const traad::OpenLane lane{traad::LeaderProfile{60.0, 1.0, {15.0, 12.0, 6.0, 0.0, 0.0, 3.0, 8.0}}};
    traad::TrafficState<double> s0({40.0, 20.0, 0.0, -20.0}, {15.0, 15.0, 14.0, 15.0});
    check_gradients(lane, s0, 120, 0.05, false);
}

TEST_CASE("Rollout rejects a bad initial state without touching the recorded trajectory") {
    const traad::RingRoad ring{100.0};
    traad::Rollout rollout{traad::Idm<>{}, ring, traad::ExplicitEuler{0.1}};
    rollout.run(ring.evenly_spaced(4, 2.0), 10);
    const auto before = rollout.states().back().x;
    CHECK_THROWS_AS(rollout.run(traad::TrafficState<double>({1.0, 2.0}, {0.0, 0.0}), 10), traad::InvalidArgument);
    CHECK(rollout.steps() == 10);
    CHECK(rollout.states().back().x == before);
    traad::TrafficState<double> wrong(3);
    CHECK_THROWS_AS(rollout.gradient_of_final(wrong), traad::InvalidArgument);
}

TEST_CASE("Rollout VJP gradient = duals = central differences through steps where a vehicle clips") {
    // Vehicle 2 drives at 5 m/s only 0.5 m behind its leader (also at 5 m/s): a = 1 − 1/1296 −
    // ((2 + 5)/0.5)² = −195.0008, so v + a dt = 5 − 19.5 < 0 — it stops from motion in one step,
    // stands clipped (a < 0) while the gap opens, and drives off again.
    const traad::Idm<> idm{};
    const traad::RingRoad ring{100.0};
    auto s0 = ring.evenly_spaced(4, 5.0);
    s0.x[2] = s0.x[1] - 5.5;
    const std::size_t steps = 120;
    const double dt = 0.1;
    traad::Rollout rollout{idm, ring, traad::ExplicitEuler{dt}};
    rollout.run(s0, steps);
    // Count the clipped vehicle-steps, and how close any step comes to the tie (central
    // differences need every v + a dt clearly on one side).
    std::size_t clipped = 0, clipped_from_motion = 0;
    double margin = 1e300;
    traad::Leaders<double> l;
    for (std::size_t k = 0; k < steps; ++k) {
        const auto& s = rollout.states()[k];
        ring.leaders(s, 0.0, l);
        for (std::size_t i = 0; i < s.size(); ++i) {
            const double vn = s.v[i] + idm.acceleration(s.v[i], l.v_lead[i], l.spacing[i] - idm.length()) * dt;
            margin = std::min(margin, std::abs(vn));
            if (vn < 0.0) {
                ++clipped;
                if (s.v[i] > 0.0) ++clipped_from_motion;
                CHECK(rollout.states()[k + 1].v[i] == 0.0);
            }
        }
    }
    CHECK(clipped_from_motion >= 1);
    CHECK(clipped > clipped_from_motion);       // it also stands clipped (v = 0, a < 0) ...
    CHECK(rollout.states().back().v[2] > 0.0);  // ... and drives off again within the rollout
    REQUIRE(margin > 1e-4);
    check_gradients(ring, s0, steps, dt, false);
}

TEST_CASE("Rollout::gradient_of a trajectory objective = forward duals = central differences") {
    // Two of the library's trajectory objectives (objectives/trajectory.hpp): the speed variance
    // at the end, var(s_T), and the time-averaged mean speed, (1/(T dt)) Σ_{k<T} v̄(s_k) dt.
    const traad::RingRoad ring{230.0};
    traad::TrafficState<double> s0 = ring.evenly_spaced(10, 6.0);
    for (std::size_t i = 0; i < s0.size(); ++i) s0.v[i] += 0.8 * std::sin(1.7 * static_cast<double>(i));
    const std::size_t steps = 120;
    const double dt = 0.1;
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    const traad::SpeedVarianceObjective variance = traad::SpeedVarianceObjective::at_end();
    const traad::MeanSpeedObjective mean = traad::MeanSpeedObjective::time_averaged(steps * dt);
    traad::Rollout rollout{idm, ring, traad::ExplicitEuler{dt}};
    rollout.run(s0, steps);
    const auto g_var = rollout.gradient_of(variance);
    const auto g_mean = rollout.gradient_of(mean);

    // Forward mode along one direction u of the initial state.
    using D1 = traad::Dual<double, 1>;
    traad::TrafficState<D1> s(s0.size()), next;
    traad::TrafficState<double> u(s0.size());
    for (std::size_t i = 0; i < s0.size(); ++i) {
        u.x[i] = std::cos(0.3 * static_cast<double>(i));
        u.v[i] = (i % 2 == 0) ? 0.7 : -0.4;
        s.x[i] = D1(s0.x[i], {u.x[i]});
        s.v[i] = D1(s0.v[i], {u.v[i]});
    }
    const auto mean_of = [](const traad::TrafficState<D1>& st) {
        D1 m(0.0);
        for (const auto& v : st.v) m += v;
        return m / static_cast<double>(st.size());
    };
    const auto variance_of = [&](const traad::TrafficState<D1>& st) {
        const D1 m = mean_of(st);
        D1 sum(0.0);
        for (const auto& v : st.v) sum += (v - m) * (v - m);
        return sum / static_cast<double>(st.size());
    };
    const traad::ExplicitEuler euler{dt};
    traad::Leaders<D1> ws;
    D1 integral(0.0);
    for (std::size_t k = 0; k < steps; ++k) {
        integral += mean_of(s);
        euler.advance(idm, ring, s, static_cast<double>(k) * dt, next, ws);
        std::swap(s, next);
    }
    const D1 mean_dual = integral * dt / (steps * dt), var_dual = variance_of(s);
    CHECK(rollout.objective_value(variance) == doctest::Approx(var_dual.v).epsilon(1e-13));
    CHECK(rollout.objective_value(mean) == doctest::Approx(mean_dual.v).epsilon(1e-13));
    const auto directional = [&](const traad::RolloutGradient& g) {
        double d = 0.0;
        for (std::size_t i = 0; i < s0.size(); ++i) d += g.initial_state.x[i] * u.x[i] + g.initial_state.v[i] * u.v[i];
        return d;
    };
    CHECK(directional(g_var) == doctest::Approx(var_dual.d[0]).epsilon(1e-10));
    CHECK(directional(g_mean) == doctest::Approx(mean_dual.d[0]).epsilon(1e-10));
    CHECK(std::abs(var_dual.d[0]) > 1e-3);
    CHECK(std::abs(mean_dual.d[0]) > 1e-3);

    // Central differences on the speed of vehicle 3.
    const auto value_at = [&](double v3, const auto& objective) {
        traad::TrafficState<double> p = s0;
        p.v[3] = v3;
        traad::Rollout r{idm, ring, traad::ExplicitEuler{dt}};
        r.run(p, steps);
        return r.objective_value(objective);
    };
    const double h = 1e-6;
    CHECK(g_var.initial_state.v[3] ==
          doctest::Approx((value_at(s0.v[3] + h, variance) - value_at(s0.v[3] - h, variance)) / (2 * h)).epsilon(1e-5));
    CHECK(g_mean.initial_state.v[3] ==
          doctest::Approx((value_at(s0.v[3] + h, mean) - value_at(s0.v[3] - h, mean)) / (2 * h)).epsilon(1e-5));
}

TEST_CASE("A Rollout takes a Jacobian policy: every policy gives Analytic's state gradient") {
    const traad::RingRoad ring{230.0};
    traad::TrafficState<double> s0 = ring.evenly_spaced(9, 5.0);
    for (std::size_t i = 0; i < s0.size(); ++i) s0.v[i] += 0.6 * std::cos(2.3 * static_cast<double>(i));
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    const traad::ExplicitEuler euler{0.1};
    const auto objective = traad::SpeedVarianceObjective::at_end();
    traad::RolloutOptions state_only;
    state_only.parameter_gradient = false;
    traad::Rollout analytic{idm, ring, euler, state_only};
    analytic.run(s0, 80);
    const auto reference = analytic.gradient_of(objective);
    const auto agrees = [&](const traad::RolloutGradient& g, double tolerance) {
        double worst = 0.0;
        for (std::size_t i = 0; i < s0.size(); ++i) {
            worst = std::max(worst, std::abs(g.initial_state.x[i] - reference.initial_state.x[i]));
            worst = std::max(worst, std::abs(g.initial_state.v[i] - reference.initial_state.v[i]));
        }
        return worst <= tolerance;
    };
    traad::Rollout dual{idm, ring, euler, state_only, traad::jacobian::Dual{}};
    dual.run(s0, 80);
    CHECK(agrees(dual.gradient_of(objective), 1e-12));
    traad::RolloutOptions stored = state_only;
    stored.store_jacobians = true;
    traad::Rollout coloured{idm, ring, euler, stored, traad::jacobian::ColouredDual{}};
    coloured.run(s0, 80);
    CHECK(agrees(coloured.gradient_of(objective), 1e-12));
    traad::Rollout differences{idm, ring, euler, state_only, traad::jacobian::FiniteDifference{}};
    differences.run(s0, 80);
    CHECK(agrees(differences.gradient_of(objective), 1e-5));
    // Only Analytic gives the parameter Jacobians.
    CHECK_THROWS_WITH_AS((traad::Rollout{idm, ring, euler, traad::RolloutOptions{}, traad::jacobian::Dual{}}),
                         doctest::Contains("parameter_gradient"), traad::InvalidArgument);
}

TEST_CASE("Without parameter gradients a chain road's backward pass applies J_k without forming it, in the stored bits") {
    // The recomputing rollout then takes SingleStage::transpose_step (transpose_step_in_parts for
    // gradient_of_final); storing the Jacobians takes StepJacobian::apply_transpose. Both, and the
    // run with parameter gradients, agree.
    const auto check = [](const auto& road, const auto& integrator, const traad::TrafficState<double>& s0) {
        const std::size_t n = s0.size(), steps = 60;
        auto objective_gradient = [&](std::size_t k, const traad::TrafficState<double>& s,
                                      traad::TrafficState<double>& g) {
            for (std::size_t i = 0; i < n; ++i) {
                g.v[i] += (k == steps ? 1.0 : 0.01);
                g.x[i] += 1e-3 * std::sin(s.x[i]);
            }
        };
        traad::RolloutOptions fused, stored, with_parameters;
        fused.parameter_gradient = stored.parameter_gradient = false;
        stored.store_jacobians = true;
        const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
        traad::Rollout a{idm, road, integrator, fused};
        traad::Rollout b{idm, road, integrator, stored};
        traad::Rollout c{idm, road, integrator, with_parameters};
        for (auto* r : {&a, &b, &c}) r->run(s0, steps);
        const auto same_bits = [](const traad::RolloutGradient& p, const traad::RolloutGradient& q) {
            return p.initial_state.x == q.initial_state.x && p.initial_state.v == q.initial_state.v;
        };
        const auto ga = a.gradient_of_sum(objective_gradient);
        const auto gb = b.gradient_of_sum(objective_gradient);
        const auto gc = c.gradient_of_sum(objective_gradient);
        CHECK(same_bits(ga, gb));
        CHECK(same_bits(ga, gc));
        CHECK(ga.parameters.cwiseAbs().maxCoeff() == 0.0);
        CHECK(gc.parameters.cwiseAbs().maxCoeff() > 0.0);
        // The gradient of the final state alone carries λ in two parts (transpose_step_in_parts).
        traad::TrafficState<double> g_final(n);
        for (std::size_t i = 0; i < n; ++i) {
            g_final.x[i] = 0.1 * std::cos(static_cast<double>(i));
            g_final.v[i] = 1.0 + 0.01 * static_cast<double>(i);
        }
        const auto fa = a.gradient_of_final(g_final);
        CHECK(same_bits(fa, b.gradient_of_final(g_final)));
        CHECK(same_bits(fa, c.gradient_of_final(g_final)));
        CHECK(fa.parameters.cwiseAbs().maxCoeff() == 0.0);
        CHECK(fa.initial_state.v != gb.initial_state.v);  // a different objective, not a stale λ
    };
    for (const std::size_t n : {std::size_t{1}, std::size_t{7}, std::size_t{22}}) {
        CAPTURE(n);
        const traad::RingRoad ring{15.0 * static_cast<double>(n)};
        auto s0 = ring.evenly_spaced(n, 6.0);
        if (n > 1) s0.x[1] -= 3.0;  // a wave
        check(ring, traad::ExplicitEuler{0.1}, s0);
        check(ring, traad::SemiImplicitEuler{0.1}, s0);
        const traad::OpenLane led{traad::LeaderProfile{s0.x[0] + 20.0, 1.0, {6.0, 4.0, 8.0, 5.0}}};
        check(led, traad::Ballistic{0.1}, s0);
    }
}
