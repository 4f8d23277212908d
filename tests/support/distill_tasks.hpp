#pragma once
// Small known tasks for the distillation tests.
//
// DriftTask: a case built to show compounding error. A deviation e (m, from a set gap) obeys
//
//     e' = e + dt (λ e + a − d_t),   λ = 3 /s (open loop unstable),   e_0 = 0
//
// under a disturbance d_t = A sin(ω t + φ) (A, φ drawn per seed) that the vehicle observes.
// The teacher a* = d_t − k e (k = 6 /s) cancels d exactly, so on teacher-driven episodes e is
// exactly 0 at every step: behaviour cloning never sees e ≠ 0, its network's dependence on e
// keeps its random initial value (the gradient of the e-weights is e · (…) = 0), and any small
// error of the student in following d is amplified by (1 + dt (λ + ∂f/∂e)) > 1 per step. Only a
// slope ∂f/∂e < −λ stabilises, and only states with e ≠ 0 — the ones the student visits itself —
// teach it. DAgger labels exactly those. |e| > 5 ends the episode (reported as a collision).
//
// The student's observation is [d_t, e_t] (DriftSensor). Horizon 200 steps of 0.1 s.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>
#include <stdexcept>
#include <vector>

#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"

namespace traad::test {

class DriftTask {
public:
    static constexpr double dt = 0.1;
    static constexpr double lambda = 3.0;   // /s
    static constexpr double gain = 6.0;     // k, /s
    static constexpr double limit = 5.0;    // m
    static constexpr std::size_t horizon = 200;

    const StepResult& reset(std::uint64_t seed) {
        EnvRandom rng(seed);
        amplitude_ = rng.uniform(0.5, 1.0);
        phase_ = rng.uniform(0.0, 2.0 * std::numbers::pi);
        e_ = 0.0;
        k_ = 0;
        running_ = true;
        result_ = StepResult{};
        write();
        return result_;
    }

    const StepResult& step(double a) {
        if (!running_) throw std::logic_error("DriftTask::step: no episode");
        e_ += dt * (lambda * e_ + a - disturbance());
        ++k_;
        write();
        result_.info.collision = std::abs(e_) > limit;
        result_.terminated = result_.info.collision;
        result_.truncated = k_ >= horizon;
        running_ = !(result_.terminated || result_.truncated);
        return result_;
    }

    const StepResult& last() const { return result_; }
    bool running() const { return running_; }
    std::size_t observation_size() const { return 2; }
    ActionBounds action_bounds() const { return {-20.0, 20.0}; }

    double disturbance() const { return amplitude_ * std::sin(0.5 * static_cast<double>(k_) * dt + phase_); }
    double deviation() const { return e_; }

    /// The teacher: a* = d − k e.
    static double teacher(const StepResult& r) { return r.observation[0] - gain * r.observation[1]; }

private:
    void write() {
        result_.observation = {disturbance(), e_};
        result_.info.time = static_cast<double>(k_) * dt;
    }

    double amplitude_ = 1.0;
    double phase_ = 0.0;
    double e_ = 0.0;
    std::size_t k_ = 0;
    bool running_ = false;
    StepResult result_;
};

/// The student's observation of a DriftTask: [d_t, e_t].
class DriftSensor {
public:
    std::size_t size() const { return 2; }
    void reset(const DriftTask& env) { update(env); }
    void update(const DriftTask& env) { values_ = {env.disturbance(), env.deviation()}; }
    std::span<const double> values() const { return values_; }

private:
    std::vector<double> values_{0.0, 0.0};
};

}  // namespace traad::test
