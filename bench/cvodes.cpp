// CVODES on the ring at the Sugiyama density (260 m per 22 vehicles), FLOW's IDM, from
// equilibrium with every 7th vehicle moved 0.5 m, over a 60 s horizon (waves start to grow,
// nobody reverses). Tolerances rtol = atol = 1e-6 unless named.
//
//   forward/<solver>/N          the solution alone: BDF with band, KLU or GMRES, or Adams
//   lane/<solver>/N             the same on an open lane: N vehicles 11 m apart at 10 m/s behind
//                               a leader that brakes to 4 m/s at t = 20 s and speeds up to 12 m/s
//                               at t = 30 s
//   forward_sensitivities/N     + 7 global-parameter sensitivities (BDF, automatic = KLU)
//   adjoint/N/k                 gradient of the time-averaged mean speed w.r.t. the 7 parameters
//                               and the 2N initial-state components (one backward solve), at
//                               rtol = atol = 10^-k, k = 6, 8, 10
//   euler_rollout/N/dt_ms       the same gradient of the paper's explicit-Euler scheme (Rollout,
//                               chained VJPs), dt = 100 ms and 10 ms
//   parameters_forward/P        N = 22, forward sensitivities along P per-vehicle parameters
//   parameters_adjoint          N = 22, the adjoint with all 7N per-vehicle parameters
//
// Counters: steps (internal CVODES steps, or Euler steps), vehicle_steps/s (items), and for
// the gradients rel_err, the largest parameter-gradient error relative to a reference adjoint
// at rtol = atol = 1e-11 (max over θ of |g − g_ref| / max |g_ref|). Each CVODES call builds its
// SUNDIALS objects (O(N)) inside the timed region, as a user's call does.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <traad/integrators/cvodes.hpp>
#include <traad/traad.hpp>

namespace {

constexpr double kHorizon = 60.0;  // s

struct Problem {
    traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::RingRoad ring;
    traad::TrafficState<double> initial;

    explicit Problem(std::size_t n) : ring(260.0 / 22.0 * static_cast<double>(n)) {
        initial = ring.evenly_spaced(n, idm.equilibrium_speed(ring.length() / static_cast<double>(n) - idm.length()));
        for (std::size_t i = 0; i < n; i += 7) initial.x[i] += 0.5;
    }
};

traad::CvodesOptions options(traad::CvodesLinearSolver solver = traad::CvodesLinearSolver::automatic,
                             traad::CvodesMethod method = traad::CvodesMethod::bdf, double tol = 1e-6) {
    traad::CvodesOptions o;
    o.method = method;
    o.linear_solver = method == traad::CvodesMethod::bdf ? solver : traad::CvodesLinearSolver::automatic;
    o.rtol = o.atol = tol;
    return o;
}

const auto kObjective = traad::MeanSpeedObjective::time_averaged(kHorizon);

// The reference parameter gradient (adjoint at 1e-11), computed once per N.
const Eigen::VectorXd& reference_gradient(std::size_t n) {
    static std::map<std::size_t, Eigen::VectorXd> cache;
    auto it = cache.find(n);
    if (it == cache.end()) {
        const Problem p(n);
        traad::Cvodes cv{p.idm, p.ring, options(traad::CvodesLinearSolver::band, traad::CvodesMethod::bdf, 1e-11)};
        it = cache.emplace(n, cv.adjoint_gradient(p.initial, 0.0, kHorizon, kObjective).parameters).first;
    }
    return it->second;
}

// A plain loop: Eigen's cwiseAbs().maxCoeff() trips GCC 12's -Wmaybe-uninitialized with AVX-512.
double relative_error(const Eigen::VectorXd& g, std::size_t n) {
    const Eigen::VectorXd& ref = reference_gradient(n);
    double diff = 0.0, scale = 0.0;
    for (Eigen::Index k = 0; k < ref.size(); ++k) {
        diff = std::max(diff, std::abs(g[k] - ref[k]));
        scale = std::max(scale, std::abs(ref[k]));
    }
    return diff / scale;
}

void finish(benchmark::State& state, std::size_t n, long steps) {
    state.counters["steps"] = static_cast<double>(steps);
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n) * steps);
}

void forward(benchmark::State& state, traad::CvodesLinearSolver solver, traad::CvodesMethod method) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Problem p(n);
    traad::Cvodes cv{p.idm, p.ring, options(solver, method)};
    const std::vector<double> times{kHorizon};
    long steps = 0;
    for (auto _ : state) {
        const auto sol = cv.integrate(p.initial, 0.0, times);
        steps = sol.stats.steps;
        benchmark::DoNotOptimize(sol.state.v.data());
    }
    finish(state, n, steps);
}

// A platoon behind a prescribed leader (open lane), the same horizon.
void lane(benchmark::State& state, traad::CvodesLinearSolver solver) {
    const auto n = static_cast<std::size_t>(state.range(0));
    std::vector<double> profile;
    for (int k = 0; k <= 60; ++k) profile.push_back(k < 20 ? 10.0 : (k < 30 ? 4.0 : 12.0));
    const traad::OpenLane road{traad::LeaderProfile{0.0, 1.0, profile}};
    traad::TrafficState<double> initial(n);
    for (std::size_t i = 0; i < n; ++i) {
        initial.x[i] = -11.0 * static_cast<double>(i + 1);
        initial.v[i] = 10.0;
    }
    traad::Cvodes cv{traad::Idm<>{}, road, options(solver)};
    const std::vector<double> times{kHorizon};
    long steps = 0;
    for (auto _ : state) {
        const auto sol = cv.integrate(initial, 0.0, times);
        steps = sol.stats.steps;
        benchmark::DoNotOptimize(sol.state.v.data());
    }
    finish(state, n, steps);
}
void lane_band(benchmark::State& s) { lane(s, traad::CvodesLinearSolver::band); }
void lane_klu(benchmark::State& s) { lane(s, traad::CvodesLinearSolver::klu); }
void lane_gmres(benchmark::State& s) { lane(s, traad::CvodesLinearSolver::gmres); }

void forward_band(benchmark::State& s) { forward(s, traad::CvodesLinearSolver::band, traad::CvodesMethod::bdf); }
void forward_klu(benchmark::State& s) { forward(s, traad::CvodesLinearSolver::klu, traad::CvodesMethod::bdf); }
void forward_gmres(benchmark::State& s) { forward(s, traad::CvodesLinearSolver::gmres, traad::CvodesMethod::bdf); }
void forward_adams(benchmark::State& s) { forward(s, traad::CvodesLinearSolver::automatic, traad::CvodesMethod::adams); }

void forward_sensitivities(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Problem p(n);
    traad::Cvodes cv{p.idm, p.ring, options()};
    const auto directions = traad::SensitivityDirections::all_parameters(7);
    Eigen::VectorXd g;
    long steps = 0;
    for (auto _ : state) {
        const auto fg = cv.forward_gradient(p.initial, 0.0, kHorizon, directions, kObjective);
        g = fg.gradient;
        steps = fg.solution.stats.steps;
        benchmark::DoNotOptimize(g.data());
    }
    finish(state, n, steps);
    state.counters["rel_err"] = relative_error(g, n);
}

void adjoint(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Problem p(n);
    const double tol = std::pow(10.0, -static_cast<double>(state.range(1)));
    traad::Cvodes cv{p.idm, p.ring, options(traad::CvodesLinearSolver::automatic, traad::CvodesMethod::bdf, tol)};
    Eigen::VectorXd g;
    long steps = 0;
    for (auto _ : state) {
        const auto ag = cv.adjoint_gradient(p.initial, 0.0, kHorizon, kObjective);
        g = ag.parameters;
        steps = ag.forward.steps + ag.backward.steps;
        benchmark::DoNotOptimize(g.data());
    }
    finish(state, n, steps);
    state.counters["rel_err"] = relative_error(g, n);
}

// The same objective for the Euler scheme: (1/H) Σ_k dt · v̄(s_k) over k = 0 … K−1.
void euler_rollout(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const double dt = 1e-3 * static_cast<double>(state.range(1));
    const auto steps = static_cast<std::size_t>(std::lround(kHorizon / dt));
    const Problem p(n);
    traad::Rollout rollout{p.idm, p.ring, traad::ExplicitEuler{dt}};
    const double w = dt / kHorizon / static_cast<double>(n);
    Eigen::VectorXd g;
    for (auto _ : state) {
        rollout.run(p.initial, steps);
        const auto grad = rollout.gradient_of_sum(
            [&](std::size_t k, const traad::TrafficState<double>&, traad::TrafficState<double>& lambda) {
                if (k == steps) return;
                for (double& l : lambda.v) l += w;
            });
        g = grad.parameters;
        benchmark::DoNotOptimize(g.data());
    }
    finish(state, n, static_cast<long>(steps));
    state.counters["rel_err"] = relative_error(g, n);
}

// N = 22: forward sensitivities along P per-vehicle parameters (vehicle i, parameter i mod 7)…
void parameters_forward(benchmark::State& state) {
    const std::size_t n = 22;
    const auto count = static_cast<std::size_t>(state.range(0));
    const Problem p(n);
    traad::Cvodes cv{p.idm, p.ring, options()};
    traad::SensitivityDirections d;
    for (std::size_t j = 0; j < count; ++j) d.vehicle_parameters.push_back({j % n, (j / n + j) % 7});
    long steps = 0;
    for (auto _ : state) {
        const auto fg = cv.forward_gradient(p.initial, 0.0, kHorizon, d, kObjective);
        steps = fg.solution.stats.steps;
        benchmark::DoNotOptimize(fg.gradient.data());
    }
    finish(state, n, steps);
}

// …and the adjoint, which gives all 7N of them (and the state) in one backward solve.
void parameters_adjoint(benchmark::State& state) {
    const std::size_t n = 22;
    const Problem p(n);
    traad::Cvodes cv{p.idm, p.ring, options()};
    long steps = 0;
    for (auto _ : state) {
        const auto ag = cv.adjoint_gradient(p.initial, 0.0, kHorizon, kObjective, true);
        steps = ag.forward.steps + ag.backward.steps;
        benchmark::DoNotOptimize(ag.vehicle_parameters.data());
    }
    finish(state, n, steps);
    state.counters["parameters"] = 7.0 * static_cast<double>(n);
}

void sizes(benchmark::internal::Benchmark* b) {
    for (int n : {22, 100, 1000}) b->Arg(n);
}
void large_sizes(benchmark::internal::Benchmark* b) {
    for (int n : {22, 100, 1000, 10000, 100000}) b->Arg(n);
}

}  // namespace

BENCHMARK(forward_band)->Apply(large_sizes)->Unit(benchmark::kMillisecond);
BENCHMARK(forward_klu)->Apply(large_sizes)->Unit(benchmark::kMillisecond);
BENCHMARK(forward_gmres)->Apply(large_sizes)->Unit(benchmark::kMillisecond);
BENCHMARK(forward_adams)->Apply(large_sizes)->Unit(benchmark::kMillisecond);
BENCHMARK(lane_band)->Arg(22)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(lane_klu)->Arg(22)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(lane_gmres)->Arg(22)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(forward_sensitivities)->Apply(sizes)->Unit(benchmark::kMillisecond);
BENCHMARK(adjoint)->ArgsProduct({{22, 100, 1000}, {6, 8, 10}})->Unit(benchmark::kMillisecond);
BENCHMARK(euler_rollout)->ArgsProduct({{22, 100, 1000}, {100, 10}})->Unit(benchmark::kMillisecond);
BENCHMARK(parameters_forward)->Arg(1)->Arg(7)->Arg(28)->Arg(154)->Unit(benchmark::kMillisecond);
BENCHMARK(parameters_adjoint)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
