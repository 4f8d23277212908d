#pragma once
/// \file
/// `Leaders<S>`: what a road tells the car-following model each step — for every vehicle the
/// index of the vehicle it follows, the front-to-front spacing to it and the leader's speed.
///
/// Contract every road keeps (the Jacobian policies rely on it): the spacing of vehicle i is
/// `x_leader − x_i + offset_i`, where `offset_i` does not depend on the state (the ring length
/// across the seam, 0 elsewhere). Hence ∂spacing_i/∂x_i = −1 and ∂spacing_i/∂x_leader = +1.
/// A vehicle with `index[i] == no_leader` follows nothing in the state: it drives on a free road
/// (spacing = +∞) or behind an external leader given as a function of time.

#include <cstddef>
#include <vector>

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

}  // namespace traad
