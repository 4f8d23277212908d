#pragma once
/// \file
/// What the distilled student sees: only what one vehicle's own sensors measure — its speed, the
/// gap to its leader and the closing speed — now and for the k previous steps. The teacher (a
/// phase-1 policy) may see the whole lane; the student never does.
///
/// From the road's leaders of the traffic state s at time t (road/leaders.hpp), for vehicle c:
///
///     v      = v_c                                      own speed, m/s
///     g      = clip(spacing_c − l, 0, g_max)            gap, m (l the vehicle length; +∞ on a
///                                                       free road becomes g_max)
///     w      = v_c − v_lead,c                           closing speed, m/s (> 0: approaching)
///
/// Scaling (so the inputs of the network are O(1); the defaults suit FLOW's ring and figure-eight,
/// where v <= 30 m/s and gaps are tens of metres):
///
///     o_t = [v_t / v_s,  g_t / g_s,  w_t / v_s,   v_{t−1} / v_s, g_{t−1} / g_s, w_{t−1} / v_s,  …,
///            v_{t−k} / v_s, g_{t−k} / g_s, w_{t−k} / v_s]                      3 (k + 1) values
///
/// with v_s = `speed_scale` (15 m/s), g_s = `gap_scale` (50 m), g_max = `gap_max` (200 m). At the
/// start of an episode the history is filled with the first reading (as if the vehicle had
/// driven so for k steps), so o has the same size from the first step on.
///
/// `StudentObservation` is the `StudentSensor` (distill/dagger.hpp) for a `TrafficEnv`: `reset(env)`
/// after `env.reset`, `update(env)` after every `env.step`, `values()` the current o.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// The student observation's history length and scales (file comment).
struct StudentObservationSettings {
    std::size_t history = 3;    ///< k: previous steps kept (0: the current reading only)
    double speed_scale = 15.0;  ///< v_s, m/s
    double gap_scale = 50.0;    ///< g_s, m
    double gap_max = 200.0;     ///< g_max, m: gaps are clipped to [0, g_max]

    /// 3 (k + 1).
    std::size_t size() const noexcept { return 3 * (history + 1); }

    /// Throws InvalidArgument unless k <= 1000 and the scales and g_max are finite and > 0.
    void validate(std::string_view context) const {
        if (history > 1000)
            detail::throw_invalid(context, "history", static_cast<double>(history), "at most 1000 steps");
        detail::require_positive(context, "speed_scale", speed_scale);
        detail::require_positive(context, "gap_scale", gap_scale);
        detail::require_positive(context, "gap_max", gap_max);
    }
};

/// One reading of a vehicle's own sensors (unscaled).
struct VehicleReading {
    double speed = 0.0;    ///< v, m/s
    double gap = 0.0;      ///< g, m (clipped to [0, g_max])
    double closing = 0.0;  ///< w = v − v_lead, m/s
};

/// The reading of vehicle c in state s from the leaders of s. Throws InvalidArgument for c
/// outside the state or a NaN state entry of c or its leader.
inline VehicleReading read_vehicle(const TrafficState<double>& s, const Leaders<double>& leaders, std::size_t c,
                                   double length, double gap_max) {
    if (c >= s.size() || c >= leaders.size())
        detail::throw_invalid("read_vehicle", "c", static_cast<double>(c),
                              "a vehicle index below " + std::to_string(s.size()));
    VehicleReading r;
    r.speed = s.v[c];
    r.gap = std::clamp(leaders.spacing[c] - length, 0.0, gap_max);  // +inf (free road) -> g_max
    r.closing = s.v[c] - leaders.v_lead[c];
    if (!(std::isfinite(r.speed) && std::isfinite(r.closing) && !std::isnan(r.gap)))
        detail::throw_invalid("read_vehicle", "state.v[c] or the leader's speed", r.speed + r.closing,
                              "finite speeds");
    return r;
}

/// The reading of vehicle c in state s at time t on `road`; `leaders` is scratch (reused).
/// Throws InvalidArgument for c outside the state (before the leader pass) or a NaN state entry.
template <class Road>
VehicleReading read_vehicle(const Road& road, const TrafficState<double>& s, double t, std::size_t c,
                            double length, double gap_max, Leaders<double>& leaders) {
    if (c >= s.size())
        detail::throw_invalid("read_vehicle", "c", static_cast<double>(c),
                              "a vehicle index below " + std::to_string(s.size()));
    road.leaders(s, t, leaders);
    return read_vehicle(s, leaders, c, length, gap_max);
}

/// The student's observation with its history (file comment).
class StudentObservation {
public:
    /// Throws InvalidArgument for bad settings (StudentObservationSettings::validate).
    explicit StudentObservation(StudentObservationSettings settings = {}) : settings_(settings) {
        settings_.validate("StudentObservation");
        values_.assign(settings_.size(), 0.0);
    }

    std::size_t size() const noexcept { return values_.size(); }
    const StudentObservationSettings& settings() const noexcept { return settings_; }
    /// o_t (file comment); valid until the next `reset` or `update`.
    std::span<const double> values() const noexcept { return values_; }

    /// Starts an episode: every history slot holds `r`.
    void reset(const VehicleReading& r) {
        for (std::size_t lag = 0; lag <= settings_.history; ++lag) write(lag, r);
    }
    /// Shifts the history by one step and puts `r` in front.
    void update(const VehicleReading& r) {
        std::copy_backward(values_.begin(), values_.end() - 3, values_.end());
        write(0, r);
    }

    /// `reset` with the controlled vehicle's reading in a `TrafficEnv`'s current state.
    template <class Env>
    void reset(const Env& env) {
        reset(read(env));
    }
    /// `update` with the controlled vehicle's reading in a `TrafficEnv`'s current state.
    template <class Env>
    void update(const Env& env) {
        update(read(env));
    }

private:
    // An environment that keeps its current state's leaders (`TrafficEnv::leaders()`) is read
    // from them, not from a second leader pass.
    template <class Env>
    VehicleReading read(const Env& env) {
        const auto& s = env.settings();
        if constexpr (requires { env.leaders(); })
            return read_vehicle(env.state(), env.leaders(), s.controlled, s.idm.length, settings_.gap_max);
        else
            return read_vehicle(env.road(), env.state(), env.time(), s.controlled, s.idm.length, settings_.gap_max,
                                leaders_);
    }

    void write(std::size_t lag, const VehicleReading& r) {
        double* o = values_.data() + 3 * lag;
        o[0] = r.speed / settings_.speed_scale;
        o[1] = r.gap / settings_.gap_scale;
        o[2] = r.closing / settings_.speed_scale;
    }

    StudentObservationSettings settings_;
    std::vector<double> values_;
    Leaders<double> leaders_;
};

}  // namespace traad
