#pragma once
/// \file
/// Training checkpoints: the whole state of an on-policy learner at an iteration boundary, in
/// one text file, so that a stopped run resumes and continues exactly as if it had not stopped.
///
///     traad-checkpoint 1
///     <kind> <name> …            one entry per line, in any order:
///       number <name> <x>        a scalar (%.17g: read back exactly)
///       vector <name> <n> <x_1> … <x_n>
///       rng <name> <state>       an EnvRandom (EnvRandom::write)
///     end
///
/// `CheckpointWriter` writes entries; `CheckpointReader` reads a whole file and hands entries
/// out by name, throwing `CheckpointError` (naming the file, the entry and what was expected)
/// for a wrong magic or version, a missing or duplicate entry, a wrong vector size, a
/// non-finite number or a missing `end`. What the learners store is listed by
/// `OnPolicyCore::save` and the learners' `save_checkpoint`.

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "traad/core/random.hpp"
#include "traad/rl/adam.hpp"

namespace traad {

/// A checkpoint file could not be read (file comment).
class CheckpointError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Writes the entries of a checkpoint (file comment).
class CheckpointWriter {
public:
    void number(const std::string& name, double x) { out_ << "number " << name << ' ' << text(x) << '\n'; }
    void vector(const std::string& name, const Eigen::Ref<const Eigen::VectorXd>& v) {
        out_ << "vector " << name << ' ' << v.size();
        for (Eigen::Index k = 0; k < v.size(); ++k) out_ << ' ' << text(v(k));
        out_ << '\n';
    }
    void vector(const std::string& name, const std::vector<double>& v) {
        vector(name, Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
    }
    void rng(const std::string& name, const EnvRandom& r) {
        out_ << "rng " << name << ' ';
        r.write(out_);
        out_ << '\n';
    }

    /// Writes the file (magic line, entries, `end`) through a temporary file and a rename, so an
    /// interrupted write never leaves a half checkpoint. Throws std::runtime_error on I/O errors.
    void save(const std::filesystem::path& path) const {
        const std::filesystem::path tmp = path.string() + ".tmp";
        {
            std::ofstream f(tmp);
            f << "traad-checkpoint 1\n" << out_.str() << "end\n";
            if (!f) throw std::runtime_error("traad: cannot write checkpoint " + tmp.string());
        }
        std::filesystem::rename(tmp, path);
    }

private:
    static std::string text(double x) {
        char buffer[32];
        std::snprintf(buffer, sizeof buffer, "%.17g", x);
        return buffer;
    }
    std::ostringstream out_;
};

/// Reads a checkpoint and hands out its entries by name (file comment).
class CheckpointReader {
public:
    explicit CheckpointReader(const std::filesystem::path& path) : path_(path.string()) {
        std::ifstream f(path);
        if (!f) fail("cannot open the file");
        std::string line;
        if (!std::getline(f, line) || line != "traad-checkpoint 1") fail("the first line is not 'traad-checkpoint 1'");
        bool ended = false;
        while (std::getline(f, line)) {
            if (line == "end") {
                ended = true;
                break;
            }
            std::istringstream in(line);
            std::string kind, name;
            in >> kind >> name;
            if (kind != "number" && kind != "vector" && kind != "rng") fail("unknown entry '" + line.substr(0, 40) + "'");
            const std::streamoff at = in.tellg();
            const std::string rest = at < 0 ? std::string() : line.substr(static_cast<std::size_t>(at));
            if (!entries_.emplace(kind + " " + name, rest).second) fail("duplicate entry " + kind + " " + name);
        }
        if (!ended) fail("no 'end' line (a truncated file?)");
    }

    double number(const std::string& name) const {
        std::istringstream in(entry("number", name));
        double x = 0.0;
        if (!(in >> x) || !std::isfinite(x)) fail("number " + name + " is not a finite number");
        return x;
    }
    /// The vector `name`; throws unless it has `size` finite entries.
    Eigen::VectorXd vector(const std::string& name, std::size_t size) const {
        std::istringstream in(entry("vector", name));
        std::size_t n = 0;
        if (!(in >> n) || n != size)
            fail("vector " + name + " has " + std::to_string(n) + " entries, expected " + std::to_string(size));
        Eigen::VectorXd v(static_cast<Eigen::Index>(n));
        for (Eigen::Index k = 0; k < v.size(); ++k)
            if (!(in >> v(k)) || !std::isfinite(v(k))) fail("vector " + name + " entry " + std::to_string(k) + " is not finite");
        return v;
    }
    std::vector<double> values(const std::string& name, std::size_t size) const {
        const Eigen::VectorXd v = vector(name, size);
        return {v.data(), v.data() + v.size()};
    }
    void rng(const std::string& name, EnvRandom& r) const {
        std::istringstream in(entry("rng", name));
        try {
            r.read(in);
        } catch (const std::runtime_error&) {
            fail("rng " + name + " is not a generator state");
        }
    }

private:
    [[noreturn]] void fail(const std::string& what) const {
        throw CheckpointError("traad: checkpoint " + path_ + ": " + what);
    }
    const std::string& entry(const std::string& kind, const std::string& name) const {
        const auto it = entries_.find(kind + " " + name);
        if (it == entries_.end()) fail("missing entry " + kind + " " + name);
        return it->second;
    }

    std::string path_;
    std::map<std::string, std::string> entries_;
};

/// An optimiser's state as read from a checkpoint, checked against the optimiser it is for.
struct AdamCheckpoint {
    Eigen::VectorXd first_moment, second_moment;
    std::size_t steps = 0;
    void apply(Adam& adam) const { adam.restore(first_moment, second_moment, steps); }
};

/// Writes Adam's moments and step count as `<name>_m`, `<name>_v`, `<name>_steps`.
inline void save_adam(CheckpointWriter& w, const std::string& name, const Adam& adam) {
    w.vector(name + "_m", adam.first_moment());
    w.vector(name + "_v", adam.second_moment());
    w.number(name + "_steps", static_cast<double>(adam.steps()));
}

/// Reads what `save_adam` wrote for an optimiser of `like`'s size; throws CheckpointError for a
/// wrong size or a negative second moment.
inline AdamCheckpoint read_adam(const CheckpointReader& r, const std::string& name, const Adam& like) {
    const auto n = static_cast<std::size_t>(like.first_moment().size());
    AdamCheckpoint a{r.vector(name + "_m", n), r.vector(name + "_v", n), 0};
    if (!(a.second_moment.minCoeff() >= 0.0)) throw CheckpointError("traad: checkpoint: " + name + "_v < 0");
    const double steps = r.number(name + "_steps");
    if (!(steps >= 0.0)) throw CheckpointError("traad: checkpoint: " + name + "_steps < 0");
    a.steps = static_cast<std::size_t>(steps);
    return a;
}

}  // namespace traad
