#pragma once
/// \file
/// Jacobian policies: four interchangeable ways to compute one step and its `StepJacobian`.
///
/// | policy             | how                                                          | cost per step     |
/// |--------------------|--------------------------------------------------------------|-------------------|
/// | `Analytic`         | the integrator's hand-derived blocks                         | O(N)              |
/// | `Dual`             | duals through each vehicle's update, 4 local directions      | O(N)              |
/// | `ColouredDual`     | duals through the whole step, vehicles coloured (4–6 dirs)   | O(N)              |
/// | `DenseDual`        | duals through the whole step, all 2N directions (8 a pass)   | O(N²), a baseline |
/// | `FiniteDifference` | coloured central differences through the whole step          | O(N), for checks  |
///
/// Every policy is called as `policy(model, road, integrator, in, t, out, J)` and fills the
/// same `StepJacobian<double>` and the next state `out` (which may alias `in`). A policy
/// object keeps its scratch buffers, so reusing one avoids allocation; a temporary works too.
/// The integrator must be single-stage (its step touches only a vehicle and its leader:
/// `Integrator::single_stage`); a multi-stage one such as `Rk4` is refused at compile time.
///
/// `Dual` differentiates the integrator's per-vehicle update `vehicle_step(kernel, x, v,
/// spacing, v_lead, ctx)` with the four directions (x_i, v_i, x_L, v_L), entering the spacing
/// through the road contract ∂spacing/∂x_i = −1, ∂spacing/∂x_L = +1 (road/leaders.hpp), and
/// passes the vehicle's `VehicleContext` {t, i} (the key of a stochastic model's draws); the
/// loop runs over vehicles on plain arrays, so the compiler vectorises it across vehicles.
/// `ColouredDual`, `DenseDual` and `FiniteDifference` treat the whole step — road included —
/// as a black box of the state, which is what a generic AD tool does.

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/autodiff/dual_arrays.hpp"
#include "traad/core/config.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/core/state.hpp"
#include "traad/jacobian/colouring.hpp"
#include "traad/jacobian/step_jacobian.hpp"
#include "traad/road/leaders.hpp"

namespace traad::jacobian {

/// An integrator whose step Jacobian has the `StepJacobian` sparsity (`single_stage == true`).
template <class Integrator>
concept SingleStageIntegrator = requires {
    requires Integrator::single_stage;
};

namespace detail {

// Runs the step on seeded duals and copies the derivatives of the directions `slot(j)` (−1: not
// seeded in this pass) into J. Direction 2·slot is the x-seed, 2·slot+1 the v-seed.
template <int K, class Model, class Road, class Integrator, class Slot>
void dual_pass(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
               double t, TrafficState<traad::Dual<double, K>>& din, TrafficState<traad::Dual<double, K>>& dout,
               Leaders<traad::Dual<double, K>>& dleaders, const std::vector<int>& leader, StepJacobian<double>& J,
               Slot&& slot) {
    using D = traad::Dual<double, K>;
    const std::size_t n = in.size();
    din.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
        din.x[j] = D(in.x[j]);
        din.v[j] = D(in.v[j]);
        const int s = slot(j);
        if (s >= 0) {
            din.x[j].d[static_cast<std::size_t>(2 * s)] = 1.0;
            din.v[j].d[static_cast<std::size_t>(2 * s + 1)] = 1.0;
        }
    }
    integrator.advance(model, road, din, t, dout, dleaders);
    const auto rows = J.position_rows();
    for (std::size_t i = 0; i < n; ++i) {
        const int s = slot(i);
        if (s >= 0) {
            rows.xx[i] = dout.x[i].d[static_cast<std::size_t>(2 * s)];
            rows.xv[i] = dout.x[i].d[static_cast<std::size_t>(2 * s + 1)];
            J.vx[i] = dout.v[i].d[static_cast<std::size_t>(2 * s)];
            J.vv[i] = dout.v[i].d[static_cast<std::size_t>(2 * s + 1)];
        }
        const int l = leader[i];
        if (l < 0 || static_cast<std::size_t>(l) == i) continue;
        const int sl = slot(static_cast<std::size_t>(l));
        if (sl >= 0) {
            rows.lxx[i] = dout.x[i].d[static_cast<std::size_t>(2 * sl)];
            rows.lxv[i] = dout.x[i].d[static_cast<std::size_t>(2 * sl + 1)];
            J.lvx[i] = dout.v[i].d[static_cast<std::size_t>(2 * sl)];
            J.lvv[i] = dout.v[i].d[static_cast<std::size_t>(2 * sl + 1)];
        }
    }
}

// Sizes J and copies the leader indices.
inline void size_with_leaders(StepJacobian<double>& J, const std::vector<int>& leader) {
    J.resize(leader.size());
    std::copy(leader.begin(), leader.end(), J.leader.begin());
}

// `size_with_leaders`, and zeroes the leader blocks that no pass writes.
inline void prepare(StepJacobian<double>& J, const std::vector<int>& leader) {
    size_with_leaders(J, leader);
    const auto rows = J.position_rows();
    for (std::size_t i = 0; i < leader.size(); ++i)
        if (leader[i] < 0 || static_cast<std::size_t>(leader[i]) == i) rows.lxx[i] = rows.lxv[i] = J.lvx[i] = J.lvv[i] = 0.0;
}

template <int K>
struct DualBuffers {
    TrafficState<traad::Dual<double, K>> in, out;
    Leaders<traad::Dual<double, K>> leaders;
};

template <int K>
struct DualArrayBuffers {
    DualArrayState<K> in;
    // c(i) and c(L(i)) (−1 without a leader in the state, or with itself as leader), as 8-byte
    // integers: the vehicle loop that reads them vectorises only with 8-byte elements.
    std::vector<std::int64_t> own_colour, leader_colour;
    std::uint64_t seeded_generation = 0;  // the colouring these and `in`'s seeds are for (0: none)
    std::size_t seeded_size = 0;
};

// A sink of `advance_into` that keeps nothing: what the requirement on the integrator names.
template <int K>
inline constexpr auto ignore_vehicle = [](std::size_t, const traad::Dual<double, K>&, const traad::Dual<double, K>&) {};

}  // namespace detail

/// Hand-derived blocks from the integrator (`advance_with_jacobian`).
class Analytic {
public:
    template <class Model, class Road, SingleStageIntegrator Integrator>
    void operator()(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
                    double t, TrafficState<double>& out, StepJacobian<double>& J) {
        integrator.advance_with_jacobian(model, road, in, t, out, leaders_, J);
    }

private:
    Leaders<double> leaders_;
};

/// Forward-mode duals through each vehicle's update with the four local directions
/// (x_i, v_i, x_L, v_L): row block i of J is exactly the derivative of that update.
class Dual {
public:
    template <class Model, class Road, SingleStageIntegrator Integrator>
    void operator()(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
                    double t, TrafficState<double>& out, StepJacobian<double>& J) {
        road.leaders(in, t, leaders_);
        const std::size_t n = in.size();
        J.resize(n);
        out.resize(n);
        std::copy(leaders_.index.begin(), leaders_.index.end(), J.leader.begin());
        rows(model, integrator, t, n, in.x.data(), in.v.data(), leaders_.index.data(), leaders_.spacing.data(),
             leaders_.v_lead.data(), J, out.x.data(), out.v.data());
    }

private:
    template <class Model, class Integrator>
    static void rows(const Model& model, const Integrator& integrator, double t, std::size_t n, const double* x,
                     const double* v, const int* leader, const double* spacing, const double* v_lead,
                     StepJacobian<double>& J, double* x_out, double* v_out) {
        using D = traad::Dual<double, 4>;  // directions: x_i, v_i, x_L, v_L
        const auto rows = J.position_rows();
        double* jxx = rows.xx;
        double* jxv = rows.xv;
        double* jvx = J.vx.data();
        double* jvv = J.vv.data();
        double* jlxx = rows.lxx;
        double* jlxv = rows.lxv;
        double* jlvx = J.lvx.data();
        double* jlvv = J.lvv.data();
        model.with_kernel([&](const auto kernel) TRAAD_FLATTEN {
            TRAAD_NO_LOOP_CARRIED_DEPENDENCE
            for (std::size_t i = 0; i < n; ++i) {
                // A leader in the state enters through the x_L, v_L directions; a vehicle that
                // leads itself (a ring of one) through its own; an external leader not at all.
                const bool self = leader[i] == static_cast<int>(i);
                const double other = (leader[i] >= 0 && !self) ? 1.0 : 0.0;
                const double own = self ? 1.0 : 0.0;
                const D xi(x[i], {1.0, 0.0, 0.0, 0.0});
                const D vi(v[i], {0.0, 1.0, 0.0, 0.0});
                const D si(spacing[i], {own - 1.0, 0.0, other, 0.0});
                const D li(v_lead[i], {0.0, own, 0.0, other});
                const auto next = integrator.vehicle_step(kernel, xi, vi, si, li, VehicleContext{t, i});
                jxx[i] = next.x.d[0];
                jxv[i] = next.x.d[1];
                jlxx[i] = next.x.d[2];
                jlxv[i] = next.x.d[3];
                jvx[i] = next.v.d[0];
                jvv[i] = next.v.d[1];
                jlvx[i] = next.v.d[2];
                jlvv[i] = next.v.d[3];
                x_out[i] = next.x.v;
                v_out[i] = next.v.v;
            }
        });
    }

    Leaders<double> leaders_;
};

/// Forward-mode duals through the whole step (road, model and integrator as one function of
/// the state) with a colouring of the leader graph (`LeaderColouring`): 4 directions for an
/// open lane or an even ring, 6 for an odd ring, more passes only for unusual graphs. Where the
/// integrator steps a `DualArrayState` (a single-stage scheme on a chain road), the duals are
/// stored one array per direction and one pass takes all colours, so the step's vehicle loop
/// vectorises across vehicles; elsewhere they are a `TrafficState` of duals.
class ColouredDual {
public:
    template <class Model, class Road, SingleStageIntegrator Integrator>
    void operator()(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
                    double t, TrafficState<double>& out, StepJacobian<double>& J) {
        leader_graph(road, in, t);
        if constexpr (requires { integrator.advance_into(model, road, arrays4_.in, t, detail::ignore_vehicle<4>); }) {
            // A chain road's leader graph is a path or a cycle: 2 colours, 3 for an odd cycle.
            // The pass writes every entry of every block (zeros included): no `prepare`.
            detail::size_with_leaders(J, probe_.index);
            assert(colouring_.count() <= 3);
            if (colouring_.count() <= 2)
                run_arrays(arrays4_, model, road, integrator, in, t, out, J);
            else
                run_arrays(arrays6_, model, road, integrator, in, t, out, J);
        } else {
            detail::prepare(J, probe_.index);
            if (colouring_.count() <= 2)
                run(buffers4_, model, road, integrator, in, t, out, J);
            else
                run(buffers6_, model, road, integrator, in, t, out, J);
        }
    }

    /// The colouring used by the last call.
    const LeaderColouring& colouring() const noexcept { return colouring_; }

private:
    template <int K, class Model, class Road, class Integrator>
    void run(detail::DualBuffers<K>& b, const Model& model, const Road& road, const Integrator& integrator,
             const TrafficState<double>& in, double t, TrafficState<double>& out, StepJacobian<double>& J) {
        constexpr int per_pass = K / 2;
        const int passes = (colouring_.count() + per_pass - 1) / per_pass;
        for (int p = 0; p < passes; ++p) {
            detail::dual_pass<K>(model, road, integrator, in, t, b.in, b.out, b.leaders, probe_.index, J,
                                 [&](std::size_t j) {
                                     const int c = colouring_.colour(j) - p * per_pass;
                                     return (c >= 0 && c < per_pass) ? c : -1;
                                 });
        }
        const std::size_t n = in.size();
        out.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            out.x[i] = b.out.x[i].v;
            out.v[i] = b.out.v[i].v;
        }
    }

    // The leaders' indices into probe_.index, coloured. On a chain road they are i − 1 and the
    // front's (the `ChainRoad` contract), so only a change of the front's or of N recolours.
    template <class Road>
    void leader_graph(const Road& road, const TrafficState<double>& in, double t) {
        if constexpr (ChainRoad<Road>) {
            require_consistent_sizes(in, "ColouredDual: in");  // before the road reads it
            const std::size_t n = in.size();
            if (n > 0) {
                const int front = road.front_leader(in, t).index;
                if (chain_graph_ && probe_.index.size() == n && probe_.index[0] == front) return;
                probe_.index.resize(n);
                probe_.index[0] = front;
                for (std::size_t i = 1; i < n; ++i) probe_.index[i] = static_cast<int>(i - 1);
                colouring_.update(probe_.index);
                chain_graph_ = true;
                return;
            }
        }
        road.leaders(in, t, probe_);
        colouring_.update(probe_.index);
        chain_graph_ = false;
    }

    // One pass of all colours (C = K/2 <= 3) on duals in structure-of-arrays form, where the
    // integrator steps such a state (a chain road): the vehicle loop vectorises across vehicles.
    template <int K, class Model, class Road, class Integrator>
    void run_arrays(detail::DualArrayBuffers<K>& b, const Model& model, const Road& road, const Integrator& integrator,
                    const TrafficState<double>& in, double t, TrafficState<double>& out, StepJacobian<double>& J) {
        constexpr int colours = K / 2;
        const std::size_t n = in.size();
        const int* colour = colouring_.colours();
        b.in.resize(n);
        std::copy_n(in.x.data(), n, b.in.x.value());
        std::copy_n(in.v.data(), n, b.in.v.value());
        // Colour c's x-seed is direction 2c, its v-seed direction 2c + 1. The seeds depend on the
        // colouring alone, so they are written only when it changed.
        const int* leader = probe_.index.data();
        if (b.seeded_generation != colouring_.generation() || b.seeded_size != n) {
            // And the colour of each vehicle's leader in the state (−1: none, or itself).
            b.own_colour.assign(colour, colour + n);
            b.leader_colour.resize(n);
            for (std::size_t i = 0; i < n; ++i) {
                const int l = leader[i];
                b.leader_colour[i] = (l >= 0 && static_cast<std::size_t>(l) != i) ? colour[l] : -1;
            }
            for (int c = 0; c < colours; ++c) {
                double* x_seed = b.in.x.derivative(2 * c);
                double* v_seed = b.in.v.derivative(2 * c + 1);
                std::fill_n(b.in.x.derivative(2 * c + 1), n, 0.0);
                std::fill_n(b.in.v.derivative(2 * c), n, 0.0);
                for (std::size_t j = 0; j < n; ++j) x_seed[j] = v_seed[j] = colour[j] == c ? 1.0 : 0.0;
            }
            b.seeded_generation = colouring_.generation();
            b.seeded_size = n;
        }
        // Row block i: its own columns in the directions of c(i), its leader's in those of c(L(i))
        // (zero without a leader in the state, or with itself as leader: no colour matches −1),
        // taken from each vehicle's new duals inside the step's vehicle loop, where `out` is
        // written too (the loop reads only b.in, so `out` may be `in`).
        out.resize(n);
        double* const x_out = out.x.data();
        double* const v_out = out.v.data();
        const auto rows = J.position_rows();
        double* const vx = J.vx.data();
        double* const vv = J.vv.data();
        double* const lvx = J.lvx.data();
        double* const lvv = J.lvv.data();
        const std::int64_t* const own_colour = b.own_colour.data();
        const std::int64_t* const leader_colour = b.leader_colour.data();
        using D = traad::Dual<double, K>;
        integrator.advance_into(model, road, b.in, t, [=](std::size_t i, const D& x_next, const D& v_next) {
            const std::int64_t own = own_colour[i], lead = leader_colour[i];
            double xx = 0.0, xv = 0.0, dvx = 0.0, dvv = 0.0, lxx = 0.0, lxv = 0.0, ldvx = 0.0, ldvv = 0.0;
            // Colour by colour, unrolled at compile time (a loop here keeps GCC from
            // vectorising the vehicle loop around it).
            const auto pick = [&]<int c>(std::integral_constant<int, c>) {
                constexpr auto x_dir = static_cast<std::size_t>(2 * c), v_dir = x_dir + 1;
                const std::uint64_t is_own = traad::detail::mask_of(own == c), is_lead = traad::detail::mask_of(lead == c);
                xx = traad::detail::select_bits(is_own, x_next.d[x_dir], xx);
                xv = traad::detail::select_bits(is_own, x_next.d[v_dir], xv);
                dvx = traad::detail::select_bits(is_own, v_next.d[x_dir], dvx);
                dvv = traad::detail::select_bits(is_own, v_next.d[v_dir], dvv);
                lxx = traad::detail::select_bits(is_lead, x_next.d[x_dir], lxx);
                lxv = traad::detail::select_bits(is_lead, x_next.d[v_dir], lxv);
                ldvx = traad::detail::select_bits(is_lead, v_next.d[x_dir], ldvx);
                ldvv = traad::detail::select_bits(is_lead, v_next.d[v_dir], ldvv);
            };
            [&]<int... c>(std::integer_sequence<int, c...>) {
                (pick(std::integral_constant<int, c>{}), ...);
            }(std::make_integer_sequence<int, colours>{});
            rows.xx[i] = xx;
            rows.xv[i] = xv;
            vx[i] = dvx;
            vv[i] = dvv;
            rows.lxx[i] = lxx;
            rows.lxv[i] = lxv;
            lvx[i] = ldvx;
            lvv[i] = ldvv;
            x_out[i] = x_next.v;
            v_out[i] = v_next.v;
        });
    }

    Leaders<double> probe_;
    bool chain_graph_ = false;  // probe_.index is a chain's graph, built by leader_graph
    LeaderColouring colouring_;
    detail::DualBuffers<4> buffers4_;
    detail::DualBuffers<6> buffers6_;
    detail::DualArrayBuffers<4> arrays4_;
    detail::DualArrayBuffers<6> arrays6_;
};

/// Forward-mode duals over all 2N input directions, 8 per pass (4 vehicles): the naive
/// O(N²) forward mode that a generic tool performs, kept as the benchmarks' baseline.
class DenseDual {
public:
    static constexpr int width = 8;

    template <class Model, class Road, SingleStageIntegrator Integrator>
    void operator()(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
                    double t, TrafficState<double>& out, StepJacobian<double>& J) {
        road.leaders(in, t, probe_);
        detail::prepare(J, probe_.index);
        constexpr std::size_t vehicles_per_pass = width / 2;
        const std::size_t n = in.size();
        for (std::size_t first = 0; first < n; first += vehicles_per_pass) {
            detail::dual_pass<width>(model, road, integrator, in, t, b_.in, b_.out, b_.leaders, probe_.index, J,
                                     [&](std::size_t j) {
                                         return (j >= first && j < first + vehicles_per_pass)
                                                    ? static_cast<int>(j - first)
                                                    : -1;
                                     });
        }
        out.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            out.x[i] = b_.out.x[i].v;
            out.v[i] = b_.out.v[i].v;
        }
    }

private:
    Leaders<double> probe_;
    detail::DualBuffers<width> b_;
};

/// Coloured central differences with step h_j = relative_step · max(1, |u_j|) for each input.
/// Accurate to about 1e-8 relative away from kinks (clip, floors); meant for checks.
class FiniteDifference {
public:
    explicit FiniteDifference(double relative_step = 1e-6) : h_(relative_step) {
        traad::detail::require_positive("FiniteDifference", "relative_step", relative_step);
    }

    template <class Model, class Road, SingleStageIntegrator Integrator>
    void operator()(const Model& model, const Road& road, const Integrator& integrator, const TrafficState<double>& in,
                    double t, TrafficState<double>& out, StepJacobian<double>& J) {
        road.leaders(in, t, leaders_);
        colouring_.update(leaders_.index);
        detail::prepare(J, leaders_.index);
        const auto rows = J.position_rows();
        base_ = in;  // `out` may alias `in`
        const std::size_t n = base_.size();
        for (int c = 0; c < colouring_.count(); ++c) {
            for (int component = 0; component < 2; ++component) {
                plus_ = base_;
                minus_ = base_;
                for (std::size_t j = 0; j < n; ++j) {
                    if (colouring_.colour(j) != c) continue;
                    auto& up = component == 0 ? plus_.x[j] : plus_.v[j];
                    auto& down = component == 0 ? minus_.x[j] : minus_.v[j];
                    const double h = step(component == 0 ? base_.x[j] : base_.v[j]);
                    up += h;
                    down -= h;
                }
                integrator.advance(model, road, plus_, t, out_plus_, leaders_);
                integrator.advance(model, road, minus_, t, out_minus_, leaders_);
                for (std::size_t i = 0; i < n; ++i) {
                    auto read = [&](std::size_t j, double& dx, double& dv) {
                        const double h = step(component == 0 ? base_.x[j] : base_.v[j]);
                        const double inv = 1.0 / ((component == 0 ? base_.x[j] + h : base_.v[j] + h) -
                                                  (component == 0 ? base_.x[j] - h : base_.v[j] - h));
                        dx = (out_plus_.x[i] - out_minus_.x[i]) * inv;
                        dv = (out_plus_.v[i] - out_minus_.v[i]) * inv;
                    };
                    if (colouring_.colour(i) == c)
                        read(i, component == 0 ? rows.xx[i] : rows.xv[i], component == 0 ? J.vx[i] : J.vv[i]);
                    const int l = J.leader[i];
                    if (l >= 0 && static_cast<std::size_t>(l) != i && colouring_.colour(static_cast<std::size_t>(l)) == c)
                        read(static_cast<std::size_t>(l), component == 0 ? rows.lxx[i] : rows.lxv[i],
                             component == 0 ? J.lvx[i] : J.lvv[i]);
                }
            }
        }
        integrator.advance(model, road, base_, t, out, leaders_);
    }

private:
    double step(double u) const { return h_ * std::max(1.0, std::abs(u)); }

    double h_;
    Leaders<double> leaders_;
    LeaderColouring colouring_;
    TrafficState<double> base_, plus_, minus_, out_plus_, out_minus_;
};

}  // namespace traad::jacobian
