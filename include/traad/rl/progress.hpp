#pragma once
/// \file
/// Reporting a training run: `ProgressReporter` prints one line per iteration (iteration,
/// environment steps, mean return, KL, clip fraction, steps/s) and, when the stream is a
/// terminal, redraws a progress bar in place instead; `write_curve_csv` writes the learning
/// curve with one row per iteration and every `IterationStats` field.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <unistd.h>

#include "traad/rl/on_policy.hpp"

namespace traad {

/// Prints training progress (file comment). Use as the callback of `train`.
class ProgressReporter {
public:
    /// `label` prefixes every line; `interactive` redraws one line with a bar instead of
    /// printing a line per iteration (pass `stdout_is_terminal()` when `out` is std::cout).
    ProgressReporter(std::ostream& out, std::string label, std::size_t total_steps, bool interactive)
        : out_(out), label_(std::move(label)), total_(total_steps), interactive_(interactive) {}

    /// True when standard output is a terminal.
    static bool stdout_is_terminal() { return ::isatty(STDOUT_FILENO) == 1; }

    void operator()(const IterationStats& s) {
        char line[256];
        std::snprintf(line, sizeof line, "%s it %4zu  steps %9zu  return %10.3f  kl %8.5f  clip %5.3f  %8.0f steps/s",
                      label_.c_str(), s.iteration, s.env_steps, s.mean_return, s.approx_kl, s.clip_fraction,
                      s.steps_per_second);
        if (!interactive_) {
            out_ << line << '\n';
            return;
        }
        const double fraction = total_ > 0 ? std::min(1.0, static_cast<double>(s.env_steps) / static_cast<double>(total_)) : 1.0;
        constexpr int width = 24;
        const int filled = static_cast<int>(std::lround(fraction * width));
        out_ << '\r' << '[' << std::string(static_cast<std::size_t>(filled), '#')
             << std::string(static_cast<std::size_t>(width - filled), ' ') << "] " << line << std::flush;
        if (s.env_steps >= total_) out_ << '\n';
    }

private:
    std::ostream& out_;
    std::string label_;
    std::size_t total_;
    bool interactive_;
};

/// The CSV header of `write_curve_csv`.
inline const char* curve_csv_header() {
    return "iteration,env_steps,episodes,mean_return,mean_length,perturbed_samples,approx_kl,clip_fraction,"
           "policy_loss,value_loss,entropy,explained_variance,steps_per_second";
}

/// Writes the header and one row per iteration (full precision; NaN where no episode ended).
inline void write_curve_csv(std::ostream& out, const std::vector<IterationStats>& curve) {
    out << curve_csv_header() << '\n';
    char row[512];
    for (const IterationStats& s : curve) {
        std::snprintf(row, sizeof row, "%zu,%zu,%zu,%.17g,%.17g,%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.6g\n",
                      s.iteration, s.env_steps, s.episodes, s.mean_return, s.mean_length, s.perturbed_samples,
                      s.approx_kl, s.clip_fraction, s.policy_loss, s.value_loss, s.entropy, s.explained_variance,
                      s.steps_per_second);
        out << row;
    }
    if (!out) throw std::runtime_error("traad: write_curve_csv: the output stream failed");
}

/// Writes the curve to `path` (replacing it).
inline void write_curve_csv(const std::filesystem::path& path, const std::vector<IterationStats>& curve) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error("traad: write_curve_csv: cannot open " + path.string());
    write_curve_csv(out, curve);
}

}  // namespace traad
