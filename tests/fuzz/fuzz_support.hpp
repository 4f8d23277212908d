#pragma once
// Helpers shared by the libFuzzer targets of tests/fuzz/ (docs/fuzzing.md).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include <unistd.h>

namespace traad_fuzz {

inline std::string_view text(const std::uint8_t* data, std::size_t size) {
    return {reinterpret_cast<const char*>(data), size};
}

/// A finding that is not a crash (a broken round trip, an unexpected exception type): print
/// it and abort, which libFuzzer reports with the input that caused it.
[[noreturn]] inline void finding(const std::string& what) {
    std::fprintf(stderr, "traad fuzz finding: %s\n", what.c_str());
    std::fflush(stderr);
    std::abort();
}

/// Runs `read`: true if it returned, false if it threw `Error` (the reader refused the input).
/// Any other exception is a finding: a reader's bad input must come out as its own error.
template <class Error, class Read>
bool refuses_only_with(const char* reader, Read&& read) {
    try {
        read();
        return true;
    } catch (const Error&) {
        return false;
    } catch (const std::exception& e) {
        finding(std::string(reader) + " threw something other than its error type: " + e.what());
    }
}

/// Runs `f`, which must not throw at all (what a reader accepted must be usable).
template <class F>
void must_succeed(const char* what, F&& f) {
    try {
        f();
    } catch (const std::exception& e) {
        finding(std::string(what) + " failed: " + e.what());
    }
}

/// This process's own scratch directory, for readers that take a path: $TMPDIR/traad-fuzz-<pid>.
/// libFuzzer ends the process with _Exit, so nothing removes it; run_fuzzer.cmake points TMPDIR
/// into the test's work directory, which the next run clears.
inline const std::filesystem::path& scratch() {
    static const std::filesystem::path dir = [] {
        const auto d = std::filesystem::temp_directory_path() / ("traad-fuzz-" + std::to_string(::getpid()));
        std::filesystem::create_directories(d);
        return d;
    }();
    return dir;
}

/// Writes `content` to scratch()/name and returns the path.
inline std::string write_file(const std::string& name, std::string_view content) {
    const std::string path = (scratch() / name).string();
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    if (!out) finding("cannot write the scratch file " + path);
    return path;
}

}  // namespace traad_fuzz
