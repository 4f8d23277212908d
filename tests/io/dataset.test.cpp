// The traffic-annotated dataset: a write-read round trip of real ring-environment steps is exact
// (and re-writing what was read gives the same text), the header is the documented one, and
// malformed files are rejected with the line, the column and the problem named.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <traad/env/ring_env.hpp>
#include <traad/io/dataset.hpp>

#include "support/env_checks.hpp"

namespace {

// Two short gated ring episodes written to a dataset; the results are kept for comparison.
struct Recorded {
    std::string csv;
    std::vector<traad::StepResult> results;
    std::vector<std::size_t> episodes, steps;
};

Recorded record() {
    traad::RingScenario sc;
    sc.env.warmup_steps = 100;
    sc.env.horizon = 60;
    sc.env.gating = {true, 0.0};
    traad::RingEnv<traad::CombinedReward<>> env{sc};
    std::ostringstream out;
    traad::DatasetWriter writer{out, 22, env.observation_size()};
    Recorded rec;
    for (std::size_t episode = 0; episode < 2; ++episode) {
        env.reset(100 + episode);
        for (std::size_t k = 0; env.running(); ++k) {
            const auto& r = env.step(1.5 * std::sin(0.3 * static_cast<double>(k)));  // some clipped
            writer.write(episode, env.steps(), r);
            rec.results.push_back(r);
            rec.episodes.push_back(episode);
            rec.steps.push_back(env.steps());
        }
    }
    CHECK(writer.rows() == 120);
    rec.csv = out.str();
    return rec;
}

std::string replace_line(const std::string& csv, std::size_t line, const std::string& with) {
    std::istringstream in(csv);
    std::string out, l;
    for (std::size_t k = 1; std::getline(in, l); ++k) out += (k == line ? with : l) + "\n";
    return out;
}

std::string line_of(const std::string& csv, std::size_t line) {
    std::istringstream in(csv);
    std::string l;
    for (std::size_t k = 1; k <= line; ++k) std::getline(in, l);
    return l;
}

void expect_error(const std::string& csv, std::size_t line, const std::string& fragment) {
    std::istringstream in(csv);
    try {
        traad::read_dataset(in);
        FAIL("expected a DatasetError");
    } catch (const traad::DatasetError& e) {
        CHECK(e.line() == line);
        CHECK(std::string(e.what()).find("line " + std::to_string(line)) != std::string::npos);
        CHECK_MESSAGE(std::string(e.what()).find(fragment) != std::string::npos, std::string(e.what()));
    }
}

}  // namespace

TEST_CASE("Dataset round trip: every field of every step reads back bit for bit") {
    const Recorded rec = record();
    std::istringstream in(rec.csv);
    const traad::Dataset data = traad::read_dataset(in);
    CHECK(data.vehicles == 22);
    CHECK(data.observation_size == 3);
    REQUIRE(data.rows.size() == rec.results.size());
    std::size_t gated = 0, clipped = 0;
    for (std::size_t k = 0; k < data.rows.size(); ++k) {
        const auto& row = data.rows[k];
        const auto& r = rec.results[k];
        CAPTURE(k);
        CHECK(row.episode == rec.episodes[k]);
        CHECK(row.step == rec.steps[k]);
        CHECK(row.time == r.info.time);
        CHECK(row.action == r.info.action);
        CHECK(row.applied_action == r.info.applied_action);
        CHECK(row.expert_action == r.info.expert_action);
        CHECK(row.gated == r.info.gated);
        CHECK(row.reward == r.reward);
        CHECK(row.terminated == r.terminated);
        CHECK(row.truncated == r.truncated);
        CHECK(row.collision == r.info.collision);
        CHECK(row.observation == r.observation);
        CHECK(row.state.x == r.info.state.x);
        CHECK(row.state.v == r.info.state.v);
        CHECK(row.d_reward_d_action == r.d_reward_d_action);
        CHECK(row.d_state_d_action.x == r.d_state_d_action.x);
        CHECK(row.d_state_d_action.v == r.d_state_d_action.v);
        CHECK(row.d_observation_d_action == r.d_observation_d_action);
        gated += row.gated;
        clipped += std::abs(row.action) > 1.0;
    }
    CHECK(gated > 0);
    CHECK(clipped > 0);
    CHECK(data.rows.back().truncated);

    // Writing what was read gives the same text.
    std::ostringstream again;
    traad::DatasetWriter writer{again, data.vehicles, data.observation_size};
    for (const auto& row : data.rows) writer.write(row);
    CHECK(again.str() == rec.csv);
}

TEST_CASE("The header is the documented one") {
    const Recorded rec = record();
    const std::string header = line_of(rec.csv, 1);
    CHECK(header.starts_with("episode,step,time,action,applied_action,expert_action,gated,reward,terminated,"
                             "truncated,collision,obs_0,obs_1,obs_2,x_0,v_0,x_1,v_1,"));
    CHECK(header.find(",x_21,v_21,dr_da,dx_0_da,dv_0_da,") != std::string::npos);
    CHECK(header.ends_with(",dx_21_da,dv_21_da,dobs_0_da,dobs_1_da,dobs_2_da"));
}

TEST_CASE("Special values and CRLF line ends survive the round trip") {
    traad::DatasetRow row;
    row.observation = {std::numeric_limits<double>::infinity(), -0.0, 1e-300};
    row.state = traad::TrafficState<double>({1.0 / 3.0}, {0.1});
    row.d_state_d_action = traad::TrafficState<double>({0.0}, {0.1});
    row.d_observation_d_action = {0.0, 0.1, -2.5e-17};
    row.reward = std::nan("");
    std::ostringstream out;
    traad::DatasetWriter writer{out, 1, 3};
    writer.write(row);
    std::string csv = out.str();
    std::string crlf;
    for (char ch : csv) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
    for (const std::string& text : {csv, crlf}) {
        std::istringstream in(text);
        const auto back = traad::read_dataset(in);
        REQUIRE(back.rows.size() == 1);
        CHECK(back.rows[0].observation[0] == std::numeric_limits<double>::infinity());
        CHECK(std::signbit(back.rows[0].observation[1]));
        CHECK(back.rows[0].observation[2] == 1e-300);
        CHECK(back.rows[0].state.x[0] == 1.0 / 3.0);
        CHECK(std::isnan(back.rows[0].reward));
    }
}

TEST_CASE("Malformed datasets: a clear error with the line number") {
    const Recorded rec = record();
    expect_error("", 1, "empty input");
    expect_error("a,b,c\n", 1, "not a traad dataset");
    std::string header = line_of(rec.csv, 1);
    expect_error(replace_line(rec.csv, 1, header.substr(0, header.rfind(','))), 1, "dobs_2_da");  // last column cut
    std::string swapped = header;
    swapped.replace(swapped.find("v_3,"), 4, "q_3,");
    expect_error(replace_line(rec.csv, 1, swapped), 1, "expected 'v_3'");

    std::string row = line_of(rec.csv, 5);
    expect_error(replace_line(rec.csv, 5, row + ",7"), 5, "fields, expected");
    expect_error(replace_line(rec.csv, 5, ""), 5, "1 fields, expected");
    // Field 8 is the reward.
    std::vector<std::string> f;
    std::istringstream split(row);
    for (std::string x; std::getline(split, x, ',');) f.push_back(x);
    auto joined = [&](std::size_t k, const std::string& value) {
        auto g = f;
        g[k] = value;
        std::string s;
        for (std::size_t j = 0; j < g.size(); ++j) s += (j ? "," : "") + g[j];
        return s;
    };
    expect_error(replace_line(rec.csv, 5, joined(7, "abc")), 5, "column 8 (reward): 'abc' is not a number");
    expect_error(replace_line(rec.csv, 5, joined(7, "1.5x")), 5, "not a number");
    expect_error(replace_line(rec.csv, 5, joined(7, "")), 5, "column 8 (reward)");
    expect_error(replace_line(rec.csv, 5, joined(6, "2")), 5, "column 7 (gated): '2' is not 0 or 1");
    expect_error(replace_line(rec.csv, 5, joined(0, "-1")), 5, "column 1 (episode)");
    expect_error(replace_line(rec.csv, 9, joined(20, "nope")), 9, "column 21 (x_3)");  // 11 + 3 + x_0 v_0 … v_2

    CHECK_THROWS_AS(traad::read_dataset(std::filesystem::path("/nonexistent/traad.csv")), traad::DatasetError);
}

TEST_CASE("The writer rejects rows whose sizes differ from its header") {
    std::ostringstream out;
    traad::DatasetWriter writer{out, 2, 3};
    traad::DatasetRow row;
    row.observation = {1.0, 2.0};
    row.state = traad::TrafficState<double>(2);
    row.d_state_d_action = traad::TrafficState<double>(2);
    row.d_observation_d_action = {0.0, 0.0, 0.0};
    CHECK_THROWS_WITH_AS(writer.write(row), doctest::Contains("observation.size()"), traad::InvalidArgument);
    CHECK(writer.rows() == 0);
    CHECK_THROWS_WITH_AS((traad::DatasetWriter{out, 0, 3}), doctest::Contains("vehicles"), traad::InvalidArgument);
}

TEST_CASE("A dataset file on disk reads back") {
    const Recorded rec = record();
    const auto path = std::filesystem::temp_directory_path() / "traad_dataset_test.csv";
    {
        std::ofstream file(path);
        file << rec.csv;
    }
    const auto data = traad::read_dataset(path);
    CHECK(data.rows.size() == rec.results.size());
    std::filesystem::remove(path);
}
