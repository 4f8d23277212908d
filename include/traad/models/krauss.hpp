#pragma once
/// \file
/// The Krauss model as SUMO 1.15 implements it (its default car-following model `Krauss`,
/// with the semi-implicit update), as a map model: the next speed of a vehicle from its speed
/// v, its leader's speed v_l, the gap s (spacing − l) and the step dt.
///
/// Safe speed — the exact discrete-time speed from which braking at b in steps of dt (after
/// the reaction time τ) stops the vehicle behind a leader that itself brakes at b:
///
///     B = b dt,   G = s − s0 + brakeGap(v_l) − ε,   ε = 0.001 m (SUMO's NUMERICAL_EPS)
///     brakeGap(v_l) = dt (m v_l − B m (m + 1)/2),   m = ⌊v_l / B⌋  (whole braking steps)
///     n = ⌊½ − (τ − ½ √(dt² + 4 (dt (2G/B − τ) + τ²))) / dt⌋
///     h = ½ n (n − 1) B dt + n B τ,      v_safe = n B + (G − h) / (n dt + τ)
///
/// and v_safe = 0 if G <= 0, +∞ on a free road (s = +∞). That is SUMO's stop speed for the
/// leader's braking distance; SUMO's follow speed (maximumSafeFollowSpeed) adds two cases, both
/// with g = s − s0 (SUMO's gap):
///
///     x = v_safe                                  if g >= 0
///     x = max(0, v − b_e dt)                      if g < 0  (closer than s0)
///
/// and, when b_e ≠ b and x asks for braking harder than b (D = (v − x)/dt > b + ε), the
/// emergency refinement: with the leader braking at b (its brake distance d_l = v_l²/(2b)),
///
///     b_req = b_e                       if g <= 0
///           = v² / (2 (g + d_l))        if that is <= b          (stopping behind it is possible)
///           = (v² − v_l²) / (2 g)       otherwise
///     x = max(0, v − dt min(max(1.2 b_req, b), D))                (1.2: SUMO's amplifier)
///
/// i.e. a vehicle that is too close brakes only as hard as it needs, not at b_e at once (SUMO's
/// calculateEmergencyDeceleration). SUMO's speed finalisation with its deceleration bounds and
/// dawdling then gives
///
///     v_pos = min(min(v_max, v + a dt), x)                            (desired, safe speed)
///     v_min = min(max(0, v − b dt), max(v_pos, max(0, v − b_e dt)))    (brake at most b unless unsafe)
///     v_hi  = max(v_min, v_pos)
///     v'    = max(v_min, max(0, v_hi − dt σ r min(a, v_hi)))            (dawdling, r ~ U[0, 1))
///
/// with r drawn per vehicle and step from `uniform_draw(seed, {t, i})` (core/random.hpp), so
/// σ = 0 is deterministic and σ > 0 is reproducible from its seed. SUMO's dawdling compares
/// the speed (m/s) with the acceleration's number (m/s²): min(a, v_hi) is that comparison.
/// Last, as SUMO's vehicle does after its model (MSVehicle::executeMove), v' = 0 when
/// v' < 1e-4 dt (NUMERICAL_EPS_SPEED, 1e-5 m/s at dt = 0.1 s): a creeping approach to a
/// standing leader ends in a standstill.
/// The lane speed limit and the vehicle's maximum speed are one parameter v_max here, and the
/// leader's (apparent) deceleration is the follower's b. Not modelled: per-vehicle speed
/// factors, and SUMO's braking above the lane's limit (a vehicle faster than v_max brakes here
/// by the bounds above).
///
/// Partials. v' is piecewise smooth: each min/max selects one candidate and v' carries that
/// candidate's derivative (ties go to the first argument, the library's rule), scaled by
/// (1 − dt σ r) when dawdling acts on v_hi < a. With w = 1 / (n dt + τ) the candidates are
///
///     candidate      ∂/∂s   ∂/∂v   ∂/∂v_l     parameters
///     v + a dt        0      1      0         ∂/∂a = dt
///     v_max           0      0      0         ∂/∂v_max = 1
///     v − b dt        0      1      0         ∂/∂b = −dt
///     v − b_e dt      0      1      0         ∂/∂b_e = −dt
///     v_safe          w      0      w dt m    ∂/∂s0 = −w,  ∂/∂τ = −n B w − (G − h) w²,
///                                             ∂/∂b = dt (n − (½ n (n−1) dt + n τ) w) − w dt² m (m+1)/2
///     0               0      0      0
///
/// and, in the emergency refinement, x = v − dt q with q one of 1.2 b_req, b, D (∂D = (∂v − ∂x₀)/dt
/// for the unrefined x₀); with E = g + d_l, b₁ = v²/(2E), b₂ = (v² − v_l²)/(2g):
///
///     candidate      ∂/∂s       ∂/∂v    ∂/∂v_l            parameters
///     b₁            −b₁/E       v/E     −b₁ v_l/(b E)     ∂/∂s0 = b₁/E, ∂/∂b = b₁ d_l/(b E)
///     b₂            −b₂/g       v/g     −v_l/g            ∂/∂s0 = b₂/g
///     b_e, b         0          0       0                 ∂/∂b_e = 1, ∂/∂b = 1
///
/// b₁ and b₂ are smooth but not linear in the state: the only non-linear branches of the update.
///
/// and dawdling adds ∂/∂σ = −dt r min(a, v_hi) (plus ∂/∂a = −dt σ r where min picks a); the
/// length enters through the gap, ∂/∂l = −∂/∂s. n and m are piecewise constant; v_safe is
/// continuous across their jumps (h(n+1) − h(n) = B (n dt + τ)), so those are kinks too. The
/// refinement's switch (D = b + ε) is a small jump (at most ε dt in v'), not only a kink.
///
/// The update has no branch (every case is a select, each testing a comparison of values, not
/// an enum) and n, m come from std::floor / std::trunc where SSE4.1 makes them one instruction,
/// else from integer conversion (they would be library calls). GCC 12 vectorises the double
/// loop with -fno-math-errno -fno-trapping-math (the errno handling of sqrt and the possible
/// trap of a float-to-integer conversion otherwise keep it scalar). It is arithmetic-bound:
/// the step constants' reciprocals (1/B, 8 dt/B, 1/(2 dt), 1/dt, 1/(2b)) are loop invariants,
/// hoisted, so a vehicle costs two divisions ((G − h)/(n dt + τ) and b_req, whose two cases
/// share one) and one square root; the discriminant and h are factored to a few fused
/// multiply-adds. With σ = 0 the kernel also offers `next_speeds`, the map step's fast path over
/// a block of vehicles: the update's common branch in two stages (`common_safe_speed`,
/// `common_speed`), each a branch-free loop that vectorises, then the full update of the few
/// vehicles the branch refuses (docs/models.md, "Performance"); `SingleStage`
/// (integrators/single_stage.hpp) calls it for every block of `speed_block` vehicles.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string_view>
#include <tuple>
#include <type_traits>

#include "traad/autodiff/dual.hpp"
#include "traad/core/config.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/core/random.hpp"
#include "traad/models/concepts.hpp"

namespace traad {

/// Krauss parameters (units in the comments); `T` is double, or a dual for sensitivities.
/// The defaults are SUMO 1.15's passenger vehicle type on a lane of SUMO's default speed.
template <class T = double>
struct KraussParameters {
    T max_acceleration{2.6};        ///< a, m/s²
    T deceleration{4.5};            ///< b, m/s²: comfortable braking, also assumed for the leader
    T emergency_deceleration{9.0};  ///< b_e, m/s²: hardest braking (>= b)
    T sigma{0.5};                   ///< σ, dawdling imperfection in [0, 1] (0: deterministic)
    T tau{1.0};                     ///< τ, s: the driver's reaction time (desired headway)
    T min_gap{2.5};                 ///< s0, m: gap kept to a standing leader
    T length{5.0};                  ///< l, vehicle length, m (gap = spacing − l)
    T max_speed{13.89};             ///< v_max, m/s: lane speed limit (SUMO's default 50 km/h)
    std::uint64_t seed{0};          ///< seed of the dawdling draws

    /// Every field, the parameters first in `KraussParameter` order (models/derivatives.hpp).
    template <class Self>
    static auto fields(Self& p) {
        return std::tie(p.max_acceleration, p.deceleration, p.emergency_deceleration, p.sigma, p.tau, p.min_gap,
                        p.length, p.max_speed, p.seed);
    }

    /// SUMO's passenger type with σ = 0: the deterministic Krauss model.
    static KraussParameters deterministic() {
        KraussParameters p;
        p.sigma = T(0.0);
        return p;
    }
};

/// Index of each Krauss parameter in `Krauss::parameter_partials` and in sensitivity outputs.
enum class KraussParameter : std::size_t {
    max_acceleration,
    deceleration,
    emergency_deceleration,
    sigma,
    tau,
    min_gap,
    length,
    max_speed
};

namespace detail {

/// Which branch of the safe speed applies: no room (G <= 0, v_safe = 0), the exact
/// discrete-time formula, or a free road (G = +∞, no constraint).
enum class SafeBranch { no_room, exact, unconstrained };

/// ⌊x⌋ and x rounded toward zero for the whole steps n and m: std::floor / std::trunc where
/// they are one instruction (SSE4.1), else by integer conversion (`floor_clamped`,
/// `trunc_clamped`: no library call, still vectorisable). Equal for |x| <= 2^52.
inline double krauss_floor(double x) {
#if defined(__SSE4_1__)
    return std::floor(x);
#else
    return floor_clamped(x);
#endif
}
inline double krauss_trunc(double x) {
#if defined(__SSE4_1__)
    return std::trunc(x);
#else
    return trunc_clamped(x);
#endif
}

/// The safe speed and the pieces its derivatives need.
template <class R>
struct KraussSafeSpeed {
    R value;  ///< v_safe, m/s
    R G;      ///< distance available for braking, m
    R h;      ///< distance covered by n braking steps, m
    double n; ///< number of whole braking steps
    double m; ///< the leader's whole braking steps in brakeGap
    SafeBranch branch;
};

/// The distance available for braking and the leader's whole braking steps in it.
template <class R>
struct KraussBrakingRoom {
    R G;       ///< distance available for braking, m
    double m;  ///< the leader's whole braking steps in brakeGap
};

/// The exact branch of the safe speed (0 < G < +∞) and the pieces its derivatives need.
template <class R>
struct KraussExactSafeSpeed {
    R value;   ///< v_safe, m/s
    R h;       ///< distance covered by n braking steps, m
    double n;  ///< number of whole braking steps
};

/// A candidate speed of the Krauss update with its derivatives: d[0] = ∂/∂s, d[1] = ∂/∂v,
/// d[2] = ∂/∂v_l, d[3 + k] = ∂/∂θ_k (θ in the order of `KraussParameter`).
template <class R, std::size_t W>
struct KraussCandidate {
    R value;
    std::array<R, W> d{};
};

// The candidate min/max keeps with the library's rule (ties to the first argument).
template <class R, std::size_t W>
KraussCandidate<R, W> pick_min(const KraussCandidate<R, W>& a, const KraussCandidate<R, W>& b) {
    return value_of(b.value) < value_of(a.value) ? b : a;
}
template <class R, std::size_t W>
KraussCandidate<R, W> pick_max(const KraussCandidate<R, W>& a, const KraussCandidate<R, W>& b) {
    return value_of(b.value) > value_of(a.value) ? b : a;
}

/// The Krauss update with its parameters, copied by value into hot loops. `Dawdle` is false
/// only for σ = 0 with double parameters: the update then skips the draw (its value is the
/// same bit for bit), and only ∂/∂σ, which needs the draw, is computed with it.
template <class T, bool Dawdle>
struct KraussKernel {
    T accel, decel, emergency, sigma, tau, min_gap, length, max_speed;
    std::uint64_t seed;

    static constexpr double numerical_eps = 0.001;        ///< SUMO's NUMERICAL_EPS, m (and m/s²)
    static constexpr double emergency_amplifier = 1.2;  ///< SUMO's EMERGENCY_DECEL_AMPLIFIER
    /// A next speed below this times dt (m/s, per s of step) is set to 0: SUMO's vehicle does so
    /// (NUMERICAL_EPS_SPEED = 0.1 NUMERICAL_EPS TS, 1e-5 m/s at dt = 0.1 s) when it is not at a stop.
    static constexpr double standstill_speed = 1e-4;

    /// The emergency refinement applies where the follow speed asks for a deceleration above
    /// this (m/s²): b + ε, or +∞ when b_e = b (never). One comparison with a loop invariant: a
    /// select on the invariant `b != b_e` inside the comparison keeps GCC from vectorising.
    double refine_threshold() const {
        return value_of(decel) != value_of(emergency) ? value_of(decel) + numerical_eps
                                                      : std::numeric_limits<double>::infinity();
    }

    /// The safe speed (file comment) from the gap s (m) and the leader's speed (m/s).
    template <class S>
    KraussSafeSpeed<promote_t<S, T>> safe_speed(const S& gap, const S& v_lead, double dt) const {
        using R = promote_t<S, T>;
        const auto [G, m] = braking_room(gap, v_lead, dt);
        const double g = value_of(G);
        // The selects below test g itself, not `branch`: a select on the enum does not vectorise
        // well (GCC rebuilds its mask lane by lane in general-purpose registers).
        const bool room = g > 0.0;
        const bool exact_branch = room && g < std::numeric_limits<double>::infinity();
        const SafeBranch branch = !room ? SafeBranch::no_room
                                  : exact_branch ? SafeBranch::exact
                                                 : SafeBranch::unconstrained;
        // Off the exact branch the formula is evaluated for G = 0 (n = 0) and its result is
        // discarded: no branch in the loop, so the double case vectorises, and no NaN is formed.
        const auto e = exact_safe_speed(G, exact_branch ? g : 0.0, dt);
        const R value = exact_branch ? e.value : !room ? R{} : R(std::numeric_limits<double>::infinity());
        return {value, G, e.h, e.n, m, branch};
    }

    /// G, the distance available for braking (m): gap s − s0 − ε plus the leader's brake gap,
    /// and the leader's whole braking steps m in it.
    template <class S>
    KraussBrakingRoom<promote_t<S, T>> braking_room(const S& gap, const S& v_lead, double dt) const {
        using R = promote_t<S, T>;
        const T B = decel * dt;
        // SUMO's brakeGap(v_l, b, 0) with int() truncation for the whole steps m, factored:
        // dt (m v_l − B m (m + 1)/2) = m (dt v_l − ½ B dt (m + 1)).
        const double m = krauss_trunc(value_of(v_lead) * (1.0 / value_of(B)));
        const T half_b_dt2 = 0.5 * B * dt;
        const R brake_gap = m * (v_lead * dt - half_b_dt2 * (m + 1.0));
        return {gap - (min_gap + numerical_eps) + brake_gap, m};
    }

    /// The exact branch of the safe speed from G (m), with `g` the value its discriminant uses
    /// (G's value where 0 < G < +∞; callers pass something else only to discard the result).
    template <class R>
    KraussExactSafeSpeed<R> exact_safe_speed(const R& G, double g, double dt) const {
        const T B = decel * dt;
        const T half_b_dt2 = 0.5 * B * dt;
        // n is a whole number of steps: computed on values (its derivative is zero). The
        // discriminant dt² + 4 (dt (2G/B − τ) + τ²) is (2τ − dt)² + 8 dt G / B, >= 0 for G >= 0,
        // and n = ⌊½ − τ/dt + √disc / (2 dt)⌋. The step constants (1/B, 8 dt/B, 1/(2 dt), ...)
        // are loop invariants: hoisted, they leave one division.
        const double t = value_of(tau);
        const double disc = g * (8.0 * dt / value_of(B)) + (2.0 * t - dt) * (2.0 * t - dt);
        const double n = krauss_floor(std::sqrt(disc) * (0.5 / dt) + (0.5 - t / dt));
        // h = ½ n (n − 1) B dt + n B τ = n (½ B dt n + B (τ − ½ dt))
        const R h(n * (half_b_dt2 * n + B * (tau - 0.5 * dt)));
        return {n * B + (G - h) / (n * dt + tau), h, n};
    }

    /// SUMO's follow speed x (file comment): the safe speed, the case closer than s0 and the
    /// emergency refinement, from own speed v, leader speed v_l (m/s), gap s (m) and dt (s).
    /// Branch-free (selects only), like `safe_speed`; the quotients of the branches not taken
    /// are computed on a guarded denominator, so no NaN is formed.
    template <class S>
    promote_t<S, T> follow_speed(const S& v, const S& v_lead, const S& gap, double dt) const {
        using R = promote_t<S, T>;
        const R v_safe = safe_speed(gap, v_lead, dt).value;
        const R g = gap - min_gap;
        const double gv = value_of(g);
        const R x0 = gv >= 0.0 ? v_safe : detail::max_of(R(v - emergency * dt), R{});
        const R wanted = (v - x0) * (1.0 / dt);
        const bool refine = value_of(wanted) > refine_threshold();
        const R g_guarded = gv > 0.0 ? g : R(1.0);
        const R leader_brake = v_lead * v_lead * (0.5 / decel);
        const R e = g_guarded + leader_brake;
        // b1 = v²/(2e) or b2 = (v² − v_l²)/(2g): the test b1 <= b on the numerator, one division.
        const R half_v2 = 0.5 * (v * v);
        const bool stop_behind = value_of(half_v2) <= value_of(decel) * value_of(e);
        const R numerator = stop_behind ? half_v2 : R(0.5 * (v * v - v_lead * v_lead));
        const R b_req = numerator / (stop_behind ? e : g_guarded);
        const R required = !(gv > 0.0) ? R(R{} + emergency) : b_req;
        const R q = detail::min_of(detail::max_of(R(emergency_amplifier * required), R(R{} + decel)), wanted);
        const R x_refined = detail::max_of(R(v - q * dt), R{});
        return refine ? x_refined : x0;
    }

    /// v' (m/s) from own speed v, leader speed v_l (m/s), gap s (m), step dt (s) and the
    /// vehicle's context (the key of its dawdling draw).
    template <class S>
    promote_t<S, T> next_speed(const S& v, const S& v_lead, const S& gap, double dt,
                               const VehicleContext& context) const {
        using R = promote_t<S, T>;
        const R v_safe = follow_speed(v, v_lead, gap, dt);
        const R v_accel = v + accel * dt;
        const R v_pos = detail::min_of(detail::min_of(R{} + max_speed, v_accel), v_safe);
        const R v_brake = v - decel * dt;
        const R v_emergency = v - emergency * dt;
        const R v_min = detail::min_of(detail::max_of(R{}, v_brake),
                                       detail::max_of(v_pos, detail::max_of(R{}, v_emergency)));
        const R v_hi = detail::max_of(v_min, v_pos);
        if constexpr (!Dawdle) {
            // v_hi = max(v_min, max(0, v_hi − 0)): v_hi >= v_min >= 0
            return value_of(v_hi) < standstill_speed * dt ? R{} : v_hi;
        } else {
            const double r = uniform_draw(seed, context);
            const R dawdled = v_hi - dt * sigma * r * detail::min_of(R{} + accel, v_hi);
            const R v_next = detail::max_of(v_min, detail::max_of(R{}, dawdled));
            return value_of(v_next) < standstill_speed * dt ? R{} : v_next;
        }
    }

    /// The most vehicles one call of `next_speeds` takes.
    static constexpr std::size_t speed_block = 256;

    /// v' of `count` <= speed_block vehicles (numbers first..first+count−1 of the state, at the
    /// step from time t) from their speeds, spacings and leader speeds: the common branch for the
    /// whole block in two stages, then `next_speed` for the vehicles it refuses. The same bits as
    /// `next_speed` for every vehicle. `speed` must not overlap the inputs.
    void next_speeds(std::size_t count, std::size_t first, double t, double dt, const double* v,
                     const double* spacing, const double* v_lead, double* speed) const
        requires(!Dawdle && std::is_same_v<T, double>)
    {
        std::array<double, speed_block> v_safe, room;
        std::array<double, speed_block> refused;  // 1 or 0, doubles: the vector width of the speeds
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t j = 0; j < count; ++j) common_safe_speed(spacing[j] - length, v_lead[j], dt, v_safe[j], room[j]);
        std::size_t refusals = 0;
        TRAAD_NO_LOOP_CARRIED_DEPENDENCE
        for (std::size_t j = 0; j < count; ++j) {
            double v_new = 0.0;
            const bool ok = common_speed(v[j], spacing[j] - length, v_safe[j], room[j], dt, v_new);
            speed[j] = v_new;
            refused[j] = ok ? 0.0 : 1.0;
            refusals += ok ? 0 : 1;
        }
        if (refusals == 0) return;
        for (std::size_t j = 0; j < count; ++j)
            if (refused[j] != 0.0)
                speed[j] = next_speed(v[j], v_lead[j], spacing[j] - length, dt, VehicleContext{t, first + j});
    }

    /// The common branch of `next_speed`, in two stages that `next_speeds` runs each over a
    /// block of vehicles: two short dependency chains (the square root and the division are in
    /// the first) keep more vehicles in flight than one long one.
    /// Stage 1: the safe speed v_safe (m/s) and G, the distance available for braking (m),
    /// from gap s (m) and leader speed v_l (m/s).
    void common_safe_speed(double gap, double v_lead, double dt, double& v_safe, double& room) const
        requires(!Dawdle && std::is_same_v<T, double>)
    {
        // Only 0 < G < +∞ is common (stage 2 refuses the rest), so no selects: the exact formula
        // for every vehicle, at max(G, 0) (a refused vehicle's result may be NaN; it is discarded).
        room = braking_room(gap, v_lead, dt).G;
        v_safe = exact_safe_speed(room, detail::max_of(room, 0.0), dt).value;
    }

    /// Stage 2: where none of `next_speed`'s special cases applies — room to brake (0 < G < +∞;
    /// a vehicle on a free road is refused too, it is rare), not closer than s0 (g >= 0), no
    /// emergency refinement — v' in `speed` and true; false where one applies (`speed` is then meaningless and `next_speed` gives v'). Where it returns
    /// true, `speed` equals `next_speed`'s bit for bit: x = v_safe there, and since b_e >= b
    /// the bounds reduce to v' = max(v_pos, max(0, v − b_e dt)) (v_pos >= max(0, v − b_e dt)
    /// gives v_hi = v_pos; else v_hi = max(0, v − b_e dt)), then the snap to a standstill.
    bool common_speed(double v, double gap, double v_safe, double room, double dt, double& speed) const
        requires(!Dawdle && std::is_same_v<T, double>)
    {
        const double wanted = (v - v_safe) * (1.0 / dt);
        const double v_pos = detail::min_of(detail::min_of(max_speed, v + accel * dt), v_safe);
        const double v_hi = detail::max_of(v_pos, detail::max_of(0.0, v - emergency * dt));
        speed = v_hi < standstill_speed * dt ? 0.0 : v_hi;
        return room > 0.0 && room < std::numeric_limits<double>::infinity() && gap - min_gap >= 0.0 &&
               !(wanted > refine_threshold());
    }

    /// v' and its hand-derived partials in gap, own speed and leader speed (file comment).
    template <class S>
    SpeedPartials<promote_t<S, T>> partials(const S& v, const S& v_lead, const S& gap, double dt,
                                            const VehicleContext& context) const {
        const auto c = linearise<Dawdle, 0>(v, v_lead, gap, dt, context);
        return {c.value, c.d[0], c.d[1], c.d[2]};
    }

    /// ∂v'/∂θ for θ in the order of `KraussParameter`.
    template <class S>
    std::array<promote_t<S, T>, 8> parameter_partials(const S& v, const S& v_lead, const S& gap, double dt,
                                                      const VehicleContext& context) const {
        const auto c = linearise<true, 8>(v, v_lead, gap, dt, context);
        std::array<promote_t<S, T>, 8> d;
        for (std::size_t k = 0; k < 8; ++k) d[k] = c.d[3 + k];
        return d;
    }

private:
    // `follow_speed` on candidates, from the safe-speed candidate; values and selections are
    // those of `follow_speed`, expression for expression.
    template <std::size_t P, class S, class C>
    C follow_candidate(const C& v_safe, const S& v, const S& v_lead, const S& gap, double dt) const {
        using R = promote_t<S, T>;
        constexpr std::size_t b_ = 4, be_ = 5, s0_ = 8;
        const C zero{R{}};
        const R g = gap - min_gap;
        const double gv = value_of(g);
        C stop_now{R(v - emergency * dt)};
        stop_now.d[1] = R(1.0);
        if constexpr (P > 0) stop_now.d[be_] = R(-dt);
        const C x0 = gv >= 0.0 ? v_safe : pick_max(stop_now, zero);
        const double inv_dt = 1.0 / dt;
        C wanted{(v - x0.value) * inv_dt};
        for (std::size_t j = 0; j < wanted.d.size(); ++j) wanted.d[j] = ((j == 1 ? R(1.0) : R{}) - x0.d[j]) * inv_dt;
        const bool refine = value_of(wanted.value) > refine_threshold();
        if (!refine) return x0;

        const R g_guarded = gv > 0.0 ? g : R(1.0);
        const R leader_brake = v_lead * v_lead * (0.5 / decel);
        const R e = g_guarded + leader_brake;
        const R half_v2 = 0.5 * (v * v);
        const bool stop_behind = value_of(half_v2) <= value_of(decel) * value_of(e);
        C b1{half_v2 / e};
        b1.d[0] = -b1.value / e;
        b1.d[1] = v / e;
        b1.d[2] = -b1.value * (v_lead / decel) / e;
        C b2{0.5 * (v * v - v_lead * v_lead) / g_guarded};
        b2.d[0] = -b2.value / g_guarded;
        b2.d[1] = v / g_guarded;
        b2.d[2] = -v_lead / g_guarded;
        C c_emergency{R{} + emergency};
        C c_decel{R{} + decel};
        if constexpr (P > 0) {
            b1.d[s0_] = b1.value / e;
            b1.d[b_] = b1.value * leader_brake / (decel * e);
            b2.d[s0_] = b2.value / g_guarded;
            c_emergency.d[be_] = R(1.0);
            c_decel.d[b_] = R(1.0);
        }
        const C required = !(gv > 0.0) ? c_emergency : stop_behind ? b1 : b2;
        C amplified{emergency_amplifier * required.value};
        for (std::size_t j = 0; j < amplified.d.size(); ++j) amplified.d[j] = emergency_amplifier * required.d[j];
        const C q = pick_min(pick_max(amplified, c_decel), wanted);
        C refined{v - q.value * dt};
        for (std::size_t j = 0; j < refined.d.size(); ++j) refined.d[j] = (j == 1 ? R(1.0) : R{}) - dt * q.d[j];
        return pick_max(refined, zero);
    }

    // The update of `next_speed` on candidates that carry their hand-derived derivatives
    // (3 state partials and P parameter partials). Values and selections are those of
    // `next_speed`, expression for expression, so the speed is the same bit for bit.
    template <bool WithDawdle, std::size_t P, class S>
    KraussCandidate<promote_t<S, T>, 3 + P> linearise(const S& v, const S& v_lead, const S& gap, double dt,
                                                      const VehicleContext& context) const {
        using R = promote_t<S, T>;
        using C = KraussCandidate<R, 3 + P>;
        constexpr std::size_t a_ = 3, b_ = 4, be_ = 5, sigma_ = 6, tau_ = 7, s0_ = 8, l_ = 9, vmax_ = 10;

        const auto sf = safe_speed(gap, v_lead, dt);
        C v_safe{sf.value};
        if (sf.branch == SafeBranch::exact) {
            const R w(1.0 / (sf.n * dt + tau));
            v_safe.d[0] = w;
            v_safe.d[2] = w * (dt * sf.m);
            if constexpr (P > 0) {
                const T B = decel * dt;
                v_safe.d[b_] = dt * (sf.n - (0.5 * sf.n * (sf.n - 1.0) * dt + sf.n * tau) * w) -
                               w * (dt * dt * sf.m * (sf.m + 1.0) / 2.0);
                v_safe.d[tau_] = -sf.n * B * w - (sf.G - sf.h) * w * w;
                v_safe.d[s0_] = -w;
            }
        }
        C v_accel{v + accel * dt};
        v_accel.d[1] = R(1.0);
        const C zero{R{}};
        v_safe = follow_candidate<P>(v_safe, v, v_lead, gap, dt);
        C v_limit{R{} + max_speed};
        C v_brake{v - decel * dt};
        v_brake.d[1] = R(1.0);
        C v_emergency{v - emergency * dt};
        v_emergency.d[1] = R(1.0);
        if constexpr (P > 0) {
            v_accel.d[a_] = R(dt);
            v_limit.d[vmax_] = R(1.0);
            v_brake.d[b_] = R(-dt);
            v_emergency.d[be_] = R(-dt);
        }

        const C v_pos = pick_min(pick_min(v_limit, v_accel), v_safe);
        const C v_min = pick_min(pick_max(zero, v_brake), pick_max(v_pos, pick_max(zero, v_emergency)));
        C result = pick_max(v_min, v_pos);
        if constexpr (WithDawdle) {
            const double r = uniform_draw(seed, context);
            C a_candidate{R{} + accel};
            if constexpr (P > 0) a_candidate.d[a_] = R(1.0);
            const C m = pick_min(a_candidate, result);
            const T k = dt * sigma * r;
            C dawdled{result.value - dt * sigma * r * m.value};
            for (std::size_t j = 0; j < 3 + P; ++j) dawdled.d[j] = result.d[j] - k * m.d[j];
            if constexpr (P > 0) dawdled.d[sigma_] = dawdled.d[sigma_] - dt * r * m.value;
            result = pick_max(v_min, pick_max(zero, dawdled));
        }
        if (value_of(result.value) < standstill_speed * dt) result = zero;  // SUMO's snap to a standstill
        if constexpr (P > 0) result.d[l_] = -result.d[0];  // the gap is spacing − l
        return result;
    }
};

}  // namespace detail

/// The Krauss model (SUMO's default); parameters validated on construction.
template <class T = double>
class Krauss {
public:
    using Scalar = T;
    using Parameters = KraussParameters<T>;
    static constexpr std::size_t num_parameters = 8;

    /// Throws InvalidArgument (naming the field and value) unless a, b, τ, l and v_max are
    /// finite and > 0, b_e is finite and >= b, σ is in [0, 1] and s0 is finite and >= 0.
    explicit Krauss(const Parameters& p = Parameters{}) : p_(p) {
        constexpr std::string_view ctx = "Krauss";
        detail::require_positive(ctx, "max_acceleration (a)", value_of(p.max_acceleration));
        detail::require_positive(ctx, "deceleration (b)", value_of(p.deceleration));
        const double be = value_of(p.emergency_deceleration);
        if (!(std::isfinite(be) && be >= value_of(p.deceleration)))
            detail::throw_invalid(ctx, "emergency_deceleration (b_e)", be,
                                  "a finite value >= deceleration (" + detail::format_number(value_of(p.deceleration)) +
                                      ")");
        const double sigma = value_of(p.sigma);
        if (!(sigma >= 0.0 && sigma <= 1.0)) detail::throw_invalid(ctx, "sigma", sigma, "a value in [0, 1]");
        detail::require_positive(ctx, "tau", value_of(p.tau));
        detail::require_non_negative(ctx, "min_gap (s0)", value_of(p.min_gap));
        detail::require_positive(ctx, "length (l)", value_of(p.length));
        detail::require_positive(ctx, "max_speed (v_max)", value_of(p.max_speed));
    }

    const Parameters& parameters() const noexcept { return p_; }
    /// Vehicle length l (m), the part of the spacing that is not gap.
    const T& length() const noexcept { return p_.length; }

    /// Calls `f(kernel)`; the kernel skips the dawdling draw when σ = 0 (double parameters).
    /// Use it around hot loops.
    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        if constexpr (std::is_arithmetic_v<T>) {
            if (p_.sigma == 0.0) return f(kernel<false>());
        }
        return f(kernel<true>());
    }

    /// v' (m/s) from own speed, leader speed (m/s), gap s = spacing − l (m), dt (s), context.
    template <class S>
    promote_t<S, T> next_speed(const S& v, const S& v_lead, const S& gap, double dt,
                               const VehicleContext& context) const {
        return with_kernel([&](const auto& k) { return k.next_speed(v, v_lead, gap, dt, context); });
    }
    /// v' and its hand-derived partials in gap, own speed and leader speed.
    template <class S>
    SpeedPartials<promote_t<S, T>> partials(const S& v, const S& v_lead, const S& gap, double dt,
                                            const VehicleContext& context) const {
        return with_kernel([&](const auto& k) { return k.partials(v, v_lead, gap, dt, context); });
    }
    /// ∂v'/∂θ in the order of `KraussParameter`.
    template <class S>
    std::array<promote_t<S, T>, 8> parameter_partials(const S& v, const S& v_lead, const S& gap, double dt,
                                                      const VehicleContext& context) const {
        return with_kernel([&](const auto& k) { return k.parameter_partials(v, v_lead, gap, dt, context); });
    }
    /// SUMO's safe speed v_safe (m/s) behind a leader at gap s (m) driving at v_l (m/s), for a
    /// step dt (s): 0 when there is no room, +∞ on a free road.
    template <class S>
    promote_t<S, T> safe_speed(const S& gap, const S& v_lead, double dt) const {
        return kernel<true>().safe_speed(gap, v_lead, dt).value;
    }

    /// SUMO's follow speed (m/s): `safe_speed`, the case closer than s0 and the emergency
    /// refinement (file comment), for own speed v, gap s (m), leader speed v_l (m/s), step dt (s).
    template <class S>
    promote_t<S, T> follow_speed(const S& v, const S& v_lead, const S& gap, double dt) const {
        return kernel<true>().follow_speed(v, v_lead, gap, dt);
    }

private:
    template <bool Dawdle>
    detail::KraussKernel<T, Dawdle> kernel() const {
        return {p_.max_acceleration, p_.deceleration, p_.emergency_deceleration, p_.sigma, p_.tau,
                p_.min_gap,          p_.length,       p_.max_speed,              p_.seed};
    }

    Parameters p_;
};

static_assert(MapModel<Krauss<double>>);

}  // namespace traad
