// Student files at their limits (issue 16): a tiny file that declares a huge network is refused
// before anything is allocated for it, and subnormal parameters read back exactly.
#include <doctest/doctest.h>

#include <limits>
#include <sstream>
#include <string>

#include "text_file_checks.hpp"
#include "traad/distill/student.hpp"
#include "traad/distill/student_file.hpp"
#include "traad/distill/student_observation.hpp"

TEST_CASE("a student file declaring a 900-million-parameter network is refused without allocating") {
    // widths 30000 -> 30000 -> 1: 30000 · 30001 + 30001 = 900 060 001 numbers (7.2 GB).
    traad::test::check_rejected<traad::PolicyFileError>(
        [](std::istream& in) { return traad::load_student(in); },
        "traad-student 1\nsizes 3 30000 30000 1\nparameters 900060001\n", 3,
        "missing parameter 0 of the 900060001 declared", "student file");
}

TEST_CASE("subnormal student parameters round-trip exactly") {
    const traad::StudentObservationSettings obs{0, 12.0, 40.0, 150.0};
    traad::SavedStudent s{traad::MlpStudent(obs.size(), {2}, 3), obs};
    s.student.parameters()(0) = std::numeric_limits<double>::denorm_min();
    s.student.parameters()(1) = -3e-315;
    std::ostringstream out;
    traad::save_student(out, s);
    std::istringstream in(out.str());
    const traad::SavedStudent t = traad::load_student(in);
    CHECK(t.student.parameters() == s.student.parameters());
}
