// libFuzzer target: traad::CheckpointReader (rl/checkpoint.hpp) on arbitrary bytes.
//
// The reader takes a path, so the bytes go to a scratch file. A learner asks for its entries by
// name and size; here every entry line the input names is asked for as a number, as a vector
// (of the size the line declares, when that is a small integer, and of size 1), as a generator
// state and as an Adam state. Properties: the constructor and every lookup either succeed or
// throw CheckpointError; anything else (another exception, a crash, a leak, a huge allocation, a
// sanitizer report) is a finding. docs/fuzzing.md.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <traad/rl/checkpoint.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string bytes(traad_fuzz::text(data, size));
    const std::string path = traad_fuzz::write_file("checkpoint.txt", bytes);
    std::optional<traad::CheckpointReader> read;
    if (!traad_fuzz::refuses_only_with<traad::CheckpointError>("CheckpointReader", [&] { read.emplace(path); })) return 0;
    const traad::CheckpointReader& reader = *read;
    const auto lookup = [](const char* what, auto&& f) { traad_fuzz::refuses_only_with<traad::CheckpointError>(what, f); };

    std::istringstream lines(bytes);
    std::string line;
    std::getline(lines, line);  // the magic line
    while (std::getline(lines, line) && line != "end") {
        std::istringstream fields(line);
        std::string kind, name, count;
        fields >> kind >> name >> count;
        lookup("CheckpointReader::number", [&] { (void)reader.number(name); });
        lookup("CheckpointReader::vector", [&] { (void)reader.vector(name, 1); });
        // The declared size when it is small: a learner asks for its own size, never a huge one.
        std::size_t n = 0;
        if (!count.empty() && count.size() <= 4 && count.find_first_not_of("0123456789") == std::string::npos)
            n = std::stoul(count);
        lookup("CheckpointReader::values", [&] { (void)reader.values(name, n); });
        lookup("CheckpointReader::rng", [&] {
            traad::EnvRandom rng(1);
            reader.rng(name, rng);
            (void)rng.normal();
        });
        if (n >= 1 && name.size() > 2 && name.compare(name.size() - 2, 2, "_m") == 0) {
            const std::string stem = name.substr(0, name.size() - 2);
            lookup("read_adam", [&] {
                const traad::Adam like(n);
                (void)traad::read_adam(reader, stem, like);
            });
        }
    }
    return 0;
}
