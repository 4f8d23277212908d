#pragma once
/// \file
/// Reporting a training run: `ProgressReporter` prints one line per iteration (iteration,
/// environment steps, mean return — "—" when no episode ended in it —, KL, clip fraction,
/// steps/s, and the estimated time left from the time since it was constructed) and, when the stream is a
/// terminal, redraws a progress bar in place instead; `write_curve_csv` writes the learning
/// curve with one row per iteration and every `IterationStats` field.

#include <algorithm>
#include <chrono>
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
        // ETA: the time since construction, extrapolated linearly in environment steps.
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        const double left = s.env_steps > 0 && total_ > s.env_steps
                                ? elapsed * static_cast<double>(total_ - s.env_steps) / static_cast<double>(s.env_steps)
                                : 0.0;
        char ret[32];
        if (std::isfinite(s.mean_return)) std::snprintf(ret, sizeof ret, "%10.3f", s.mean_return);
        else std::snprintf(ret, sizeof ret, "%10s", "\u2014");  // no episode ended in this iteration
        char line[320];
        std::snprintf(line, sizeof line,
                      "%s it %4zu  steps %9zu  return %s  kl %8.5f  clip %5.3f  %8.0f steps/s  ETA %5.0f s",
                      label_.c_str(), s.iteration, s.env_steps, ret, s.approx_kl, s.clip_fraction, s.steps_per_second,
                      left);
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
    std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();  // construction: the run's start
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
