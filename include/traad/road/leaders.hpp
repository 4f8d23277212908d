#pragma once
/// \file
/// `Leaders<S>`: what a road tells the car-following model each step — for every vehicle the
/// index of the vehicle it follows, the front-to-front spacing to it and the leader's speed.
///
/// Contract every road keeps (the Jacobian policies and `leaders_along` rely on it): the spacing
/// of vehicle i is `x_leader − x_i + offset_i`, where `offset_i` does not depend on the state (the
/// ring length across the seam, the figure-eight's crossing offset, 0 elsewhere), and `v_lead_i`
/// is `v_leader`. Hence ∂spacing_i/∂x_i = −1, ∂spacing_i/∂x_leader = +1, ∂v_lead_i/∂v_leader = 1.
/// Which leader is chosen depends on the state only through its values (it is piecewise
/// constant), so derivatives are taken with the leaders fixed. A vehicle with
/// `index[i] == no_leader` follows nothing in the state: either it is behind something outside
/// the state at a position p_i(t) (an external leader, the figure-eight's stop line) — spacing
/// p_i(t) − x_i, `v_lead_i` a function of time only — or it drives on a free road: spacing +∞
/// (a constant) and `v_lead_i = v_i` (`OpenLane`; the interaction term vanishes).

#include <cmath>
#include <concepts>
#include <cstddef>
#include <type_traits>
#include <utility>
#include <vector>

#include "traad/autodiff/dual.hpp"
#include "traad/core/state.hpp"

namespace traad {

/// Per-vehicle leader data for one step (reused between steps: `resize` keeps capacity).
template <class S>
struct Leaders {
    static constexpr int no_leader = -1;  ///< index value of a vehicle with no leader in the state

    std::vector<int> index;  ///< leader of vehicle i, or `no_leader`
    std::vector<S> spacing;  ///< front-to-front distance to the leader, m (+inf on a free road)
    std::vector<S> v_lead;   ///< speed of the leader, m/s

    void resize(std::size_t n) {
        index.resize(n, no_leader);
        spacing.resize(n);
        v_lead.resize(n);
    }
    std::size_t size() const noexcept { return index.size(); }
};

/// The leaders of a state s along a state tangent (ẋ, v̇): `out` holds the values of `l` (the
/// road's leaders of s) with their directional derivatives by the contract (file comment),
///
///     leader j in the state   ∂spacing = ẋ_j − ẋ_i,  ∂v_lead = v̇_j   (j = i on a ring of one)
///     outside the state       ∂spacing = −ẋ_i,       ∂v_lead = 0
///     free road (spacing +∞)  ∂spacing = 0,          ∂v_lead = v̇_i
///
/// which is what the road's own `leaders` gives on the dual state (s, (ẋ, v̇)), to the sign of a
/// zero, without running its leader logic again (on the figure-eight, the crossing). O(N).
inline void leaders_along(const Leaders<double>& l, const TrafficState<double>& tangent,
                          Leaders<Dual<double, 1>>& out) {
    using D = Dual<double, 1>;
    const std::size_t n = l.size();
    out.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const int j = l.index[i];
        out.index[i] = j;
        if (j != Leaders<double>::no_leader) {
            const auto k = static_cast<std::size_t>(j);
            out.spacing[i] = D(l.spacing[i], {tangent.x[k] - tangent.x[i]});
            out.v_lead[i] = D(l.v_lead[i], {tangent.v[k]});
        } else if (std::isfinite(l.spacing[i])) {
            out.spacing[i] = D(l.spacing[i], {-tangent.x[i]});
            out.v_lead[i] = D(l.v_lead[i]);
        } else {
            out.spacing[i] = D(l.spacing[i]);
            out.v_lead[i] = D(l.v_lead[i], {tangent.v[i]});
        }
    }
}

/// The scalar of a state's positions: S for a `TrafficState<S>`, `Dual<double, K>` for a
/// `DualArrayState<K>` (whose elements are read by value).
template <class State>
using state_scalar_t = std::remove_cvref_t<decltype(std::declval<const State&>().x[0])>;

/// What a road says of its front vehicle (vehicle 0): its leader's index (or
/// `Leaders<S>::no_leader`), the spacing to it and its speed, as `leaders` gives them.
template <class S>
struct FrontLeader {
    int index;
    S spacing;
    S v_lead;
};

/// A road whose leaders form a chain: for every vehicle i >= 1 its `leaders` are index i − 1,
/// spacing x_{i−1} − x_i and v_lead v_{i−1}, and `front_leader(s, t)` gives vehicle 0's entry
/// (an open lane, a ring). The single-stage integrators then take the leaders inside their
/// vehicle loop instead of a pass of their own (integrators/single_stage.hpp).
template <class R>
concept ChainRoad = requires(const R& r, const TrafficState<double>& s, double t) {
    { r.front_leader(s, t) } -> std::same_as<FrontLeader<double>>;
};

/// Adjoints of the spacings and leader speeds of a `Leaders<double>`: ∂J/∂spacing_i, ∂J/∂v_lead_i.
struct LeadersAdjoint {
    std::vector<double> spacing;
    std::vector<double> v_lead;

    /// N vehicles, all 0; keeps capacity, so a reused adjoint does not allocate.
    void reset(std::size_t n) {
        spacing.assign(n, 0.0);
        v_lead.assign(n, 0.0);
    }
};

/// The transpose of `leaders_along`: adds g · ∂(spacing, v_lead)/∂s of the leaders `l` into the
/// state adjoint `out` (x part, v part), by the contract (file comment),
///
///     leader j in the state   out.x_j += g_spacing_i,  out.x_i −= g_spacing_i,  out.v_j += g_v_lead_i
///     outside the state       out.x_i −= g_spacing_i
///     free road (spacing +∞)  out.v_i += g_v_lead_i
///
/// so that ⟨g, leaders_along(t)⟩ = ⟨add_leaders_adjoint(g), t⟩ for every tangent t. O(N); `out`
/// must hold N vehicles.
inline void add_leaders_adjoint(const Leaders<double>& l, const LeadersAdjoint& g, TrafficState<double>& out) {
    const std::size_t n = l.size();
    for (std::size_t i = 0; i < n; ++i) {
        const int j = l.index[i];
        if (j != Leaders<double>::no_leader) {
            const auto k = static_cast<std::size_t>(j);
            out.x[k] += g.spacing[i];
            out.x[i] -= g.spacing[i];
            out.v[k] += g.v_lead[i];
        } else if (std::isfinite(l.spacing[i])) {
            out.x[i] -= g.spacing[i];
        } else {
            out.v[i] += g.v_lead[i];
        }
    }
}

}  // namespace traad
