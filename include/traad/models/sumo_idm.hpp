#pragma once
/// \file
/// SUMO 1.15's IDM as a discrete speed map (`SumoIdm`, a map model), to be driven by
/// `SumoEuler` (integrators/sumo_euler.hpp: SUMO's name for `MapStep`): the next speed v' of a
/// vehicle from its speed v, its leader's speed v_l and its gap s, exactly as SUMO computes it —
/// same operations, same order, so that traad and `sumo` give the same trajectories
/// (docs/validation.md).
///
/// The IDM loop (MSCFModel_IDM::_v) with K = max(1, int(dt/stepping + 0.5)) sub-steps, starting
/// from u = v, g = s:
///
///     s*  = g0 + max(0, u T + u (u − v_l) / (2√(ab)))
///     g   = max(0.001, g)
///     acc = a (1 − (u/v0)^δ − (s*/g)²)
///     u   = max(0, u + acc dt / K)
///     g  −= max(0, (u − v_l) dt / K)
///
/// The follow speed is this loop with g0 = s0 (the minimum gap); the free speed the same loop
/// with g0 = 0, s = 10⁶ m and v_l = v0. A vehicle with no leader (s = +∞) has no follow speed.
/// SUMO's speed finalisation (MSCFModel::finalizeSpeed with the IDM's minNextSpeed,
/// semi-implicit update, action step = dt) then gives
///
///     vPos = min(follow, free)
///     vMin = min(max(v − D dt, 0), max(vPos, max(v − b_e dt, 0))),   D = max(b, min(b_e, 1.5))
///     vMax = min(v + ((v0 − v)/dt) dt, min(v + a dt, v_max), vPos)
///     v'   = max(vMin, vMax)
///
/// with b_e the emergency deceleration and v_max the vehicle type's maximum speed; v0 is SUMO's
/// speed limit for the vehicle (lane speed × speed factor, capped at v_max). Every kink above
/// takes the library's tie rule (max/min keep their first argument), in the forward pass, in
/// the dual pass and in the hand-derived derivatives alike.
///
/// `derivatives` gives ∂v'/∂(s, v, v_l) and ∂v'/∂θ (θ in `IdmParameter` order) by the chain
/// rule through the K sub-steps of both loops and the finalisation: per sub-step, with
/// I = u T + u (u − v_l)/(2√(ab)), χ = [I > 0], γ = [g > 0.001], P = (u/v0)^δ, Q = (s*/g)²,
///
///     dI   = T du + u dT + ((u − v_l) du + u (du − dv_l)) / (2√(ab)) − u (u − v_l)/(2√(ab))² d(2√(ab))
///     ds*  = χ dI + ds0,          dg ← γ dg
///     dP   = δ (u/v0)^(δ−1) (du/v0 − u dv0/v0²) + P ln(u/v0) dδ      (ln term 0 at u = 0)
///     dQ   = 2 s* ds*/g² − 2 Q dg/g
///     dacc = (1 − P − Q) da − a (dP + dQ)
///     du  ← [u + acc dt/K > 0] (du + dt/K dacc),   dg ← dg − [(u − v_l) dt/K > 0] dt/K (du − dv_l)
///
/// (free loop: ds0 = 0, dv_l = dv0, starting dg = 0), then the derivative of whichever argument
/// each min/max of the finalisation selected (∂(v + ((v0 − v)/dt) dt) = dv0). The length l
/// enters only through s = spacing − l, so ∂v'/∂l = −∂v'/∂s.
///
/// The power (u/v0)^δ. SUMO calls pow(u/v0, δ). For δ == 4 (every preset here, and SUMO's
/// default) traad computes x⁴ instead by a double-double square (`detail::quartic_rounded`):
/// correctly rounded, branch-free and inline, where glibc's pow(x, 4.0) is a library call that
/// misrounds about 0.08 % of its results by one ulp (glibc 2.36, random x in [0, 1.2)). So by
/// default traad's x⁴ and SUMO's differ by one ulp in about one call in 1200 — far below the
/// 5e-9 at which tests/sumo see the traces agree. `SumoIdmParameters::libm_power = true`
/// restores std::pow exactly as SUMO calls it (bit-compatible with a SUMO built against the same
/// libm, at the cost of a library call per power, which also keeps the vehicle loop scalar);
/// δ ≠ 4 always takes std::pow. Every path —
/// `next_speed` on doubles and on duals, and `derivatives` — takes the same power, so their
/// values stay bit-identical; its derivative is 4x³ for x⁴ (δ (u/v0)^(δ−1) for std::pow), and
/// the ln term of ∂/∂δ is the same in both modes.
///
/// Kernels. `with_kernel(f)` gives a kernel that finds K and the power at run time (a loop of K
/// sub-steps). `with_kernel(dt, f)`, which SumoEuler uses, decides once per step: for δ == 4
/// without `libm_power` and K in 1..4 it passes a `detail::SumoIdmKernel<T, K, true>`, whose K
/// sub-steps are unrolled at compile time and whose power is the inline x⁴; otherwise the
/// run-time kernel. All kernels give the same bits. With K and the power fixed, the update has
/// no branch (the free-road case is a select; the follow loop runs anyway, harmless at s = +∞)
/// and no library call, so GCC 12 vectorises SumoEuler's loop over vehicles (x⁴'s exact square
/// error is one fma with -mfma, else Dekker's split, the same bits; the benchmark target is
/// built with -fno-math-errno -fno-trapping-math as for Krauss). Per vehicle it costs five
/// divisions (two per loop and the finalisation's (v0 − v)/dt), which SUMO's operation order
/// keeps: none may become a multiplication by a reciprocal without changing bits.
///
/// "Same bits" assumes the compiler does not contract a·b + c into fused multiply-adds. GCC
/// does so by default in C++ when the target has FMA (-march=native: -ffp-contract=fast), and
/// differently in a vectorised and a scalar loop; such a build still agrees with SUMO to
/// round-off, but its kernels (and the two powers) can differ in the last bits (3e-12 m after
/// 3000 steps of a 22-vehicle ring). Build with -ffp-contract=off, or for a target without
/// FMA (the default x86-64), for SUMO's arithmetic exactly.
///
/// Not modelled: SUMO's free-speed branch for a vehicle faster than v0 (it brakes towards its
/// lane's limit over a lane-dependent distance); `check_speeds` refuses such states.

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

#include "traad/autodiff/dual.hpp"
#include "traad/core/errors.hpp"
#include "traad/core/math.hpp"
#include "traad/core/random.hpp"
#include "traad/core/state.hpp"
#include "traad/models/concepts.hpp"
#include "traad/models/idm.hpp"

namespace traad {

/// Parameters of SUMO's IDM. `idm.floor_interaction` is ignored: SUMO always floors s*.
template <class T = double>
struct SumoIdmParameters {
    IdmParameters<T> idm{};               ///< v0 (the vehicle's speed limit), T, a, b, δ, s0, l
    double emergency_deceleration{9.0};   ///< b_e (emergencyDecel), m/s²
    double max_speed{55.55};              ///< v_max (the vehicle type's maxSpeed), m/s
    double stepping{0.25};                ///< IDM sub-step length (stepping), s
    /// (u/v0)^δ by std::pow, exactly as SUMO calls it, instead of the correctly rounded x⁴ used
    /// for δ == 4 by default (file comment: the two differ by one ulp in about 0.08 % of calls).
    bool libm_power{false};

    /// FLOW's highway IDM (v0 = 30, T = 1, a = 1, b = 1.5, δ = 4, s0 = 2, l = 5) with SUMO's
    /// defaults for the rest (b_e = 9, v_max = 55.55, stepping 0.25 s).
    static SumoIdmParameters flow() { return SumoIdmParameters{}; }
    /// SUMO 1.15's defaults for a passenger car with the IDM: accel 2.6, decel 4.5,
    /// emergencyDecel 9, tau 1, minGap 2.5, length 5, maxSpeed 55.55, delta 4, stepping 0.25,
    /// and v0 = 13.89 m/s (netconvert's default lane speed).
    static SumoIdmParameters sumo_passenger() {
        SumoIdmParameters p;
        p.idm.desired_speed = T(13.89);
        p.idm.time_headway = T(1.0);
        p.idm.max_acceleration = T(2.6);
        p.idm.comfortable_deceleration = T(4.5);
        p.idm.delta = T(4.0);
        p.idm.min_gap = T(2.5);
        p.idm.length = T(5.0);
        return p;
    }
};

/// The next speed of one vehicle under SUMO's IDM and its hand-derived derivatives.
struct SumoSpeedDerivatives {
    double speed;                         ///< v', m/s
    double d_gap;                         ///< ∂v'/∂s, 1/s
    double d_speed;                       ///< ∂v'/∂v
    double d_leader_speed;                ///< ∂v'/∂v_l
    std::array<double, 7> d_parameters;   ///< ∂v'/∂θ in `IdmParameter` order (zero unless asked for)
};

namespace detail {

/// min(a, b) by value with the library's kink rule (ties take the first argument).
template <class S>
S sumo_min(const S& a, const S& b) {
    if constexpr (std::is_arithmetic_v<S>) {
        return b < a ? b : a;
    } else {
        using std::min;
        return min(a, b);
    }
}

/// x² − hi for hi = fl(x²) by Dekker's product of x's Veltkamp halves (26 bits each, so every
/// partial product is exact): exact for |x| < 2^996 barring underflow, and no fma needed.
inline double square_error_split(double x, double hi) noexcept {
    const double c = 134217729.0 * x;  // (2^27 + 1) x
    const double xh = c - (c - x);
    const double xl = x - xh;
    return ((xh * xh - hi) + 2.0 * (xh * xl)) + xl * xl;
}

/// x² − hi for hi = fl(x²), exactly (barring underflow and overflow): one fused multiply-add
/// where the target has it, else `square_error_split` (the same bits; both vectorise, where a
/// library fma would be a call).
inline double square_error(double x, double hi) noexcept {
#if defined(__FMA__) || defined(__FP_FAST_FMA)
    return std::fma(x, x, -hi);
#else
    return square_error_split(x, hi);
#endif
}

/// x⁴ from the double-double square: x² = hi + lo and hi² = p + e exactly, so x⁴ = p + e +
/// 2 hi lo + lo², summed as p + (e + 2 hi lo) with an error of about 2^−53 ulp — correctly
/// rounded unless x⁴ lies that close to a rounding midpoint (none among the tests' millions of
/// random x, checked against __float128). +inf once x⁴ overflows. Branch-free and without
/// library calls, so hot loops vectorise.
inline double quartic_rounded(double x) noexcept {
    const double hi = x * x;
    const double lo = square_error(x, hi);
    const double p = hi * hi;
    const double e = square_error(hi, p);
    const double r = p + (e + 2.0 * hi * lo);
    return p < std::numeric_limits<double>::infinity() ? r : p;
}

/// x^δ at δ == 4 (the caller has checked value_of(δ) == 4) for doubles and duals: the value
/// `quartic_rounded` gives, the derivative 4x³ dx + x⁴ ln(x) dδ (the ln term 0 at x == 0, as
/// the library's pow with a dual exponent).
template <class R, class E>
R quartic_power(const R& x, const E& delta) {
    if constexpr (std::is_arithmetic_v<R>) {
        return quartic_rounded(x);
    } else if constexpr (!std::is_arithmetic_v<E> && !std::is_same_v<E, R>) {
        return quartic_power(x, R(delta));  // an exponent of the dual's value type
    } else {
        using std::log;
        using V = std::remove_cvref_t<decltype(x.v)>;
        const V& xv = x.v;
        const V val = quartic_power(xv, [&] {
            if constexpr (std::is_arithmetic_v<E>) return delta;
            else return delta.v;
        }());
        const V slope = 4.0 * (xv * xv * xv);
        if constexpr (std::is_arithmetic_v<E>) {
            return dual_chain(val, slope, x);
        } else {
            const V ln_term = xv == 0.0 ? V() : V(val * log(xv));
            return dual_chain2(val, slope, x, ln_term, delta);
        }
    }
}

/// SUMO's IDM with its constants, copied by value into hot loops. `K` > 0 fixes the number of
/// sub-steps at compile time (the kernel is then for a dt with substeps(dt) == K only: the
/// sub-steps are unrolled); K = 0 takes substeps(dt) at run time. `Quartic` fixes the power at
/// the correctly rounded x⁴ (δ == 4 and not `libm_power`); otherwise `power` chooses at run time.
template <class T, int K = 0, bool Quartic = false>
struct SumoIdmKernel {
    static_assert(K >= 0, "K = 0 (run-time sub-steps) or a fixed count K >= 1");
    static constexpr int fixed_substeps = K;  ///< 0: substeps(dt) at run time
    T v0, time_headway, a, b, delta, s0, length;
    T two_sqrt_ab;  // 2√(ab), as SUMO's myTwoSqrtAccelDecel
    T min_decel;    // D = max(b, min(b_e, 1.5)), the IDM's minNextSpeed deceleration
    double emergency_deceleration, max_speed, stepping;
    bool libm_power;  // std::pow even for δ == 4 (ignored when Quartic)

    /// K = max(1, int(dt/stepping + 0.5)); saturates at INT_MAX instead of overflowing.
    int substeps(double dt) const noexcept {
        const double q = dt / stepping + 0.5;
        if (!(q >= 2.0)) return 1;
        if (q >= static_cast<double>(std::numeric_limits<int>::max())) return std::numeric_limits<int>::max();
        return static_cast<int>(q);
    }

    /// (u/v0)^δ as every path computes it: the correctly rounded x⁴ when δ == 4 and not
    /// `libm_power`, else std::pow (SUMO's call).
    template <class R>
    R power(const R& x) const {
        using std::pow;
        if constexpr (!Quartic) {
            if (!quartic()) return R(pow(x, delta));
        }
        return quartic_power(x, delta);
    }

    /// The number of sub-steps this kernel takes for a step dt.
    int steps(double dt) const noexcept {
        if constexpr (K > 0) return K;
        else return substeps(dt);
    }

    // MSCFModel_IDM::_v: K sub-steps from speed v at gap `gap` behind a leader at v_lead;
    // `g0` is s0 (follow) or 0 (free). `first_power` is (v/v0)^δ, which the follow and the free
    // loop share in their first sub-step (same operands, so the same bits as SUMO's second pow).
    template <class R>
    R loop(R u, const R& v_lead, R gap, const T& g0, double dt, const R& first_power) const {
        if constexpr (K > 0) {
            constexpr double kd = static_cast<double>(K);
            substep(u, gap, v_lead, g0, dt, kd, first_power);
            [&]<int... I>(std::integer_sequence<int, I...>) {
                (((void)I, substep(u, gap, v_lead, g0, dt, kd, power(R(u / v0)))), ...);
            }(std::make_integer_sequence<int, K - 1>{});
        } else {
            const int k = substeps(dt);
            const double kd = static_cast<double>(k);
            for (int it = 0; it < k; ++it) substep(u, gap, v_lead, g0, dt, kd, it == 0 ? first_power : power(R(u / v0)));
        }
        return max_of(R{}, u);
    }

    // One sub-step of the loop, (u/v0)^δ given.
    template <class R>
    void substep(R& u, R& gap, const R& v_lead, const T& g0, double dt, double kd, const R& power_u) const {
        const R dv = u - v_lead;
        const R s = max_of(R{}, R(u * time_headway + u * dv / two_sqrt_ab)) + g0;
        gap = max_of(R(0.001), gap);
        const R acc = a * (1.0 - power_u - (s * s) / (gap * gap));
        u = max_of(R{}, R(u + acc * dt / kd));
        gap = gap - max_of(R{}, R((u - v_lead) * dt / kd));
    }

    /// v' (m/s) from own speed v, leader speed v_l (m/s) and gap s (m), time step dt (s).
    template <class S>
    promote_t<S, T> next_speed(const S& v, const S& v_lead, const S& gap, double dt) const {
        using R = promote_t<S, T>;
        const R vv = R{} + v;
        const R first_power = power(R(vv / v0));
        // No leader (gap +inf, a free road): SUMO has no follow speed then, only the free one.
        // The follow loop runs anyway (harmless at an infinite gap), so the choice is a select.
        const R follow_loop = loop(vv, R{} + v_lead, R{} + gap, s0, dt, first_power);
        const R follow = free_road(value_of(gap)) ? R(std::numeric_limits<double>::infinity()) : follow_loop;
        const R free = loop(vv, R{} + v0, R(1e6), T(0.0), dt, first_power);
        const R vpos = sumo_min(follow, free);
        const R emergency = max_of(R(vv - emergency_deceleration * dt), R{});
        const R vmin = sumo_min(max_of(R(vv - min_decel * dt), R{}), max_of(vpos, emergency));
        const R limit = vv + (v0 - vv) / dt * dt;
        const R vmax = sumo_min(sumo_min(limit, sumo_min(R(vv + a * dt), R(max_speed))), vpos);
        return max_of(vmin, vmax);
    }

    /// v' and its derivatives in gap, own speed, leader speed and (if `parameters`) the seven
    /// IDM parameters; `speed` is bit-identical to `next_speed<double>`.
    SumoSpeedDerivatives derivatives(double v, double v_lead, double gap, double dt, bool parameters) const {
        static_assert(std::is_same_v<T, double>, "hand-derived derivatives need double parameters");
        return parameters ? derive<9>(v, v_lead, gap, dt) : derive<3>(v, v_lead, gap, dt);
    }

    /// The map-model form of `next_speed` (models/concepts.hpp): SUMO's IDM draws nothing, so the
    /// vehicle's context is not used.
    template <class S>
    promote_t<S, T> next_speed(const S& v, const S& v_lead, const S& gap, double dt, const VehicleContext&) const {
        return next_speed(v, v_lead, gap, dt);
    }

    /// v' and its hand-derived partials in gap, own speed and leader speed (the map model's
    /// override of the dual default, models/derivatives.hpp).
    SpeedPartials<double> partials(double v, double v_lead, double gap, double dt, const VehicleContext&) const
        requires std::is_same_v<T, double>
    {
        const auto d = derive<3>(v, v_lead, gap, dt);
        return {d.speed, d.d_gap, d.d_speed, d.d_leader_speed};
    }

    /// ∂v'/∂θ for the seven IDM parameters, hand-derived (`IdmParameter` order).
    std::array<double, 7> parameter_partials(double v, double v_lead, double gap, double dt,
                                             const VehicleContext&) const
        requires std::is_same_v<T, double>
    {
        return derive<9>(v, v_lead, gap, dt).d_parameters;
    }

private:
    static bool free_road(double gap) noexcept { return std::isinf(gap) && gap > 0.0; }
    // Whether `power` takes the correctly rounded x⁴.
    bool quartic() const noexcept { return Quartic || (!libm_power && value_of(delta) == 4.0); }

    // Tangent directions: 0 v, 1 v_l, 2 gap, then 3 v0, 4 T, 5 a, 6 b, 7 δ, 8 s0.
    template <std::size_t N>
    struct Tangent {
        double value;
        std::array<double, N> d;
    };

    template <std::size_t N>
    static std::array<double, N> unit(std::size_t i) {
        std::array<double, N> e{};
        if (i < N) e[i] = 1.0;
        return e;
    }

    // The loop above with the chain rule carried along (file comment).
    template <std::size_t N>
    Tangent<N> loop_tangent(Tangent<N> u, const Tangent<N>& vl, Tangent<N> g, bool follow, double dt) const {
        using std::log;
        using std::pow;
        const int k = steps(dt);
        const double kd = static_cast<double>(k);
        const double h = dt / kd;
        std::array<double, N> d_tsab{};  // d(2√(ab)) = (2√(ab)/(2a)) da + (2√(ab)/(2b)) db
        if constexpr (N > 6) {
            d_tsab[5] = two_sqrt_ab / (2.0 * a);
            d_tsab[6] = two_sqrt_ab / (2.0 * b);
        }
        for (int it = 0; it < k; ++it) {
            const double dv = u.value - vl.value;
            const double closing = u.value * dv / two_sqrt_ab;
            const double interaction = u.value * time_headway + closing;
            const bool chi = interaction > 0.0;
            const double s = (chi ? interaction : 0.0) + (follow ? s0 : 0.0);
            const bool live_gap = g.value > 0.001;
            const double gf = live_gap ? g.value : 0.001;
            const double r = u.value / v0;
            const double p = power(r);
            const double rd1 = quartic() ? (r * r) * r : pow(r, delta - 1.0);  // r^(δ−1)
            const double ln_r = r > 0.0 ? log(r) : 0.0;
            const double q = (s * s) / (gf * gf);
            const double base = 1.0 - p - q;
            const double acc = a * base;
            const double raw = u.value + acc * dt / kd;
            const bool live_u = raw > 0.0;
            const double u_next = live_u ? raw : 0.0;
            const double w = (u_next - vl.value) * dt / kd;
            const bool live_w = w > 0.0;
            std::array<double, N> du_next{}, dg_next{};
            for (std::size_t j = 0; j < N; ++j) {
                double di = time_headway * u.d[j] + (dv * u.d[j] + u.value * (u.d[j] - vl.d[j])) / two_sqrt_ab -
                            closing / two_sqrt_ab * d_tsab[j];
                if (j == 4) di += u.value;  // ∂I/∂T
                double ds = chi ? di : 0.0;
                if (follow && j == 8) ds += 1.0;  // ∂s*/∂s0
                const double dgf = live_gap ? g.d[j] : 0.0;
                double dp = delta * rd1 * u.d[j] / v0;
                if (j == 3) dp -= delta * rd1 * u.value / (v0 * v0);  // ∂P/∂v0
                if (j == 7) dp += p * ln_r;                           // ∂P/∂δ
                const double dq = 2.0 * s * ds / (gf * gf) - 2.0 * q * dgf / gf;
                double dacc = -a * (dp + dq);
                if (j == 5) dacc += base;  // ∂acc/∂a
                du_next[j] = live_u ? u.d[j] + h * dacc : 0.0;
                dg_next[j] = dgf - (live_w ? h * (du_next[j] - vl.d[j]) : 0.0);
            }
            u = {u_next, du_next};
            g = {gf - (live_w ? w : 0.0), dg_next};
        }
        if (!(u.value > 0.0)) return {0.0, std::array<double, N>{}};
        return u;
    }

    template <std::size_t N>
    SumoSpeedDerivatives derive(double v, double v_lead, double gap, double dt) const {
        using Tg = Tangent<N>;
        const Tg vv{v, unit<N>(0)};
        const Tg follow = free_road(gap) ? Tg{std::numeric_limits<double>::infinity(), std::array<double, N>{}}
                                         : loop_tangent<N>(vv, Tg{v_lead, unit<N>(1)}, Tg{gap, unit<N>(2)}, true, dt);
        const Tg free = loop_tangent<N>(vv, Tg{v0, unit<N>(3)}, Tg{1e6, std::array<double, N>{}}, false, dt);
        // The finalisation, each min/max choosing as sumo_min and max_of do (ties: first argument).
        const Tg zero{0.0, std::array<double, N>{}};
        auto take_max = [](const Tg& x, const Tg& y) { return y.value > x.value ? y : x; };
        auto take_min = [](const Tg& x, const Tg& y) { return y.value < x.value ? y : x; };
        const Tg vpos = take_min(follow, free);
        const Tg emergency = take_max(Tg{v - emergency_deceleration * dt, unit<N>(0)}, zero);
        Tg comfortable{v - min_decel * dt, unit<N>(0)};
        if constexpr (N > 6) {
            if (min_decel == b) comfortable.d[6] = -dt;  // D = b on this branch (the first argument of max)
        }
        const Tg vmin = take_min(take_max(comfortable, zero), take_max(vpos, emergency));
        const Tg limit{v + (v0 - v) / dt * dt, unit<N>(3)};  // ∂/∂v = 1 − 1 = 0, ∂/∂v0 = 1
        Tg accel{v + a * dt, unit<N>(0)};
        if constexpr (N > 5) accel.d[5] = dt;
        const Tg vmax = take_min(take_min(limit, take_min(accel, Tg{max_speed, std::array<double, N>{}})), vpos);
        const Tg out = take_max(vmin, vmax);
        SumoSpeedDerivatives r{out.value, out.d[2], out.d[0], out.d[1], {}};
        if constexpr (N > 8) {
            for (std::size_t p = 0; p < 6; ++p) r.d_parameters[p] = out.d[3 + p];
            r.d_parameters[6] = -out.d[2];  // ∂/∂l = −∂/∂s
        }
        return r;
    }
};

}  // namespace detail

/// SUMO 1.15's IDM as a speed map; parameters validated on construction.
template <class T = double>
class SumoIdm {
public:
    using Scalar = T;
    using Parameters = SumoIdmParameters<T>;
    static constexpr std::size_t num_parameters = 7;  ///< the IDM's, in `IdmParameter` order

    /// Throws InvalidArgument (naming the field and value) unless v0 >= 0.001 (so SUMO's floor
    /// max(0.001, v0) never acts), T, a, b, s0, l, b_e, v_max and stepping are finite and > 0,
    /// and δ is finite and >= 1.
    explicit SumoIdm(const Parameters& p = Parameters{}) : p_(p) {
        constexpr std::string_view ctx = "SumoIdm";
        const double v0 = value_of(p.idm.desired_speed);
        if (!(std::isfinite(v0) && v0 >= 0.001))
            detail::throw_invalid(ctx, "desired_speed (v0)", v0, "a finite value >= 0.001");
        detail::require_positive(ctx, "time_headway (T)", value_of(p.idm.time_headway));
        detail::require_positive(ctx, "max_acceleration (a)", value_of(p.idm.max_acceleration));
        detail::require_positive(ctx, "comfortable_deceleration (b)", value_of(p.idm.comfortable_deceleration));
        const double delta = value_of(p.idm.delta);
        if (!(std::isfinite(delta) && delta >= 1.0)) detail::throw_invalid(ctx, "delta", delta, "a finite value >= 1");
        detail::require_positive(ctx, "min_gap (s0)", value_of(p.idm.min_gap));
        detail::require_positive(ctx, "length (l)", value_of(p.idm.length));
        detail::require_positive(ctx, "emergency_deceleration (b_e)", p.emergency_deceleration);
        detail::require_positive(ctx, "max_speed (v_max)", p.max_speed);
        detail::require_positive(ctx, "stepping", p.stepping);
    }

    const Parameters& parameters() const noexcept { return p_; }
    /// Vehicle length l (m), the part of the spacing that is not gap.
    const T& length() const noexcept { return p_.idm.length; }

    /// Calls `f(kernel)` with the precomputed kernel, valid for any dt (its sub-step count and
    /// its power are chosen at run time).
    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        return f(kernel<0, false>());
    }

    /// Calls `f(kernel)` with a kernel for the step dt only, dispatched once: for δ == 4 without
    /// `libm_power` and K = substeps(dt) in 1..4, a kernel with K and the power fixed at compile
    /// time (its sub-steps unrolled, so a loop over vehicles vectorises); else the run-time one.
    /// Every kernel gives the same bits. Use it around hot loops of one step (SumoEuler does).
    template <class F>
    decltype(auto) with_kernel(double dt, F&& f) const {
        if (!p_.libm_power && value_of(p_.idm.delta) == 4.0) {
            switch (kernel<0, false>().substeps(dt)) {
            case 1: return f(kernel<1, true>());
            case 2: return f(kernel<2, true>());
            case 3: return f(kernel<3, true>());
            case 4: return f(kernel<4, true>());
            default: break;
            }
        }
        return f(kernel<0, false>());
    }

    /// v' (m/s) from own speed v, leader speed v_l (m/s) and gap s = spacing − l (m), step dt (s).
    template <class S>
    promote_t<S, T> next_speed(const S& v, const S& v_lead, const S& gap, double dt) const {
        return with_kernel([&](const auto& k) { return k.next_speed(v, v_lead, gap, dt); });
    }
    /// v' and its hand-derived derivatives (state, and the parameters if asked for).
    SumoSpeedDerivatives derivatives(double v, double v_lead, double gap, double dt, bool parameters = true) const {
        return with_kernel([&](const auto& k) { return k.derivatives(v, v_lead, gap, dt, parameters); });
    }

    /// Throws InvalidArgument naming the first vehicle faster than v0: SUMO then takes a
    /// braking branch that depends on its lane layout, which this model does not reproduce.
    /// `s` is a `TrafficState` or a `DualArrayState`.
    template <class State>
    void check_speeds(const State& s, std::string_view context) const {
        const double v0 = value_of(p_.idm.desired_speed);
        // A count first, which vectorises (an early exit would not); the search only on failure.
        std::size_t faster = 0;
        for (std::size_t i = 0; i < s.size(); ++i) faster += value_of(s.v[i]) > v0 ? 1 : 0;
        if (faster == 0) return;
        for (std::size_t i = 0; i < s.size(); ++i)
            if (value_of(s.v[i]) > v0)
                detail::throw_invalid(context, "v[" + std::to_string(i) + "]", value_of(s.v[i]),
                                      "<= desired_speed (v0) " + detail::format_number(v0) +
                                          " (SUMO's free-speed branch above v0 is not modelled)");
    }

private:
    template <int K, bool Quartic>
    detail::SumoIdmKernel<T, K, Quartic> kernel() const {
        using std::sqrt;
        const auto& q = p_.idm;
        return {q.desired_speed,
                q.time_headway,
                q.max_acceleration,
                q.comfortable_deceleration,
                q.delta,
                q.min_gap,
                q.length,
                T(2.0 * sqrt(q.max_acceleration * q.comfortable_deceleration)),
                detail::max_of(q.comfortable_deceleration,
                               T(p_.emergency_deceleration < 1.5 ? p_.emergency_deceleration : 1.5)),
                p_.emergency_deceleration,
                p_.max_speed,
                p_.stepping,
                p_.libm_power};
    }

    Parameters p_;
};

}  // namespace traad
