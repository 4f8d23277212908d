#pragma once
/// \file
/// `FigureEight`: FLOW's figure-eight — one lane, a closed loop of length L that crosses itself
/// once. Positions are unwrapped arc lengths along the loop (as on `RingRoad`), vehicle 0 is
/// the front-most, vehicle i > 0 follows vehicle i − 1 and vehicle 0 follows vehicle N − 1 across
/// the seam. At the crossing a vehicle also follows a *virtual leader* from the other branch.
///
/// Geometry (docs/roads.md has the diagram). Ring radius r, crossing length j, arm h = r + j/2:
///
///     [0, h)                 straight A, northbound, from the crossing up to (0, r)
///     [h, h + 3πr/2)         upper loop: 3/4 circle about (r, r), from (0, r) round to (r, 0)
///     [h + 3πr/2, 3h + 3πr/2) straight B, westbound, (r, 0) → crossing → (−r, 0)
///     [3h + 3πr/2, 3h + 3πr) lower loop: 3/4 circle about (−r, −r), from (−r, 0) round to (0, −r)
///     [3h + 3πr, L)          straight A, northbound, from (0, −r) up to the crossing
///
///     L = 4h + 3πr = 4r + 2j + 3πr
///
/// so the loop passes the crossing at s = 0 (straight A) and at s = L/2 (straight B). FLOW's
/// network has r = 30 m, 3πr/2 arcs and straights of length r; SUMO adds its centre junction
/// (2.9 + 3.3 per lane = 6.2 m per pass) and ten 0.28 m connector gaps, which FLOW counts as
/// part of its 417.94 m loop. The default j = 7.6 m (6.2 + 5 · 0.28) reproduces that length:
/// L = 120 + 15.2 + 90π = 417.94 m. With j = 0 the loop is the bare geometric figure-eight,
/// 402.74 m. `point` draws the straights compressed by r/h so the picture is FLOW's.
///
/// The crossing. The two passes are half a loop apart, so a position s on one branch at a given
/// distance from the crossing has its *projection* s ± L/2 on the other branch at the same
/// distance. Each vehicle has a conflict coordinate u (m) and a crossing k (an integer; the
/// crossing sits at the unwrapped position c = k L/2, on straight A for even k, B for odd k):
///
///     clearing    e = x − c_last < l:   u = −e    (its body still covers the crossing point)
///     approaching otherwise:            u = c_next − x > 0
///
/// with l the vehicle length. Priority: the vehicle with the smaller u goes first (it is
/// closer to the crossing, or further through it); on a tie the lower index goes first. A
/// vehicle i with u_i <= D (the approach distance; by default the arm h) looks at the vehicles
/// of the other branch (the other parity of k) that have priority over it and takes the one
/// with the largest u, j. Its projected spacing is
///
///     σ = u_i − u_j = x_j − x_i + (c_i − c_j)
///
/// and the candidate leader is
///
///     j itself (index j, speed v_j, spacing σ)  if u_i <= 0 or σ − l >= g_y    (projection)
///     the crossing's stop line (no leader, speed 0, spacing u_i + l, so gap u_i)  otherwise
///
/// where g_y is the yield gap: when j is alongside i (their projections overlap), i cannot
/// follow j and brakes to stop before the crossing instead, until j has moved a vehicle length
/// plus g_y ahead. The effective leader of vehicle i is the candidate with the smaller spacing
/// of {real leader, crossing candidate}; a tie keeps the real leader. A vehicle in the crossing
/// (u_i <= 0) with a priority vehicle not yet through (u_j > −l) has σ < l: the negative gap
/// reports the collision.
///
/// The road contract (road/leaders.hpp) holds for every choice: the offset c_i − c_j (a
/// multiple of L/2), L across the seam and u_i + l + x_i = c_i + l for the stop line depend on
/// the state only through which leader is chosen, so ∂spacing_i/∂x_i = −1 and
/// ∂spacing_i/∂x_leader = +1; the leader index may change from one step to the next.
/// `leaders` is O(N): the vehicles within D of the crossing form one contiguous run of indices
/// per branch, ordered by u, and a merge of the two runs finds every priority vehicle.

#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/road/leaders.hpp"

namespace traad {

/// Who a vehicle follows on the figure-eight.
enum class FigureEightLeader : unsigned char {
    loop,        ///< its real leader along the loop
    projection,  ///< a vehicle of the other branch, projected onto its own (a virtual leader)
    stop_line    ///< the crossing's stop line (no leader in the state, speed 0)
};

/// A point of the plane, m.
struct PlanePoint {
    double x;
    double y;
};

/// Settings of a `FigureEight`; the defaults are FLOW's figure-eight.
struct FigureEightSettings {
    double radius = 30.0;                     ///< r, ring radius, m
    double crossing_length = 7.6;             ///< j, length of each pass through the crossing, m
    double vehicle_length = 5.0;              ///< l, m: when a vehicle has cleared the crossing
    std::optional<double> approach_distance;  ///< D, m: default the arm r + j/2
    double yield_gap = 2.0;                   ///< g_y, m: least projected gap a yielding vehicle follows
};

/// FLOW's figure-eight: a single-lane loop through one crossing, with virtual leaders there.
class FigureEight {
public:
    /// Throws InvalidArgument unless r > 0, j >= 0, l > 0, g_y > 0 (finite) and
    /// 0 < D with D + l < L/2 (the approach zones of the two branches do not overlap).
    explicit FigureEight(const FigureEightSettings& settings = {})
        : r_(settings.radius), j_(settings.crossing_length), l_(settings.vehicle_length),
          gy_(settings.yield_gap) {
        constexpr std::string_view ctx = "FigureEight";
        detail::require_positive(ctx, "radius", r_);
        detail::require_non_negative(ctx, "crossing_length", j_);
        detail::require_positive(ctx, "vehicle_length", l_);
        detail::require_positive(ctx, "yield_gap", gy_);
        h_ = r_ + 0.5 * j_;
        arc_ = 1.5 * std::numbers::pi * r_;
        length_ = 4.0 * h_ + 2.0 * arc_;
        half_ = 0.5 * length_;
        d_ = settings.approach_distance.value_or(h_);
        if (!(std::isfinite(d_) && d_ > 0.0 && d_ + l_ < half_))
            detail::throw_invalid(ctx, "approach_distance", d_,
                                  "> 0 with approach_distance + vehicle_length < L/2 = " +
                                      detail::format_number(half_));
    }

    /// Loop length L = 4r + 2j + 3πr, m.
    double length() const noexcept { return length_; }
    /// Ring radius r, m.
    double radius() const noexcept { return r_; }
    /// Length j of each pass through the crossing, m.
    double crossing_length() const noexcept { return j_; }
    /// Vehicle length l the crossing logic assumes, m.
    double vehicle_length() const noexcept { return l_; }
    /// Approach distance D, m.
    double approach_distance() const noexcept { return d_; }
    /// Yield gap g_y, m.
    double yield_gap() const noexcept { return gy_; }

    /// Fills the leader index, spacing and leader speed of every vehicle (file comment).
    /// Throws InvalidArgument, before `out` changes, if `s.v` and `s.x` differ in length.
    template <class S>
    void leaders(const TrafficState<S>& s, double t, Leaders<S>& out) const {
        leaders(s, t, out, nullptr);
    }

    /// As `leaders`, and, if `kinds` is non-null, who each vehicle follows.
    template <class S>
    void leaders(const TrafficState<S>& s, double /*t*/, Leaders<S>& out, std::vector<FigureEightLeader>* kinds) const {
        require_consistent_sizes(s, "FigureEight::leaders");
        const std::size_t n = s.size();
        out.resize(n);
        if (kinds) kinds->assign(n, FigureEightLeader::loop);
        if (n == 0) return;
        // The loop, as on a ring of length L.
        out.index[0] = static_cast<int>(n - 1);
        out.spacing[0] = s.x[n - 1] - s.x[0] + length_;
        out.v_lead[0] = s.v[n - 1];
        for (std::size_t i = 1; i < n; ++i) {
            out.index[i] = static_cast<int>(i - 1);
            out.spacing[i] = s.x[i - 1] - s.x[i];
            out.v_lead[i] = s.v[i - 1];
        }
        if (n == 1) return;

        // The two approach runs (branch 0: even k, branch 1: odd k), each in increasing u.
        Run run[2];
        for (std::size_t i = 0; i < n; ++i) {
            const Conflict c = conflict(value_of(s.x[i]));
            if (!(c.u <= d_)) continue;
            Run& r = run[c.branch];
            if (r.count == 0 || c.u < r.first_conflict.u) {
                r.first = i;
                r.first_conflict = c;
            }
            ++r.count;
        }
        if (run[0].count == 0 || run[1].count == 0) return;

        // Merge in (u, index) order; each vehicle's priority vehicle is the last one taken from
        // the other run. head[b] is the next vehicle of run b and its conflict, computed once.
        std::size_t taken[2] = {0, 0};
        Head head[2] = {{run[0].first, run[0].first_conflict}, {run[1].first, run[1].first_conflict}};
        Head last[2] = {};
        bool any[2] = {false, false};
        while (taken[0] < run[0].count || taken[1] < run[1].count) {
            int b;
            if (taken[0] == run[0].count) {
                b = 1;
            } else if (taken[1] == run[1].count) {
                b = 0;
            } else {
                const double u0 = head[0].conflict.u, u1 = head[1].conflict.u;
                b = (u1 < u0 || (u1 == u0 && head[1].index < head[0].index)) ? 1 : 0;
            }
            const Head h = head[b];
            if (++taken[b] < run[b].count) {
                const std::size_t next = (run[b].first + taken[b]) % n;
                head[b] = {next, conflict(value_of(s.x[next]))};
            }
            if (any[1 - b]) yield(s, h, last[1 - b], out, kinds);
            last[b] = h;
            any[b] = true;
        }
    }

    /// Throws InvalidArgument unless `vehicle_length` is the road's, the state is finite with
    /// speeds >= 0, positions strictly decreasing from vehicle 0 within one lap, and every gap
    /// to the effective leader (spacing − l) is > 0: no overlap on the loop and none at the crossing.
    template <class S>
    void validate(const TrafficState<S>& s, double vehicle_length, double t = 0.0,
                  std::string_view context = "FigureEight") const {
        if (!(vehicle_length == l_))
            detail::throw_invalid(context, "vehicle_length", vehicle_length,
                                  "the road's vehicle_length " + detail::format_number(l_) +
                                      " (the crossing logic uses it)");
        validate_values(s, context);
        const std::size_t n = s.size();
        for (std::size_t i = 1; i < n; ++i) {
            const double gap = value_of(s.x[i - 1]) - value_of(s.x[i]) - l_;
            if (!(gap > 0.0))
                detail::throw_invalid(context, "gap of vehicle " + std::to_string(i) + " (x[" + std::to_string(i - 1) +
                                                   "] - x[" + std::to_string(i) + "] - length)",
                                      gap, "> 0 (positions strictly decreasing from vehicle 0, no overlap)");
        }
        const double seam = value_of(s.x[n - 1]) + length_ - value_of(s.x[0]) - l_;
        if (!(seam > 0.0))
            detail::throw_invalid(context, "gap of vehicle 0 across the seam (x[N-1] + L - x[0] - length)", seam,
                                  "> 0 (all vehicles within one lap, no overlap)");
        TrafficState<double> plain(n);
        for (std::size_t i = 0; i < n; ++i) {
            plain.x[i] = value_of(s.x[i]);
            plain.v[i] = value_of(s.v[i]);
        }
        Leaders<double> l;
        leaders(plain, t, l);
        for (std::size_t i = 0; i < n; ++i) {
            const double gap = l.spacing[i] - l_;
            if (!(gap > 0.0))
                detail::throw_invalid(context,
                                      "gap of vehicle " + std::to_string(i) + " at the crossing (to the projection of vehicle " +
                                          std::to_string(l.index[i]) + ")",
                                      gap, "> 0 (two vehicles inside the crossing)");
        }
    }

    /// Maps an unwrapped position into [0, L), m.
    double wrap(double x) const noexcept {
        const double r = std::fmod(x, length_);
        return r < 0.0 ? r + length_ : r;
    }

    /// The drawn point of arc-length position x (m), FLOW's layout: crossing at the origin,
    /// straights along the axes drawn with length 2r (compressed by r/h), loops about (±r, ±r).
    PlanePoint point(double x) const noexcept {
        const double s = wrap(x);
        const double squeeze = r_ / h_;
        const double b3 = h_ + arc_;           // start of straight B
        const double b4 = 3.0 * h_ + arc_;     // start of the lower loop
        const double b5 = 3.0 * h_ + 2.0 * arc_;  // start of the last straight
        if (s < h_) return {0.0, s * squeeze};
        if (s < b3) {
            const double th = (s - h_) / r_;
            return {r_ * (1.0 - std::cos(th)), r_ * (1.0 + std::sin(th))};
        }
        if (s < b4) return {r_ - (s - b3) * squeeze, 0.0};
        if (s < b5) {
            const double th = 0.5 * std::numbers::pi + (s - b4) / r_;
            return {-r_ + r_ * std::cos(th), -r_ + r_ * std::sin(th)};
        }
        return {0.0, -r_ + (s - b5) * squeeze};
    }

    /// N vehicles evenly spaced at one speed (m/s), half a spacing off the crossing:
    /// x_i = (N − 1 − i + ½) L / N. With N even, vehicles i and i + N/2 are level in
    /// projection; near the crossing the higher index of such a pair waits at the stop line.
    TrafficState<double> evenly_spaced(std::size_t n, double speed) const {
        return spaced("FigureEight::evenly_spaced", n, speed, 0.5, 0.0);
    }

    /// N vehicles at one speed (m/s) as FLOW's uniform start places them: L/N apart from the
    /// foot of straight A (FLOW's "bottom" edge, h before the crossing) in FLOW's order of ids,
    /// so that vehicle N − 1 stands at the foot and vehicle 0 (FLOW's last id, its controlled
    /// vehicle) N − 1 spacings further on: x_i = (N − 1 − i) L / N − h. With the defaults and
    /// N = 14 vehicle 0 stands 63.6 m before the crossing and vehicles 12 and 5 level at 3.9 m
    /// from it (the higher index waits at the stop line). Other N may put two vehicles inside
    /// the crossing; `validate` reports it.
    TrafficState<double> flow_start(std::size_t n, double speed) const {
        return spaced("FigureEight::flow_start", n, speed, 0.0, -h_);
    }

    /// Conflict coordinate u (m) of an unwrapped position x (m) and its crossing index k
    /// (crossing at k L/2); see the file comment.
    struct Conflict {
        double u;
        double k;    ///< integer-valued
        int branch;  ///< k mod 2: 0 for straight A, 1 for straight B
    };
    Conflict conflict(double x) const noexcept {
        double m = std::floor(x / half_);
        double e = x - m * half_;
        if (e < 0.0) {
            m -= 1.0;
            e = x - m * half_;
        } else if (e >= half_) {
            m += 1.0;
            e = x - m * half_;
        }
        const double k = e < l_ ? m : m + 1.0;
        const double u = k * half_ - x;
        // k is integer-valued, so k/2 is exact and whole exactly when k is even (as k mod 2 == 0,
        // without a call of fmod).
        const double half_k = 0.5 * k;
        return {u, k, std::floor(half_k) == half_k ? 0 : 1};
    }

private:
    // N vehicles at one speed, x_i = (N − 1 − i + spacings) L / N + metres.
    TrafficState<double> spaced(std::string_view context, std::size_t n, double speed, double spacings,
                                double metres) const {
        if (n == 0) detail::throw_invalid(context, "n", 0.0, "at least 1 vehicle");
        detail::require_non_negative(context, "speed", speed);
        TrafficState<double> s(n);
        for (std::size_t i = 0; i < n; ++i) {
            s.x[i] = (static_cast<double>(n - 1 - i) + spacings) * length_ / static_cast<double>(n) + metres;
            s.v[i] = speed;
        }
        return s;
    }

    struct Run {
        std::size_t first = 0;     // index of the vehicle with the smallest u
        Conflict first_conflict{};  // its conflict
        std::size_t count = 0;
    };

    // A vehicle of an approach run with its conflict.
    struct Head {
        std::size_t index = 0;
        Conflict conflict{};
    };

    // Vehicle i meets its priority vehicle j at the crossing: replace its leader when the
    // crossing candidate is nearer than the real leader (ties keep the real leader).
    template <class S>
    void yield(const TrafficState<S>& s, const Head& vehicle, const Head& priority, Leaders<S>& out,
               std::vector<FigureEightLeader>* kinds) const {
        const std::size_t i = vehicle.index, j = priority.index;
        const Conflict& ci = vehicle.conflict;
        const Conflict& cj = priority.conflict;
        const double sigma = ci.u - cj.u;
        const double real = value_of(out.spacing[i]);
        if (ci.u <= 0.0 || sigma - l_ >= gy_) {
            if (!(sigma < real)) return;
            out.index[i] = static_cast<int>(j);
            out.spacing[i] = s.x[j] - s.x[i] + S((ci.k - cj.k) * half_);
            out.v_lead[i] = s.v[j];
            if (kinds) (*kinds)[i] = FigureEightLeader::projection;
        } else {
            const double stop = ci.u + l_;
            if (!(stop < real)) return;
            out.index[i] = Leaders<S>::no_leader;
            out.spacing[i] = S(ci.k * half_ + l_) - s.x[i];
            out.v_lead[i] = S(0.0);
            if (kinds) (*kinds)[i] = FigureEightLeader::stop_line;
        }
    }

    double r_, j_, l_, gy_;
    double h_ = 0.0, arc_ = 0.0, length_ = 0.0, half_ = 0.0, d_ = 0.0;
};

}  // namespace traad
