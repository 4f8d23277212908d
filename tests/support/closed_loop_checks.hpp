// Checks of ClosedLoop and TransitionAdjoint (env/closed_loop.hpp, env/transition_adjoint.hpp),
// shared by the environments' test files (one environment per file keeps each file's template
// instantiations few):
//
//   dense_transition_row   (λ, μ, w, g) · ∂F/∂(x, v, a, u_prev) of one step by forward-mode duals
//                          through transition_from with all 2N + 2 inputs seeded, in chunks of 8
//                          (O(N²): the reference, the backward step ClosedLoop had before)
//   check_backward_steps   TransitionAdjoint against dense_transition_row along a closed-loop run,
//                          for random adjoints and for each of λ, μ, w, g alone
//   dual_return            J of a closed loop carried in duals of θ (LinearPolicy)
//   check_three_ways       ClosedLoop's ∂J/∂θ = dual_return's = central differences of J
//   reference_gradient     ∂J/∂θ by the old algorithm: dense_transition_row for every step
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/env/closed_loop.hpp>
#include <traad/core/random.hpp>
#include <traad/env/transition_adjoint.hpp>

namespace closed_loop_checks {

template <class Env>
std::vector<double> dense_transition_row(const Env& env, const traad::TrafficState<double>& s, double a,
                                         double previous, std::span<const double> noise, std::size_t k, double w,
                                         const traad::TrafficState<double>& lambda, double mu,
                                         std::span<const double> g) {
    constexpr int K = 8;
    using D = traad::Dual<double, K>;
    const std::size_t n = s.size();
    const std::size_t inputs = 2 * n + 2;
    std::vector<double> row(inputs);
    traad::TrafficState<D> ds(n);
    typename Env::template Transition<D> tr;
    for (std::size_t first = 0; first < inputs; first += K) {
        const auto seeded = [&](std::size_t j, double value) {
            D d(value);
            if (j >= first && j < first + K) d.d[j - first] = 1.0;
            return d;
        };
        for (std::size_t i = 0; i < n; ++i) {
            ds.x[i] = seeded(i, s.x[i]);
            ds.v[i] = seeded(n + i, s.v[i]);
        }
        env.transition_from(ds, seeded(2 * n, a), seeded(2 * n + 1, previous), noise, k, tr);
        for (int d = 0; d < K && first + static_cast<std::size_t>(d) < inputs; ++d) {
            double sum = w * tr.reward.d[d] + mu * tr.command.d[d];
            for (std::size_t i = 0; i < n; ++i)
                sum += lambda.x[i] * tr.state.x[i].d[d] + lambda.v[i] * tr.state.v[i].d[d];
            for (std::size_t m = 0; m < g.size(); ++m) sum += g[m] * tr.observation[m].d[d];
            row[first + static_cast<std::size_t>(d)] = sum;
        }
    }
    return row;
}

struct StepCounts {
    std::size_t steps = 0, gated = 0, capped = 0, clipped = 0, leader_changes = 0;
    std::size_t nonzero[4] = {0, 0, 0, 0};  // steps in which λ, μ, w, g alone gave a non-zero row
};

// Along `steps` steps of env with a_k = policy(o_k) + offset_k, TransitionAdjoint's row equals
// the dense dual row (relative 1e-10 of the row's largest entry) for random (λ, μ, w, g) and for
// each of them alone (so a dropped term of any of the four fails where it is non-zero).
template <class Env, class Policy>
StepCounts check_backward_steps(Env env, const Policy& policy, std::size_t steps, std::span<const double> offsets) {
    traad::TransitionAdjoint<Env> adjoint;
    traad::EnvRandom rng{99};
    const std::size_t n = env.state().size();
    const std::size_t o = env.observation_size();
    StepCounts counts;
    std::vector<int> leaders;
    for (std::size_t k = 0; k < steps && env.running(); ++k) {
        const traad::TrafficState<double> s = env.state();
        const std::vector<double> noise = env.noise();
        const double previous = env.previous_command();
        const double a = policy.action(env.last().observation) + offsets[k % offsets.size()];
        traad::TrafficState<double> lambda(n);
        for (std::size_t i = 0; i < n; ++i) {
            lambda.x[i] = rng.normal();
            lambda.v[i] = rng.normal();
        }
        std::vector<double> g(o);
        for (double& value : g) value = rng.normal();
        const double mu = rng.normal(), w = 0.5 + rng.uniform();
        const traad::TrafficState<double> zero_state(n);
        const std::vector<double> zero_g(o, 0.0);
        for (int term = -1; term < 4; ++term) {
            const bool all = term < 0;
            const auto& l = all || term == 0 ? lambda : zero_state;
            const double m = all || term == 1 ? mu : 0.0;
            const double ww = all || term == 2 ? w : 0.0;
            const auto& gg = all || term == 3 ? g : zero_g;
            adjoint.apply(env, s, a, previous, noise, env.total_steps(), ww, l, m, gg);
            const std::vector<double> dense =
                dense_transition_row(env, s, a, previous, noise, env.total_steps(), ww, l, m, gg);
            double scale = 0.0;
            for (double value : dense) scale = std::max(scale, std::abs(value));
            const auto& d = adjoint.d_state();
            CAPTURE(k);
            CAPTURE(term);
            for (std::size_t i = 0; i < n; ++i) {
                CAPTURE(i);
                CHECK(std::abs(d.x[i] - dense[i]) <= 1e-10 * std::max(1.0, scale));
                CHECK(std::abs(d.v[i] - dense[n + i]) <= 1e-10 * std::max(1.0, scale));
            }
            CHECK(std::abs(adjoint.d_action() - dense[2 * n]) <= 1e-10 * std::max(1.0, scale));
            CHECK(std::abs(adjoint.d_previous_command() - dense[2 * n + 1]) <= 1e-10 * std::max(1.0, scale));
            if (!all && scale > 1e-8) ++counts.nonzero[term];
        }
        const auto& tr = adjoint.transition();
        counts.gated += tr.gated ? 1 : 0;
        counts.capped += tr.capped ? 1 : 0;
        counts.clipped += tr.action != a ? 1 : 0;
        if (!leaders.empty() && leaders != tr.start_leaders.index) ++counts.leader_changes;
        leaders = tr.start_leaders.index;
        ++counts.steps;
        env.step(a);
        REQUIRE(tr.state.v == env.state().v);  // the recomputed step is the environment's
    }
    return counts;
}

constexpr int P = 4;  // parameters differentiated by the forward-mode check
using DP = traad::Dual<double, P>;

struct DualRun {
    DP J{0.0};
    std::size_t gated = 0;
    std::size_t capped = 0;
    std::size_t leader_changes = 0;
};

// J = Σ γ^k r_k through `steps` steps from env's current state with a = wᵀo + b, carried in
// duals whose directions are θ[seeds[j]]; a copy of env supplies each step's noise and index.
template <class Env>
DualRun dual_return(Env env, const traad::LinearPolicy& policy, std::size_t steps, double gamma,
                    const std::vector<std::size_t>& seeds) {
    std::vector<DP> theta(policy.parameter_count());
    for (std::size_t j = 0; j < theta.size(); ++j) theta[j] = DP(policy.parameters()[static_cast<Eigen::Index>(j)]);
    for (std::size_t d = 0; d < seeds.size(); ++d) theta[seeds[d]].d[d] = 1.0;
    traad::TrafficState<DP> s(env.state().size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        s.x[i] = DP(env.state().x[i]);
        s.v[i] = DP(env.state().v[i]);
    }
    std::vector<DP> o;
    for (double value : env.last().observation) o.push_back(DP(value));
    DP previous(env.previous_command());
    typename Env::template Transition<DP> tr;
    DualRun out;
    std::vector<int> leaders;
    double discount = 1.0;
    for (std::size_t k = 0; k < steps && env.running(); ++k) {
        const DP a = policy.action_of<DP, DP>(std::span<const DP>(o), std::span<const DP>(theta));
        env.transition_from(s, a, previous, env.noise(), env.total_steps(), tr);
        env.step(a.v);  // the same step in doubles: the copy moves on with the same noise
        // The dual values are the environment's own numbers, bit for bit.
        for (std::size_t i = 0; i < s.size(); ++i) {
            REQUIRE(tr.state.x[i].v == env.state().x[i]);
            REQUIRE(tr.state.v[i].v == env.state().v[i]);
        }
        REQUIRE(tr.reward.v == env.last().reward);
        out.J += discount * tr.reward;
        discount *= gamma;
        out.gated += tr.gated ? 1 : 0;
        out.capped += tr.capped ? 1 : 0;
        if (!leaders.empty() && leaders != tr.leaders.index) ++out.leader_changes;
        leaders = tr.leaders.index;
        s = tr.state;
        o = tr.observation;
        previous = tr.command;
    }
    return out;
}

template <class Env, class Policy>
double closed_loop_return(Env env, const Policy& policy, std::size_t steps, double gamma) {
    traad::ClosedLoop<Env> loop{env};
    return loop.run(policy, steps, gamma);
}

template <class Env, class Policy>
Eigen::VectorXd closed_loop_gradient(Env env, const Policy& policy, std::size_t steps, double gamma,
                                     traad::ClosedLoopMemory memory = traad::ClosedLoopMemory::store_states) {
    traad::ClosedLoop<Env> loop{env, memory};
    loop.run(policy, steps, gamma);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    loop.gradient(policy, g);
    return g;
}

// ClosedLoop's ∂J/∂θ_j against dual_return (1e-9) and central differences of J (1e-5) for θ_j, j in
// `seeds`, each of which must matter (|∂J/∂θ_j| > 1e-6).
template <class Env>
void check_three_ways(const Env& start, const traad::LinearPolicy& policy, std::size_t steps, double gamma,
                      const std::vector<std::size_t>& seeds, DualRun& dual) {
    Env env = start;
    traad::ClosedLoop<Env> loop{env};
    const double J = loop.run(policy, steps, gamma);
    REQUIRE(loop.steps() == steps);
    Eigen::VectorXd reverse = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    loop.gradient(policy, reverse);

    dual = dual_return(start, policy, steps, gamma, seeds);
    CHECK(dual.J.v == J);  // the same closed loop
    for (std::size_t d = 0; d < seeds.size(); ++d) {
        const auto j = static_cast<Eigen::Index>(seeds[d]);
        CAPTURE(j);
        const double forward = dual.J.d[d];
        CHECK(std::abs(reverse[j] - forward) <= 1e-9 * std::max(1.0, std::abs(forward)));
        const double h = 1e-6;
        Eigen::VectorXd plus = policy.parameters(), minus = policy.parameters();
        plus[j] += h;
        minus[j] -= h;
        const double fd = (closed_loop_return(start, traad::LinearPolicy{plus}, steps, gamma) -
                           closed_loop_return(start, traad::LinearPolicy{minus}, steps, gamma)) /
                          (2 * h);
        CHECK(std::abs(reverse[j] - fd) <= 1e-5 * std::max(1.0, std::abs(fd)));
        CHECK(std::abs(forward) > 1e-6);  // a parameter that matters
    }
}

// ∂J/∂θ as ClosedLoop computed it before its O(N) backward step: the same recursion with every
// step's row from dense_transition_row.
template <class Env, class Policy>
Eigen::VectorXd reference_gradient(Env env, const Policy& policy, std::size_t steps, double gamma) {
    struct Record {
        traad::TrafficState<double> state;
        std::vector<double> noise, observation;
        std::size_t k;
        double previous, action;
    };
    std::vector<Record> records;
    for (std::size_t k = 0; k < steps && env.running(); ++k) {
        const double a = policy.action(env.last().observation);
        records.push_back({env.state(), env.noise(), env.last().observation, env.total_steps(),
                           env.previous_command(), a});
        env.step(a);
    }
    const std::size_t n = env.state().size();
    Eigen::VectorXd gradient = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    traad::TrafficState<double> lambda(n);
    double mu = 0.0;
    std::vector<double> g(env.observation_size(), 0.0), g_o(g.size());
    for (std::size_t k = records.size(); k-- > 0;) {
        const Record& r = records[k];
        const std::vector<double> row = dense_transition_row(env, r.state, r.action, r.previous, r.noise, r.k,
                                                             std::pow(gamma, static_cast<double>(k)), lambda, mu, g);
        policy.vjp(r.observation, row[2 * n], g_o, gradient);
        for (std::size_t i = 0; i < n; ++i) {
            lambda.x[i] = row[i];
            lambda.v[i] = row[n + i];
        }
        mu = row[2 * n + 1];
        g = g_o;
    }
    return gradient;
}

// The scenario's observe_vjp and add_leaders_adjoint at env's current state, each against a
// forward-mode dual along random tangents t (leaders_along): ⟨g, ∂o t⟩ = ⟨observe_vjp(g), t⟩ and
// ⟨g_l, ∂leaders t⟩ = ⟨add_leaders_adjoint(g_l), t⟩, to round-off.
template <class Env>
void check_observation_adjoint(const Env& env, std::uint64_t seed) {
    using D1 = traad::Dual<double, 1>;
    traad::EnvRandom rng{seed};
    const auto& s = env.state();
    const auto& leaders = env.leaders();
    const std::size_t n = s.size();
    for (int trial = 0; trial < 3; ++trial) {
        traad::TrafficState<double> t(n);
        for (std::size_t i = 0; i < n; ++i) {
            t.x[i] = rng.normal();
            t.v[i] = rng.normal();
        }
        traad::Leaders<D1> dl;
        traad::leaders_along(leaders, t, dl);
        traad::TrafficState<D1> ds(n);
        for (std::size_t i = 0; i < n; ++i) {
            ds.x[i] = D1(s.x[i], {t.x[i]});
            ds.v[i] = D1(s.v[i], {t.v[i]});
        }
        std::vector<D1> o(env.observation_size());
        env.scenario().observe(env.road(), ds, env.time(), dl, env.settings().controlled, std::span<D1>(o));
        std::vector<double> g(o.size());
        for (double& value : g) value = rng.normal();
        double forward = 0.0;
        for (std::size_t m = 0; m < o.size(); ++m) forward += g[m] * o[m].d[0];
        traad::TrafficState<double> g_state(n);
        traad::LeadersAdjoint g_leaders;
        g_leaders.reset(n);
        env.scenario().observe_vjp(env.road(), s, env.time(), leaders, env.settings().controlled, g, g_state, g_leaders);
        traad::add_leaders_adjoint(leaders, g_leaders, g_state);
        double reverse = 0.0;
        for (std::size_t i = 0; i < n; ++i) reverse += g_state.x[i] * t.x[i] + g_state.v[i] * t.v[i];
        CHECK(reverse == doctest::Approx(forward).epsilon(1e-12));
        CHECK(std::abs(forward) > 1e-3);

        // add_leaders_adjoint alone, for random spacing and leader-speed adjoints.
        traad::LeadersAdjoint gl;
        gl.reset(n);
        double along = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
            gl.spacing[i] = rng.normal();
            gl.v_lead[i] = rng.normal();
            along += gl.spacing[i] * dl.spacing[i].d[0] + gl.v_lead[i] * dl.v_lead[i].d[0];
        }
        traad::TrafficState<double> back(n);
        traad::add_leaders_adjoint(leaders, gl, back);
        double through = 0.0;
        for (std::size_t i = 0; i < n; ++i) through += back.x[i] * t.x[i] + back.v[i] * t.v[i];
        CHECK(through == doctest::Approx(along).epsilon(1e-12));
    }
}

// |a − b| <= tol · max(1, |b|) entry by entry, and b not all 0.
inline void check_close(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double tol) {
    REQUIRE(a.size() == b.size());
    for (Eigen::Index j = 0; j < a.size(); ++j) {
        CAPTURE(j);
        CHECK(std::abs(a[j] - b[j]) <= tol * std::max(1.0, std::abs(b[j])));
    }
    CHECK(b.cwiseAbs().maxCoeff() > 1e-6);
}

}  // namespace closed_loop_checks
