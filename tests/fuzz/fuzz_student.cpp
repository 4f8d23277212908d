// libFuzzer target: traad::load_student (distill/student_file.hpp) on arbitrary bytes.
//
// Properties: load_student either throws PolicyFileError or returns a student that acts on an
// observation of its size and round-trips exactly through save_student. Anything else (another
// exception, a crash, a leak, a huge allocation, a sanitizer report) is a finding. docs/fuzzing.md.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <traad/distill/student_file.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::istringstream in{std::string(traad_fuzz::text(data, size))};
    std::optional<traad::SavedStudent> s;
    if (!traad_fuzz::refuses_only_with<traad::PolicyFileError>("load_student", [&] { s = traad::load_student(in); }))
        return 0;
    traad_fuzz::must_succeed("acting with and round-tripping a student that loaded", [&] {
        const std::vector<double> observation(s->observation.size(), 0.5);
        (void)s->student.act(observation);
        std::ostringstream first;
        traad::save_student(first, *s);
        std::istringstream again(first.str());
        std::ostringstream second;
        traad::save_student(second, traad::load_student(again));
        if (first.str() != second.str()) traad_fuzz::finding("save_student(load_student(save_student(s))) differs");
    });
    return 0;
}
