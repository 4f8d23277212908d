// libFuzzer target: traad::load_policy (rl/policy_file.hpp) on arbitrary bytes.
//
// Properties: load_policy either throws PolicyFileError or returns a policy that acts on an
// observation, is written by save_policy and read back, and writes the same text again (the
// round trip is exact). Any other exception, a crash, a leak, an allocation above libFuzzer's
// -malloc_limit_mb or a sanitizer report is a finding. docs/fuzzing.md.

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include <Eigen/Core>

#include <traad/rl/policy_file.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::istringstream in{std::string(traad_fuzz::text(data, size))};
    traad::SavedPolicy p;
    if (!traad_fuzz::refuses_only_with<traad::PolicyFileError>("load_policy", [&] { p = traad::load_policy(in); }))
        return 0;
    traad_fuzz::must_succeed("acting with and round-tripping a policy that loaded", [&] {
        const Eigen::VectorXd observation = Eigen::VectorXd::Ones(static_cast<Eigen::Index>(p.policy.observation_size()));
        Eigen::VectorXd action(static_cast<Eigen::Index>(p.policy.action_size()));
        traad::MlpWorkspace ws;
        Eigen::MatrixXd scratch;
        p.act(observation, ws, scratch, action);

        std::ostringstream first;
        traad::save_policy(first, p);
        std::istringstream again(first.str());
        std::ostringstream second;
        traad::save_policy(second, traad::load_policy(again));
        if (first.str() != second.str()) traad_fuzz::finding("save_policy(load_policy(save_policy(p))) differs");
    });
    return 0;
}
