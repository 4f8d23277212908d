// Saving and loading students (distill/student_file.hpp): an exact round trip, and corrupt or
// mismatched files rejected with the line named; the StudentController drives with a loaded one.
#include <doctest/doctest.h>

#include <filesystem>
#include <sstream>
#include <string>

#include "text_file_checks.hpp"
#include "traad/distill/student.hpp"
#include "traad/distill/student_file.hpp"
#include "traad/distill/student_observation.hpp"
#include "traad/env/episode_metrics.hpp"
#include "traad/env/ring_env.hpp"

namespace {

traad::SavedStudent example_student() {
    const traad::StudentObservationSettings obs{2, 12.0, 40.0, 150.0};
    return traad::SavedStudent{traad::MlpStudent(obs.size(), {5, 3}, 7), obs};
}

std::string saved(const traad::SavedStudent& s) {
    std::ostringstream out;
    traad::save_student(out, s);
    return out.str();
}

void check_rejected(const std::string& text, std::size_t line, const std::string& words) {
    traad::test::check_rejected<traad::PolicyFileError>([](std::istream& in) { return traad::load_student(in); }, text,
                                                        line, words, "student file");
}

using traad::test::replace_line;

}  // namespace

TEST_CASE("save_student / load_student: an exact round trip") {
    const traad::SavedStudent s = example_student();
    std::istringstream in(saved(s));
    const traad::SavedStudent back = traad::load_student(in);
    CHECK(back.student.network().sizes() == s.student.network().sizes());
    CHECK(back.student.parameters() == s.student.parameters());
    CHECK(back.observation.history == 2);
    CHECK(back.observation.speed_scale == 12.0);
    CHECK(back.observation.gap_scale == 40.0);
    CHECK(back.observation.gap_max == 150.0);

    const auto path = std::filesystem::temp_directory_path() / "traad_student_test.student.txt";
    traad::save_student(path, s);
    const traad::SavedStudent from_disk = traad::load_student(path);
    CHECK(from_disk.student.parameters() == s.student.parameters());
    std::filesystem::remove(path);
    CHECK_THROWS_AS(traad::load_student(path), traad::PolicyFileError);
}

TEST_CASE("load_student: corrupt or mismatched files fail naming the line") {
    const std::string good = saved(example_student());
    check_rejected(replace_line(good, 1, "traad-policy 1"), 1, "expected 'traad-student'");
    check_rejected(replace_line(good, 1, "traad-student 2"), 1, "unsupported version");
    check_rejected(replace_line(good, 2, "sizes 4 9 5 3 2"), 2, "output width must be 1");
    check_rejected(replace_line(good, 2, "sizes 1 9"), 2, "number of widths");
    check_rejected(replace_line(good, 2, "sizes 4 9 5 0 1"), 2, "width 2");
    check_rejected(replace_line(good, 2, "sizes 4 9 6 3 1"), 3, "does not match the architecture");
    check_rejected(replace_line(good, 3, "parameters 3 1 2 nan"), 3, "does not match");
    {
        std::string t = good;
        const std::size_t p = t.find("parameters ");
        const std::size_t first = t.find(' ', t.find(' ', p) + 1) + 1;  // the first θ
        t.replace(first, t.find(' ', first) - first, "inf");
        check_rejected(t, 3, "parameter 0");
    }
    check_rejected(replace_line(good, 4, "observation 3 12 40 150"), 4, "input width is 9");
    check_rejected(replace_line(good, 4, "observation 2 12 -40 150"), 4, "must be > 0");
    check_rejected(replace_line(good, 4, "observation 2 12 40"), 4, "missing the maximum gap");
    check_rejected(replace_line(good, 5, "fin"), 5, "expected 'end'");
    check_rejected(good.substr(0, good.find("end")), 5, "missing");
    check_rejected(good + "more\n", 6, "unexpected data after 'end'");
}

TEST_CASE("save_student rejects a student whose input size is not its observation's") {
    traad::SavedStudent s = example_student();
    s.observation.history = 1;
    std::ostringstream out;
    CHECK_THROWS_WITH_AS(traad::save_student(out, s), doctest::Contains("student.input_size()"), traad::InvalidArgument);
    CHECK(out.str().empty());
}

TEST_CASE("StudentController drives a ring with a loaded student, rebuilding its observation each step") {
    const traad::SavedStudent s = example_student();
    std::istringstream in(saved(s));
    const traad::SavedStudent loaded = traad::load_student(in);
    traad::RingScenario sc;
    sc.env.warmup_steps = 100;
    sc.env.horizon = 50;
    traad::RingEnv<> env(sc);
    traad::StudentController controller(env, loaded.student, loaded.observation);
    traad::StudentObservation check(loaded.observation);
    std::size_t matched = 0;
    const auto m = traad::run_episode(env, 4, [&](const traad::StepResult& r) {
        const double a = controller(r);
        if (env.steps() == 0) check.reset(env); else check.update(env);
        if (a == s.student.act(check.values())) ++matched;
        return a;
    });
    CHECK(m.steps == 50);
    CHECK(matched == 50);
    CHECK_THROWS_AS(traad::StudentController(env, loaded.student, traad::StudentObservationSettings{1}),
                    traad::InvalidArgument);
}
