// Mlp (rl/mlp.hpp): backprop and the parameter JVP against central differences of the
// forward pass, orthogonal initialisation, forward_each's batch independence, and bad input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/core/random.hpp"
#include "traad/rl/mlp.hpp"

namespace {

Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols, traad::EnvRandom& rng) {
    Eigen::MatrixXd m(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
        for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = rng.normal();
    return m;
}

// L(θ) = Σ W ⊙ f_θ(X) for a fixed weight matrix W: ∂L/∂f = W.
double weighted_output(const traad::Mlp& net, const Eigen::VectorXd& theta, const Eigen::MatrixXd& x,
                       const Eigen::MatrixXd& w) {
    traad::MlpWorkspace ws;
    return (net.forward(theta, x, ws).array() * w.array()).sum();
}

}  // namespace

TEST_CASE("Mlp backward equals central differences of the forward pass") {
    traad::EnvRandom rng(7);
    const traad::Mlp net({3, 5, 4, 2});
    CHECK(net.parameter_count() == 5 * 4 + 4 * 6 + 2 * 5);
    Eigen::VectorXd theta = net.initial_parameters(rng, 1.3, 0.7);
    for (Eigen::Index k = 0; k < theta.size(); ++k) theta(k) += 0.1 * rng.normal();  // non-zero biases too
    const Eigen::MatrixXd x = random_matrix(3, 6, rng);
    const Eigen::MatrixXd w = random_matrix(2, 6, rng);

    traad::MlpWorkspace ws;
    net.forward(theta, x, ws);
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(theta.size());
    net.backward(theta, w, ws, grad);

    const double h = 1e-6;
    for (Eigen::Index k = 0; k < theta.size(); ++k) {
        Eigen::VectorXd plus = theta, minus = theta;
        plus(k) += h;
        minus(k) -= h;
        const double fd = (weighted_output(net, plus, x, w) - weighted_output(net, minus, x, w)) / (2 * h);
        CHECK(grad(k) == doctest::Approx(fd).epsilon(1e-6).scale(1.0));
    }

    // backward accumulates: a second call doubles the gradient.
    Eigen::VectorXd twice = grad;
    net.backward(theta, w, ws, twice);
    CHECK((twice - 2.0 * grad).norm() < 1e-12 * (1.0 + grad.norm()));
}

TEST_CASE("Mlp jvp equals the directional derivative of the forward pass and agrees with backward") {
    traad::EnvRandom rng(11);
    const traad::Mlp net({4, 8, 3});
    const Eigen::VectorXd theta = net.initial_parameters(rng);
    Eigen::VectorXd dtheta(theta.size());
    for (Eigen::Index k = 0; k < dtheta.size(); ++k) dtheta(k) = rng.normal();
    const Eigen::MatrixXd x = random_matrix(4, 5, rng);

    traad::MlpWorkspace ws;
    net.forward(theta, x, ws);
    const Eigen::MatrixXd jv = net.jvp(theta, dtheta, ws);

    const double h = 1e-6;
    traad::MlpWorkspace a, b;
    const Eigen::MatrixXd plus = net.forward(theta + h * dtheta, x, a);
    const Eigen::MatrixXd minus = net.forward(theta - h * dtheta, x, b);
    const Eigen::MatrixXd fd = (plus - minus) / (2 * h);
    CHECK((jv - fd).cwiseAbs().maxCoeff() < 1e-7);

    // Adjoint identity: <W, J θ̇> = <Jᵀ W, θ̇>, JVP and VJP of the same map.
    const Eigen::MatrixXd w = random_matrix(3, 5, rng);
    Eigen::VectorXd vjp = Eigen::VectorXd::Zero(theta.size());
    net.backward(theta, w, ws, vjp);
    CHECK((jv.array() * w.array()).sum() == doctest::Approx(vjp.dot(dtheta)).epsilon(1e-12));
}

TEST_CASE("Mlp initial weights are orthogonal with the requested gains, biases zero") {
    traad::EnvRandom rng(3);
    const traad::Mlp net({6, 10, 4, 1});
    const Eigen::VectorXd theta = net.initial_parameters(rng, 2.0, 0.5);
    // Layer 1: 10 x 6 (tall): WᵀW = gain² I.
    const Eigen::Map<const Eigen::MatrixXd> w1(theta.data(), 10, 6);
    CHECK((w1.transpose() * w1 - 4.0 * Eigen::MatrixXd::Identity(6, 6)).norm() < 1e-12);
    CHECK(theta.segment(60, 10).norm() == 0.0);
    // Layer 2: 4 x 10 (wide): W Wᵀ = gain² I.
    const Eigen::Map<const Eigen::MatrixXd> w2(theta.data() + 70, 4, 10);
    CHECK((w2 * w2.transpose() - 4.0 * Eigen::MatrixXd::Identity(4, 4)).norm() < 1e-12);
    // Output layer 1 x 4 with gain 0.5: a row of norm 0.5.
    const Eigen::Map<const Eigen::MatrixXd> w3(theta.data() + 114, 1, 4);
    CHECK(w3.norm() == doctest::Approx(0.5).epsilon(1e-12));
    // The same seed gives the same network; another seed another one.
    traad::EnvRandom same(3), other(4);
    CHECK(net.initial_parameters(same, 2.0, 0.5) == theta);
    CHECK(net.initial_parameters(other, 2.0, 0.5) != theta);
}

TEST_CASE("Mlp rejects bad architectures, parameter vectors and batches") {
    CHECK_THROWS_AS(traad::Mlp({3}), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::Mlp({3, 0, 1}), traad::InvalidArgument);
    const traad::Mlp net({2, 3, 1});
    traad::EnvRandom rng(1);
    const Eigen::VectorXd theta = net.initial_parameters(rng);
    traad::MlpWorkspace ws;
    CHECK_THROWS_AS(net.forward(theta.head(3), Eigen::MatrixXd::Zero(2, 1), ws), traad::InvalidArgument);
    CHECK_THROWS_AS(net.forward(theta, Eigen::MatrixXd::Zero(3, 1), ws), traad::InvalidArgument);
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(theta.size());
    CHECK_THROWS_AS(net.backward(theta, Eigen::MatrixXd::Zero(1, 1), ws, grad), std::logic_error);  // no forward yet
    net.forward(theta, Eigen::MatrixXd::Zero(2, 4), ws);
    CHECK_THROWS_AS(net.backward(theta, Eigen::MatrixXd::Zero(1, 3), ws, grad), std::logic_error);  // other batch
    CHECK_THROWS_AS(net.backward(theta, Eigen::MatrixXd::Zero(2, 4), ws, grad), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(net.initial_parameters(rng, std::nan("")), doctest::Contains("hidden_gain"),
                         traad::InvalidArgument);
}

TEST_CASE("the vectorised tanh is within about one ulp of std::tanh, tiny and huge inputs included") {
    Eigen::MatrixXd z(1, 12), scratch;
    z << 0.0, 1e-300, -3e-9, 1e-4, -0.3, 0.5493, 1.0, -2.5, 8.0, 19.0, -40.0, 710.0;
    const Eigen::MatrixXd x = z;
    traad::detail::tanh_in_place(z, scratch);
    for (Eigen::Index k = 0; k < x.cols(); ++k) {
        CAPTURE(x(0, k));
        const double exact = std::tanh(x(0, k));
        CHECK(std::abs(z(0, k) - exact) <= 4e-16 * std::abs(exact));
    }
    traad::EnvRandom rng(13);
    Eigen::MatrixXd wide(8, 500);
    for (Eigen::Index j = 0; j < wide.cols(); ++j)
        for (Eigen::Index i = 0; i < wide.rows(); ++i) wide(i, j) = 4.0 * rng.normal();
    const Eigen::MatrixXd before = wide;
    traad::detail::tanh_in_place(wide, scratch);
    double worst = 0.0;
    for (Eigen::Index k = 0; k < wide.size(); ++k)
        worst = std::max(worst, std::abs(wide(k) - std::tanh(before(k))) / std::abs(std::tanh(before(k))));
    CHECK(worst <= 4e-16);
}

TEST_CASE("Mlp forward_each: a column's bits do not depend on its batch, and it equals forward to rounding") {
    traad::EnvRandom rng(11);
    const traad::Mlp net({3, 32, 32, 1});
    const Eigen::VectorXd theta = net.initial_parameters(rng, 1.4, 0.9);
    const Eigen::MatrixXd x = random_matrix(3, 37, rng);
    traad::MlpWorkspace ws;
    const Eigen::MatrixXd all = net.forward_each(theta, x, ws);
    const Eigen::MatrixXd product = net.forward(theta, x, ws);
    CHECK((all - product).cwiseAbs().maxCoeff() < 1e-14);
    // Every column alone, and the columns in slices of 1, 5 and 31: the same bits as in the batch of 37.
    for (Eigen::Index width : {1, 5, 31}) {
        CAPTURE(width);
        for (Eigen::Index first = 0; first < x.cols(); first += width) {
            const Eigen::Index n = std::min(width, x.cols() - first);
            const Eigen::MatrixXd part = net.forward_each(theta, x.middleCols(first, n), ws);
            CHECK(part == all.middleCols(first, n));
        }
    }
    CHECK_THROWS_AS(net.forward_each(theta, random_matrix(2, 4, rng), ws), traad::InvalidArgument);
}

TEST_CASE("BasicMlp<float> starts from double's weights rounded and agrees with it to float rounding") {
    traad::EnvRandom rng_double(11), rng_float(11);
    const traad::Mlp net({3, 6, 2});
    const traad::BasicMlp<float> net_float({3, 6, 2});
    const Eigen::VectorXd theta = net.initial_parameters(rng_double, 1.3, 0.7);
    const Eigen::VectorXf theta_float = net_float.initial_parameters(rng_float, 1.3, 0.7);
    CHECK(theta_float == theta.cast<float>());

    traad::EnvRandom rng(3);
    const Eigen::MatrixXd x = random_matrix(3, 5, rng);
    const Eigen::MatrixXd w = random_matrix(2, 5, rng);
    traad::MlpWorkspace ws;
    traad::BasicMlpWorkspace<float> ws_float;
    const Eigen::MatrixXd y = net.forward(theta, x, ws);
    const Eigen::MatrixXf y_float = net_float.forward(theta_float, x.cast<float>(), ws_float);
    CHECK((y_float.cast<double>() - y).norm() < 1e-5 * (1.0 + y.norm()));
    CHECK((y_float.cast<double>() - y).norm() > 0.0);  // it did compute in float

    Eigen::VectorXd grad = Eigen::VectorXd::Zero(theta.size());
    Eigen::VectorXf grad_float = Eigen::VectorXf::Zero(theta_float.size());
    net.backward(theta, w, ws, grad);
    net_float.backward(theta_float, w.cast<float>(), ws_float, grad_float);
    CHECK((grad_float.cast<double>() - grad).norm() < 1e-5 * (1.0 + grad.norm()));
}
