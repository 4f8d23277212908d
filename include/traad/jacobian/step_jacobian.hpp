#pragma once
/// \file
/// `StepJacobian<T>`: the Jacobian of one simulation step s_{t+1} = Φ(s_t) in O(N) memory.
///
/// In a car-following step the new state of vehicle i depends only on its own state and on
/// its leader's, so row block i of the 2N×2N Jacobian has two non-zero 2×2 blocks:
///
///     ∂(x'_i, v'_i)/∂(x_i, v_i) = [xx xv; vx vv]_i              (the self block)
///     ∂(x'_i, v'_i)/∂(x_L, v_L) = [lxx lxv; lvx lvv]_i,  L = leader[i]   (the leader block)
///
/// `leader[i] == -1` means no leader in the state (free road, external leader): the leader
/// block is then ignored. A vehicle may lead itself (a ring of one): both blocks then add up.
/// This covers open lanes (block bidiagonal), rings (plus one block across the seam) and
/// virtual leaders (any index). Tangent and cotangent vectors use the state's own layout,
/// `TrafficState<T>` (x part, v part); `to_dense` gives the paper's interleaved matrix.

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"

namespace traad {

/// Per-vehicle self and leader 2×2 blocks of a step Jacobian (structure of arrays).
template <class T = double>
class StepJacobian {
public:
    // Self block: ∂x'_i/∂x_i, ∂x'_i/∂v_i, ∂v'_i/∂x_i, ∂v'_i/∂v_i.
    std::vector<T> xx, xv, vx, vv;
    // Leader block: ∂x'_i/∂x_L, ∂x'_i/∂v_L, ∂v'_i/∂x_L, ∂v'_i/∂v_L with L = leader[i].
    std::vector<T> lxx, lxv, lvx, lvv;
    std::vector<int> leader;  ///< L = leader[i], or −1 for none

    /// Resizes every array; keeps capacity, so a reused Jacobian does not allocate.
    void resize(std::size_t n) {
        for (auto* a : {&xx, &xv, &vx, &vv, &lxx, &lxv, &lvx, &lvv}) a->resize(n);
        leader.resize(n, -1);
    }
    /// Number of vehicles.
    std::size_t size() const noexcept { return leader.size(); }

    /// Jacobian-vector product out = J u (out must not alias u).
    void apply(const TrafficState<T>& u, TrafficState<T>& out) const {
        check_size(u, "StepJacobian::apply");
        const std::size_t n = size();
        out.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            T ox = xx[i] * u.x[i] + xv[i] * u.v[i];
            T ov = vx[i] * u.x[i] + vv[i] * u.v[i];
            const int l = leader[i];
            if (l >= 0) {
                ox += lxx[i] * u.x[l] + lxv[i] * u.v[l];
                ov += lvx[i] * u.x[l] + lvv[i] * u.v[l];
            }
            out.x[i] = ox;
            out.v[i] = ov;
        }
    }

    /// Vector-Jacobian product out = Jᵀ w (out must not alias w): the reverse-mode step.
    void apply_transpose(const TrafficState<T>& w, TrafficState<T>& out) const {
        check_size(w, "StepJacobian::apply_transpose");
        const std::size_t n = size();
        out.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            out.x[i] = xx[i] * w.x[i] + vx[i] * w.v[i];
            out.v[i] = xv[i] * w.x[i] + vv[i] * w.v[i];
        }
        for (std::size_t i = 0; i < n; ++i) {
            const int l = leader[i];
            if (l < 0) continue;
            out.x[l] += lxx[i] * w.x[i] + lvx[i] * w.v[i];
            out.v[l] += lxv[i] * w.x[i] + lvv[i] * w.v[i];
        }
    }

    /// Writes the paper's dense 2N×2N Jacobian (interleaved [x1 v1 … xN vN]) into `out`,
    /// resizing it only when its shape differs.
    void to_dense(Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& out) const {
        const auto n = static_cast<Eigen::Index>(size());
        out.resize(2 * n, 2 * n);
        out.setZero();
        for (Eigen::Index i = 0; i < n; ++i) {
            const auto k = static_cast<std::size_t>(i);
            out(2 * i, 2 * i) += xx[k];
            out(2 * i, 2 * i + 1) += xv[k];
            out(2 * i + 1, 2 * i) += vx[k];
            out(2 * i + 1, 2 * i + 1) += vv[k];
            const Eigen::Index l = leader[k];
            if (l < 0) continue;
            out(2 * i, 2 * l) += lxx[k];
            out(2 * i, 2 * l + 1) += lxv[k];
            out(2 * i + 1, 2 * l) += lvx[k];
            out(2 * i + 1, 2 * l + 1) += lvv[k];
        }
    }
    /// The paper's dense 2N×2N Jacobian (allocates; for interop and tests).
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> to_dense() const {
        Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> m;
        to_dense(m);
        return m;
    }

private:
    void check_size(const TrafficState<T>& u, const char* context) const {
        if (u.x.size() != size() || u.v.size() != size())
            detail::throw_invalid(context, "vector size", static_cast<double>(u.x.size()),
                                  "the Jacobian's number of vehicles (" + std::to_string(size()) + ")");
    }
};

/// ∂(x'_i, v'_i)/∂θ of one step for P parameters (row i is vehicle i; N×P each).
template <class T = double>
struct ParameterJacobian {
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> dx;  ///< ∂x'_i/∂θ_p
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> dv;  ///< ∂v'_i/∂θ_p

    void resize(std::size_t n, std::size_t p) {
        dx.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(p));
        dv.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(p));
    }
};

}  // namespace traad
