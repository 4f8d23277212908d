// ClosedLoop (env/closed_loop.hpp): the reverse-mode gradient of a closed-loop return with
// respect to the policy's parameters, checked twice — against forward-mode duals carried through
// the same closed loop (TrafficEnv::transition_from with dual state, action and command) and
// against central differences of the return — on the ring with the gate active and on the
// figure-eight with its changing leader graph; DeterministicPolicy's VJPs (an MLP with its
// observation normaliser) against central differences, and through ClosedLoop; plus
// transition_from against step and bad input.
#include <doctest/doctest.h>

#include <cmath>
#include <cstddef>
#include <span>
#include <stdexcept>
#include <vector>

#include <Eigen/Core>

#include <traad/autodiff/dual.hpp>
#include <traad/env/closed_loop.hpp>
#include <traad/env/figure_eight_env.hpp>
#include <traad/env/ring_env.hpp>
#include <traad/core/random.hpp>
#include <traad/rl/deterministic_policy.hpp>
#include <traad/road/figure_eight.hpp>

namespace {

constexpr int P = 4;  // parameters differentiated by the forward-mode check
using DP = traad::Dual<double, P>;

struct DualRun {
    DP J{0.0};
    std::size_t gated = 0;
    std::size_t leader_changes = 0;
};

// J = Σ γ^k r_k through `steps` steps from env's current state with a = wᵀo + b, carried in
// duals whose directions are θ[seeds[j]]; a copy of env supplies each step's noise and index.
template <class Env>
DualRun dual_return(Env env, const traad::LinearPolicy& policy, std::size_t steps, double gamma,
                    const std::vector<std::size_t>& seeds) {
    std::vector<DP> theta(policy.parameter_count());
    for (std::size_t j = 0; j < theta.size(); ++j) theta[j] = DP(policy.parameters()[static_cast<Eigen::Index>(j)]);
    for (std::size_t d = 0; d < seeds.size(); ++d) theta[seeds[d]].d[d] = 1.0;
    traad::TrafficState<DP> s(env.state().size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        s.x[i] = DP(env.state().x[i]);
        s.v[i] = DP(env.state().v[i]);
    }
    std::vector<DP> o;
    for (double value : env.last().observation) o.push_back(DP(value));
    DP previous(env.previous_command());
    typename Env::template Transition<DP> tr;
    DualRun out;
    std::vector<int> leaders;
    double discount = 1.0;
    for (std::size_t k = 0; k < steps && env.running(); ++k) {
        const DP a = policy.action_of<DP, DP>(std::span<const DP>(o), std::span<const DP>(theta));
        env.transition_from(s, a, previous, env.noise(), env.total_steps(), tr);
        env.step(a.v);  // the same step in doubles: the copy moves on with the same noise
        // The dual values are the environment's own numbers, bit for bit.
        for (std::size_t i = 0; i < s.size(); ++i) {
            REQUIRE(tr.state.x[i].v == env.state().x[i]);
            REQUIRE(tr.state.v[i].v == env.state().v[i]);
        }
        REQUIRE(tr.reward.v == env.last().reward);
        out.J += discount * tr.reward;
        discount *= gamma;
        out.gated += tr.gated ? 1 : 0;
        if (!leaders.empty() && leaders != tr.leaders.index) ++out.leader_changes;
        leaders = tr.leaders.index;
        s = tr.state;
        o = tr.observation;
        previous = tr.command;
    }
    return out;
}

template <class Env>
double closed_loop_return(Env env, const traad::LinearPolicy& policy, std::size_t steps, double gamma) {
    traad::ClosedLoop<Env> loop{env};
    return loop.run(policy, steps, gamma);
}

template <class Env>
void check_three_ways(const Env& start, const traad::LinearPolicy& policy, std::size_t steps, double gamma,
                      const std::vector<std::size_t>& seeds, DualRun& dual) {
    Env env = start;
    traad::ClosedLoop<Env> loop{env};
    const double J = loop.run(policy, steps, gamma);
    REQUIRE(loop.steps() == steps);
    Eigen::VectorXd reverse = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    loop.gradient(policy, reverse);

    dual = dual_return(start, policy, steps, gamma, seeds);
    CHECK(dual.J.v == J);  // the same closed loop
    for (std::size_t d = 0; d < seeds.size(); ++d) {
        const auto j = static_cast<Eigen::Index>(seeds[d]);
        CAPTURE(j);
        const double forward = dual.J.d[d];
        CHECK(std::abs(reverse[j] - forward) <= 1e-9 * std::max(1.0, std::abs(forward)));
        const double h = 1e-6;
        Eigen::VectorXd plus = policy.parameters(), minus = policy.parameters();
        plus[j] += h;
        minus[j] -= h;
        const double fd = (closed_loop_return(start, traad::LinearPolicy{plus}, steps, gamma) -
                           closed_loop_return(start, traad::LinearPolicy{minus}, steps, gamma)) /
                          (2 * h);
        CHECK(std::abs(reverse[j] - fd) <= 1e-5 * std::max(1.0, std::abs(fd)));
        CHECK(std::abs(forward) > 1e-6);  // a parameter that matters
    }
}

}  // namespace

TEST_CASE("ClosedLoop on the ring: reverse mode = forward duals = central differences, gate active") {
    traad::RingScenario sc;
    sc.env.gating = {true, 0.0};  // the paper's gate: the expert brakes in some of the steps
    traad::RingEnv<> env{sc};
    env.reset(11);
    // a = 0.8 (v_L − v)/15-scaled + 0.3 gap-scaled − 0.1 own-speed-scaled + 0.05
    const traad::LinearPolicy policy{(Eigen::VectorXd(4) << -0.1, 0.8, 0.3, 0.05).finished()};
    DualRun dual;
    check_three_ways(env, policy, 200, 0.99, {0, 1, 2, 3}, dual);
    CHECK(dual.gated > 0);    // the gate's derivative (0 w.r.t. the action) is exercised
    CHECK(dual.gated < 200);  // and the policy's
}

TEST_CASE("ClosedLoop on the figure-eight: through the crossing's changing leader graph") {
    traad::FigureEightScenario<traad::FigureEight> eight;  // FLOW's (a named scenario: FigureEight's constructor is explicit)
    eight.env.gating = {true, 0.0};  // no collision: the expert brakes when it must
    traad::FigureEightEnv<traad::FigureEight> env{eight};
    env.reset(5);
    for (int k = 0; k < 150; ++k) env.step(1.0);  // moving traffic, leaders changing at the crossing
    Eigen::VectorXd theta = Eigen::VectorXd::Zero(29);
    for (Eigen::Index j = 0; j < 28; ++j) theta[j] = 0.2 * std::sin(1.7 * static_cast<double>(j));
    theta[28] = 0.5;
    const traad::LinearPolicy policy{theta};
    DualRun dual;
    check_three_ways(env, policy, 150, 1.0, {0, 7, 20, 28}, dual);
    CHECK(dual.leader_changes > 0);
}

TEST_CASE("transition_from at the current state equals transition and step") {
    traad::RingEnv<> env{};
    env.reset(3);
    for (int k = 0; k < 20; ++k) env.step(0.2);
    typename traad::RingEnv<>::Transition<double> from, here;
    env.transition_from(env.state(), 0.4, env.previous_command(), env.noise(), env.total_steps(), from);
    env.transition(0.4, here);
    const auto& r = env.step(0.4);
    CHECK(from.state.x == here.state.x);
    CHECK(from.state.v == here.state.v);
    CHECK(from.state.v == r.info.state.v);
    CHECK(from.reward == r.reward);
    CHECK(from.observation == r.observation);
    CHECK(from.command == r.info.applied_action);
}

TEST_CASE("ClosedLoop and transition_from refuse bad input before anything changes") {
    traad::RingEnv<> env{};
    traad::ClosedLoop<traad::RingEnv<>> loop{env};
    const traad::LinearPolicy policy{Eigen::VectorXd::Zero(4)};
    CHECK_THROWS_AS(loop.run(policy, 10, 0.99), std::logic_error);  // no episode yet
    env.reset(1);
    CHECK_THROWS_AS(loop.run(policy, 0, 0.99), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(loop.run(policy, 10, 1.5), doctest::Contains("gamma"), traad::InvalidArgument);
    const std::vector<double> short_exploration(3, 0.0);
    CHECK_THROWS_WITH_AS(loop.run(policy, 10, 0.99, short_exploration), doctest::Contains("exploration"),
                         traad::InvalidArgument);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(4);
    CHECK_THROWS_AS(loop.gradient(policy, g), std::logic_error);  // nothing recorded
    CHECK(env.steps() == 0);
    loop.run(policy, 5, 0.99);
    Eigen::VectorXd wrong = Eigen::VectorXd::Zero(3);
    CHECK_THROWS_WITH_AS(loop.gradient(policy, wrong), doctest::Contains("gradient.size()"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::LinearPolicy{Eigen::VectorXd::Zero(1)}, traad::InvalidArgument);
    typename traad::RingEnv<>::Transition<double> tr;
    const std::vector<double> noise(3, 0.0);
    CHECK_THROWS_WITH_AS(env.transition_from(env.state(), 0.0, 0.0, noise, env.total_steps(), tr),
                         doctest::Contains("noise.size()"), traad::InvalidArgument);
    traad::TrafficState<double> small(2);
    CHECK_THROWS_WITH_AS(env.transition_from(small, 0.0, 0.0, env.noise(), env.total_steps(), tr),
                         doctest::Contains("s.size()"), traad::InvalidArgument);
}

namespace {

// A 3 -> 8 -> 1 tanh mean network with log σ, random θ, and a normaliser with statistics.
traad::SavedPolicy small_mlp_policy() {
    traad::SavedPolicy saved{traad::GaussianPolicy{traad::Mlp{{3, 8, 1}}}, {}, true, traad::ObservationNormalizer{3}};
    traad::EnvRandom rng{4};
    saved.parameters = saved.policy.initial_parameters(rng, 0.1, -1.0);  // small actions: inside the bounds
    Eigen::MatrixXd batch(3, 4);
    batch << 0.1, 0.3, 0.2, 0.25, -0.02, 0.03, 0.0, 0.01, 0.03, 0.05, 0.04, 0.06;
    saved.normalizer.update(batch);
    return saved;
}

}  // namespace

TEST_CASE("DeterministicPolicy: its VJPs equal central differences of the action") {
    traad::DeterministicPolicy policy{small_mlp_policy()};
    const std::vector<double> o{0.22, 0.004, 0.041};
    const double g = 1.7;
    std::vector<double> g_o(3);
    Eigen::VectorXd g_theta = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    policy.vjp(o, g, g_o, g_theta);
    const double h = 1e-6;
    for (std::size_t j = 0; j < 3; ++j) {
        auto plus = o, minus = o;
        plus[j] += h;
        minus[j] -= h;
        CHECK(g_o[j] == doctest::Approx(g * (policy.action(plus) - policy.action(minus)) / (2 * h)).epsilon(1e-6));
    }
    CHECK(std::abs(g_o[1]) > 0.0);
    for (Eigen::Index k = 0; k < g_theta.size(); ++k) {
        const double saved = policy.parameters()[k];
        policy.parameters()[k] = saved + h;
        const double up = policy.action(o);
        policy.parameters()[k] = saved - h;
        const double down = policy.action(o);
        policy.parameters()[k] = saved;
        CHECK(g_theta[k] == doctest::Approx(g * (up - down) / (2 * h)).epsilon(1e-6).scale(1e-3));
    }
    CHECK(g_theta[g_theta.size() - 1] == 0.0);  // log σ does not move the mean action
    // Where the normaliser clips, the observation has no effect.
    const std::vector<double> far{1e6, 0.004, 0.041};
    policy.vjp(far, g, g_o, g_theta);
    CHECK(g_o[0] == 0.0);
    CHECK_THROWS_AS(policy.action(std::vector<double>{0.1, 0.2}), traad::InvalidArgument);
}

TEST_CASE("ClosedLoop with an MLP policy: reverse mode = central differences of the return") {
    traad::RingScenario sc;
    sc.env.gating = {true, 0.0};
    traad::RingEnv<> start{sc};
    start.reset(21);
    traad::DeterministicPolicy policy{small_mlp_policy()};
    auto env = start;
    traad::ClosedLoop<traad::RingEnv<>> loop{env};
    loop.run(policy, 120, 0.99);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(policy.parameter_count()));
    loop.gradient(policy, g);
    const double h = 1e-6;
    for (Eigen::Index k : {Eigen::Index{0}, Eigen::Index{13}, Eigen::Index{40}}) {
        CAPTURE(k);
        const double saved = policy.parameters()[k];
        const auto J = [&](double value) {
            policy.parameters()[k] = value;
            auto copy = start;
            traad::ClosedLoop<traad::RingEnv<>> l{copy};
            return l.run(policy, 120, 0.99);
        };
        const double fd = (J(saved + h) - J(saved - h)) / (2 * h);
        policy.parameters()[k] = saved;
        CHECK(g[k] == doctest::Approx(fd).epsilon(1e-5).scale(1e-3));
        CHECK(std::abs(fd) > 1e-4);
    }
}
