#pragma once
/// \file
/// DAgger-style on-policy supervision (Ross, Gordon & Bagnell 2011; Learning by Cheating's
/// second stage): the student drives, the teacher labels the states the student visits, the
/// dataset grows and the student is refit. Generic over the environment (`Environment`), the
/// teacher (a callable `const StepResult& -> double`: a `PolicyController` of a saved phase-1
/// policy, the IDM expert, a linear law), the student (`ImitationStudent`: `act(o)` and
/// `clone_behaviour(student, data, settings)`) and the sensor that builds the student's
/// observation (`StudentSensor`; `StudentObservation` for a `TrafficEnv`).
///
///     D ← the given dataset (may be empty)
///     for i = 0 … I − 1:
///         β_i = β0^i   (β_0 = 1: the teacher drives; β0 = 0 gives the student every step from i = 1)
///         for each of E episodes (seeds derive_seed(seed, i E + e)):
///             at every state s_t:  o_t = sensor(s_t),  a*_t = teacher(r_t)
///                 y_t = mask.label(a*_t, a_expert(s_t))     (distill/gating_mask.hpp)
///                 D ← D ∪ {(o_t, y_t)}
///                 execute a*_t with probability β_i, else the student's f_θ(o_t)
///         refit the student on D (clone_behaviour; warm start from the current θ)
///
/// The per-step mixture π_i = β_i π* + (1 − β_i) π̂ is DAgger's; iteration 0 alone is behaviour
/// cloning on teacher-driven states, so "pure cloning" is `iterations = 1`. The coin of each step
/// comes from one `EnvRandom(seed)`, the episodes from derived seeds: a run is a function of the
/// settings. a_expert(s_t) is the environment's `expert_action()` at the state being labelled
/// (the mask needs an environment that has it). Each iteration reports the on-policy
/// disagreement mean |f_θ(o_t) − y_t| over the states it visited (before its refit), the share
/// of steps the student drove and the collisions.

#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/distill/behaviour_cloning.hpp"
#include "traad/distill/distill_dataset.hpp"
#include "traad/distill/gating_mask.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"

namespace traad {

/// Builds the student's observation from an environment (distill/student_observation.hpp).
template <class S, class Env>
concept StudentSensor = requires(S& s, const S& cs, const Env& env) {
    { cs.size() } -> std::convertible_to<std::size_t>;
    s.reset(env);
    s.update(env);
    { cs.values() } -> std::convertible_to<std::span<const double>>;
};

/// A student DAgger can drive and refit.
template <class St>
concept ImitationStudent = requires(St& s, const St& cs, std::span<const double> o, const DistillDataset& d,
                                    const CloningSettings& c) {
    { cs.act(o) } -> std::convertible_to<double>;
    { cs.input_size() } -> std::convertible_to<std::size_t>;
    clone_behaviour(s, d, c);
};

/// DAgger's options (file comment).
struct DaggerSettings {
    std::size_t iterations = 4;              ///< I (1: behaviour cloning only)
    std::size_t episodes_per_iteration = 2;  ///< E
    std::size_t max_steps = 0;               ///< steps per episode at most (0: the environment's horizon)
    double beta0 = 0.5;                      ///< β_i = β0^i, β0 in [0, 1]
    GatingMask mask{false, 0.0};             ///< off by default: the teacher labels every state
    CloningSettings fit{};                   ///< the refit after every iteration
    std::uint64_t seed = 0;                  ///< episodes and mixing coins

    /// Throws InvalidArgument naming the field.
    void validate(const char* context) const {
        if (iterations == 0) detail::throw_invalid(context, "iterations", 0.0, "at least 1");
        if (episodes_per_iteration == 0) detail::throw_invalid(context, "episodes_per_iteration", 0.0, "at least 1");
        if (!(beta0 >= 0.0 && beta0 <= 1.0)) detail::throw_invalid(context, "beta0", beta0, "a value in [0, 1]");
        mask.validate(context);
        fit.validate(context);
    }
};

/// One DAgger iteration's summary.
struct DaggerIteration {
    std::size_t iteration = 0;
    double beta = 1.0;             ///< β_i
    std::size_t steps = 0;         ///< states visited (and labelled) in this iteration
    double student_share = 0.0;    ///< share of the steps the student's action was executed
    double disagreement = 0.0;     ///< mean |f_θ(o_t) − y_t| over the visited states (before the refit), m/s²
    double supervised_share = 0.0;  ///< share of the labels that are the teacher's (1 without the mask)
    std::size_t collisions = 0;    ///< episodes ended by a collision
    std::size_t dataset_size = 0;  ///< |D| after the iteration
    CloningStats fit;              ///< the refit
};

/// Runs DAgger (file comment) on `env`; `data` grows, `student` is refit. Throws InvalidArgument
/// before anything changes for bad settings or mismatched sizes (sensor, student, dataset).
template <Environment Env, class Teacher, ImitationStudent Student, StudentSensor<Env> Sensor>
std::vector<DaggerIteration> dagger(Env& env, Teacher&& teacher, Student& student, Sensor& sensor, DistillDataset& data,
                                    const DaggerSettings& settings) {
    constexpr const char* ctx = "dagger";
    settings.validate(ctx);
    if (student.input_size() != sensor.size())
        detail::throw_invalid(ctx, "student.input_size()", static_cast<double>(student.input_size()),
                              "the sensor's size " + std::to_string(sensor.size()));
    if (data.input_size() != sensor.size())
        detail::throw_invalid(ctx, "data.input_size()", static_cast<double>(data.input_size()),
                              "the sensor's size " + std::to_string(sensor.size()));
    constexpr bool has_expert = requires(const Env& e) { { e.expert_action() } -> std::convertible_to<double>; };
    if constexpr (!has_expert) {
        if (settings.mask.enabled)
            detail::throw_invalid(ctx, "mask.enabled", 1.0, "false (this environment has no expert_action())");
    }
    const auto expert_of = [&]([[maybe_unused]] const StepResult& r) {
        if constexpr (has_expert)
            return static_cast<double>(env.expert_action());
        else
            return r.info.expert_action;
    };

    EnvRandom coin(settings.seed);
    std::vector<DaggerIteration> report;
    double beta = 1.0;
    for (std::size_t i = 0; i < settings.iterations; ++i) {
        DaggerIteration it;
        it.iteration = i;
        it.beta = beta;
        double student_steps = 0.0, supervised = 0.0, disagreement = 0.0;
        for (std::size_t e = 0; e < settings.episodes_per_iteration; ++e) {
            const std::uint64_t episode = i * settings.episodes_per_iteration + e;
            const StepResult* r = &env.reset(EnvRandom::derive_seed(settings.seed, episode));
            sensor.reset(env);
            std::size_t steps = 0;
            while (env.running() && (settings.max_steps == 0 || steps < settings.max_steps)) {
                const std::span<const double> o = sensor.values();
                const double a_teacher = static_cast<double>(teacher(*r));
                const double a_expert = expert_of(*r);
                const double label = settings.mask.label(a_teacher, a_expert);
                if (settings.mask.teacher_supervises(a_expert)) supervised += 1.0;
                data.add(o, label);
                double a = a_teacher;
                if (i > 0) {  // iteration 0: the student is not trained yet and never drives
                    const double a_student = static_cast<double>(student.act(o));
                    disagreement += std::abs(a_student - label);
                    if (!(coin.uniform() < beta)) {
                        a = a_student;
                        student_steps += 1.0;
                    }
                }
                r = &env.step(a);
                ++steps;
                ++it.steps;
                if (r->info.collision) ++it.collisions;
                if (env.running()) sensor.update(env);
            }
        }
        const double visited = static_cast<double>(it.steps);
        it.student_share = visited > 0.0 ? student_steps / visited : 0.0;
        it.disagreement = i > 0 && visited > 0.0 ? disagreement / visited : 0.0;
        it.supervised_share = visited > 0.0 ? supervised / visited : 0.0;
        CloningSettings fit = settings.fit;
        fit.seed = EnvRandom::derive_seed(settings.fit.seed, i);
        it.fit = clone_behaviour(student, data, fit);
        it.dataset_size = data.size();
        report.push_back(it);
        beta *= settings.beta0;
    }
    return report;
}

}  // namespace traad
