// leaders_along: the leaders of a state along a tangent, from the double leaders by the road
// contract, equal the road's own `leaders` on the dual state (values and derivatives) for
// every road and every kind of leader: the loop and the seam, a ring of one, an open lane's
// free road and its prescribed leader, the figure-eight's projection and stop line.

#include <doctest/doctest.h>

#include <cstddef>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/core/state.hpp>
#include <traad/road/figure_eight.hpp>
#include <traad/road/leaders.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

namespace {

using D = traad::Dual<double, 1>;

// Compares leaders_along with the road's dual pass along a tangent that moves every vehicle
// (distinct derivatives, so a wrong leader or sign shows).
template <class Road>
void check_along(const Road& road, const traad::TrafficState<double>& s, double t = 0.0) {
    const std::size_t n = s.size();
    traad::TrafficState<double> tangent(n);
    traad::TrafficState<D> dual(n);
    for (std::size_t i = 0; i < n; ++i) {
        tangent.x[i] = 0.5 + static_cast<double>(i);
        tangent.v[i] = -1.0 - 2.0 * static_cast<double>(i);
        dual.x[i] = D(s.x[i], {tangent.x[i]});
        dual.v[i] = D(s.v[i], {tangent.v[i]});
    }
    traad::Leaders<double> l;
    road.leaders(s, t, l);
    traad::Leaders<D> expected, along;
    road.leaders(dual, t, expected);
    traad::leaders_along(l, tangent, along);
    REQUIRE(along.size() == n);
    CHECK(along.index == expected.index);
    for (std::size_t i = 0; i < n; ++i) {
        CAPTURE(i);
        CHECK(along.spacing[i].v == expected.spacing[i].v);
        CHECK(along.spacing[i].d[0] == expected.spacing[i].d[0]);
        CHECK(along.v_lead[i].v == expected.v_lead[i].v);
        CHECK(along.v_lead[i].d[0] == expected.v_lead[i].d[0]);
    }
}

}  // namespace

TEST_CASE("leaders_along: the ring (seam, a ring of one) and the open lane (free road, prescribed leader)") {
    const traad::RingRoad ring{100.0};
    check_along(ring, traad::TrafficState<double>({90.0, 50.0, 20.0}, {1.0, 2.0, 3.0}));
    check_along(ring, traad::TrafficState<double>({7.0}, {1.0}));
    const traad::TrafficState<double> lane_state({30.0, 10.0}, {5.0, 6.0});
    check_along(traad::OpenLane{}, lane_state);
    check_along(traad::OpenLane{traad::LeaderProfile{60.0, 1.0, {4.0, 8.0}}}, lane_state, 0.5);
}

TEST_CASE("leaders_along: the figure-eight's projection and stop line") {
    const traad::FigureEight road;
    const double half = road.length() / 2;
    std::vector<traad::FigureEightLeader> kinds;
    traad::Leaders<double> l;
    // Vehicle 1 follows the projection of vehicle 0; then (3 m behind it) waits at the stop line.
    const traad::TrafficState<double> projection({half - 8.0, -25.0}, {6.0, 7.0});
    const traad::TrafficState<double> stop({half - 12.0, -15.0}, {5.0, 5.0});
    road.leaders(projection, 0.0, l, &kinds);
    CHECK(kinds[1] == traad::FigureEightLeader::projection);
    road.leaders(stop, 0.0, l, &kinds);
    CHECK(kinds[1] == traad::FigureEightLeader::stop_line);
    check_along(road, projection);
    check_along(road, stop);
    check_along(road, road.evenly_spaced(14, 3.0));
}
