#pragma once
// Small models with known solutions, for checking integrators exactly.

#include <array>
#include <cstddef>

#include <traad/models/concepts.hpp>
#include <traad/models/idm.hpp>

namespace traad::test {

// A model with a prescribed acceleration a = c + k·v (m/s²), whatever the leader: the ODE
// v̇ = c + k v has a closed-form flow, and a test can put v + a dt exactly on a tie.
struct LinearAcceleration {
    using Scalar = double;
    static constexpr std::size_t num_parameters = 1;
    double c, k;
    struct Kernel {
        double c, k, length;
        template <class S>
        S acceleration(const S& v, const S&, const S&) const {
            return c + k * v;
        }
        template <class S>
        traad::AccelerationPartials<S> partials(const S& v, const S&, const S&) const {
            return {c + k * v, S{}, S(k), S{}};
        }
        template <class S>
        std::array<S, 1> parameter_partials(const S&, const S&, const S&) const {
            return {S(1.0)};
        }
    };
    double length() const { return 5.0; }
    template <class F>
    decltype(auto) with_kernel(F&& f) const {
        return f(Kernel{c, k, 5.0});
    }
    template <class S>
    S acceleration(const S& v, const S& vl, const S& s) const {
        return Kernel{c, k, 5.0}.acceleration(v, vl, s);
    }
    template <class S>
    traad::AccelerationPartials<S> partials(const S& v, const S& vl, const S& s) const {
        return Kernel{c, k, 5.0}.partials(v, vl, s);
    }
    template <class S>
    std::array<S, 1> parameter_partials(const S& v, const S& vl, const S& s) const {
        return Kernel{c, k, 5.0}.parameter_partials(v, vl, s);
    }
};
static_assert(traad::OdeModel<LinearAcceleration>);

}  // namespace traad::test
