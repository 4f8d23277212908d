// GaussianPolicy (rl/gaussian_policy.hpp): log-probability, entropy and KL against their closed
// forms evaluated independently, the log-probability gradient and the Fisher-vector product
// against central differences.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/rl/gaussian_policy.hpp"

namespace {

struct Setup {
    traad::GaussianPolicy policy{traad::Mlp({3, 6, 2})};
    Eigen::VectorXd theta;
    Eigen::MatrixXd obs;
    Eigen::MatrixXd actions;

    Setup() {
        traad::EnvRandom rng(5);
        theta = policy.initial_parameters(rng, 1.0, 0.0);
        theta.tail(2) << -0.3, 0.4;  // σ = (e^−0.3, e^0.4)
        obs.resize(3, 7);
        actions.resize(2, 7);
        for (Eigen::Index j = 0; j < 7; ++j) {
            for (Eigen::Index i = 0; i < 3; ++i) obs(i, j) = rng.normal();
            for (Eigen::Index i = 0; i < 2; ++i) actions(i, j) = rng.normal();
        }
    }
};

double normal_log_density(double x, double mu, double sigma) {
    return -0.5 * std::pow((x - mu) / sigma, 2) - std::log(sigma * std::sqrt(2 * std::numbers::pi));
}

}  // namespace

TEST_CASE("log_prob and entropy are the closed forms of a diagonal Gaussian") {
    Setup s;
    traad::MlpWorkspace ws;
    Eigen::VectorXd lp(7);
    s.policy.log_prob(s.theta, s.obs, s.actions, ws, lp);
    const Eigen::MatrixXd mu = s.policy.mean(s.theta, s.obs, ws);
    for (Eigen::Index j = 0; j < 7; ++j) {
        const double expected = normal_log_density(s.actions(0, j), mu(0, j), std::exp(-0.3)) +
                                normal_log_density(s.actions(1, j), mu(1, j), std::exp(0.4));
        CHECK(lp(j) == doctest::Approx(expected).epsilon(1e-13));
    }
    const double h = 0.5 * std::log(2 * std::numbers::pi * std::numbers::e);
    CHECK(s.policy.entropy(s.theta) == doctest::Approx(2 * h + 0.1).epsilon(1e-14));
}

TEST_CASE("backward_log_prob equals central differences of the weighted log-probability") {
    Setup s;
    Eigen::VectorXd w(7);
    w << 0.3, -1.2, 0.5, 2.0, -0.7, 0.1, 1.1;
    traad::MlpWorkspace ws;
    Eigen::VectorXd lp(7);
    s.policy.log_prob(s.theta, s.obs, s.actions, ws, lp);
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(s.theta.size());
    s.policy.backward_log_prob(s.theta, s.actions, w, ws, grad);
    const auto objective = [&](const Eigen::VectorXd& th) {
        traad::MlpWorkspace local;
        Eigen::VectorXd out(7);
        s.policy.log_prob(th, s.obs, s.actions, local, out);
        return w.dot(out);
    };
    const double h = 1e-6;
    for (Eigen::Index k = 0; k < s.theta.size(); ++k) {
        Eigen::VectorXd plus = s.theta, minus = s.theta;
        plus(k) += h;
        minus(k) -= h;
        CHECK(grad(k) == doctest::Approx((objective(plus) - objective(minus)) / (2 * h)).epsilon(1e-6).scale(1.0));
    }
}

TEST_CASE("mean_kl is the closed form, zero at equal policies, and its Hessian is the Fisher-vector product") {
    Setup s;
    traad::MlpWorkspace ws;
    const Eigen::MatrixXd mu_old = s.policy.mean(s.theta, s.obs, ws);
    const Eigen::VectorXd ls_old = s.policy.log_std(s.theta);
    CHECK(s.policy.mean_kl(mu_old, ls_old, s.theta, s.obs, ws) == doctest::Approx(0.0).scale(1.0).epsilon(1e-15));

    // A shifted policy: KL of two 1-D Gaussians, log(σ₂/σ₁) + (σ₁² + (μ₁ − μ₂)²)/(2σ₂²) − ½, summed
    // over components and averaged over states.
    traad::EnvRandom rng(9);
    Eigen::VectorXd other = s.theta;
    for (Eigen::Index k = 0; k < other.size(); ++k) other(k) += 0.05 * rng.normal();
    const Eigen::MatrixXd mu_new = s.policy.mean(other, s.obs, ws);
    double expected = 0.0;
    for (Eigen::Index j = 0; j < 7; ++j)
        for (Eigen::Index a = 0; a < 2; ++a) {
            const double s1 = std::exp(ls_old(a)), s2 = std::exp(other(other.size() - 2 + a));
            expected += std::log(s2 / s1) + (s1 * s1 + std::pow(mu_old(a, j) - mu_new(a, j), 2)) / (2 * s2 * s2) - 0.5;
        }
    CHECK(s.policy.mean_kl(mu_old, ls_old, other, s.obs, ws) == doctest::Approx(expected / 7).epsilon(1e-13));

    // uᵀ F v = ¼ (q(u + v) − q(u − v)), q(w) = d²/dt² KL(π_θ ‖ π_{θ + t w}) at t = 0 (central
    // second difference; KL and its first derivative vanish at t = 0).
    Eigen::VectorXd u(s.theta.size()), v(s.theta.size());
    for (Eigen::Index k = 0; k < u.size(); ++k) {
        u(k) = rng.normal();
        v(k) = rng.normal();
    }
    const auto q = [&](const Eigen::VectorXd& w) {
        const double h = 1e-4;
        traad::MlpWorkspace local;
        return (s.policy.mean_kl(mu_old, ls_old, s.theta + h * w, s.obs, local) +
                s.policy.mean_kl(mu_old, ls_old, s.theta - h * w, s.obs, local)) /
               (h * h);
    };
    Eigen::VectorXd fv(s.theta.size());
    s.policy.fisher_vector_product(s.theta, s.obs, v, ws, fv);
    CHECK(u.dot(fv) == doctest::Approx(0.25 * (q(u + v) - q(u - v))).epsilon(1e-5));
    Eigen::VectorXd fu(s.theta.size());
    s.policy.fisher_vector_product(s.theta, s.obs, u, ws, fu);
    CHECK(u.dot(fv) == doctest::Approx(v.dot(fu)).epsilon(1e-12));  // F is symmetric
    CHECK(v.dot(fv) > 0.0);                                        // and positive
}

TEST_CASE("sample draws mu + sigma xi from the generator") {
    Setup s;
    traad::MlpWorkspace ws;
    traad::EnvRandom a(42), b(42);
    Eigen::VectorXd action(2);
    s.policy.sample(s.theta, s.obs.col(0), ws, a, action);
    const Eigen::MatrixXd mu = s.policy.mean(s.theta, s.obs.col(0), ws);
    const double xi0 = b.normal(), xi1 = b.normal();
    CHECK(action(0) == doctest::Approx(mu(0, 0) + std::exp(-0.3) * xi0).epsilon(1e-15));
    CHECK(action(1) == doctest::Approx(mu(1, 0) + std::exp(0.4) * xi1).epsilon(1e-15));
}

TEST_CASE("GaussianPolicy rejects mismatched sizes") {
    Setup s;
    traad::MlpWorkspace ws;
    Eigen::VectorXd lp(7);
    CHECK_THROWS_AS(s.policy.log_prob(s.theta.head(5), s.obs, s.actions, ws, lp), traad::InvalidArgument);
    CHECK_THROWS_AS(s.policy.log_prob(s.theta, s.obs, s.actions.leftCols(3), ws, lp), traad::InvalidArgument);
    Eigen::VectorXd small(3);
    CHECK_THROWS_AS(s.policy.fisher_vector_product(s.theta, s.obs, s.theta, ws, small), traad::InvalidArgument);
}
