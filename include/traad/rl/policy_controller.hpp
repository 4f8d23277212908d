#pragma once
/// \file
/// `PolicyController`: drives an environment with a trained policy's deterministic action
/// μ(õ) — the controller `run_episode` (env/episode_metrics.hpp) and the distillation teacher
/// call with the result of the previous step. It owns its scratch buffers, so a step does not
/// allocate; one controller per thread.

#include <Eigen/Core>

#include "traad/env/environment.hpp"
#include "traad/rl/policy_file.hpp"

namespace traad {

/// The mean action of a `SavedPolicy` for the observation of a `StepResult` (file comment).
class PolicyController {
public:
    /// Throws InvalidArgument unless the policy has exactly one action (the environments' u).
    explicit PolicyController(SavedPolicy policy) : policy_(std::move(policy)), action_(1) {
        if (policy_.policy.action_size() != 1)
            detail::throw_invalid("PolicyController", "policy.action_size()",
                                  static_cast<double>(policy_.policy.action_size()), "1 (one acceleration)");
    }

    /// μ(õ) for `r.observation` (m/s²; the environment clips it to its bounds).
    double operator()(const StepResult& r) {
        const Eigen::Map<const Eigen::VectorXd> o(r.observation.data(), static_cast<Eigen::Index>(r.observation.size()));
        policy_.act(o, ws_, scratch_, action_);
        return action_(0);
    }

    const SavedPolicy& policy() const noexcept { return policy_; }

private:
    SavedPolicy policy_;
    MlpWorkspace ws_;
    Eigen::MatrixXd scratch_;
    Eigen::VectorXd action_;
};

}  // namespace traad
