// libFuzzer target: traad-sim's scenario file, initial-state CSV and --set parsing, through the
// tool itself. CMake compiles tools/traad_sim.cpp unchanged into this target with
// -Dmain=traad_sim_main (tests/fuzz/CMakeLists.txt), and each input is run as a command line:
//
//   input = SCENARIO [ "\n%%\n" CSV [ "\n%%\n" SETS ] ]
//   traad-sim <scratch>/scenario.txt [-i <scratch>/state.csv] -o <scratch>/out.csv [--set LINE]...
//
// SCENARIO is the scenario file, CSV (when present) the `id,x,v` file passed with -i, and every
// non-empty line of SETS one `--set KEY=VALUE`. Without a CSV the scenario's own `initial` is
// read (evenly_spaced, or a file name in the scratch directory).
//
// Properties: the tool returns one of its documented exit statuses (0, 1, 2, 3) — it catches its
// errors and names them; with 0 the output file is complete (a header, whole lines, no
// OUTPUT.partial left); with 3 (a failed run) there is no OUTPUT and OUTPUT.partial ends with the
// line `# incomplete: ...`. A crash, an escaped exception, a leak, an allocation above
// libFuzzer's -malloc_limit_mb or a sanitizer report is a finding.
//
// Inputs that only ask for a long simulation are rejected (return -1, kept out of the corpus):
// steps above kMaxSteps, evenly spaced vehicles in (kMaxVehicles, 10^6] (above 10^6 traad-sim
// refuses them itself, which is worth reaching), and an `initial` outside the scratch directory
// (a path with '/': /dev/zero would never end). docs/fuzzing.md.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "fuzz_support.hpp"

int traad_sim_main(int argc, char** argv);

namespace {

constexpr unsigned long long kMaxSteps = 100;
constexpr unsigned long long kMaxVehicles = 100;
constexpr std::string_view kSeparator = "\n%%\n";

std::string_view trim(std::string_view s) {
    const auto first = s.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) return {};
    return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

// A whole number as traad-sim's from_chars reads it (leading zeros included), if it fits in 19 digits.
bool whole(std::string_view s, unsigned long long& value) {
    while (s.size() > 1 && s.front() == '0') s.remove_prefix(1);
    if (s.empty() || s.size() > 19 || s.find_first_not_of("0123456789") != std::string_view::npos) return false;
    value = std::stoull(std::string(s));
    return true;
}

// False when `key = value` (as traad-sim reads it) asks for a long run or a file outside the scratch.
bool acceptable(std::string_view key, std::string_view value) {
    unsigned long long n = 0;
    if (key == "steps" && whole(value, n) && n > kMaxSteps) return false;
    if (key == "vehicles" && whole(value, n) && n > kMaxVehicles && n <= 1'000'000) return false;
    if (key == "initial" && value.find('/') != std::string_view::npos) return false;
    return true;
}

// The lines of `text`, each as traad-sim's scenario reader sees it (BOM, comments, trimming).
bool scan_scenario(std::string_view text) {
    std::size_t start = 0;
    for (bool first = true; start <= text.size(); first = false) {
        const std::size_t end = std::min(text.find('\n', start), text.size());
        std::string_view line = text.substr(start, end - start);
        start = end + 1;
        if (first && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
        line = trim(line.substr(0, line.find('#')));
        const auto eq = line.find('=');
        if (eq != std::string_view::npos && !acceptable(trim(line.substr(0, eq)), trim(line.substr(eq + 1))))
            return false;
        if (end == text.size()) break;
    }
    return true;
}

std::string read_all(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view input = traad_fuzz::text(data, size);
    std::string_view scenario = input, csv, sets;
    bool has_csv = false;
    if (const auto a = input.find(kSeparator); a != std::string_view::npos) {
        scenario = input.substr(0, a);
        csv = input.substr(a + kSeparator.size());
        has_csv = true;
        if (const auto b = csv.find(kSeparator); b != std::string_view::npos) {
            sets = csv.substr(b + kSeparator.size());
            csv = csv.substr(0, b);
        }
    }
    std::vector<std::string> set_lines;
    for (std::size_t start = 0; start < sets.size();) {
        const std::size_t end = std::min(sets.find('\n', start), sets.size());
        if (end > start) set_lines.emplace_back(sets.substr(start, end - start));
        start = end + 1;
    }
    if (!scan_scenario(scenario)) return -1;
    for (const auto& s : set_lines) {
        const auto eq = s.find('=');
        if (eq != std::string::npos && !acceptable(trim(std::string_view(s).substr(0, eq)),
                                                   trim(std::string_view(s).substr(eq + 1))))
            return -1;
    }

    std::error_code ec;
    for (const char* stale : {"state.csv", "out.csv", "out.csv.partial"})
        std::filesystem::remove(traad_fuzz::scratch() / stale, ec);
    std::vector<std::string> args{"traad-sim", traad_fuzz::write_file("scenario.txt", scenario)};
    if (has_csv) {
        args.emplace_back("-i");
        args.push_back(traad_fuzz::write_file("state.csv", csv));
    }
    args.emplace_back("-o");
    args.push_back((traad_fuzz::scratch() / "out.csv").string());
    for (const auto& s : set_lines) {
        args.emplace_back("--set");
        args.push_back(s);
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int status = traad_sim_main(static_cast<int>(args.size()), argv.data());
    if (status < 0 || status > 3) traad_fuzz::finding("traad-sim returned " + std::to_string(status) + ", not 0-3");
    const auto out = traad_fuzz::scratch() / "out.csv";
    const auto partial = traad_fuzz::scratch() / "out.csv.partial";
    if (status == 0) {  // a complete output, renamed into place
        const std::string text = read_all(out);
        if (std::filesystem::exists(partial) || !(text.starts_with("t,id,x,v,a\n") || text.starts_with("key,value\n")) ||
            text.back() != '\n')
            traad_fuzz::finding("traad-sim returned 0 without a complete output file");
    }
    if (status == 3) {  // the run failed: no OUTPUT, and OUTPUT.partial ends with the marker line
        const std::string text = read_all(partial);
        const auto last = text.rfind('\n', text.size() >= 2 ? text.size() - 2 : 0);
        if (std::filesystem::exists(out) || text.compare(last == std::string::npos ? 0 : last + 1, 14, "# incomplete: ") != 0)
            traad_fuzz::finding("traad-sim returned 3 without marking its output incomplete");
    }
    return 0;
}
