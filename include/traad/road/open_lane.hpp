#pragma once
/// \file
/// `OpenLane`: a straight single lane. Vehicle i > 0 follows vehicle i − 1 (spacing x_{i−1} − x_i).
/// The front vehicle either drives on a free road (spacing +∞, so IDM's interaction term
/// vanishes) or follows an external leader whose speed over time is prescribed by a
/// `LeaderProfile` — a leader that is not part of the state, so it has no Jacobian column.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// A prescribed leader: speeds sampled every `sample_dt` seconds from t = 0, linearly
/// interpolated and held constant after the last sample; the position is the exact integral
/// of that piecewise-linear speed from `x0` (m) at t = 0.
class LeaderProfile {
public:
    /// Throws InvalidArgument for a non-finite `x0`, a non-positive `sample_dt`, no samples, or a
    /// negative or non-finite speed.
    LeaderProfile(double x0, double sample_dt, std::vector<double> speeds)
        : x0_(x0), dt_(sample_dt), speeds_(std::move(speeds)) {
        detail::require_finite("LeaderProfile", "x0", x0);
        detail::require_positive("LeaderProfile", "sample_dt", sample_dt);
        if (speeds_.empty()) detail::throw_invalid("LeaderProfile", "speeds.size()", 0.0, "at least 1 sample");
        for (std::size_t k = 0; k < speeds_.size(); ++k)
            if (!(std::isfinite(speeds_[k]) && speeds_[k] >= 0.0))
                detail::throw_invalid("LeaderProfile", "speeds[" + std::to_string(k) + "]", speeds_[k],
                                      "a finite speed >= 0");
        positions_.resize(speeds_.size());
        positions_[0] = x0_;
        for (std::size_t k = 1; k < speeds_.size(); ++k)
            positions_[k] = positions_[k - 1] + 0.5 * (speeds_[k - 1] + speeds_[k]) * dt_;
    }

    /// Leader speed at time t (s), m/s; t < 0 uses the first sample.
    double speed(double t) const noexcept {
        const auto [k, frac] = locate(t);
        if (k + 1 >= speeds_.size()) return speeds_.back();
        return speeds_[k] + frac * (speeds_[k + 1] - speeds_[k]);
    }

    /// Leader position at time t (s), m.
    double position(double t) const noexcept {
        if (t <= 0.0) return x0_ + speeds_.front() * t;
        const auto [k, frac] = locate(t);
        if (k + 1 >= speeds_.size())
            return positions_.back() + speeds_.back() * (t - dt_ * static_cast<double>(speeds_.size() - 1));
        const double tau = frac * dt_;
        const double slope = (speeds_[k + 1] - speeds_[k]) / dt_;
        return positions_[k] + speeds_[k] * tau + 0.5 * slope * tau * tau;
    }

private:
    std::pair<std::size_t, double> locate(double t) const noexcept {
        if (!(t > 0.0)) return {0, 0.0};
        const double u = t / dt_;
        const double last = static_cast<double>(speeds_.size() - 1);
        if (u >= last) return {speeds_.size() - 1, 0.0};
        const auto k = static_cast<std::size_t>(u);
        return {k, u - static_cast<double>(k)};
    }

    double x0_;
    double dt_;
    std::vector<double> speeds_;
    std::vector<double> positions_;  // position at each sample time
};

/// A straight single lane; the front vehicle is free or follows a `LeaderProfile`.
class OpenLane {
public:
    /// The front vehicle drives on a free road.
    OpenLane() = default;
    /// The front vehicle follows a prescribed leader.
    explicit OpenLane(LeaderProfile leader) : leader_(std::make_shared<const LeaderProfile>(std::move(leader))) {}

    /// True when the front vehicle follows a prescribed leader.
    bool has_leader() const noexcept { return leader_ != nullptr; }
    /// The prescribed leader; throws std::logic_error unless `has_leader()`.
    const LeaderProfile& leader() const {
        if (!leader_) throw std::logic_error("traad: OpenLane::leader: the front vehicle drives on a free road");
        return *leader_;
    }

    /// Fills leader index, spacing and leader speed (see the file comment), at time t (s).
    /// Throws InvalidArgument, before `out` changes, if `s.v` and `s.x` differ in length.
    template <class S>
    void leaders(const TrafficState<S>& s, double t, Leaders<S>& out) const {
        require_consistent_sizes(s, "OpenLane::leaders");
        const std::size_t n = s.size();
        out.resize(n);
        if (n == 0) return;
        out.index[0] = Leaders<S>::no_leader;
        if (leader_) {
            out.spacing[0] = S(leader_->position(t)) - s.x[0];
            out.v_lead[0] = S(leader_->speed(t));
        } else {
            out.spacing[0] = S(std::numeric_limits<double>::infinity());
            out.v_lead[0] = s.v[0];
        }
        for (std::size_t i = 1; i < n; ++i) {
            out.index[i] = static_cast<int>(i - 1);
            out.spacing[i] = s.x[i - 1] - s.x[i];
            out.v_lead[i] = s.v[i - 1];
        }
    }

    /// Vehicle 0's leader (`ChainRoad`), as `leaders` gives it: the prescribed leader at time t,
    /// or a free road. The state (a `TrafficState` or a `DualArrayState`) must hold at least one
    /// vehicle.
    template <class State>
    auto front_leader(const State& s, double t) const -> FrontLeader<state_scalar_t<State>> {
        using S = state_scalar_t<State>;
        if (leader_) return {Leaders<S>::no_leader, S(leader_->position(t)) - s.x[0], S(leader_->speed(t))};
        return {Leaders<S>::no_leader, S(std::numeric_limits<double>::infinity()), s.v[0]};
    }

    /// Throws InvalidArgument unless the state is finite with speeds >= 0, positions strictly
    /// decreasing from vehicle 0 with every gap (spacing − `vehicle_length`) > 0, and, with a
    /// prescribed leader, the front vehicle's gap to it at time t > 0.
    template <class S>
    void validate(const TrafficState<S>& s, double vehicle_length, double t = 0.0,
                  std::string_view context = "OpenLane") const {
        validate_values(s, context);
        for (std::size_t i = 1; i < s.size(); ++i) {
            const double gap = value_of(s.x[i - 1]) - value_of(s.x[i]) - vehicle_length;
            if (!(gap > 0.0))
                detail::throw_invalid(context, "gap of vehicle " + std::to_string(i) + " (x[" + std::to_string(i - 1) +
                                                   "] - x[" + std::to_string(i) + "] - length)",
                                      gap, "> 0 (positions strictly decreasing from vehicle 0, no overlap)");
        }
        if (leader_) {
            const double gap = leader_->position(t) - value_of(s.x[0]) - vehicle_length;
            if (!(gap > 0.0))
                detail::throw_invalid(context, "gap of vehicle 0 to the prescribed leader", gap, "> 0");
        }
    }

private:
    // Shared, not copied: the profile is immutable, and copies of a lane are cheap (an optional
    // of it made GCC 12 warn, wrongly, of an uninitialised copy at -O3).
    std::shared_ptr<const LeaderProfile> leader_;
};

}  // namespace traad
