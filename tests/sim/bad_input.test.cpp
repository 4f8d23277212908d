// Bad input at the public entry points (issue 16): a state whose v is shorter (or longer) than
// its x is refused by traad::step, the roads' leaders, the integrators' advance, Simulation and
// Rollout with InvalidArgument before anything is written (it used to read past the end of v);
// a Rollout whose run() throws after its validation is marked failed, and its gradients then
// throw std::logic_error instead of differentiating a spliced trajectory.

#include <doctest/doctest.h>

#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/rollout.hpp>
#include <traad/sim/simulation.hpp>
#include <traad/sim/step.hpp>

namespace {

// Four vehicles on a 260 m ring, one speed missing (x and v are public: a caller can do this).
traad::TrafficState<double> short_speeds() {
    traad::TrafficState<double> s = traad::RingRoad{260.0}.evenly_spaced(4, 5.0);
    s.v.pop_back();
    return s;
}

const traad::TrafficState<double> sentinel{{7.0, 3.0}, {1.0, 2.0}};

void check_untouched(const traad::TrafficState<double>& out) {
    CHECK(out.x == sentinel.x);
    CHECK(out.v == sentinel.v);
}

}  // namespace

TEST_CASE("traad::step refuses a state whose v and x differ in length, before writing") {
    const traad::RingRoad ring{260.0};
    const traad::Idm<> idm{};
    const traad::ExplicitEuler euler{0.1};
    const traad::TrafficState<double> in = short_speeds();

    traad::TrafficState<double> out = sentinel;
    traad::Leaders<double> leaders;
    CHECK_THROWS_WITH_AS(traad::step(idm, ring, euler, in, 0.0, out, leaders),
                         doctest::Contains("traad::step: in: state.v.size() = 3, expected state.x.size() = 4"),
                         traad::InvalidArgument);
    check_untouched(out);

    traad::StepJacobian<double> J;
    CHECK_THROWS_WITH_AS(traad::step(idm, ring, euler, in, 0.0, out, J, traad::jacobian::Analytic{}),
                         doctest::Contains("state.v.size() = 3"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::step(idm, ring, euler, in, 0.0, out, J, traad::jacobian::Dual{}), traad::InvalidArgument);
    check_untouched(out);
    CHECK(J.size() == 0);

    traad::TrafficState<double> longer = ring.evenly_spaced(4, 5.0);
    longer.v.push_back(1.0);  // more speeds than positions: refused as well
    CHECK_THROWS_WITH_AS(traad::step(idm, ring, euler, longer, 0.0, out, leaders),
                         doctest::Contains("state.v.size() = 5"), traad::InvalidArgument);
    check_untouched(out);
}

TEST_CASE("the roads' leaders and the integrators' advance refuse it too") {
    const traad::TrafficState<double> in = short_speeds();
    traad::Leaders<double> leaders;
    CHECK_THROWS_WITH_AS(traad::RingRoad{260.0}.leaders(in, 0.0, leaders), doctest::Contains("RingRoad::leaders"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::OpenLane{}.leaders(in, 0.0, leaders), doctest::Contains("OpenLane::leaders"),
                         traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(traad::FigureEight{}.leaders(in, 0.0, leaders), doctest::Contains("FigureEight::leaders"),
                         traad::InvalidArgument);
    CHECK(leaders.size() == 0);  // nothing written

    traad::TrafficState<double> out = sentinel;
    CHECK_THROWS_AS(traad::ExplicitEuler{0.1}.advance(traad::Idm<>{}, traad::RingRoad{260.0}, in, 0.0, out, leaders),
                    traad::InvalidArgument);
    check_untouched(out);
    traad::StepJacobian<double> J;
    CHECK_THROWS_AS(traad::ExplicitEuler{0.1}.advance_with_jacobian(traad::Idm<>{}, traad::RingRoad{260.0}, in, 0.0,
                                                                    out, leaders, J),
                    traad::InvalidArgument);
    check_untouched(out);
}

TEST_CASE("Simulation and Rollout refuse such an initial state, naming it") {
    const traad::RingRoad ring{260.0};
    CHECK_THROWS_WITH_AS((traad::Simulation{traad::Idm<>{}, ring, traad::ExplicitEuler{0.1}, short_speeds()}),
                         doctest::Contains("Simulation: initial state: state.v.size() = 3"), traad::InvalidArgument);
    traad::Rollout rollout{traad::Idm<>{}, ring, traad::ExplicitEuler{0.1}};
    CHECK_THROWS_WITH_AS(rollout.run(short_speeds(), 5), doctest::Contains("Rollout::run: initial state"),
                         traad::InvalidArgument);
    CHECK_FALSE(rollout.failed());
    CHECK(rollout.states().empty());
}

namespace {

// Two vehicles on a 200 m ring; the follower (vehicle 1, 30 m/s, 55 m behind a standing leader)
// barely brakes (T = 0.01 s, b = 1e6 m/s²: s* stays near s0) and, with 1 s steps, drives into the
// leader in step 1 (from t = 1 s to 2 s). The calm start is a uniform flow.
traad::Idm<> careless() {
    auto p = traad::IdmParameters<>::flow_highway();
    p.desired_speed = 100.0;
    p.time_headway = 0.01;
    p.comfortable_deceleration = 1e6;
    return traad::Idm<>{p};
}
traad::TrafficState<double> crash_start() { return {{80.0, 20.0}, {0.0, 30.0}}; }
traad::TrafficState<double> calm_start() { return traad::RingRoad{200.0}.evenly_spaced(2, 3.0); }

}  // namespace

TEST_CASE("a Rollout whose run() throws is marked failed: its gradients throw, not splice") {
    const traad::RingRoad ring{200.0};
    for (const bool store : {false, true}) {
        CAPTURE(store);
        traad::RolloutOptions options;
        options.store_jacobians = store;
        traad::Rollout rollout{careless(), ring, traad::ExplicitEuler{1.0}, options};
        rollout.run(calm_start(), 10);
        CHECK_FALSE(rollout.failed());
        traad::TrafficState<double> g(2);
        g.v = {0.5, 0.5};
        const traad::RolloutGradient good = rollout.gradient_of_final(g);

        // A bad initial state changes nothing: the earlier recording stays usable.
        CHECK_THROWS_AS(rollout.run(short_speeds(), 10), traad::InvalidArgument);
        CHECK_THROWS_AS(rollout.run(calm_start(), 10, std::numeric_limits<double>::infinity()), traad::InvalidArgument);
        CHECK_FALSE(rollout.failed());
        CHECK(rollout.steps() == 10);
        const traad::RolloutGradient again = rollout.gradient_of_final(g);
        CHECK(again.initial_state.x == good.initial_state.x);
        CHECK(again.initial_state.v == good.initial_state.v);
        CHECK(again.parameters == good.parameters);

        // A collision in step 1 (t = 1 s -> 2 s): the exception propagates, the rollout is failed.
        CHECK_THROWS_AS(rollout.run(crash_start(), 10), traad::CollisionError);
        CHECK(rollout.failed());
        CHECK(rollout.steps() == 2);  // the steps taken, the failing one included
        REQUIRE(rollout.states().size() == 3);
        CHECK(rollout.states()[0].x == crash_start().x);
        CHECK(rollout.states()[2].x[1] >= rollout.states()[2].x[0] - 5.0);  // the overlapping state, kept
        CHECK_THROWS_WITH_AS(rollout.gradient_of_final(g),
                             doctest::Contains("the last Rollout::run() failed (in step 1 of 10, t = 1 s to 2 s: "
                                               "traad: collision"),
                             std::logic_error);
        CHECK_THROWS_AS(rollout.gradient_of_sum([](std::size_t, const traad::TrafficState<double>&,
                                                   traad::TrafficState<double>&) {}),
                        std::logic_error);

        // A successful run makes it usable again, with the same numbers as before.
        rollout.run(calm_start(), 10);
        CHECK_FALSE(rollout.failed());
        const traad::RolloutGradient after = rollout.gradient_of_final(g);
        CHECK(after.initial_state.v == good.initial_state.v);
        CHECK(after.parameters == good.parameters);
    }
}
