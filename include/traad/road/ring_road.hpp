#pragma once
/// \file
/// `RingRoad`: a closed single-lane loop of length L (m). Vehicle i > 0 follows vehicle i − 1;
/// vehicle 0 (the front-most) follows vehicle N − 1 across the seam:
///
///     spacing_i = x_{i−1} − x_i            (i > 0)
///     spacing_0 = x_{N−1} + L − x_0        (the seam; with N = 1 a vehicle follows itself, spacing L)
///
/// Positions are unwrapped arc lengths, so these stay smooth while vehicles lap; `wrap` maps
/// a position into [0, L) for display.

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>

#include "traad/core/config.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// A single-lane ring road of a given length (m).
class RingRoad {
public:
    /// Throws InvalidArgument unless `length` is finite and > 0 (m).
    explicit RingRoad(double length) : length_(length) {
        detail::require_positive("RingRoad", "length", length);
    }

    /// Ring length, m.
    double length() const noexcept { return length_; }

    /// Fills the leader index, spacing and leader speed of every vehicle (see the file comment).
    /// Throws InvalidArgument, before `out` changes, if `s.v` and `s.x` differ in length.
    template <class S>
    void leaders(const TrafficState<S>& s, double /*t*/, Leaders<S>& out) const {
        require_consistent_sizes(s, "RingRoad::leaders");
        const std::size_t n = s.size();
        out.resize(n);
        if (n == 0) return;
        out.index[0] = static_cast<int>(n - 1);
        for (std::size_t i = 1; i < n; ++i) out.index[i] = static_cast<int>(i - 1);
        spacings(n, s.x.data(), s.v.data(), out.spacing.data(), out.v_lead.data());
    }

    /// Vehicle 0's leader (`ChainRoad`): vehicle N − 1 across the seam, as `leaders` gives it
    /// (itself on a ring of one). The state (a `TrafficState` or a `DualArrayState`) must hold at
    /// least one vehicle.
    template <class State>
    auto front_leader(const State& s, double /*t*/) const -> FrontLeader<state_scalar_t<State>> {
        const std::size_t n = s.size();
        return {static_cast<int>(n - 1), s.x[n - 1] - s.x[0] + length_, s.v[n - 1]};
    }

    /// The spacing and leader speed of each of n >= 1 vehicles at x[0 … n−1], v[0 … n−1] (file
    /// comment), into spacing[] and v_lead[]: `leaders` without the indices, on raw arrays (a
    /// batch of rings stored one after the other, env/ring_vector_env.hpp).
    template <class S>
    void spacings(std::size_t n, const S* x, const S* v, S* spacing, S* v_lead) const {
        spacing[0] = x[n - 1] - x[0] + length_;
        v_lead[0] = v[n - 1];
        // The four arrays are distinct (callers' contract): the loop vectorises.
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t i = 1; i < n; ++i) {
            spacing[i] = x[i - 1] - x[i];
            v_lead[i] = v[i - 1];
        }
    }

    /// Throws InvalidArgument unless the state is finite with speeds >= 0, positions strictly
    /// decreasing from vehicle 0, and every bumper-to-bumper gap (spacing − `vehicle_length`) > 0,
    /// the seam included.
    template <class S>
    void validate(const TrafficState<S>& s, double vehicle_length, double /*t*/ = 0.0,
                  std::string_view context = "RingRoad") const {
        validate_values(s, context);
        const std::size_t n = s.size();
        for (std::size_t i = 1; i < n; ++i) {
            const double gap = value_of(s.x[i - 1]) - value_of(s.x[i]) - vehicle_length;
            if (!(gap > 0.0))
                detail::throw_invalid(context, "gap of vehicle " + std::to_string(i) + " (x[" + std::to_string(i - 1) +
                                                   "] - x[" + std::to_string(i) + "] - length)",
                                      gap, "> 0 (positions strictly decreasing from vehicle 0, no overlap)");
        }
        const double seam = value_of(s.x[n - 1]) + length_ - value_of(s.x[0]) - vehicle_length;
        if (!(seam > 0.0))
            detail::throw_invalid(context, "gap of vehicle 0 across the seam (x[N-1] + L - x[0] - length)", seam,
                                  "> 0 (all vehicles within one lap, no overlap)");
    }

    /// Maps an unwrapped position into [0, L), m.
    double wrap(double x) const noexcept {
        const double r = std::fmod(x, length_);
        return r < 0.0 ? r + length_ : r;
    }

    /// N vehicles evenly spaced around the ring at one speed (m/s): x_i = (N − 1 − i) L / N.
    TrafficState<double> evenly_spaced(std::size_t n, double speed) const {
        if (n == 0) detail::throw_invalid("RingRoad::evenly_spaced", "n", 0.0, "at least 1 vehicle");
        detail::require_non_negative("RingRoad::evenly_spaced", "speed", speed);
        TrafficState<double> s(n);
        for (std::size_t i = 0; i < n; ++i) {
            s.x[i] = static_cast<double>(n - 1 - i) * length_ / static_cast<double>(n);
            s.v[i] = speed;
        }
        return s;
    }

private:
    double length_;
};

}  // namespace traad
