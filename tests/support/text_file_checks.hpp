#pragma once
// Helpers for the tests of line-oriented text files (policy and student files): replace one
// line, and check that a loader rejects a text with an exception naming the line and a problem.

#include <doctest/doctest.h>

#include <cstddef>
#include <sstream>
#include <string>

namespace traad::test {

/// `text` with its 1-based line `line` replaced by `with`.
inline std::string replace_line(std::string text, std::size_t line, const std::string& with) {
    std::size_t begin = 0;
    for (std::size_t k = 1; k < line; ++k) begin = text.find('\n', begin) + 1;
    const std::size_t end = text.find('\n', begin);
    return text.replace(begin, end - begin, with);
}

/// `load(istream&)` must throw Error with `line()` == line and a message containing
/// "<kind> line <line>" and `words`.
template <class Error, class Load>
void check_rejected(Load&& load, const std::string& text, std::size_t line, const std::string& words,
                    const std::string& kind) {
    std::istringstream in(text);
    try {
        load(in);
        FAIL("accepted a bad file: " << words);
    } catch (const Error& e) {
        const std::string message = e.what();
        CAPTURE(message);
        CHECK(e.line() == line);
        CHECK(message.find(kind + " line " + std::to_string(line)) != std::string::npos);
        CHECK(message.find(words) != std::string::npos);
    }
}

}  // namespace traad::test
