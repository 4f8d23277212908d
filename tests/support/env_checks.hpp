#pragma once
// Checks shared by the environment tests: the one-step gradients of `step` against the whole
// transition evaluated on duals and against central differences of `step` on copies of the
// environment, and a bit-for-bit comparison of two step results.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <traad/autodiff/dual.hpp>
#include <traad/env/environment.hpp>

namespace traad::test {

// What check_step_gradients found: whether central differences were usable (no kink inside the
// stencil) for the reward and for every state and observation entry.
struct GradientCheck {
    bool reward_fd = false;
    std::size_t entries_fd = 0, entries = 0;
};

// One derivative by central differences of f(a ± h); `usable` is false when the two one-sided
// differences disagree, i.e. a kink (clip, gate switch, fuel cut) lies inside the stencil.
inline double central(double plus, double mid, double minus, double h, double scale, bool& usable) {
    const double forward = (plus - mid) / h, backward = (mid - minus) / h;
    usable = std::abs(forward - backward) <= 1e-4 * scale;
    return (plus - minus) / (2.0 * h);
}

// `env` must be running. Steps copies with a, a + h and a − h, and evaluates the transition on
// a dual action; checks ∂r/∂a, ∂s'/∂a and ∂o'/∂a against both (dual to 1e-12, central
// differences to 1e-6, relative to the larger of 1 and the entry).
template <class Env>
GradientCheck check_step_gradients(const Env& env, double a, double h = 1e-6) {
    using D = traad::Dual<double, 1>;
    Env at = env, plus = env, minus = env;
    const traad::StepResult r = at.step(a);
    const traad::StepResult rp = plus.step(a + h);
    const traad::StepResult rm = minus.step(a - h);
    typename Env::template Transition<D> dual;
    env.transition(traad::seed<1>(a, 0), dual);

    GradientCheck out;
    auto compare = [&](double analytic, const D& d, double p, double mid, double m) {
        const double scale = std::max(1.0, std::abs(analytic));
        CHECK(d.v == doctest::Approx(mid).epsilon(1e-14));
        CHECK(std::abs(analytic - d.d[0]) <= 1e-12 * scale);
        bool usable = false;
        const double fd = central(p, mid, m, h, scale, usable);
        if (usable) CHECK(std::abs(analytic - fd) <= 1e-6 * scale);
        return usable;
    };
    {
        CAPTURE(a);
        out.reward_fd = compare(r.d_reward_d_action, dual.reward, rp.reward, r.reward, rm.reward);
        const std::size_t n = r.info.state.size();
        for (std::size_t i = 0; i < n; ++i) {
            CAPTURE(i);
            out.entries_fd += compare(r.d_state_d_action.x[i], dual.state.x[i], rp.info.state.x[i],
                                      r.info.state.x[i], rm.info.state.x[i]);
            out.entries_fd += compare(r.d_state_d_action.v[i], dual.state.v[i], rp.info.state.v[i],
                                      r.info.state.v[i], rm.info.state.v[i]);
            out.entries += 2;
        }
        for (std::size_t k = 0; k < r.observation.size(); ++k) {
            CAPTURE(k);
            out.entries_fd += compare(r.d_observation_d_action[k], dual.observation[k], rp.observation[k],
                                      r.observation[k], rm.observation[k]);
            ++out.entries;
        }
    }
    return out;
}

// Two step results are bit-for-bit the same.
inline bool same(const traad::StepResult& a, const traad::StepResult& b) {
    return a.observation == b.observation && a.reward == b.reward && a.terminated == b.terminated &&
           a.truncated == b.truncated && a.info.collision == b.info.collision &&
           a.info.collision_vehicle == b.info.collision_vehicle && a.info.fuel == b.info.fuel &&
           a.info.state.x == b.info.state.x && a.info.state.v == b.info.state.v && a.info.time == b.info.time &&
           a.info.action == b.info.action && a.info.applied_action == b.info.applied_action &&
           a.info.expert_action == b.info.expert_action && a.info.gated == b.info.gated &&
           a.d_reward_d_action == b.d_reward_d_action && a.d_state_d_action.x == b.d_state_d_action.x &&
           a.d_state_d_action.v == b.d_state_d_action.v && a.d_observation_d_action == b.d_observation_d_action;
}

}  // namespace traad::test
