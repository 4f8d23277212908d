#pragma once
/// \file
/// A traffic-annotated dataset in CSV: one row per environment step with the observation, the
/// controlled vehicle's action (as given and as applied), the safety expert's action, the lane's
/// traffic state [x v] of every vehicle, the reward and the one-step gradients — the paper's
/// dataset contribution in traad's setting. `DatasetWriter` writes it, `read_dataset` reads it back.
///
/// Columns, for N vehicles and an observation of M values (a header row names them):
///
/// | column(s)                          | meaning                                               | unit     |
/// |------------------------------------|-------------------------------------------------------|----------|
/// | episode, step                      | episode number (the caller's), step within it         | —        |
/// | time                               | simulated time after the step                         | s        |
/// | action, applied_action, expert_action | a as given, u as applied, a_e of the safety expert  | m/s²     |
/// | gated                              | 1 if the expert's command was applied, else 0         | —        |
/// | reward                             | r                                                     | reward   |
/// | terminated, truncated, collision   | 0 or 1                                                | —        |
/// | obs_0 … obs_{M−1}                  | o'                                                    | as o     |
/// | x_0, v_0, …, x_{N−1}, v_{N−1}      | the traffic state after the step                      | m, m/s   |
/// | dr_da                              | ∂r/∂a                                                 | per m/s² |
/// | dx_0_da, dv_0_da, …                | ∂x'_i/∂a, ∂v'_i/∂a                                    | s², s    |
/// | dobs_0_da … dobs_{M−1}_da          | ∂o'_k/∂a                                              | per m/s² |
///
/// Numbers are written in the shortest form that reads back to the same double (`std::to_chars`),
/// so a write–read round trip is exact. The reader checks the header (it infers N and M from the
/// obs_ and x_ columns, then expects exactly the writer's header), the number of fields of every
/// row and every field — time, actions and positions finite, every speed v_i finite and >= 0 —
/// and throws `DatasetError` naming the line (1-based), the column and what was wrong. The
/// observation, reward and gradient columns hold what the environment returned, IEEE specials
/// included (an infinite gap observation, say), and round-trip exactly. The writer refuses
/// (InvalidArgument naming the column, before anything of the row is written) a row the reader
/// would refuse.

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <istream>
#include <iterator>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "traad/core/errors.hpp"
#include "traad/core/state.hpp"
#include "traad/env/environment.hpp"

namespace traad {

/// A malformed dataset file: the message names the line (1-based) and the column.
class DatasetError : public std::runtime_error {
public:
    DatasetError(const std::string& what, std::size_t line) : std::runtime_error(what), line_(line) {}
    /// The 1-based line of the file where the problem is.
    std::size_t line() const noexcept { return line_; }

private:
    std::size_t line_;
};

/// One row of a dataset (the columns of the file comment).
struct DatasetRow {
    std::uint64_t episode = 0;
    std::uint64_t step = 0;
    double time = 0.0;            ///< s
    double action = 0.0;          ///< m/s²
    double applied_action = 0.0;  ///< m/s²
    double expert_action = 0.0;   ///< m/s²
    bool gated = false;
    double reward = 0.0;
    bool terminated = false;
    bool truncated = false;
    bool collision = false;
    std::vector<double> observation;
    TrafficState<double> state;  ///< x (m), v (m/s)
    double d_reward_d_action = 0.0;
    TrafficState<double> d_state_d_action;  ///< s², s
    std::vector<double> d_observation_d_action;
};

/// A dataset read back: N, M and the rows.
struct Dataset {
    std::size_t vehicles = 0;
    std::size_t observation_size = 0;
    std::vector<DatasetRow> rows;
};

namespace detail {

inline constexpr std::string_view dataset_leading_columns[] = {
    "episode", "step", "time", "action", "applied_action", "expert_action", "gated",
    "reward", "terminated", "truncated", "collision"};

// The header's column names for N vehicles and M observation values.
inline std::vector<std::string> dataset_columns(std::size_t n, std::size_t m) {
    std::vector<std::string> c(std::begin(dataset_leading_columns), std::end(dataset_leading_columns));
    for (std::size_t k = 0; k < m; ++k) c.push_back("obs_" + std::to_string(k));
    for (std::size_t i = 0; i < n; ++i) {
        c.push_back("x_" + std::to_string(i));
        c.push_back("v_" + std::to_string(i));
    }
    c.emplace_back("dr_da");
    for (std::size_t i = 0; i < n; ++i) {
        c.push_back("dx_" + std::to_string(i) + "_da");
        c.push_back("dv_" + std::to_string(i) + "_da");
    }
    for (std::size_t k = 0; k < m; ++k) c.push_back("dobs_" + std::to_string(k) + "_da");
    return c;
}

// Splits `line` at commas into `fields` (views into `line`).
inline void split_csv(std::string_view line, std::vector<std::string_view>& fields) {
    fields.clear();
    std::size_t start = 0;
    for (;;) {
        const std::size_t comma = line.find(',', start);
        if (comma == std::string_view::npos) {
            fields.push_back(line.substr(start));
            return;
        }
        fields.push_back(line.substr(start, comma - start));
        start = comma + 1;
    }
}

[[noreturn]] inline void throw_dataset(std::size_t line, std::size_t column, std::string_view name,
                                       std::string_view problem) {
    std::string message = "traad: dataset line " + std::to_string(line);
    if (column > 0) message += ", column " + std::to_string(column) + " (" + std::string(name) + ")";
    message += ": ";
    message += problem;
    throw DatasetError(message, line);
}

// Reads the fields of one row in order, each checked and converted.
class DatasetFieldReader {
public:
    DatasetFieldReader(const std::vector<std::string_view>& fields, const std::vector<std::string>& names,
                       std::size_t line)
        : fields_(fields), names_(names), line_(line) {}

    // Any double, IEEE specials included (the observation, reward and gradient columns).
    double number() {
        const std::string_view f = next();
        double value = 0.0;
        const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), value);
        if (ec != std::errc{} || end != f.data() + f.size() || f.empty())
            fail("'" + std::string(f) + "' is not a number");
        return value;
    }
    // A finite number (time, actions, positions): from_chars also reads "nan" and "inf", refused
    // here, where the line and the column are known, not later by whatever consumes the row.
    double finite() {
        const double value = number();
        if (!std::isfinite(value)) fail("'" + std::string(fields_[column_ - 1]) + "' is not a finite number");
        return value;
    }
    // A finite speed >= 0 (m/s).
    double speed() {
        const double value = finite();
        if (!(value >= 0.0)) fail("'" + std::string(fields_[column_ - 1]) + "' is a negative speed, expected >= 0 m/s");
        return value;
    }
    std::uint64_t count() {
        const std::string_view f = next();
        std::uint64_t value = 0;
        const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), value);
        if (ec != std::errc{} || end != f.data() + f.size() || f.empty())
            fail("'" + std::string(f) + "' is not a non-negative integer");
        return value;
    }
    bool flag() {
        const std::string_view f = next();
        if (f == "0") return false;
        if (f == "1") return true;
        fail("'" + std::string(f) + "' is not 0 or 1");
    }

private:
    std::string_view next() { return fields_[column_++]; }
    [[noreturn]] void fail(const std::string& problem) const {
        throw_dataset(line_, column_, names_[column_ - 1], problem);
    }

    const std::vector<std::string_view>& fields_;
    const std::vector<std::string>& names_;
    std::size_t line_;
    std::size_t column_ = 0;  // fields read so far (the 1-based column of the last one)
};

}  // namespace detail

/// Writes dataset rows as CSV (file comment); the header is written by the constructor.
class DatasetWriter {
public:
    /// Throws InvalidArgument unless vehicles >= 1.
    DatasetWriter(std::ostream& out, std::size_t vehicles, std::size_t observation_size)
        : out_(out), n_(vehicles), m_(observation_size) {
        if (vehicles == 0) detail::throw_invalid("DatasetWriter", "vehicles", 0.0, "at least 1");
        const auto columns = detail::dataset_columns(n_, m_);
        for (std::size_t k = 0; k < columns.size(); ++k) out_ << (k == 0 ? "" : ",") << columns[k];
        out_ << '\n';
        check_stream();
    }

    /// One row for step `step` of episode `episode` from an environment's result. Throws
    /// InvalidArgument if the result's sizes differ from the header's, or for a non-finite time,
    /// action or position or a non-finite or negative speed (naming the column), before anything
    /// is written.
    void write(std::uint64_t episode, std::uint64_t step, const StepResult& r) {
        check_sizes(r.observation.size(), r.info.state.size(), r.d_state_d_action.size(),
                    r.d_observation_d_action.size());
        write_row(episode, step, r.info.time, r.info.action, r.info.applied_action, r.info.expert_action,
                  r.info.gated, r.reward, r.terminated, r.truncated, r.info.collision, r.observation, r.info.state,
                  r.d_reward_d_action, r.d_state_d_action, r.d_observation_d_action);
    }
    /// One row as read back by `read_dataset`.
    void write(const DatasetRow& row) {
        check_sizes(row.observation.size(), row.state.size(), row.d_state_d_action.size(),
                    row.d_observation_d_action.size());
        write_row(row.episode, row.step, row.time, row.action, row.applied_action, row.expert_action, row.gated,
                  row.reward, row.terminated, row.truncated, row.collision, row.observation, row.state,
                  row.d_reward_d_action, row.d_state_d_action, row.d_observation_d_action);
    }

    /// Rows written so far.
    std::size_t rows() const noexcept { return rows_; }

private:
    void check_sizes(std::size_t obs, std::size_t state, std::size_t d_state, std::size_t d_obs) const {
        constexpr std::string_view ctx = "DatasetWriter::write";
        if (obs != m_) detail::throw_invalid(ctx, "observation.size()", static_cast<double>(obs), std::to_string(m_));
        if (state != n_) detail::throw_invalid(ctx, "state.size()", static_cast<double>(state), std::to_string(n_));
        if (d_state != n_)
            detail::throw_invalid(ctx, "d_state_d_action.size()", static_cast<double>(d_state), std::to_string(n_));
        if (d_obs != m_)
            detail::throw_invalid(ctx, "d_observation_d_action.size()", static_cast<double>(d_obs), std::to_string(m_));
    }

    void check_stream() const {
        if (!out_) throw std::runtime_error("traad: DatasetWriter: the output stream failed");
    }

    // Numbers through std::to_chars: the shortest round-trip form, independent of the stream's locale.
    template <class Number>
    void put_plain(Number x) {
        char buf[64];
        const auto res = std::to_chars(buf, buf + sizeof buf, x);
        out_ << std::string_view(buf, static_cast<std::size_t>(res.ptr - buf));
    }
    void put(double x) {
        out_ << ',';
        put_plain(x);
    }
    void put_flag(bool b) { out_ << ',' << (b ? '1' : '0'); }

    void write_row(std::uint64_t episode, std::uint64_t step, double time, double action, double applied,
                   double expert, bool gated, double reward, bool terminated, bool truncated, bool collision,
                   const std::vector<double>& obs, const TrafficState<double>& state, double dr,
                   const TrafficState<double>& ds, const std::vector<double>& dobs) {
        require_consistent_sizes(state, "DatasetWriter::write: state");
        require_consistent_sizes(ds, "DatasetWriter::write: d_state_d_action");
        // What read_dataset checks (the names are built only on failure): time, actions, state.
        const auto check = [&](double x, std::size_t column, bool speed) {
            if (!(std::isfinite(x) && (!speed || x >= 0.0))) [[unlikely]]
                detail::throw_invalid("DatasetWriter::write", detail::dataset_columns(n_, m_)[column], x,
                                      speed ? "a finite speed >= 0" : "a finite number");
        };
        check(time, 2, false);
        check(action, 3, false);
        check(applied, 4, false);
        check(expert, 5, false);
        const std::size_t state_column = std::size(detail::dataset_leading_columns) + m_;
        for (std::size_t i = 0; i < n_; ++i) {
            check(state.x[i], state_column + 2 * i, false);
            check(state.v[i], state_column + 2 * i + 1, true);
        }
        put_plain(episode);
        out_ << ',';
        put_plain(step);
        put(time);
        put(action);
        put(applied);
        put(expert);
        put_flag(gated);
        put(reward);
        put_flag(terminated);
        put_flag(truncated);
        put_flag(collision);
        for (double o : obs) put(o);
        for (std::size_t i = 0; i < n_; ++i) {
            put(state.x[i]);
            put(state.v[i]);
        }
        put(dr);
        for (std::size_t i = 0; i < n_; ++i) {
            put(ds.x[i]);
            put(ds.v[i]);
        }
        for (double o : dobs) put(o);
        out_ << '\n';
        check_stream();
        ++rows_;
    }

    std::ostream& out_;
    std::size_t n_, m_;
    std::size_t rows_ = 0;
};

/// Reads a dataset written by `DatasetWriter`. Throws DatasetError (line, column, problem) for an
/// empty input, a header that is not the writer's, a row with the wrong number of fields, or a
/// field that is not a number, a finite number (time, actions, positions), a finite speed >= 0,
/// a non-negative integer or a 0/1 flag where one is expected.
inline Dataset read_dataset(std::istream& in) {
    std::string line;
    std::size_t line_number = 1;
    if (!std::getline(in, line)) detail::throw_dataset(1, 0, "", "empty input: no header");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string_view> fields;
    detail::split_csv(line, fields);

    Dataset data;
    for (const auto f : fields) {
        data.observation_size += f.starts_with("obs_");
        data.vehicles += f.starts_with("x_");
    }
    if (data.vehicles == 0) detail::throw_dataset(1, 0, "", "the header has no x_0 column (not a traad dataset)");
    const std::vector<std::string> names = detail::dataset_columns(data.vehicles, data.observation_size);
    for (std::size_t k = 0; k < names.size() || k < fields.size(); ++k) {
        if (k >= fields.size())
            detail::throw_dataset(1, k + 1, names[k], "missing; the header ends early");
        if (k >= names.size())
            detail::throw_dataset(1, k + 1, fields[k], "unexpected extra column");
        if (fields[k] != names[k])
            detail::throw_dataset(1, k + 1, fields[k], "expected '" + names[k] + "'");
    }

    const std::size_t n = data.vehicles, m = data.observation_size;
    while (std::getline(in, line)) {
        ++line_number;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        detail::split_csv(line, fields);
        if (fields.size() != names.size())
            detail::throw_dataset(line_number, 0, "",
                                  std::to_string(fields.size()) + " fields, expected " + std::to_string(names.size()));
        detail::DatasetFieldReader read{fields, names, line_number};
        DatasetRow row;
        row.episode = read.count();
        row.step = read.count();
        row.time = read.finite();
        row.action = read.finite();
        row.applied_action = read.finite();
        row.expert_action = read.finite();
        row.gated = read.flag();
        row.reward = read.number();
        row.terminated = read.flag();
        row.truncated = read.flag();
        row.collision = read.flag();
        row.observation.resize(m);
        for (double& o : row.observation) o = read.number();
        row.state.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            row.state.x[i] = read.finite();
            row.state.v[i] = read.speed();
        }
        row.d_reward_d_action = read.number();
        row.d_state_d_action.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            row.d_state_d_action.x[i] = read.number();
            row.d_state_d_action.v[i] = read.number();
        }
        row.d_observation_d_action.resize(m);
        for (double& o : row.d_observation_d_action) o = read.number();
        data.rows.push_back(std::move(row));
    }
    if (in.bad()) detail::throw_dataset(line_number, 0, "", "read error");
    return data;
}

/// Reads the dataset file at `path`; throws DatasetError (line 0) if it cannot be opened.
inline Dataset read_dataset(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in) throw DatasetError("traad: dataset " + path.string() + ": cannot open the file", 0);
    return read_dataset(in);
}

}  // namespace traad
