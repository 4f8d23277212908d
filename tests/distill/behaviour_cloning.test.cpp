// Behaviour cloning (distill/imitation_loss.hpp, distill/behaviour_cloning.hpp): the L1 and L2
// gradients against central differences, a known linear teacher distilled into the MLP student
// with a small error on held-out states of a ring, determinism per seed, and bad input.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "traad/core/errors.hpp"
#include "traad/distill/behaviour_cloning.hpp"
#include "traad/distill/distill_dataset.hpp"
#include "traad/distill/student.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/core/random.hpp"
#include "traad/env/ring_env.hpp"

namespace {

// A batch loss L(θ) of a student on fixed data, for the finite differences.
double batch_loss(const traad::MlpStudent& s, const Eigen::MatrixXd& x, const Eigen::RowVectorXd& y,
                  traad::ImitationLoss loss) {
    const Eigen::RowVectorXd p = s.predict(x);
    Eigen::RowVectorXd g(p.size());
    return traad::imitation_loss(loss, p, y, g);
}

// The known teacher: a linear law of the student observation (current reading and one lag).
double linear_teacher(std::span<const double> o) { return 0.2 + 3.0 * (o[1] - 0.4) - 4.0 * o[2] + 1.5 * o[5]; }

// States of a ring driven by the IDM expert, labelled by the linear teacher.
traad::DistillDataset ring_states(std::uint64_t seed, std::size_t episodes) {
    traad::RingScenario sc;
    sc.env.warmup_steps = 300;
    sc.env.horizon = 400;
    sc.env.gating = {true, std::numeric_limits<double>::infinity()};  // the expert drives (unclipped)
    traad::RingEnv<> env(sc);
    traad::StudentObservation sensor({1, 15.0, 50.0, 200.0});
    traad::DistillDataset data(sensor.size());
    for (std::size_t e = 0; e < episodes; ++e) {
        env.reset(traad::EnvRandom::derive_seed(seed, e));
        sensor.reset(env);
        while (env.running()) {
            data.add(sensor.values(), linear_teacher(sensor.values()));
            env.step(0.0);
            if (env.running()) sensor.update(env);
        }
    }
    return data;
}

}  // namespace

TEST_CASE("imitation_loss: L1 and L2 values and gradients, through the MLP, against central differences") {
    traad::MlpStudent student(4, {8, 8}, 5);
    traad::EnvRandom rng(9);
    Eigen::MatrixXd x(4, 12);
    Eigen::RowVectorXd y(12);
    for (Eigen::Index j = 0; j < 12; ++j) {
        for (Eigen::Index i = 0; i < 4; ++i) x(i, j) = rng.normal();
        y(j) = rng.normal();  // residuals far from 0: L1 is differentiable there
    }
    for (const auto loss : {traad::ImitationLoss::L1, traad::ImitationLoss::L2}) {
        CAPTURE(static_cast<int>(loss));
        const Eigen::RowVectorXd p = student.predict(x);
        Eigen::RowVectorXd dl(12);
        const double value = traad::imitation_loss(loss, p, y, dl);
        const Eigen::RowVectorXd r = p - y;
        CHECK(value == doctest::Approx(loss == traad::ImitationLoss::L1 ? r.cwiseAbs().mean()
                                                                           : 0.5 * r.squaredNorm() / 12.0));
        traad::MlpWorkspace ws;
        student.network().forward(student.parameters(), x, ws);
        Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(student.network().parameter_count()));
        student.network().backward(student.parameters(), dl, ws, g);
        const double h = 1e-6;
        double worst = 0.0;
        for (Eigen::Index k = 0; k < g.size(); ++k) {
            traad::MlpStudent plus = student, minus = student;
            plus.parameters()(k) += h;
            minus.parameters()(k) -= h;
            const double fd = (batch_loss(plus, x, y, loss) - batch_loss(minus, x, y, loss)) / (2.0 * h);
            worst = std::max(worst, std::abs(fd - g(k)));
        }
        CHECK(worst < 1e-7);
        CHECK(g.norm() > 1e-3);  // the check is not vacuous
    }
}

TEST_CASE("imitation_loss: the L1 subgradient is 0 at a zero residual, sign(r)/B elsewhere") {
    const Eigen::RowVector3d p(1.0, 2.0, 3.0), y(1.0, 3.0, 2.0);
    Eigen::RowVector3d g;
    CHECK(traad::imitation_loss(traad::ImitationLoss::L1, p, y, g) == doctest::Approx(2.0 / 3.0));
    CHECK(g(0) == 0.0);
    CHECK(g(1) == doctest::Approx(-1.0 / 3.0));
    CHECK(g(2) == doctest::Approx(1.0 / 3.0));
    CHECK(traad::imitation_loss(traad::ImitationLoss::L2, p, y, g) == doctest::Approx(1.0 / 3.0));
    CHECK(g(1) == doctest::Approx(-1.0 / 3.0));
    Eigen::RowVector2d short_g;
    CHECK_THROWS_AS(traad::imitation_loss(traad::ImitationLoss::L2, p, y, short_g), traad::InvalidArgument);
}

TEST_CASE("behaviour cloning: a known linear teacher distilled into the MLP student, small error on held-out states") {
    const traad::DistillDataset train = ring_states(11, 4);
    const traad::DistillDataset held_out = ring_states(12345, 1);
    REQUIRE(train.size() == 1600);
    double mean = 0.0, spread = 0.0;
    for (double y : held_out.labels()) mean += y / static_cast<double>(held_out.size());
    for (double y : held_out.labels()) spread += std::abs(y - mean) / static_cast<double>(held_out.size());
    REQUIRE(spread > 0.1);  // the labels vary: a constant does not fit them
    for (const auto loss : {traad::ImitationLoss::L1, traad::ImitationLoss::L2}) {
        CAPTURE(static_cast<int>(loss));
        traad::MlpStudent student(train.input_size(), {32, 32}, 1);
        traad::CloningSettings s;
        s.epochs = 60;
        s.loss = loss;
        const double before = traad::imitation_error(student, held_out, traad::ImitationLoss::L1);
        const traad::CloningStats stats = traad::clone_behaviour(student, train, s);
        const double after = traad::imitation_error(student, held_out, traad::ImitationLoss::L1);
        MESSAGE("held-out mean |f - y| = " << after << " m/s^2 (label spread " << spread << ", before " << before << ")");
        CHECK(stats.last_epoch_loss < stats.first_epoch_loss);
        CHECK(after < 0.05 * spread);
        CHECK(after < 0.1 * before);
    }
}

TEST_CASE("behaviour cloning is deterministic per seed") {
    const traad::DistillDataset data = ring_states(3, 1);
    traad::CloningSettings s;
    s.epochs = 3;
    traad::MlpStudent a(data.input_size(), {8}, 4), b(data.input_size(), {8}, 4), c(data.input_size(), {8}, 4);
    traad::clone_behaviour(a, data, s);
    traad::clone_behaviour(b, data, s);
    s.seed = 1;
    traad::clone_behaviour(c, data, s);
    CHECK(a.parameters() == b.parameters());
    CHECK(a.parameters() != c.parameters());
}

TEST_CASE("behaviour cloning: bad input is rejected before the student changes") {
    traad::MlpStudent student(3, {4}, 0);
    const Eigen::VectorXd theta = student.parameters();
    traad::DistillDataset data(3);
    traad::CloningSettings s;
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(student, data, s), doctest::Contains("data.size()"),
                         traad::InvalidArgument);
    const double o[3] = {0.1, 0.2, 0.3};
    data.add(o, 1.0);
    s.epochs = 0;
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(student, data, s), doctest::Contains("epochs"), traad::InvalidArgument);
    s = {};
    s.batch_size = 0;
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(student, data, s), doctest::Contains("batch_size"), traad::InvalidArgument);
    s = {};
    s.adam.learning_rate = -1.0;
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(student, data, s), doctest::Contains("learning_rate"),
                         traad::InvalidArgument);
    s = {};
    s.final_learning_rate_fraction = 0.0;
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(student, data, s), doctest::Contains("final_learning_rate_fraction"),
                         traad::InvalidArgument);
    traad::MlpStudent other(4, {4}, 0);
    CHECK_THROWS_WITH_AS(traad::clone_behaviour(other, data, traad::CloningSettings{}), doctest::Contains("input_size"),
                         traad::InvalidArgument);
    CHECK(student.parameters() == theta);

    // the dataset rejects a wrong size or a non-finite value and stays unchanged
    const double two[2] = {0.0, 0.0};
    CHECK_THROWS_WITH_AS(data.add(two, 0.0), doctest::Contains("input.size()"), traad::InvalidArgument);
    const double nan[3] = {0.0, std::numeric_limits<double>::quiet_NaN(), 0.0};
    CHECK_THROWS_WITH_AS(data.add(nan, 0.0), doctest::Contains("input[1]"), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(data.add(o, std::numeric_limits<double>::infinity()), doctest::Contains("label"),
                         traad::InvalidArgument);
    CHECK(data.size() == 1);
    CHECK_THROWS_AS(traad::DistillDataset(0), traad::InvalidArgument);
    CHECK_THROWS_WITH_AS(student.act(two), doctest::Contains("o.size()"), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::MlpStudent(0), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::MlpStudent(traad::Mlp({3, 2}), Eigen::VectorXd::Zero(8)), traad::InvalidArgument);
    CHECK_THROWS_AS(traad::MlpStudent(traad::Mlp({3, 1}), Eigen::VectorXd::Zero(3)), traad::InvalidArgument);
}
