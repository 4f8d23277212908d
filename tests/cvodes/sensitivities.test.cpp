// Forward and adjoint sensitivities of traad::Cvodes against forward-mode duals through a
// small-step RK4 rollout (every vehicle its own Idm<Dual> copy, so global parameters, one
// vehicle's parameters and initial-state components are all seeded in one pass), and the adjoint
// gradient against the forward-sensitivity gradient, for a terminal cost, an integral cost and
// their sum.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/integrators/cvodes.hpp>
#include <traad/models/idm.hpp>
#include <traad/road/open_lane.hpp>
#include <traad/road/ring_road.hpp>

#include "rk4_reference.hpp"
#include "scenarios.hpp"

namespace {

using traad::CvodesLinearSolver;
using traad::CvodesMethod;
using traad::CvodesOptions;
using traad::TrafficState;

constexpr int kDirections = 13;  // 7 global parameters, 3 vehicle parameters, 3 initial-state components
using D = traad::Dual<double, kDirections>;

traad::SensitivityDirections test_directions(std::size_t n) {
    auto d = traad::SensitivityDirections::all_parameters(7);
    d.vehicle_parameters = {{std::min<std::size_t>(3, n - 1), 1}, {n / 2, 2}, {0, 6}};  // T, a, and l of one vehicle each
    d.initial_state = {{0, traad::StateComponent::position},
                       {std::min<std::size_t>(5, n - 1), traad::StateComponent::speed},
                       {n - 1, traad::StateComponent::position}};
    return d;
}

// Parameter k of a parameter set, in `IdmParameter` order.
template <class P>
auto& field(P& p, std::size_t k) {
    decltype(&p.desired_speed) fields[] = {&p.desired_speed, &p.time_headway, &p.max_acceleration,
                                           &p.comfortable_deceleration, &p.delta, &p.min_gap, &p.length};
    return *fields[k];
}

// Every vehicle's own dual IDM: global direction k seeds θ_k of all; a vehicle direction seeds
// only that vehicle's copy.
std::vector<traad::Idm<D>> seeded_models(const traad::IdmParameters<>& p, const traad::SensitivityDirections& d,
                                         std::size_t n) {
    std::vector<traad::IdmParameters<D>> params(n);
    for (auto& q : params) {
        for (std::size_t k = 0; k < 7; ++k) field(q, k) = D(field(p, k));
        q.floor_interaction = p.floor_interaction;
    }
    for (std::size_t j = 0; j < d.parameters.size(); ++j)
        for (auto& q : params) field(q, d.parameters[j]).d[j] = 1.0;
    for (std::size_t m = 0; m < d.vehicle_parameters.size(); ++m) {
        const auto& vp = d.vehicle_parameters[m];
        field(params[vp.vehicle], vp.parameter).d[d.parameters.size() + m] = 1.0;
    }
    std::vector<traad::Idm<D>> models;
    for (const auto& q : params) models.emplace_back(q);
    return models;
}

TrafficState<D> seeded_state(const TrafficState<double>& s, const traad::SensitivityDirections& d) {
    TrafficState<D> out(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        out.x[i] = D(s.x[i]);
        out.v[i] = D(s.v[i]);
    }
    const std::size_t first = d.parameters.size() + d.vehicle_parameters.size();
    for (std::size_t m = 0; m < d.initial_state.size(); ++m) {
        const auto& c = d.initial_state[m];
        (c.component == traad::StateComponent::position ? out.x : out.v)[c.vehicle].d[first + m] = 1.0;
    }
    return out;
}

// The dual RK4 reference: final state (with its 13 derivatives) and ∫ g over [0, t_end].
template <class Road, class Integrand>
std::pair<TrafficState<D>, D> dual_rk4(const Road& road, const TrafficState<double>& s0, double t_end,
                                       const traad::SensitivityDirections& d, Integrand g, double dt = 0.005) {
    const auto models = seeded_models(traad::IdmParameters<>::flow_highway(), d, s0.size());
    auto s = seeded_state(s0, d);
    const D integral = traad::test::rk4_rollout(
        road, s, 0.0, dt, static_cast<std::size_t>(std::lround(t_end / dt)),
        [&](std::size_t i, const D& v, const D& vl, const D& spacing) {
            return models[i].acceleration(v, vl, D(spacing - models[i].length()));
        },
        g);
    return {s, integral};
}

TrafficState<double> perturbed_ring(const traad::RingRoad& ring, std::size_t n) {
    const traad::Idm<> idm{};
    auto s = ring.evenly_spaced(n, idm.equilibrium_speed(ring.length() / static_cast<double>(n) - idm.length()));
    s.x[0] += 1.0;
    s.v[n / 3] *= 0.5;  // a clear speed spread, so the variance objective is well conditioned
    return s;
}


// max over a direction's components of |cvodes − dual|, relative to the largest |dual|.
double relative_difference(const TrafficState<double>& s, const TrafficState<D>& ref, std::size_t j) {
    double diff = 0.0, scale = 0.0;
    for (std::size_t i = 0; i < s.size(); ++i) {
        diff = std::max({diff, std::abs(s.x[i] - ref.x[i].d[j]), std::abs(s.v[i] - ref.v[i].d[j])});
        scale = std::max({scale, std::abs(ref.x[i].d[j]), std::abs(ref.v[i].d[j])});
    }
    return diff / scale;
}

std::vector<CvodesOptions> every_method(double tol) {
    std::vector<CvodesOptions> all;
    for (auto ls : {CvodesLinearSolver::band, CvodesLinearSolver::klu, CvodesLinearSolver::gmres}) {
        CvodesOptions o;
        o.linear_solver = ls;
        all.push_back(o);
    }
    all.emplace_back();
    all.back().method = CvodesMethod::adams;
    for (auto& o : all) o.rtol = o.atol = tol;
    return all;
}

template <class Road>
void check_forward_sensitivities(const Road& road, const TrafficState<double>& s0, double t_end) {
    const auto d = test_directions(s0.size());
    REQUIRE(d.size() == kDirections);
    const auto [ref, unused] = dual_rk4(road, s0, t_end, d, [](const TrafficState<D>&) { return D{}; });
    const std::vector<double> times{t_end / 2.0, t_end};
    for (const CvodesOptions& o : every_method(1e-8)) {
        CAPTURE(static_cast<int>(o.method));
        CAPTURE(static_cast<int>(o.linear_solver));
        traad::Cvodes cv{traad::Idm<>{}, road, o};
        std::size_t observed = 0;
        const auto fs = cv.forward_sensitivities(s0, 0.0, times, d,
                                                 [&](const TrafficState<double>&, std::span<const TrafficState<double>> s,
                                                     double) { observed += s.size(); });
        CHECK(observed == 3 * d.size());
        REQUIRE(fs.sensitivities.size() == d.size());
        for (std::size_t j = 0; j < d.size(); ++j) {
            CAPTURE(j);
            CHECK(relative_difference(fs.sensitivities[j], ref, j) <= 1e-5);
        }
        for (std::size_t i = 0; i < s0.size(); ++i) CHECK(fs.state.v[i] == doctest::Approx(ref.v[i].v).epsilon(1e-6));
    }
}

}  // namespace

TEST_CASE("forward sensitivities = forward-mode duals through RK4 (parameters, one vehicle's parameters, initial state)") {
    const traad::RingRoad ring{260.0};
    check_forward_sensitivities(ring, perturbed_ring(ring, 22), 30.0);
    check_forward_sensitivities(traad::RingRoad{91.0}, perturbed_ring(traad::RingRoad{91.0}, 7), 30.0);
    check_forward_sensitivities(traad::test::braking_lane(), traad::test::braking_lane_start(), 10.0);
}

TEST_CASE("forward sensitivities: the initial sensitivities are the seeds, and the per-vehicle ones sum to the global") {
    const traad::RingRoad ring{91.0};
    const auto s0 = perturbed_ring(ring, 7);
    auto d = traad::SensitivityDirections::all_parameters(7);
    for (std::size_t i = 0; i < 7; ++i) d.vehicle_parameters.push_back({i, 1});  // every vehicle's own T
    d.initial_state = {{2, traad::StateComponent::speed}};
    CvodesOptions o;
    o.rtol = o.atol = 1e-9;
    traad::Cvodes cv{traad::Idm<>{}, ring, o};
    bool first = true;
    const auto fs = cv.forward_sensitivities(
        s0, 0.0, std::vector<double>{20.0}, d, [&](const TrafficState<double>&, std::span<const TrafficState<double>> s, double t) {
            if (!first) return;
            first = false;
            CHECK(t == 0.0);
            for (std::size_t j = 0; j + 1 < s.size(); ++j)
                CHECK((*std::max_element(s[j].v.begin(), s[j].v.end()) == 0.0 && *std::min_element(s[j].x.begin(), s[j].x.end()) == 0.0));
            CHECK(s.back().v[2] == 1.0);
            CHECK(s.back().x[2] == 0.0);
        });
    for (std::size_t i = 0; i < 7; ++i) {
        double sum_x = 0.0, sum_v = 0.0;
        for (std::size_t m = 0; m < 7; ++m) {
            sum_x += fs.sensitivities[7 + m].x[i];
            sum_v += fs.sensitivities[7 + m].v[i];
        }
        CHECK(sum_x == doctest::Approx(fs.sensitivities[1].x[i]).epsilon(1e-6).scale(1e-6));
        CHECK(sum_v == doctest::Approx(fs.sensitivities[1].v[i]).epsilon(1e-6).scale(1e-6));
    }
}

namespace {

// Terminal speed variance plus the time-averaged mean speed: both parts of Φ at once.
struct VarianceAndMeanSpeed {
    traad::SpeedVarianceObjective variance = traad::SpeedVarianceObjective::at_end();
    traad::MeanSpeedObjective mean;
    explicit VarianceAndMeanSpeed(double duration) : mean(traad::MeanSpeedObjective::time_averaged(duration)) {}
    double terminal(const TrafficState<double>& s) const { return variance.terminal(s) + mean.terminal(s); }
    void add_terminal_gradient(const TrafficState<double>& s, TrafficState<double>& g) const {
        variance.add_terminal_gradient(s, g);
        mean.add_terminal_gradient(s, g);
    }
    double integrand(const TrafficState<double>& s, double t) const { return variance.integrand(s, t) + mean.integrand(s, t); }
    void add_integrand_gradient(const TrafficState<double>& s, double t, TrafficState<double>& g) const {
        variance.add_integrand_gradient(s, t, g);
        mean.add_integrand_gradient(s, t, g);
    }
};

template <class S>
S dual_mean(const TrafficState<S>& s) {
    S m{};
    for (const auto& v : s.v) m = m + v;
    return m / static_cast<double>(s.size());
}
template <class S>
S dual_variance(const TrafficState<S>& s) {
    const S m = dual_mean(s);
    S var{};
    for (const auto& v : s.v) var = var + (v - m) * (v - m);
    return var / static_cast<double>(s.size());
}

double max_abs(const Eigen::VectorXd& v) { return v.cwiseAbs().maxCoeff(); }

// Adjoint (all parameters per vehicle, whole initial state) against the forward-sensitivity
// gradient along every one of those directions and against the dual RK4 gradient.
template <class Road, class Objective, class DualObjective>
void check_adjoint(const Road& road, const TrafficState<double>& s0, double t_end, const Objective& objective,
                   DualObjective dual_terminal, bool integral, double tol) {
    const std::size_t n = s0.size();
    CvodesOptions o;
    o.rtol = o.atol = tol;
    for (const CvodesOptions& opt : every_method(tol)) {
        CAPTURE(static_cast<int>(opt.method));
        CAPTURE(static_cast<int>(opt.linear_solver));
        traad::Cvodes cv{traad::Idm<>{}, road, opt};
        const auto adj = cv.adjoint_gradient(s0, 0.0, t_end, objective, true);

        auto all = traad::SensitivityDirections::all_parameters(7);
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t k = 0; k < 7; ++k) all.vehicle_parameters.push_back({i, k});
        for (std::size_t i = 0; i < n; ++i) {
            all.initial_state.push_back({i, traad::StateComponent::position});
            all.initial_state.push_back({i, traad::StateComponent::speed});
        }
        const auto fwd = cv.forward_gradient(s0, 0.0, t_end, all, objective);
        CHECK(adj.objective == doctest::Approx(fwd.objective).epsilon(1e-8));

        Eigen::VectorXd adj_all(static_cast<Eigen::Index>(all.size()));
        adj_all.head(7) = adj.parameters;
        for (std::size_t i = 0; i < n; ++i) {
            adj_all.segment(7 + 7 * static_cast<Eigen::Index>(i), 7) =
                adj.vehicle_parameters.row(static_cast<Eigen::Index>(i)).transpose();
            adj_all[static_cast<Eigen::Index>(7 + 7 * n + 2 * i)] = adj.initial_state.x[i];
            adj_all[static_cast<Eigen::Index>(7 + 7 * n + 2 * i + 1)] = adj.initial_state.v[i];
        }
        // Blocks: global parameters, per-vehicle parameters, initial state.
        const std::array<std::pair<Eigen::Index, Eigen::Index>, 3> blocks{
            {{0, 7}, {7, static_cast<Eigen::Index>(7 * n)}, {static_cast<Eigen::Index>(7 + 7 * n), static_cast<Eigen::Index>(2 * n)}}};
        for (const auto& [start, len] : blocks) {
            CAPTURE(start);
            const Eigen::VectorXd f = fwd.gradient.segment(start, len), a = adj_all.segment(start, len);
            CHECK(max_abs(a - f) <= 1e-6 * max_abs(f));
        }
    }

    // Dual RK4 reference along the 13 test directions.
    const auto d = test_directions(n);
    const auto [ref, integral_part] = dual_rk4(road, s0, t_end, d, [&](const TrafficState<D>& s) {
        return integral ? dual_mean(s) / t_end : D{};
    });
    const D phi = dual_terminal(ref) + integral_part;
    traad::Cvodes cv{traad::Idm<>{}, road, o};
    const auto adj = cv.adjoint_gradient(s0, 0.0, t_end, objective, true);
    CHECK(adj.objective == doctest::Approx(phi.v).epsilon(1e-8));
    Eigen::VectorXd a(kDirections), r(kDirections);
    for (std::size_t k = 0; k < 7; ++k) a[static_cast<Eigen::Index>(k)] = adj.parameters[static_cast<Eigen::Index>(k)];
    for (std::size_t m = 0; m < d.vehicle_parameters.size(); ++m)
        a[static_cast<Eigen::Index>(7 + m)] = adj.vehicle_parameters(static_cast<Eigen::Index>(d.vehicle_parameters[m].vehicle),
                                                                     static_cast<Eigen::Index>(d.vehicle_parameters[m].parameter));
    for (std::size_t m = 0; m < d.initial_state.size(); ++m) {
        const auto& c = d.initial_state[m];
        a[static_cast<Eigen::Index>(10 + m)] =
            c.component == traad::StateComponent::position ? adj.initial_state.x[c.vehicle] : adj.initial_state.v[c.vehicle];
    }
    for (int j = 0; j < kDirections; ++j) r[j] = phi.d[static_cast<std::size_t>(j)];
    CHECK(max_abs(a.head(7) - r.head(7)) <= 1e-6 * max_abs(r.head(7)));
    CHECK(max_abs(a.segment(7, 3) - r.segment(7, 3)) <= 1e-6 * max_abs(r.segment(7, 3)));
    CHECK(max_abs(a.tail(3) - r.tail(3)) <= 1e-6 * max_abs(r.tail(3)));
}

}  // namespace

TEST_CASE("adjoint gradient = forward-sensitivity gradient = dual gradient: terminal, integral and both") {
    const traad::RingRoad ring{7.0 * 260.0 / 22.0};  // the Sugiyama density: waves grow
    const auto s0 = perturbed_ring(ring, 7);
    const double T = 30.0;
    check_adjoint(ring, s0, T, traad::SpeedVarianceObjective::at_end(), [](const TrafficState<D>& s) { return dual_variance(s); },
                  false, 1e-11);
    check_adjoint(ring, s0, T, traad::MeanSpeedObjective::time_averaged(T), [](const TrafficState<D>&) { return D{}; }, true,
                  1e-11);
    check_adjoint(ring, s0, T, VarianceAndMeanSpeed(T), [](const TrafficState<D>& s) { return dual_variance(s); }, true,
                  1e-11);
    check_adjoint(traad::test::braking_lane(), traad::test::braking_lane_start(), 10.0, VarianceAndMeanSpeed(10.0),
                  [](const TrafficState<D>& s) { return dual_variance(s); }, true, 1e-11);
}
