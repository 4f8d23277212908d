// Training progress and curves (rl/progress.hpp): the per-iteration line, the redrawn bar for a
// terminal, and the curve CSV (header, one row per iteration, full precision, NaN kept).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "traad/rl/progress.hpp"

namespace {

traad::IterationStats row(std::size_t iteration, std::size_t steps, double mean_return) {
    traad::IterationStats s;
    s.iteration = iteration;
    s.env_steps = steps;
    s.mean_return = mean_return;
    s.approx_kl = 0.0123;
    s.clip_fraction = 0.25;
    s.steps_per_second = 5000.0;
    return s;
}

}  // namespace

TEST_CASE("ProgressReporter prints one line per iteration, or redraws a bar on a terminal") {
    std::ostringstream lines;
    traad::ProgressReporter plain(lines, "ppo", 200, false);
    plain(row(1, 100, 12.5));
    plain(row(2, 200, 13.25));
    const std::string text = lines.str();
    CHECK(text.find("ppo it    1  steps       100  return     12.500") != std::string::npos);
    CHECK(text.find("kl  0.01230  clip 0.250") != std::string::npos);
    CHECK(std::count(text.begin(), text.end(), '\n') == 2);
    CHECK(text.find('\r') == std::string::npos);
    CHECK(text.find("ETA") != std::string::npos);
    std::ostringstream none;
    traad::ProgressReporter no_episode(none, "ppo", 200, false);
    no_episode(row(1, 100, std::nan("")));  // no episode ended: a dash, not "nan"
    CHECK(none.str().find(" \u2014  kl") != std::string::npos);
    CHECK(none.str().find("nan") == std::string::npos);

    std::ostringstream bar;
    traad::ProgressReporter interactive(bar, "trpo", 200, true);
    interactive(row(1, 100, 1.0));
    CHECK(bar.str().rfind("\r[############            ] trpo it    1", 0) == 0);  // half of 24
    CHECK(bar.str().find('\n') == std::string::npos);                             // redrawn in place
    interactive(row(2, 200, 2.0));
    CHECK(bar.str().find("\r[########################] trpo it    2") != std::string::npos);
    CHECK(bar.str().back() == '\n');  // the line is finished once the run is
}

TEST_CASE("write_curve_csv writes the header and every iteration at full precision") {
    std::vector<traad::IterationStats> curve{row(1, 2048, std::nan("")), row(2, 4096, 1.0 / 3.0)};
    curve[1].episodes = 2;
    curve[1].perturbed_samples = 1500;
    std::ostringstream out;
    traad::write_curve_csv(out, curve);
    std::istringstream in(out.str());
    std::string header, first, second, extra;
    std::getline(in, header);
    std::getline(in, first);
    std::getline(in, second);
    CHECK(header == traad::curve_csv_header());
    CHECK(first.rfind("1,2048,0,nan,", 0) == 0);
    CHECK(second.rfind("2,4096,2,0.33333333333333331,nan,1500,", 0) == 0);
    CHECK_FALSE(std::getline(in, extra));
    CHECK(std::count(header.begin(), header.end(), ',') == std::count(second.begin(), second.end(), ','));
}
