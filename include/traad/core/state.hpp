#pragma once
/// \file
/// `TrafficState<T>`: the positions and speeds of N vehicles on one lane, stored as two contiguous
/// arrays (structure of arrays) so that per-vehicle loops vectorise. Vehicle 0 is the front-most.
///
/// The paper writes the state interleaved, q = [x1 v1 x2 v2 … xN vN]; `to_interleaved` and
/// `from_interleaved` convert to and from that layout (index 2i is x_i, 2i+1 is v_i).
/// Positions are arc lengths along the lane (m); on a ring they are *unwrapped* (they keep
/// growing as vehicles lap), so gaps stay smooth functions of the state.

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/autodiff/dual.hpp"

namespace traad {

/// Positions (m) and speeds (m/s) of N vehicles; vehicle 0 is the front-most.
template <class T>
struct TrafficState {
    std::vector<T> x;  ///< positions, m (front-most first, so x[i-1] > x[i] on an open lane)
    std::vector<T> v;  ///< speeds, m/s

    TrafficState() = default;
    /// N vehicles, all at position 0 with speed 0 (fill them before use).
    explicit TrafficState(std::size_t n) : x(n, T(0.0)), v(n, T(0.0)) {}
    TrafficState(std::vector<T> positions, std::vector<T> speeds) : x(std::move(positions)), v(std::move(speeds)) {
        if (x.size() != v.size())
            detail::throw_invalid("TrafficState", "speeds.size()", static_cast<double>(v.size()),
                                  "the number of positions (" + std::to_string(x.size()) + ")");
    }

    /// Number of vehicles.
    std::size_t size() const noexcept { return x.size(); }

    /// Resizes both arrays; keeps existing capacity, so a reused state does not allocate.
    void resize(std::size_t n) {
        x.resize(n, T(0.0));
        v.resize(n, T(0.0));
    }

    /// The paper's layout [x1 v1 … xN vN].
    Eigen::Matrix<T, Eigen::Dynamic, 1> to_interleaved() const {
        Eigen::Matrix<T, Eigen::Dynamic, 1> q(2 * static_cast<Eigen::Index>(size()));
        for (std::size_t i = 0; i < size(); ++i) {
            q[2 * static_cast<Eigen::Index>(i)] = x[i];
            q[2 * static_cast<Eigen::Index>(i) + 1] = v[i];
        }
        return q;
    }

    /// Builds a state from the paper's layout [x1 v1 … xN vN]; the length must be even.
    static TrafficState from_interleaved(const Eigen::Matrix<T, Eigen::Dynamic, 1>& q) {
        if (q.size() % 2 != 0)
            detail::throw_invalid("TrafficState::from_interleaved", "q.size()", static_cast<double>(q.size()),
                                  "an even length [x1 v1 ... xN vN]");
        TrafficState s(static_cast<std::size_t>(q.size() / 2));
        for (std::size_t i = 0; i < s.size(); ++i) {
            s.x[i] = q[2 * static_cast<Eigen::Index>(i)];
            s.v[i] = q[2 * static_cast<Eigen::Index>(i) + 1];
        }
        return s;
    }
};

/// Throws InvalidArgument unless the state's two arrays have the same length (`x` and `v` are
/// public, so a caller can resize one alone). One comparison: the public entry points that read
/// a state (`step`, the roads' `leaders`, the integrators' `advance`) call it on every step.
template <class T>
void require_consistent_sizes(const TrafficState<T>& s, std::string_view context) {
    if (s.x.size() != s.v.size()) [[unlikely]]
        detail::throw_invalid(context, "state.v.size()", static_cast<double>(s.v.size()),
                              "state.x.size() = " + std::to_string(s.x.size()) + " (one speed per position)");
}

/// Throws InvalidArgument unless the state has at least one vehicle, finite positions and
/// finite, non-negative speeds. Ordering and overlap depend on the road (see `Road::validate`).
template <class T>
void validate_values(const TrafficState<T>& s, std::string_view context) {
    require_consistent_sizes(s, context);
    if (s.size() == 0) detail::throw_invalid(context, "number of vehicles", 0.0, "at least 1");
    for (std::size_t i = 0; i < s.size(); ++i) {
        const double xi = value_of(s.x[i]);
        const double vi = value_of(s.v[i]);
        if (!std::isfinite(xi)) detail::throw_invalid(context, "x[" + std::to_string(i) + "]", xi, "a finite position");
        if (!(std::isfinite(vi) && vi >= 0.0))
            detail::throw_invalid(context, "v[" + std::to_string(i) + "]", vi, "a finite speed >= 0");
    }
}

}  // namespace traad
