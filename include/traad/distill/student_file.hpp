#pragma once
/// \file
/// Saving and loading a distilled student, in the line-oriented text format of the phase-1
/// policy files (rl/policy_file.hpp, whose reader and number writer it reuses): numbers with 17
/// significant digits, read back exactly.
///
///     traad-student 1
///     sizes <L+1> <n_0> … <n_L>                       n_L = 1 (one acceleration)
///     parameters <P> <θ_1> … <θ_P>                    P = Σ n_l (n_{l−1} + 1), Mlp's layout
///     observation <k> <v_s> <g_s> <g_max>             the student observation (n_0 = 3 (k + 1))
///     end
///
/// `load_student` throws `PolicyFileError` naming the line and the problem: a wrong magic or
/// version, widths out of range, an output width other than 1, a parameter count other than the
/// architecture's, a non-finite number, an observation whose size is not n_0 or whose scales are
/// not positive, a missing `end` or trailing data.

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "traad/distill/student.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/rl/mlp.hpp"
#include "traad/rl/policy_file.hpp"

namespace traad {

/// A student with the observation it was trained on.
struct SavedStudent {
    MlpStudent student;
    StudentObservationSettings observation;
};

/// Writes `s` (file comment). Throws InvalidArgument when the student's input size is not the
/// observation's or the observation settings are bad.
inline void save_student(std::ostream& out, const SavedStudent& s) {
    s.observation.validate("save_student");
    if (s.student.input_size() != s.observation.size())
        detail::throw_invalid("save_student", "student.input_size()", static_cast<double>(s.student.input_size()),
                              "the observation's size " + std::to_string(s.observation.size()));
    const Mlp& net = s.student.network();
    out << "traad-student 1\nsizes " << net.sizes().size();
    for (std::size_t n : net.sizes()) out << ' ' << n;
    out << "\nparameters " << s.student.parameters().size();
    detail::write_numbers(out, s.student.parameters());
    out << "\nobservation " << s.observation.history;
    detail::write_numbers(out, Eigen::Vector3d(s.observation.speed_scale, s.observation.gap_scale, s.observation.gap_max));
    out << "\nend\n";
    if (!out) throw std::runtime_error("traad: save_student: the output stream failed");
}

/// Writes `s` to `path` (replacing it).
inline void save_student(const std::filesystem::path& path, const SavedStudent& s) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error("traad: save_student: cannot open " + path.string() + " for writing");
    save_student(out, s);
}

/// Reads a student written by `save_student`; throws PolicyFileError naming the line.
inline SavedStudent load_student(std::istream& in) {
    detail::PolicyLineReader reader(in, "student file");
    reader.expect_magic("traad-student");
    const std::vector<std::size_t> sizes = reader.widths();
    if (sizes.back() != 1) reader.fail("the output width must be 1 (one acceleration)");
    Mlp net(sizes);
    Eigen::VectorXd theta = reader.parameters(net.parameter_count());
    StudentObservationSettings observation;
    {
        auto fields = reader.next("observation");
        observation.history = reader.count(fields, "the history length");
        observation.speed_scale = reader.number(fields, "the speed scale");
        observation.gap_scale = reader.number(fields, "the gap scale");
        observation.gap_max = reader.number(fields, "the maximum gap");
        if (observation.history > 1000) reader.fail("the history length must be at most 1000");
        if (!(observation.speed_scale > 0.0 && observation.gap_scale > 0.0 && observation.gap_max > 0.0))
            reader.fail("the scales and the maximum gap must be > 0");
        if (observation.size() != sizes.front())
            reader.fail("the observation has " + std::to_string(observation.size()) +
                        " values but the network's input width is " + std::to_string(sizes.front()));
        reader.finish(fields);
    }
    reader.expect_end();
    return SavedStudent{MlpStudent(std::move(net), std::move(theta)), observation};
}

/// Reads the student file at `path`; throws PolicyFileError (line 0) if it cannot be opened.
inline SavedStudent load_student(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in) throw PolicyFileError("traad: student file " + path.string() + ": cannot open the file", 0);
    return load_student(in);
}

}  // namespace traad
