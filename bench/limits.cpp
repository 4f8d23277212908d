// The distance to the limit: traad against hand-written loops of its own work, in one binary.
//
// The work is one explicit-Euler IDM step (FLOW's highway IDM, dt = 0.1 s, δ = 4) of N vehicles
// on an open lane, the front one on a free road; the state has the vehicles 20 ± 0.5 m apart at
// speeds uniform in [10, 20] m/s, so every v' > 0 (no clip). The reference loops are written
// plainly for speed — structure of arrays, the leader of vehicle i is i − 1, the front vehicle
// peeled off, no validation, no leader search — and check themselves against traad at start-up
// (they stop the program if they disagree):
//
//   limit_forward / traad_forward        the step
//   limit_jacobian / traad_jacobian      the step and its compact Jacobian: the four speed-row
//                                        entries per vehicle (the position rows [1, dt | 0 0] are
//                                        uniform), jacobian::Analytic for traad; both keep the
//                                        speed clip v' = max(0, ·) and select its rows' entries
//                                        (0 where clipped, never 0 · ∞), though no vehicle is at
//                                        the clip in this state
//   limit_chain / traad_chain_*          ∂(Σ v_T)/∂s_0 through T = 100 steps: record the states
//                                        (and the Jacobians), then the chain of VJPs backwards;
//                                        traad's Rollout recomputes J_k in the backward pass
//                                        and applies it in the same loop (`_recomputed`, its
//                                        default: SingleStage::transpose_step, as no parameter
//                                        gradient is asked for) or keeps them (`_stored`,
//                                        RolloutOptions::store_jacobians)
//   limit_vjp_chain / traad_vjp_chain_*  the backward pass alone (the VJP chain), from one
//                                        recorded run; traad carries λ from step to step in two
//                                        parts (SingleStage::transpose_step_in_parts)
//   traad_forward_rollout                the same T steps forward only (the chain's yardstick)
//
// bench/report.py prints traad/limit for each pair (docs/benchmarks.md, "Limits").

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>

#include <traad/traad.hpp>

namespace {

constexpr double kDt = 0.1;
constexpr std::size_t kChainSteps = 100;

// The benchmark state (file comment), from a SplitMix64 stream.
traad::TrafficState<double> lane_state(std::size_t n) {
    std::uint64_t z = 0x5eed;
    const auto uniform = [&] {
        z += 0x9e3779b97f4a7c15ULL;
        return static_cast<double>(traad::detail::splitmix64(z) >> 11) * 0x1.0p-53;
    };
    traad::TrafficState<double> s(n);
    double x = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        s.x[i] = x;
        s.v[i] = 10.0 + 10.0 * uniform();
        x -= 20.0 + (uniform() - 0.5);
    }
    return s;
}

// FLOW's highway IDM as plain constants.
struct Idm4 {
    double a, b, v0, time_headway, s0, length, c, inv_v0;
    Idm4() {
        const auto p = traad::IdmParameters<>::flow_highway();
        a = p.max_acceleration;
        b = p.comfortable_deceleration;
        v0 = p.desired_speed;
        time_headway = p.time_headway;
        s0 = p.min_gap;
        length = p.length;
        c = 1.0 / (2.0 * std::sqrt(a * b));
        inv_v0 = 1.0 / v0;
    }
    // a_IDM at speed v behind a leader at v_lead with gap s, the free term r³·r as traad forms it.
    double acceleration(double v, double v_lead, double gap) const {
        const double r = v * inv_v0;
        const double q = (s0 + v * time_headway + v * (v - v_lead) * c) * (1.0 / gap);
        return a * (1.0 - (r * r * r) * r - q * q);
    }
};

// The forward step (file comment): x' = x + v dt, v' = max(0, v + a dt).
void reference_step(const Idm4 m, std::size_t n, const double* __restrict x, const double* __restrict v,
                    double* __restrict xo, double* __restrict vo) {
    const double r0 = v[0] * m.inv_v0;
    const double a0 = m.a * (1.0 - (r0 * r0 * r0) * r0);  // the free road: no interaction term
    xo[0] = x[0] + v[0] * kDt;
    vo[0] = std::max(0.0, v[0] + a0 * kDt);
    for (std::size_t i = 1; i < n; ++i) {
        const double acc = m.acceleration(v[i], v[i - 1], x[i - 1] - x[i] - m.length);
        xo[i] = x[i] + v[i] * kDt;
        vo[i] = std::max(0.0, v[i] + acc * kDt);
    }
}

// The step and its speed rows: ∂v'_i/∂(x_i, v_i, x_{i−1}, v_{i−1}), each selected to 0 where the
// speed is clipped (v_i + a dt <= 0), as traad's ExplicitEuler::blocks does.
struct CompactJacobian {
    std::vector<double> vx, vv, lvx, lvv;
    void resize(std::size_t n) {
        for (auto* a : {&vx, &vv, &lvx, &lvv}) a->resize(n);
    }
};

void reference_jacobian(const Idm4 m, std::size_t n, const double* __restrict x, const double* __restrict v,
                        double* __restrict xo, double* __restrict vo, CompactJacobian& J) {
    double* __restrict jvx = J.vx.data();
    double* __restrict jvv = J.vv.data();
    double* __restrict jlvx = J.lvx.data();
    double* __restrict jlvv = J.lvv.data();
    {
        const double r = v[0] * m.inv_v0;
        const double v_new = v[0] + m.a * (1.0 - (r * r * r) * r) * kDt;
        const bool live = !(v_new <= 0.0);
        xo[0] = x[0] + v[0] * kDt;
        vo[0] = live ? v_new : 0.0;
        jvx[0] = 0.0;
        jvv[0] = live ? 1.0 - kDt * m.a * 4.0 * (r * r * r) * m.inv_v0 : 0.0;
        jlvx[0] = jlvv[0] = 0.0;
    }
    for (std::size_t i = 1; i < n; ++i) {
        const double vi = v[i], vl = v[i - 1];
        const double r = vi * m.inv_v0, r3 = r * r * r;
        const double inv_gap = 1.0 / (x[i - 1] - x[i] - m.length);
        const double q = (m.s0 + vi * m.time_headway + vi * (vi - vl) * m.c) * inv_gap;
        const double k = 2.0 * m.a * q * inv_gap;  // −∂a/∂s* · 1/s, ∂a/∂s = k q
        const double acc = m.a * (1.0 - r3 * r - q * q);
        const double v_new = vi + acc * kDt;
        const bool live = !(v_new <= 0.0);
        xo[i] = x[i] + vi * kDt;
        vo[i] = live ? v_new : 0.0;
        jvx[i] = live ? -kDt * k * q : 0.0;
        jvv[i] = live ? 1.0 + kDt * (-m.a * 4.0 * r3 * m.inv_v0 - k * (m.time_headway + (2.0 * vi - vl) * m.c)) : 0.0;
        jlvx[i] = live ? kDt * k * q : 0.0;
        jlvv[i] = live ? kDt * k * vi * m.c : 0.0;
    }
}

// Record T steps with their speed rows, then the VJP chain from g = (0, 1) (Σ v_T).
// λ' = Jᵀλ: x'_i = x_i + dt v_i; v'_i from (x_i, v_i) and the leader's (x_{i−1}, v_{i−1}).
void vjp(const CompactJacobian& J, std::size_t n, const double* __restrict lx, const double* __restrict lv,
         double* __restrict nx, double* __restrict nv) {
    const double* __restrict vx = J.vx.data();
    const double* __restrict vv = J.vv.data();
    const double* __restrict lvx = J.lvx.data();
    const double* __restrict lvv = J.lvv.data();
    for (std::size_t i = 0; i + 1 < n; ++i) {
        nx[i] = lx[i] + lv[i] * vx[i] + lv[i + 1] * lvx[i + 1];
        nv[i] = lx[i] * kDt + lv[i] * vv[i] + lv[i + 1] * lvv[i + 1];
    }
    nx[n - 1] = lx[n - 1] + lv[n - 1] * vx[n - 1];
    nv[n - 1] = lx[n - 1] * kDt + lv[n - 1] * vv[n - 1];
}

struct Chain {
    std::vector<traad::TrafficState<double>> states;
    std::vector<CompactJacobian> jacobians;
    std::vector<double> lx, lv, nx, nv;
    explicit Chain(std::size_t n) : states(kChainSteps + 1, traad::TrafficState<double>(n)), jacobians(kChainSteps) {
        for (auto& J : jacobians) J.resize(n);
        for (auto* a : {&lx, &lv, &nx, &nv}) a->resize(n);
    }
    void run(const Idm4& m, const traad::TrafficState<double>& s0) {
        record(m, s0);
        backward();
    }
    void record(const Idm4& m, const traad::TrafficState<double>& s0) {
        const std::size_t n = s0.size();
        states[0] = s0;
        for (std::size_t k = 0; k < kChainSteps; ++k)
            reference_jacobian(m, n, states[k].x.data(), states[k].v.data(), states[k + 1].x.data(),
                               states[k + 1].v.data(), jacobians[k]);
    }
    void backward() {
        const std::size_t n = lx.size();
        std::fill(lx.begin(), lx.end(), 0.0);
        std::fill(lv.begin(), lv.end(), 1.0);
        for (std::size_t k = kChainSteps; k-- > 0;) {
            vjp(jacobians[k], n, lx.data(), lv.data(), nx.data(), nv.data());
            lx.swap(nx);
            lv.swap(nv);
        }
    }
};

struct Traad {
    traad::Idm<> idm{traad::IdmParameters<>::flow_highway()};
    traad::OpenLane lane{};
    traad::ExplicitEuler euler{kDt};
};

double max_relative(const std::vector<double>& a, const std::vector<double>& b) {
    double worst = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i)
        worst = std::max(worst, std::abs(a[i] - b[i]) / std::max(1.0, std::abs(b[i])));
    return worst;
}

// The reference loops against traad at one size (file comment); exits on a disagreement.
void check_against_traad(std::size_t n) {
    const Idm4 m;
    const Traad t;
    const auto s = lane_state(n);
    traad::TrafficState<double> mine(n), theirs;
    traad::Leaders<double> ws;
    traad::StepJacobian<double> J;
    CompactJacobian C;
    C.resize(n);
    reference_jacobian(m, n, s.x.data(), s.v.data(), mine.x.data(), mine.v.data(), C);
    traad::step(t.idm, t.lane, t.euler, s, 0.0, theirs, J, traad::jacobian::Analytic{});
    const double e_state = std::max(max_relative(mine.x, theirs.x), max_relative(mine.v, theirs.v));
    const double e_jac = std::max({max_relative(C.vx, J.vx), max_relative(C.vv, J.vv), max_relative(C.lvx, J.lvx),
                                   max_relative(C.lvv, J.lvv)});
    reference_step(m, n, s.x.data(), s.v.data(), mine.x.data(), mine.v.data());
    const double e_forward = max_relative(mine.v, theirs.v);
    Chain chain(n);
    chain.run(m, s);
    traad::Rollout rollout{t.idm, t.lane, t.euler, traad::RolloutOptions{false, false, false}};
    rollout.run(s, kChainSteps);
    const auto g = rollout.gradient_of_final(traad::TrafficState<double>(std::vector<double>(n, 0.0),
                                                                          std::vector<double>(n, 1.0)));
    const double e_chain = std::max(max_relative(chain.lx, g.initial_state.x), max_relative(chain.lv, g.initial_state.v));
    std::fprintf(stderr, "limits: N = %zu: forward %.1e, step %.1e, Jacobian %.1e, chain %.1e (max relative difference to traad)\n",
                 n, e_forward, e_state, e_jac, e_chain);
    if (!(e_forward <= 1e-12 && e_state <= 1e-12 && e_jac <= 1e-12 && e_chain <= 1e-10)) {
        std::fprintf(stderr, "limits: the reference loops disagree with traad; not timing them\n");
        std::exit(1);
    }
}

// Times `work` (which returns a pointer to what it wrote, kept from the optimiser) per
// iteration; `items` vehicle-steps per call.
template <class Work>
void timed(benchmark::State& state, std::size_t items, Work&& work) {
    for (auto _ : state) {
        benchmark::DoNotOptimize(work());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(items));
}

void limit_forward(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Idm4 m;
    const auto s = lane_state(n);
    traad::TrafficState<double> out(n);
    timed(state, n, [&] {
        reference_step(m, n, s.x.data(), s.v.data(), out.x.data(), out.v.data());
        return out.v.data();
    });
}

void traad_forward(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Traad t;
    const auto s = lane_state(n);
    traad::TrafficState<double> out;
    traad::Leaders<double> ws;
    timed(state, n, [&] {
        traad::step(t.idm, t.lane, t.euler, s, 0.0, out, ws);
        return out.v.data();
    });
}

void limit_jacobian(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Idm4 m;
    const auto s = lane_state(n);
    traad::TrafficState<double> out(n);
    CompactJacobian J;
    J.resize(n);
    timed(state, n, [&] {
        reference_jacobian(m, n, s.x.data(), s.v.data(), out.x.data(), out.v.data(), J);
        return J.vv.data();
    });
}

void traad_jacobian(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Traad t;
    const auto s = lane_state(n);
    traad::TrafficState<double> out;
    traad::StepJacobian<double> J;
    traad::jacobian::Analytic policy;
    timed(state, n, [&] {
        traad::step(t.idm, t.lane, t.euler, s, 0.0, out, J, policy);
        return J.vv.data();
    });
}

// T plain traad steps: the forward rollout the chain's cost is compared with.
void traad_forward_rollout(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Traad t;
    const auto s = lane_state(n);
    traad::TrafficState<double> a, b;
    traad::Leaders<double> ws;
    timed(state, n * kChainSteps, [&] {
        a = s;
        for (std::size_t k = 0; k < kChainSteps; ++k) {
            traad::step(t.idm, t.lane, t.euler, a, 0.0, b, ws);
            std::swap(a, b);
        }
        return a.v.data();
    });
}

void limit_chain(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Idm4 m;
    const auto s = lane_state(n);
    Chain chain(n);
    timed(state, n * kChainSteps, [&] {
        chain.run(m, s);
        return chain.lv.data();
    });
}

template <bool Store>
void traad_chain(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Traad t;
    const auto s = lane_state(n);
    traad::Rollout rollout{t.idm, t.lane, t.euler, traad::RolloutOptions{false, false, Store}};
    const traad::TrafficState<double> g(std::vector<double>(n, 0.0), std::vector<double>(n, 1.0));
    rollout.run(s, kChainSteps);  // the buffers, once
    traad::RolloutGradient grad;
    timed(state, n * kChainSteps, [&] {
        rollout.run(s, kChainSteps);
        grad = rollout.gradient_of_final(g);
        return grad.initial_state.v.data();
    });
}
void traad_chain_recomputed(benchmark::State& s) { traad_chain<false>(s); }
void traad_chain_stored(benchmark::State& s) { traad_chain<true>(s); }

// The backward passes alone, from the recorded run.
void limit_vjp_chain(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    Chain chain(n);
    chain.record(Idm4{}, lane_state(n));
    timed(state, n * kChainSteps, [&] {
        chain.backward();
        return chain.lv.data();
    });
}

template <bool Store>
void traad_vjp_chain(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0));
    const Traad t;
    traad::Rollout rollout{t.idm, t.lane, t.euler, traad::RolloutOptions{false, false, Store}};
    const traad::TrafficState<double> g(std::vector<double>(n, 0.0), std::vector<double>(n, 1.0));
    rollout.run(lane_state(n), kChainSteps);
    traad::RolloutGradient grad;
    timed(state, n * kChainSteps, [&] {
        grad = rollout.gradient_of_final(g);
        return grad.initial_state.v.data();
    });
}
void traad_vjp_chain_recomputed(benchmark::State& s) { traad_vjp_chain<false>(s); }
void traad_vjp_chain_stored(benchmark::State& s) { traad_vjp_chain<true>(s); }

void sizes(benchmark::internal::Benchmark* b) {
    for (int n : {64, 512, 4096}) b->Arg(n);
}

}  // namespace

BENCHMARK(limit_forward)->Apply(sizes);
BENCHMARK(traad_forward)->Apply(sizes);
BENCHMARK(limit_jacobian)->Apply(sizes);
BENCHMARK(traad_jacobian)->Apply(sizes);
BENCHMARK(traad_forward_rollout)->Arg(512)->Arg(4096);
BENCHMARK(limit_chain)->Arg(512)->Arg(4096);
BENCHMARK(traad_chain_recomputed)->Arg(512)->Arg(4096);
BENCHMARK(traad_chain_stored)->Arg(512)->Arg(4096);
BENCHMARK(limit_vjp_chain)->Arg(512)->Arg(4096);
BENCHMARK(traad_vjp_chain_recomputed)->Arg(512)->Arg(4096);
BENCHMARK(traad_vjp_chain_stored)->Arg(512)->Arg(4096);

int main(int argc, char** argv) {
    for (std::size_t n : {8, 512}) check_against_traad(n);
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
