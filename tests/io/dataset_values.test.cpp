// Dataset values (issue 16): read_dataset refuses nan, inf and negative speeds in the time,
// action and state columns at read time, naming the line and the column (it accepted them, and a
// later consumer blamed another field without a line); DatasetWriter refuses to write such a
// row, before writing any of it. (The observation, reward and gradient columns keep IEEE
// specials: dataset.test.cpp, "Special values … survive the round trip".)

#include <doctest/doctest.h>

#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <traad/io/dataset.hpp>

namespace {

// N = 2 vehicles, M = 1 observation value: columns 1–11 leading, 12 obs_0, 13 x_0, 14 v_0,
// 15 x_1, 16 v_1, 17 dr_da, 18–21 dx_i_da / dv_i_da, 22 dobs_0_da.
traad::DatasetRow example_row() {
    traad::DatasetRow r;
    r.episode = 3;
    r.step = 7;
    r.time = 0.7;
    r.reward = 0.25;
    r.observation = {0.5};
    r.state = {{30.0, 10.0}, {4.0, 5.0}};
    r.d_reward_d_action = 0.1;
    r.d_state_d_action = {{0.005, 0.0}, {0.1, 0.0}};
    r.d_observation_d_action = {0.01};
    return r;
}

std::string written() {
    std::ostringstream out;
    traad::DatasetWriter w{out, 2, 1};
    w.write(example_row());
    w.write(example_row());
    return out.str();
}

// The text with field `column` (1-based) of line `line` replaced by `with`.
std::string with_field(std::size_t line, std::size_t column, const std::string& with) {
    std::istringstream in(written());
    std::string out, l;
    for (std::size_t k = 1; std::getline(in, l); ++k) {
        if (k == line) {
            std::size_t begin = 0;
            for (std::size_t c = 1; c < column; ++c) begin = l.find(',', begin) + 1;
            const std::size_t end = l.find(',', begin);
            l.replace(begin, (end == std::string::npos ? l.size() : end) - begin, with);
        }
        out += l + "\n";
    }
    return out;
}

void check_refused(const std::string& text, std::size_t line, const std::string& words) {
    std::istringstream in(text);
    try {
        (void)traad::read_dataset(in);
        FAIL("accepted: " << words);
    } catch (const traad::DatasetError& e) {
        const std::string message = e.what();
        CAPTURE(message);
        CHECK(e.line() == line);
        CHECK(message.find(words) != std::string::npos);
    }
}

}  // namespace

TEST_CASE("read_dataset refuses nan, inf and negative speeds, naming the line and the column") {
    std::istringstream good(written());
    CHECK(traad::read_dataset(good).rows.size() == 2);
    check_refused(with_field(2, 14, "nan"), 2, "dataset line 2, column 14 (v_0): 'nan' is not a finite number");
    check_refused(with_field(3, 16, "-1"), 3, "dataset line 3, column 16 (v_1): '-1' is a negative speed");
    check_refused(with_field(3, 16, "-inf"), 3, "column 16 (v_1): '-inf' is not a finite number");
    check_refused(with_field(2, 13, "inf"), 2, "column 13 (x_0): 'inf' is not a finite number");
    check_refused(with_field(2, 3, "nan"), 2, "column 3 (time): 'nan' is not a finite number");
    check_refused(with_field(3, 5, "inf"), 3, "column 5 (applied_action): 'inf' is not a finite number");
    check_refused(with_field(3, 16, "1e999"), 3, "column 16 (v_1): '1e999' is not a number");
    std::istringstream zero(with_field(2, 14, "0"));  // a standing vehicle is fine
    CHECK(traad::read_dataset(zero).rows[0].state.v[0] == 0.0);
}

TEST_CASE("DatasetWriter refuses a row the reader would refuse, before writing any of it") {
    std::ostringstream out;
    traad::DatasetWriter w{out, 2, 1};
    const std::string header = out.str();
    traad::DatasetRow r = example_row();
    r.state.v[1] = -0.5;
    CHECK_THROWS_WITH_AS(w.write(r), doctest::Contains("DatasetWriter::write: v_1 = -0.5, expected a finite speed >= 0"),
                         traad::InvalidArgument);
    r = example_row();
    r.action = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_WITH_AS(w.write(r), doctest::Contains("action = nan, expected a finite number"), traad::InvalidArgument);
    r = example_row();
    r.state.x[0] = std::numeric_limits<double>::infinity();
    CHECK_THROWS_WITH_AS(w.write(r), doctest::Contains("x_0 = inf"), traad::InvalidArgument);
    r = example_row();
    r.state.v.pop_back();  // v shorter than x: refused, not read past its end
    CHECK_THROWS_WITH_AS(w.write(r), doctest::Contains("state.v.size() = 1"), traad::InvalidArgument);
    CHECK(out.str() == header);
    CHECK(w.rows() == 0);
}
