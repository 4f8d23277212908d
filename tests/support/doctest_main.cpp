// The single doctest main of the traad tests: compiled once (object library traad_doctest_main)
// and linked into every traad_tests_<family> executable.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
