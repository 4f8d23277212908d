// SumoEuler with SumoIdm: the semi-implicit position update, the speed check, the five
// Jacobian policies (Analytic = Dual = ColouredDual = DenseDual to 1e-12, FiniteDifference to
// 1e-6) on rings and on the figure-eight, and Rollout gradients (state and the seven IDM
// parameters) against forward-mode duals through the same rollout, with 1 and 4 sub-steps
// (in sumo_euler_rollout.test.cpp, split off for compile time); the step's kernel (K fixed at
// 1..4) against the model's run-time one, with both powers.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <traad/autodiff/dual_arrays.hpp>
#include <traad/integrators/sumo_euler.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/models/sumo_idm.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/simulation.hpp>
#include <traad/sim/step.hpp>

#include "support/scenarios.hpp"

#include "support/sumo_parameters.hpp"

namespace {

using traad::StepJacobian;
using traad::SumoEuler;
using traad::SumoIdm;
using traad::SumoIdmParameters;
using traad::TrafficState;

using traad::test::flow_with;

// True when no vehicle's finalised speed has a kink within ±h of its inputs (FD is valid).
bool smooth_rows(const SumoIdm<>& m, const TrafficState<double>& s, const traad::Leaders<double>& l, double dt) {
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s.v[i] < 1e-3) return false;  // a standing vehicle sits on the floor of s*
        const double gap = l.spacing[i] - m.length();
        for (int which = 0; which < 3; ++which) {
            const double base[3] = {s.v[i], l.v_lead[i], gap};
            const double h = 1e-6 * std::max(1.0, std::abs(base[which])) * 4.0;
            auto f = [&](double e) {
                double in[3] = {base[0], base[1], base[2]};
                in[which] += e;
                return m.next_speed(in[0], in[1], in[2], dt);
            };
            const double left = (f(0.0) - f(-h)) / h, right = (f(h) - f(0.0)) / h;
            if (std::abs(left - right) > 1e-4 * std::max(1.0, std::abs(left))) return false;
        }
    }
    return true;
}

template <class Road>
int check_policies(const SumoIdm<>& m, const Road& road, const TrafficState<double>& s, double dt, bool with_fd) {
    const SumoEuler g{dt};
    TrafficState<double> forward;
    traad::Leaders<double> ws;
    traad::step(m, road, g, s, 0.0, forward, ws);
    StepJacobian<double> J;
    TrafficState<double> next;
    traad::step(m, road, g, s, 0.0, next, J, traad::jacobian::Analytic{});
    CHECK(next.x == forward.x);
    CHECK(next.v == forward.v);
    const Eigen::MatrixXd A = J.to_dense();
    const double scale = traad::test::scale_of(A);
    auto compare = [&](auto policy, double tol) {
        traad::step(m, road, g, s, 0.0, next, J, policy);
        CHECK((A - J.to_dense()).cwiseAbs().maxCoeff() <= tol * scale);
        CHECK(next.x == forward.x);
        CHECK(next.v == forward.v);
    };
    compare(traad::jacobian::Dual{}, 1e-12);
    compare(traad::jacobian::ColouredDual{}, 1e-12);
    compare(traad::jacobian::DenseDual{}, 1e-12);
    if (with_fd) compare(traad::jacobian::FiniteDifference{}, 1e-6);
    return with_fd ? 1 : 0;
}

}  // namespace

TEST_CASE("SumoEuler: speed from the map, then x' = x + v' dt with the new speed") {
    const SumoIdm<> m{};
    const traad::RingRoad ring{260.0};
    auto s = ring.evenly_spaced(22, 3.0);
    s.v[4] = 0.0;
    TrafficState<double> next;
    traad::Leaders<double> l;
    SumoEuler{0.1}.advance(m, ring, s, 0.0, next, l);
    ring.leaders(s, 0.0, l);  // (the step's scratch: a chain road's step leaves it unfilled)
    for (std::size_t i = 0; i < s.size(); ++i) {
        CHECK(next.v[i] == m.next_speed(s.v[i], l.v_lead[i], l.spacing[i] - 5.0, 0.1));
        CHECK(next.x[i] == s.x[i] + next.v[i] * 0.1);
    }
    // In place (out aliases in) gives the same.
    auto t = s;
    SumoEuler{0.1}.advance(m, ring, t, 0.0, t, l);
    CHECK(t.x == next.x);
    CHECK(t.v == next.v);
    // A vehicle faster than v0 is refused before anything is written.
    auto fast = s;
    fast.v[2] = 31.0;
    auto untouched = next;
    CHECK_THROWS_WITH_AS(SumoEuler{0.1}.advance(m, ring, fast, 0.0, untouched, l), doctest::Contains("v[2]"),
                         traad::InvalidArgument);
    CHECK(untouched.x == next.x);
    StepJacobian<double> J;
    CHECK_THROWS_AS(SumoEuler{0.1}.advance_with_jacobian(m, ring, fast, 0.0, untouched, l, J), traad::InvalidArgument);
    // So is it in a state of duals stored as arrays (ColouredDual's step on a ring).
    traad::DualArrayState<4> arrays, arrays_out;
    arrays.resize(fast.size());
    std::copy(fast.x.begin(), fast.x.end(), arrays.x.value());
    std::copy(fast.v.begin(), fast.v.end(), arrays.v.value());
    CHECK_THROWS_WITH_AS(SumoEuler{0.1}.advance(m, ring, arrays, 0.0, arrays_out), doctest::Contains("v[2]"),
                         traad::InvalidArgument);
    CHECK(arrays_out.size() == 0);
    CHECK_THROWS_AS(traad::jacobian::ColouredDual{}(m, ring, SumoEuler{0.1}, fast, 0.0, untouched, J),
                    traad::InvalidArgument);
    CHECK(untouched.x == next.x);
    CHECK_THROWS_AS(SumoEuler{0.0}, traad::InvalidArgument);
    static_assert(!traad::IntegratorFor<SumoEuler, traad::Idm<>, traad::RingRoad>, "SumoEuler refuses an ODE model");
    static_assert(traad::MapModel<SumoIdm<>>, "SUMO's IDM is a map model");
    static_assert(std::is_same_v<SumoEuler, traad::MapStep>, "SUMO's update is the map step");
}

TEST_CASE("SumoEuler: the step's kernel (K fixed for 1..4, either power) gives the model's bits") {
    // stepping -> K at dt = 0.1: 0.25 -> 1, 0.05 -> 2, 0.04 -> 3, 0.025 -> 4, 0.01 -> 10
    for (bool libm : {false, true}) {
        for (double stepping : {0.25, 0.05, 0.04, 0.025, 0.01}) {
            CAPTURE(libm);
            CAPTURE(stepping);
            auto p = flow_with(stepping);
            p.libm_power = libm;
            const SumoIdm<> m{p};
            auto sc = traad::test::random_scenario(64, 3);
            sc.state.x[2] = sc.state.x[1] - 7.0;  // vehicle 2 closes in fast on a slow vehicle 1
            sc.state.v[1] = 2.0;
            sc.state.v[2] = 14.0;
            const traad::RingRoad ring{sc.ring_length};
            TrafficState<double> next, with_j;
            traad::Leaders<double> l;
            SumoEuler{0.1}.advance(m, ring, sc.state, 0.0, next, l);
            ring.leaders(sc.state, 0.0, l);
            for (std::size_t i = 0; i < sc.state.size(); ++i) {
                REQUIRE(next.v[i] == m.next_speed(sc.state.v[i], l.v_lead[i], l.spacing[i] - 5.0, 0.1));
                REQUIRE(next.x[i] == sc.state.x[i] + next.v[i] * 0.1);
            }
            StepJacobian<double> J;
            traad::ParameterJacobian<double> P;
            SumoEuler{0.1}.advance_with_jacobian(m, ring, sc.state, 0.0, with_j, l, J, &P);
            CHECK(with_j.x == next.x);
            CHECK(with_j.v == next.v);
            for (std::size_t i = 0; i < sc.state.size(); ++i) {
                const auto d = m.derivatives(sc.state.v[i], l.v_lead[i], l.spacing[i] - 5.0, 0.1, true);
                REQUIRE(J.vv[i] == d.d_speed);
                REQUIRE(J.vx[i] == -d.d_gap);
                REQUIRE(J.lvv[i] == d.d_leader_speed);
                REQUIRE(P.dv(static_cast<Eigen::Index>(i), 4) == d.d_parameters[4]);  // ∂/∂δ
            }
        }
    }
}

TEST_CASE("SumoEuler: the Jacobian policies agree on rings and an open lane, 1 and 4 sub-steps") {
    for (const auto& [stepping, libm] :
         {std::pair{0.25, false}, std::pair{0.025, false}, std::pair{0.25, true}, std::pair{0.025, true}}) {
        CAPTURE(stepping);
        CAPTURE(libm);
        auto p = flow_with(stepping);
        p.libm_power = libm;
        const SumoIdm<> m{p};
        int fd_checked = 0;
        for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
            for (unsigned seed = 1; seed <= 4; ++seed) {
                CAPTURE(n);
                CAPTURE(seed);
                auto sc = traad::test::random_scenario(n, seed);
                if (n >= 3) {  // vehicle 2 closes in fast on a slow vehicle 1: it brakes at b_e
                    sc.state.x[2] = sc.state.x[1] - 7.0;
                    sc.state.v[1] = 2.0;
                    sc.state.v[2] = 14.0;
                }
                const traad::RingRoad ring{sc.ring_length};
                traad::Leaders<double> l;
                ring.leaders(sc.state, 0.0, l);
                fd_checked += check_policies(m, ring, sc.state, 0.1, smooth_rows(m, sc.state, l, 0.1));
            }
            auto sc = traad::test::random_scenario(n, 40 + static_cast<unsigned>(n), 5.0, 1.0, 40.0, 25.0, 0);
            const traad::OpenLane lane{};
            traad::Leaders<double> l;
            lane.leaders(sc.state, 0.0, l);
            fd_checked += check_policies(m, lane, sc.state, 0.1, smooth_rows(m, sc.state, l, 0.1));
        }
        CHECK(fd_checked >= 10);
    }
}

TEST_CASE("SumoEuler: the Jacobian policies agree on the figure-eight along a run") {
    const SumoIdm<> m{};
    const traad::FigureEight road;
    auto s0 = road.evenly_spaced(14, 0.0);
    for (std::size_t i = 0; i < s0.size(); ++i) s0.x[i] += 0.4 * std::sin(1.7 * static_cast<double>(i));
    traad::Simulation sim{m, road, SumoEuler{0.1}, s0};
    traad::Leaders<double> l;
    std::vector<traad::FigureEightLeader> kinds;
    int virtual_states = 0, fd_checked = 0;
    for (int k = 0; k < 1500; ++k) {
        sim.step();
        if (k % 10 != 0) continue;
        road.leaders(sim.state(), 0.0, l, &kinds);
        bool any = false;
        for (auto kind : kinds) any |= kind != traad::FigureEightLeader::loop;
        virtual_states += any;
        fd_checked += check_policies(m, road, sim.state(), 0.1, false);
    }
    CHECK(virtual_states > 20);
    CHECK(fd_checked == 0);  // FD across leader switches is covered by tests/jacobian/figure_eight.test.cpp
}
