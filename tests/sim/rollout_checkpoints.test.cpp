// A checkpointed Rollout (RolloutOptions::checkpoint_interval) against the one that stores every
// state: the same states, objective values and gradients bit for bit, for intervals that divide
// T, that do not, of 1 and beyond T, with parameters and with Krauss's dawdling (stochastic,
// recomputed by its draws' keys); its memory; and its bad inputs and failed runs.

#include <doctest/doctest.h>

#include <cstddef>
#include <stdexcept>
#include <vector>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/integrators/map_step.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/krauss.hpp>
#include <traad/objectives/trajectory.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/rollout.hpp>

namespace {

traad::TrafficState<double> perturbed_ring(const traad::RingRoad& ring, std::size_t n) {
    auto s = ring.evenly_spaced(n, 4.0);
    s.x[3] += 2.0;
    s.v[5] += 1.0;
    return s;
}

// Φ = Σ_k (k + 1)/T · mean_i v_i(k) + Σ_i x_i(T)/100: every state carries its own weight.
template <class R>
traad::RolloutGradient weighted_sum_gradient(const R& rollout) {
    const double T = static_cast<double>(rollout.steps());
    return rollout.gradient_of_sum([&](std::size_t k, const traad::TrafficState<double>& s, traad::TrafficState<double>& g) {
        const double n = static_cast<double>(s.size());
        for (std::size_t i = 0; i < s.size(); ++i) {
            g.v[i] += (static_cast<double>(k) + 1.0) / (T + 1.0) / n;
            if (static_cast<double>(k) == T) g.x[i] += 0.01;
        }
    });
}

void check_same(const traad::RolloutGradient& a, const traad::RolloutGradient& b) {
    CHECK(a.initial_state.x == b.initial_state.x);
    CHECK(a.initial_state.v == b.initial_state.v);
    CHECK(a.parameters == b.parameters);
}

// Every interval against the stored states, on `model` through `integrator`.
template <class Model, class Integrator>
void check_intervals(const Model& model, const Integrator& integrator, std::size_t steps, bool parameters) {
    const traad::RingRoad ring{260.0};
    const auto s0 = perturbed_ring(ring, 22);
    traad::RolloutOptions plain;
    plain.parameter_gradient = parameters;
    traad::Rollout full{model, ring, integrator, plain};
    full.run(s0, steps, 3.0);
    const auto expected = weighted_sum_gradient(full);
    traad::TrafficState<double> g(22);
    for (auto& w : g.v) w = 1.0;
    const auto expected_final = full.gradient_of_final(g);
    const traad::SpeedVarianceObjective objective{0.5, 1.0};
    const double expected_value = full.objective_value(objective);
    const auto expected_objective = full.gradient_of(objective);

    const std::size_t root = traad::RolloutOptions::square_root_interval(steps);
    for (const std::size_t c : std::vector<std::size_t>{1, 2, 3, 7, root, steps, steps + 5}) {
        if (c == 0) continue;
        CAPTURE(c);
        traad::RolloutOptions options = plain;
        options.checkpoint_interval = c;
        traad::Rollout checkpointed{model, ring, integrator, options};
        checkpointed.run(s0, steps, 3.0);
        REQUIRE(checkpointed.steps() == steps);
        CHECK(checkpointed.states().size() == (steps + c - 1) / c);
        CHECK(checkpointed.final_state().x == full.final_state().x);
        CHECK(checkpointed.final_state().v == full.final_state().v);
        for (const std::size_t k : {std::size_t{0}, std::size_t{1}, c - 1, c, steps / 2, steps - 1, steps}) {
            if (k > steps) continue;
            CAPTURE(k);
            const auto s = checkpointed.state(k);
            CHECK(s.x == full.states()[k].x);
            CHECK(s.v == full.states()[k].v);
        }
        check_same(weighted_sum_gradient(checkpointed), expected);
        check_same(checkpointed.gradient_of_final(g), expected_final);
        CHECK(checkpointed.objective_value(objective) == expected_value);
        check_same(checkpointed.gradient_of(objective), expected_objective);
        // The same recording answers again (the segment buffer is scratch).
        check_same(weighted_sum_gradient(checkpointed), expected);
    }
}

}  // namespace

TEST_CASE("A checkpointed Rollout gives the stored-states rollout's states, values and gradients bit for bit") {
    SUBCASE("IDM, explicit Euler, with the parameter gradient") {
        check_intervals(traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::ExplicitEuler{0.1}, 60, true);
    }
    SUBCASE("IDM, a prime number of steps, state gradient only") {
        check_intervals(traad::Idm<>{traad::IdmParameters<>::flow_highway()}, traad::ExplicitEuler{0.1}, 37, false);
    }
    SUBCASE("Krauss with dawdling (its draws are recomputed from their keys)") {
        auto p = traad::KraussParameters<>{};
        p.sigma = 0.5;
        p.seed = 11;
        check_intervals(traad::Krauss<>{p}, traad::MapStep{0.1}, 50, true);
    }
}

TEST_CASE("Checkpoints hold about 2 sqrt(T) states instead of T + 1") {
    const traad::RingRoad ring{260.0};
    const auto s0 = perturbed_ring(ring, 22);
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    constexpr std::size_t T = 400;
    traad::Rollout full{idm, ring, traad::ExplicitEuler{0.1}};
    full.run(s0, T);
    traad::RolloutOptions options;
    options.checkpoint_interval = traad::RolloutOptions::square_root_interval(T);
    CHECK(options.checkpoint_interval == 20);
    traad::Rollout checkpointed{idm, ring, traad::ExplicitEuler{0.1}, options};
    checkpointed.run(s0, T);
    const std::size_t per_state = 2 * 22 * sizeof(double);
    CHECK(full.state_bytes() >= (T + 1) * per_state);
    // After the run: 20 checkpoints, s_T and the two states the run alternates between; after
    // a backward pass, a whole segment of 20 (capacities may round up a little).
    CHECK(checkpointed.state_bytes() >= 23 * per_state);
    CHECK(checkpointed.state_bytes() <= 2 * 23 * per_state);
    traad::TrafficState<double> g(22);
    g.v[1] = 1.0;
    (void)checkpointed.gradient_of_final(g);
    CHECK(checkpointed.state_bytes() >= 41 * per_state);
    CHECK(checkpointed.state_bytes() <= 2 * 41 * per_state);
    CHECK(traad::RolloutOptions::square_root_interval(0) == 1);
    CHECK(traad::RolloutOptions::square_root_interval(1) == 1);
    CHECK(traad::RolloutOptions::square_root_interval(401) == 21);
}

TEST_CASE("A checkpointed Rollout: zero steps, bad options and arguments, and a failed run") {
    const traad::RingRoad ring{260.0};
    const auto s0 = perturbed_ring(ring, 22);
    const traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::RolloutOptions options;
    options.checkpoint_interval = 4;

    traad::Rollout zero{idm, ring, traad::ExplicitEuler{0.1}, options};
    zero.run(s0, 0);
    traad::TrafficState<double> g(22);
    g.v[0] = 1.0;
    const auto none = zero.gradient_of_final(g);
    CHECK(none.initial_state.v == g.v);
    CHECK(zero.state(0).x == s0.x);

    options.store_jacobians = true;
    CHECK_THROWS_WITH_AS((traad::Rollout{idm, ring, traad::ExplicitEuler{0.1}, options}),
                         doctest::Contains("checkpoint_interval"), traad::InvalidArgument);
    options.store_jacobians = false;

    traad::Rollout rollout{idm, ring, traad::ExplicitEuler{0.1}, options};
    CHECK_THROWS_AS(rollout.state(0), traad::InvalidArgument);  // no run yet
    rollout.run(s0, 10);
    CHECK_THROWS_WITH_AS(rollout.state(11), doctest::Contains("at most steps() = 10"), traad::InvalidArgument);

    // A collision a few steps in (a driver who hardly brakes closing on a slow leader): failed,
    // the checkpoints before it kept and the state that failed as the final one, as the
    // stored-states rollout keeps it.
    auto careless_parameters = traad::IdmParameters<>::flow_highway();
    careless_parameters.desired_speed = 100.0;
    careless_parameters.time_headway = 0.01;
    careless_parameters.comfortable_deceleration = 1e6;
    const traad::Idm<> careless{careless_parameters};
    const traad::RingRoad short_ring{200.0};
    const traad::TrafficState<double> crash{{80.0, -90.0}, {0.0, 30.0}};
    traad::Rollout plain{careless, short_ring, traad::ExplicitEuler{1.0}};
    CHECK_THROWS_AS(plain.run(crash, 10), traad::CollisionError);
    REQUIRE(plain.steps() > 4);  // past the first checkpoint interval
    traad::Rollout failing{careless, short_ring, traad::ExplicitEuler{1.0}, options};
    CHECK_THROWS_AS(failing.run(crash, 10), traad::CollisionError);
    CHECK(failing.failed());
    CHECK(failing.steps() == plain.steps());
    CHECK(failing.final_state().x == plain.states().back().x);
    CHECK(failing.final_state().v == plain.states().back().v);
    CHECK(failing.states().size() == (plain.steps() - 1) / 4 + 1);
    CHECK(failing.states()[1].x == plain.states()[4].x);
    traad::TrafficState<double> g2(2);
    CHECK_THROWS_AS(failing.gradient_of_final(g2), std::logic_error);
    CHECK_THROWS_AS(failing.state(0), std::logic_error);
}
