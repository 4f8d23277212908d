// Filling a DistillDataset from a traffic-annotated dataset file (distill/distill_dataset.hpp):
// the pairs are the student observation of one row's state and the next row's action, the
// same the live sensor gives; the targets, the mask and bad input.
#include <doctest/doctest.h>

#include <sstream>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/distill/distill_dataset.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/env/ring_env.hpp"
#include "traad/io/dataset.hpp"

TEST_CASE("append_dataset: the pairs of a written dataset are the live sensor's observations and the next actions") {
    traad::RingScenario sc;
    sc.env.warmup_steps = 200;
    sc.env.horizon = 60;
    traad::RingEnv<> env(sc);
    const traad::StudentObservationSettings obs{2, 15.0, 50.0, 200.0};
    traad::StudentObservation sensor(obs);
    std::ostringstream file;
    traad::DatasetWriter writer(file, sc.env.vehicles, env.observation_size());
    traad::DistillDataset live(obs.size());
    std::vector<double> applied, expert;
    env.reset(8);
    std::size_t step = 0;
    while (env.running()) {
        const double a = 0.3 * env.expert_action() + 0.2;  // some driver
        const auto& r = env.step(a);
        writer.write(0, step++, r);
        if (step == 1) sensor.reset(env); else sensor.update(env);
        if (env.running()) {
            live.add(sensor.values(), 0.0);
            expert.push_back(env.expert_action());
        }
    }
    std::istringstream in(file.str());
    const traad::Dataset data = traad::read_dataset(in);
    REQUIRE(data.rows.size() == 60);
    // the next rows' applied actions and expert commands
    for (std::size_t k = 1; k < data.rows.size(); ++k) applied.push_back(data.rows[k].applied_action);

    traad::DistillDataset out(obs.size());
    traad::DatasetReading how;
    how.controlled = sc.env.controlled;
    how.length = sc.env.idm.length;
    how.observation = obs;
    CHECK(traad::append_dataset(out, data, env.road(), how) == 59);
    REQUIRE(out.size() == 59);
    for (std::size_t n = 0; n < out.size(); ++n) {
        CAPTURE(n);
        for (Eigen::Index i = 0; i < out.inputs().rows(); ++i)
            CHECK(out.inputs()(i, static_cast<Eigen::Index>(n)) ==
                  doctest::Approx(live.inputs()(i, static_cast<Eigen::Index>(n))));
        CHECK(out.labels()[n] == applied[n]);
        CHECK(data.rows[n + 1].expert_action == doctest::Approx(expert[n]));
    }

    // the expert target, and the mask with the applied action
    traad::DistillDataset experts(obs.size());
    how.target = traad::DatasetTarget::Expert;
    traad::append_dataset(experts, data, env.road(), how);
    for (std::size_t n = 0; n < experts.size(); ++n) CHECK(experts.labels()[n] == data.rows[n + 1].expert_action);
    traad::DistillDataset masked(obs.size());
    how.target = traad::DatasetTarget::Applied;
    how.mask = {true, 0.0};
    traad::append_dataset(masked, data, env.road(), how);
    std::size_t braking = 0;
    for (std::size_t n = 0; n < masked.size(); ++n) {
        const auto& next = data.rows[n + 1];
        CHECK(masked.labels()[n] == (next.expert_action < 0.0 ? next.expert_action : next.applied_action));
        if (next.expert_action < 0.0) ++braking;
    }
    CHECK(braking > 0);

    // an episode boundary breaks the pairs
    traad::Dataset two = data;
    for (std::size_t k = 30; k < two.rows.size(); ++k) two.rows[k].episode = 1;
    traad::DistillDataset split(obs.size());
    how.mask.enabled = false;
    CHECK(traad::append_dataset(split, two, env.road(), how) == 58);

    // bad input: nothing is added
    traad::DistillDataset wrong(3);
    CHECK_THROWS_WITH_AS(traad::append_dataset(wrong, data, env.road(), how), doctest::Contains("out.input_size()"),
                         traad::InvalidArgument);
    how.controlled = 22;
    CHECK_THROWS_WITH_AS(traad::append_dataset(out, data, env.road(), how), doctest::Contains("controlled"),
                         traad::InvalidArgument);
    how.controlled = 0;
    how.length = 0.0;
    CHECK_THROWS_WITH_AS(traad::append_dataset(out, data, env.road(), how), doctest::Contains("length"),
                         traad::InvalidArgument);
    CHECK(out.size() == 59);
}
