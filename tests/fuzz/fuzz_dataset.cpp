// libFuzzer target: traad::read_dataset (io/dataset.hpp) on arbitrary bytes.
//
// Properties: read_dataset either throws DatasetError or returns rows that DatasetWriter
// accepts (the writer refuses only what the reader refuses), and whose written text reads back
// and writes again to the same text (the round trip is exact). Anything else (another
// exception, a crash, a leak, a huge allocation, a sanitizer report) is a finding. docs/fuzzing.md.

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include <traad/io/dataset.hpp>

#include "fuzz_support.hpp"

namespace {

std::string write(const traad::Dataset& d) {
    std::ostringstream out;
    traad::DatasetWriter writer(out, d.vehicles, d.observation_size);
    for (const auto& row : d.rows) writer.write(row);
    return out.str();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::istringstream in{std::string(traad_fuzz::text(data, size))};
    traad::Dataset d;
    if (!traad_fuzz::refuses_only_with<traad::DatasetError>("read_dataset", [&] { d = traad::read_dataset(in); }))
        return 0;
    traad_fuzz::must_succeed("writing and reading back a dataset that was read", [&] {
        const std::string first = write(d);
        std::istringstream again(first);
        const traad::Dataset e = traad::read_dataset(again);
        if (e.vehicles != d.vehicles || e.observation_size != d.observation_size || e.rows.size() != d.rows.size())
            traad_fuzz::finding("the dataset read back has other sizes");
        if (write(e) != first) traad_fuzz::finding("write(read(write(d))) differs from write(d)");
    });
    return 0;
}
