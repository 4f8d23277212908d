#pragma once
/// \file
/// `MlpStudent`: the distilled driving policy — a tanh MLP (rl/mlp.hpp) from the student
/// observation o (distill/student_observation.hpp) to one acceleration, a = f_θ(o) (m/s², the
/// environment clips it to its bounds), deterministic. `StudentController` drives a `TrafficEnv`
/// with it: the callable `run_episode` (env/episode_metrics.hpp) takes, which builds o from the
/// environment's traffic state and road, never from the teacher's observation.
///
/// The default architecture is 2 hidden layers of 32 units; the initial weights are orthogonal
/// with gain √2 on the hidden layers and `output_gain` (1) on the output (Mlp::initial_parameters).

#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/env/environment.hpp"
#include "traad/core/random.hpp"
#include "traad/rl/mlp.hpp"

namespace traad {

/// An MLP from the student's inputs to one acceleration (file comment).
class MlpStudent {
public:
    /// A network {inputs, hidden…, 1} initialised from `seed`. Throws InvalidArgument for zero
    /// inputs, a zero hidden width or a non-finite gain.
    MlpStudent(std::size_t inputs, const std::vector<std::size_t>& hidden = {32, 32}, std::uint64_t seed = 0,
               double output_gain = 1.0)
        : net_(sizes(inputs, hidden)) {
        EnvRandom rng(seed);
        theta_ = net_.initial_parameters(rng, std::numbers::sqrt2, output_gain);
    }

    /// A student with given parameters; throws InvalidArgument unless there is one output and
    /// θ has the architecture's size.
    MlpStudent(Mlp net, Eigen::VectorXd theta) : net_(std::move(net)), theta_(std::move(theta)) {
        if (net_.output_size() != 1)
            detail::throw_invalid("MlpStudent", "net.output_size()", static_cast<double>(net_.output_size()),
                                  "1 (one acceleration)");
        if (theta_.size() != static_cast<Eigen::Index>(net_.parameter_count()))
            detail::throw_invalid("MlpStudent", "theta.size()", static_cast<double>(theta_.size()),
                                  "the parameter count " + std::to_string(net_.parameter_count()));
    }

    std::size_t input_size() const noexcept { return net_.input_size(); }
    const Mlp& network() const noexcept { return net_; }
    const Eigen::VectorXd& parameters() const noexcept { return theta_; }
    /// θ, for an optimiser (size fixed by the architecture).
    Eigen::VectorXd& parameters() noexcept { return theta_; }

    /// f_θ(o), m/s². Throws InvalidArgument for a wrong input size.
    double act(std::span<const double> o) const {
        if (o.size() != input_size())
            detail::throw_invalid("MlpStudent::act", "o.size()", static_cast<double>(o.size()),
                                  "the student's input size " + std::to_string(input_size()));
        const Eigen::Map<const Eigen::VectorXd> in(o.data(), static_cast<Eigen::Index>(o.size()));
        return net_.forward(theta_, in, ws_)(0, 0);
    }

    /// f_θ for the columns of `inputs` (input_size × B), one prediction per column.
    Eigen::RowVectorXd predict(const Eigen::Ref<const Eigen::MatrixXd>& inputs) const {
        return net_.forward(theta_, inputs, ws_).row(0);
    }

private:
    static std::vector<std::size_t> sizes(std::size_t inputs, const std::vector<std::size_t>& hidden) {
        std::vector<std::size_t> s{inputs};
        s.insert(s.end(), hidden.begin(), hidden.end());
        s.push_back(1);
        return s;
    }

    Mlp net_;
    Eigen::VectorXd theta_;
    mutable MlpWorkspace ws_;  // scratch of act/predict (one student per thread)
};

/// Drives a `TrafficEnv` with a student: a callable `const StepResult& -> double` whose
/// observation is rebuilt from the environment (the history restarts when `env.steps() == 0`).
template <class Env>
class StudentController {
public:
    /// Throws InvalidArgument unless the student's input size is the observation's.
    StudentController(const Env& env, const MlpStudent& student, StudentObservationSettings observation)
        : env_(env), student_(student), sensor_(observation) {
        if (student.input_size() != sensor_.size())
            detail::throw_invalid("StudentController", "student.input_size()", static_cast<double>(student.input_size()),
                                  "the observation's size " + std::to_string(sensor_.size()));
    }

    /// f_θ(o) for the environment's current state, m/s².
    double operator()(const StepResult&) {
        if (env_.steps() == 0)
            sensor_.reset(env_);
        else
            sensor_.update(env_);
        return student_.act(sensor_.values());
    }

private:
    const Env& env_;
    const MlpStudent& student_;
    StudentObservation sensor_;
};

}  // namespace traad
