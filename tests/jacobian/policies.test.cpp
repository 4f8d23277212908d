// The four Jacobian policies agree: Analytic = Dual = DenseDual to 1e-12 and FiniteDifference
// to 1e-6 (relative to the largest entry), on random lane and ring states with clipped and
// standing vehicles, and each also returns the same next state as a plain forward step.

#include <doctest/doctest.h>

#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include <traad/core/errors.hpp>
#include <traad/integrators/explicit_euler.hpp>
#include <traad/jacobian/colouring.hpp>
#include <traad/jacobian/policies.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>
#include <traad/sim/step.hpp>

#include "support/scenarios.hpp"

namespace {

using traad::StepJacobian;
using traad::TrafficState;

struct Result {
    Eigen::MatrixXd dense;
    TrafficState<double> next;
};

template <class Road, class Policy>
Result run_policy(const traad::Idm<>& idm, const Road& road, const traad::ExplicitEuler& euler,
                  const TrafficState<double>& s, Policy&& policy) {
    Result r;
    StepJacobian<double> J;
    traad::step(idm, road, euler, s, 3.0, r.next, J, policy);
    r.dense = J.to_dense();
    return r;
}

template <class Road>
void check_all_policies(const traad::Idm<>& idm, const Road& road, const TrafficState<double>& s, double dt) {
    const traad::ExplicitEuler euler{dt};
    TrafficState<double> forward;
    traad::Leaders<double> ws;
    traad::step(idm, road, euler, s, 3.0, forward, ws);

    const auto analytic = run_policy(idm, road, euler, s, traad::jacobian::Analytic{});
    const auto dual = run_policy(idm, road, euler, s, traad::jacobian::Dual{});
    const auto coloured = run_policy(idm, road, euler, s, traad::jacobian::ColouredDual{});
    const auto dense_dual = run_policy(idm, road, euler, s, traad::jacobian::DenseDual{});
    const auto fd = run_policy(idm, road, euler, s, traad::jacobian::FiniteDifference{});

    const double scale = traad::test::scale_of(analytic.dense);
    CHECK((analytic.dense - dual.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - dense_dual.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - coloured.dense).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    CHECK((analytic.dense - fd.dense).cwiseAbs().maxCoeff() <= 1e-6 * scale);
    for (const auto* r : {&analytic, &dual, &coloured, &dense_dual, &fd}) {
        CHECK(r->next.x == forward.x);
        CHECK(r->next.v == forward.v);
    }
}

}  // namespace

TEST_CASE("Jacobian policies agree on the ring, clipped and standing vehicles included") {
    const traad::Idm<> idm{};
    for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
        for (unsigned seed = 1; seed <= 4; ++seed) {
            CAPTURE(n);
            CAPTURE(seed);
            auto sc = traad::test::random_scenario(n, seed);
            if (n >= 3) {  // vehicle 2 closes in fast on vehicle 1: its step clips
                sc.state.x[2] = sc.state.x[1] - 5.8;
                sc.state.v[1] = 2.0;
                sc.state.v[2] = 8.0;
            }
            const traad::RingRoad ring{sc.ring_length};
            const std::size_t clipped = traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1);
            if (n >= 3) CHECK(clipped > 0);  // the clip is exercised, not only the smooth branch
            check_all_policies(idm, ring, sc.state, 0.1);
        }
    }
}

TEST_CASE("Jacobian policies agree on an open lane, free and behind a prescribed leader") {
    const traad::Idm<> idm{};
    for (std::size_t n : {1u, 2u, 3u, 7u, 64u}) {
        CAPTURE(n);
        auto sc = traad::test::random_scenario(n, 11 + static_cast<unsigned>(n));
        const traad::OpenLane free_lane{};
        traad::test::keep_away_from_clip(sc.state, free_lane, idm, 0.05);
        check_all_policies(idm, free_lane, sc.state, 0.05);

        const traad::OpenLane led{traad::LeaderProfile{sc.state.x[0] + 30.0, 1.0, {12.0, 10.0, 14.0, 9.0, 11.0}}};
        traad::test::keep_away_from_clip(sc.state, led, idm, 0.05);
        check_all_policies(idm, led, sc.state, 0.05);
    }
}

TEST_CASE("Jacobian policies agree with FLOW's floored interaction term") {
    // A standing vehicle sits exactly on the floor's kink (I = 0 at v = 0), where central
    // differences straddle two branches; the floor's tie rule is tested in models/idm.test.cpp.
    auto p = traad::IdmParameters<>::flow_highway();
    p.floor_interaction = true;
    const traad::Idm<> idm{p};
    for (std::size_t n : {3u, 64u}) {
        auto sc = traad::test::random_scenario(n, 5, 5.0, 1.0, 40.0, 25.0, /*standing_every=*/0);
        const traad::RingRoad ring{sc.ring_length};
        traad::test::keep_away_from_clip(sc.state, ring, idm, 0.1);
        check_all_policies(idm, ring, sc.state, 0.1);
    }
}

TEST_CASE("The step Jacobian of the ring: hand-computed seam block and spacings, the clip zeroes rows") {
    const traad::Idm<> idm{};  // v0 = 30, T = 1, a = 1, b = 1.5, δ = 4, s0 = 2, l = 5
    const traad::RingRoad ring{100.0};
    TrafficState<double> s = ring.evenly_spaced(4, 5.0);  // x = 75, 50, 25, 0 (exact)
    s.v[2] = 0.0;
    s.x[2] = s.x[1] - 5.5;  // 44.5: 0.5 m behind its leader while standing: its Euler step clips
    s.v[3] = 3.0;           // vehicle 0's leader across the seam drives slower than vehicle 0
    // The road: vehicle 0 follows vehicle 3 across the seam at x_3 + L − x_0 = 0 + 100 − 75 = 25 m.
    traad::Leaders<double> l;
    ring.leaders(s, 0.0, l);
    CHECK(l.index == std::vector<int>{3, 0, 1, 2});
    CHECK(l.spacing == std::vector<double>{25.0, 25.0, 5.5, 44.5});
    CHECK(l.v_lead == std::vector<double>{3.0, 5.0, 5.0, 0.0});

    StepJacobian<double> J;
    TrafficState<double> next;
    traad::step(idm, ring, traad::ExplicitEuler{0.1}, s, 0.0, next, J, traad::jacobian::Analytic{});
    const Eigen::MatrixXd D = J.to_dense();
    // Hand values (python3, decimal to 40 digits), c = 1/(2√(ab)) = 1/(2√1.5) = 0.408248290463863, dt = 0.1:
    // vehicle 0: v = 5, v_l = 3, gap 20. I = 5 + 5·2·c = 9.08248290463863, q = (2 + I)/20 = 0.55412414523193151
    //   ∂a/∂s   = 2 q²/20                          = 0.030705356832901872
    //   ∂a/∂v_l = (2 q/20) v c = 0.0554124145·2.0412414523 = 0.11311011749784269
    //   ∂a/∂v   = −4 (1/6)³/30 − (2 q/20)(1 + (2·5 − 3) c) = −1/1620 − 0.0554124145·3.857738 = −0.21438386297079021
    // The seam block (rows 0-1, columns 6-7 = vehicle 3) is [0 0; dt ∂a/∂s, dt ∂a/∂v_l], the own block
    // [1 dt; −dt ∂a/∂s, 1 + dt ∂a/∂v]:
    CHECK(D(0, 6) == 0.0);
    CHECK(D(0, 7) == 0.0);
    CHECK(D(1, 6) == doctest::Approx(0.0030705356832901872).epsilon(1e-14).scale(0.0));
    CHECK(D(1, 7) == doctest::Approx(0.011311011749784269).epsilon(1e-14).scale(0.0));
    CHECK(D(0, 0) == 1.0);
    CHECK(D(0, 1) == 0.1);
    CHECK(D(1, 0) == doctest::Approx(-0.0030705356832901872).epsilon(1e-14).scale(0.0));
    CHECK(D(1, 1) == doctest::Approx(0.97856161370292098).epsilon(1e-14).scale(0.0));
    // vehicle 1: v = v_l = 5, gap 20: I = 5, q = 0.35, ∂a/∂s = 2·0.1225/20 = 0.01225 → dt ∂a/∂s = 0.001225.
    CHECK(D(3, 0) == doctest::Approx(0.001225).epsilon(1e-14).scale(0.0));
    CHECK(D(3, 2) == doctest::Approx(-0.001225).epsilon(1e-14).scale(0.0));
    // vehicle 3 behind the standing vehicle 2: v = 3, v_l = 0, gap 39.5: I = 3 + 9 c = 6.674234614174767,
    //   q = 0.21960087630822195, dt ∂a/∂s = 0.1·2 q²/39.5 = 0.00024417491076121012,
    //   dt ∂a/∂v_l = 0.1·(2 q/39.5)·3 c = 0.0013617977063878154
    CHECK(D(7, 4) == doctest::Approx(0.00024417491076121012).epsilon(1e-14).scale(0.0));
    CHECK(D(7, 5) == doctest::Approx(0.0013617977063878154).epsilon(1e-14).scale(0.0));
    // Nothing else: each speed row has its own and its leader's block only (vehicle 2's is empty).
    for (Eigen::Index row = 0; row < 8; ++row) {
        CAPTURE(row);
        const Eigen::Index nonzeros = (D.row(row).array() != 0.0).count();
        CHECK(nonzeros == (row % 2 == 0 ? 2 : row == 5 ? 0 : 4));
    }
    // The clipped vehicle: v + a dt = 0 + (1 − (2/0.5)²)·0.1 = −1.5 < 0, so v' = 0, its speed row is
    // zero and its position row is [.. 1 dt ..].
    CHECK(next.v[2] == 0.0);
    CHECK(D.row(5).cwiseAbs().maxCoeff() == 0.0);
    CHECK(D(4, 4) == 1.0);
    CHECK(D(4, 5) == 0.1);
    // The next state: x' = x + v dt, and vehicle 0's speed 5 + 0.69217482673270967·0.1.
    CHECK(next.x[0] == 75.5);
    CHECK(next.v[0] == doctest::Approx(5.0692174826732710).epsilon(1e-15).scale(0.0));
}

TEST_CASE("JVP and VJP of the structured Jacobian equal the dense products") {
    const traad::Idm<> idm{};
    for (std::size_t n : {1u, 5u, 64u}) {
        auto sc = traad::test::random_scenario(n, 3);
        const traad::RingRoad ring{sc.ring_length};
        StepJacobian<double> J;
        TrafficState<double> next;
        traad::step(idm, ring, traad::ExplicitEuler{0.1}, sc.state, 0.0, next, J, traad::jacobian::Analytic{});
        const Eigen::MatrixXd D = J.to_dense();
        auto u = traad::test::random_scenario(n, 99).state;  // any vector will do
        for (std::size_t i = 0; i < n; ++i) u.x[i] = std::sin(static_cast<double>(i) + 0.3);
        TrafficState<double> ju, jtu;
        J.apply(u, ju);
        J.apply_transpose(u, jtu);
        const Eigen::VectorXd q = u.to_interleaved();
        const double scale = traad::test::scale_of(D) * traad::test::scale_of(q);
        CHECK((ju.to_interleaved() - D * q).cwiseAbs().maxCoeff() <= 1e-13 * scale);
        CHECK((jtu.to_interleaved() - D.transpose() * q).cwiseAbs().maxCoeff() <= 1e-13 * scale);
    }
}

TEST_CASE("The leader colouring uses 2 colours on lanes and even rings, 3 on odd rings") {
    traad::jacobian::LeaderColouring c;
    for (std::size_t n : {2u, 3u, 4u, 7u, 64u, 65u}) {
        std::vector<int> ring(n), lane(n);
        for (std::size_t i = 0; i < n; ++i) {
            ring[i] = static_cast<int>((i + n - 1) % n);
            lane[i] = static_cast<int>(i) - 1;
        }
        c.update(ring);
        CHECK(c.is_proper(ring));
        CHECK(c.count() == (n % 2 == 0 ? 2 : 3));
        c.update(lane);
        CHECK(c.is_proper(lane));
        CHECK(c.count() == 2);
    }
    // A vehicle followed by three others (virtual leaders) still gets a proper colouring.
    const std::vector<int> star{-1, 0, 0, 0, 1};
    c.update(star);
    CHECK(c.is_proper(star));
}

namespace {

// A ring without `front_leader`: not a ChainRoad, so ColouredDual steps a TrafficState of duals
// (its path for every other road) instead of a DualArrayState.
struct RingWithoutFrontLeader {
    traad::RingRoad ring;
    template <class S>
    void leaders(const TrafficState<S>& s, double t, traad::Leaders<S>& out) const {
        ring.leaders(s, t, out);
    }
};

// The ring's leaders with vehicle 2 on a free road: not a chain, though vehicle 0 still follows
// vehicle N − 1 as on the ring.
struct RingWithFreeVehicle2 {
    traad::RingRoad ring;
    template <class S>
    void leaders(const TrafficState<S>& s, double t, traad::Leaders<S>& out) const {
        ring.leaders(s, t, out);
        out.index[2] = traad::Leaders<S>::no_leader;
        out.spacing[2] = S(std::numeric_limits<double>::infinity());
        out.v_lead[2] = s.v[2];
    }
};

}  // namespace

TEST_CASE("ColouredDual reused across rings and lanes: the arrays path gives the bits of the dual-state path") {
    const traad::Idm<> idm{};
    const traad::ExplicitEuler euler{0.1};
    traad::jacobian::ColouredDual reused;  // its seeds and leader colours are kept between calls
    // Even and odd rings (2 and 3 colours), a ring of one, lanes: each change of the leader graph
    // recolours, and a repeated graph keeps the seeds of the call before. Below and above
    // SingleStage::whole_loop_below (the two loops of `advance_into`).
    struct Case {
        std::size_t n;
        bool ring;
        unsigned seed;
    };
    SUBCASE("across rings and lanes, each compared with a fresh policy, the dual-state path and Analytic") {
        for (const Case c : {Case{8, true, 1}, Case{8, true, 2}, Case{9, true, 3}, Case{9, false, 4}, Case{9, true, 5},
                             Case{8, true, 6}, Case{1, true, 7}, Case{1, false, 8}, Case{64, true, 9},
                             Case{300, true, 10}, Case{301, true, 11}, Case{300, false, 12}}) {
            CAPTURE(c.n);
            CAPTURE(c.ring);
            auto sc = traad::test::random_scenario(c.n, c.seed);
            const traad::RingRoad ring{sc.ring_length};
            StepJacobian<double> J, J_fresh, J_plain, J_analytic;
            TrafficState<double> next, next_fresh, next_plain, next_analytic;
            if (c.ring) {
                traad::step(idm, ring, euler, sc.state, 3.0, next, J, reused);
                traad::step(idm, ring, euler, sc.state, 3.0, next_fresh, J_fresh, traad::jacobian::ColouredDual{});
                traad::jacobian::ColouredDual{}(idm, RingWithoutFrontLeader{ring}, euler, sc.state, 3.0, next_plain,
                                                J_plain);
                traad::step(idm, ring, euler, sc.state, 3.0, next_analytic, J_analytic, traad::jacobian::Analytic{});
            } else {
                const traad::OpenLane lane{};
                traad::step(idm, lane, euler, sc.state, 3.0, next, J, reused);
                traad::step(idm, lane, euler, sc.state, 3.0, next_fresh, J_fresh, traad::jacobian::ColouredDual{});
                next_plain = next_fresh;
                J_plain = J_fresh;
                traad::step(idm, lane, euler, sc.state, 3.0, next_analytic, J_analytic, traad::jacobian::Analytic{});
            }
            CHECK(J.leader == J_analytic.leader);
            CHECK(reused.colouring().count() == ((c.ring && c.n % 2 == 1 && c.n > 1) ? 3 : (c.n == 1 ? 1 : 2)));
            CHECK(J.to_dense() == J_fresh.to_dense());
            CHECK(J.to_dense() == J_plain.to_dense());
            CHECK(next.x == next_fresh.x);
            CHECK(next.v == next_plain.v);
            CHECK(next.x == next_analytic.x);
            CHECK(next.v == next_analytic.v);
            const double scale = traad::test::scale_of(J_analytic.to_dense());
            CHECK((J.to_dense() - J_analytic.to_dense()).cwiseAbs().maxCoeff() <= 1e-12 * scale);
        }
    }
    SUBCASE("a Jacobian full of another step's entries: the leader blocks without a leader are zeroed") {
        // The arrays path writes every block entry itself (no `prepare` pass): a vehicle with no
        // leader (the lane's front) or itself as leader (a ring of one) must come out 0 there.
        for (const Case c : {Case{9, false, 31}, Case{1, true, 32}, Case{1, false, 33}}) {
            CAPTURE(c.n);
            auto sc = traad::test::random_scenario(c.n, c.seed);
            StepJacobian<double> J, J_fresh;
            J.resize(c.n);
            for (auto* a : {&J.vx, &J.vv, &J.lvx, &J.lvv}) std::fill(a->begin(), a->end(), 7.0);
            const auto rows = J.position_rows();
            std::fill_n(rows.lxx, c.n, 7.0);
            std::fill_n(rows.lxv, c.n, 7.0);
            TrafficState<double> next, next_fresh;
            if (c.ring) {
                const traad::RingRoad ring{sc.ring_length};
                traad::step(idm, ring, euler, sc.state, 3.0, next, J, reused);
                traad::step(idm, ring, euler, sc.state, 3.0, next_fresh, J_fresh, traad::jacobian::ColouredDual{});
            } else {
                const traad::OpenLane lane{};
                traad::step(idm, lane, euler, sc.state, 3.0, next, J, reused);
                traad::step(idm, lane, euler, sc.state, 3.0, next_fresh, J_fresh, traad::jacobian::ColouredDual{});
            }
            CHECK(J.leader_xx(0) == 0.0);
            CHECK(J.leader_xv(0) == 0.0);
            CHECK(J.lvx[0] == 0.0);
            CHECK(J.lvv[0] == 0.0);
            CHECK(J.to_dense() == J_fresh.to_dense());
        }
    }
    SUBCASE("after another road's leader graph with the same front leader, the ring's own") {
        auto sc = traad::test::random_scenario(8, 23);
        const traad::RingRoad ring{sc.ring_length};
        StepJacobian<double> J, J_analytic;
        TrafficState<double> next, next_analytic;
        reused(idm, ring, euler, sc.state, 3.0, next, J);
        reused(idm, RingWithFreeVehicle2{ring}, euler, sc.state, 3.0, next, J);
        CHECK(J.leader[2] == traad::Leaders<double>::no_leader);
        reused(idm, ring, euler, sc.state, 3.0, next, J);
        traad::step(idm, ring, euler, sc.state, 3.0, next_analytic, J_analytic, traad::jacobian::Analytic{});
        CHECK(J.leader == J_analytic.leader);
        const double scale = traad::test::scale_of(J_analytic.to_dense());
        CHECK((J.to_dense() - J_analytic.to_dense()).cwiseAbs().maxCoeff() <= 1e-12 * scale);
    }
    SUBCASE("in place, the next state over the one it was computed from") {
        auto sc = traad::test::random_scenario(7, 21);
        const traad::RingRoad ring{sc.ring_length};
        StepJacobian<double> J, J_expected;
        TrafficState<double> expected;
        traad::step(idm, ring, euler, sc.state, 3.0, expected, J_expected, traad::jacobian::ColouredDual{});
        traad::step(idm, ring, euler, sc.state, 3.0, sc.state, J, reused);
        CHECK(sc.state.x == expected.x);
        CHECK(sc.state.v == expected.v);
        CHECK(J.to_dense() == J_expected.to_dense());
    }
    SUBCASE("a state with one speed too few is refused before anything is written") {
        auto sc = traad::test::random_scenario(6, 22);
        const traad::RingRoad ring{sc.ring_length};
        sc.state.v.pop_back();
        StepJacobian<double> J;
        TrafficState<double> next;
        CHECK_THROWS_AS(reused(idm, ring, euler, sc.state, 3.0, next, J), traad::InvalidArgument);
        CHECK(next.size() == 0);
        CHECK(J.size() == 0);
    }
}
