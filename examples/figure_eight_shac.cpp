// Short-horizon actor-critic (SHAC, rl/shac.hpp) on FLOW's figure-eight: the environment of the
// committed PPO policy (examples/policies/figure_eight_ppo): FigureEightEnv with FLOW's
// desired_velocity at 20 m/s, the paper's gate at 0, 13 noisy IDM humans + 1 controlled
// vehicle, 1500 steps per episode, FLOW's 28-value observation.
//
//   figure_eight_shac [--steps N] [--envs B] [--horizon H] [--lr A] [--critic-lr C] [--explore S]
//                     [--initial-action U] [--gamma G] [--hidden W] [--eval-every K] [--seed s]
//                     [--bptt | --no-critic] [--compare POLICY]... [--out DIR] [--smoke]
//
// Defaults: SHAC's own (rl/shac.hpp: h = 32, γ = 0.99, Adam 2·10⁻³ for actor and critic,
// B = 8, 64-64 tanh networks), N = 100 000 environment steps, K = 20 iterations, s = 1.
// Writes DIR/figure_eight_shac.curve.csv and DIR/figure_eight_shac.policy.txt (the best policy
// by selection return; traad-evaluate --env figure_eight --gate 0 --policy … reads it) and prints
// the table on traad-evaluate's 10 held-out episodes (examples/shac_example.hpp, which also has
// the command line and the loop). `--smoke` trains a few iterations on short episodes.

#include <cstdio>
#include <limits>

#include <traad/env/figure_eight_env.hpp>
#include <traad/objectives/rewards.hpp>
#include <traad/road/figure_eight.hpp>

#include "shac_example.hpp"

namespace {

using Road = traad::FigureEight;
using Env = traad::FigureEightEnv<Road>;

Env make_env(bool smoke, bool idm_only) {
    traad::FigureEightScenario<Road> sc{Road{}};
    sc.env.gating = {true, idm_only ? std::numeric_limits<double>::infinity() : 0.0};
    if (smoke) sc.env.horizon = 200;
    return Env{sc, traad::DesiredVelocity{}};
}

}  // namespace

int main(int argc, char** argv) {
    const shac_example::Options o = shac_example::parse(argc, argv, shac_example::Options{}, "figure_eight_shac");
    if (o.study) shac_example::usage("figure_eight_shac");  // the horizon study is ring_shac's
    return shac_example::run(o, make_env, "figure_eight");
}
