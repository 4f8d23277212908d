# python/: the `traad` Python package — the pybind11 extension `traad._traad` (src/) and the
# pure-Python layer (traad/*.py: Gymnasium-style environments, spaces, rendering).
#
#   <build>/python/traad/   the importable package: the extension and copies of traad/*.py
#                           (PYTHONPATH=<build>/python python3 -c "import traad")
#   CTest python_tests      pytest on tests/python/ (label python)
#
# Needs Debian's pybind11-dev, python3-dev and numpy (python3-numpy); `make test` installs them.
# Without them the package is not built and python_tests is registered as skipped, loudly.
# The interpreter is Debian's /usr/bin/python3 when present (the one its numpy belongs to).
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "traad: pybind11 or the Python 3 headers not found; the Python package is not built")
  if(TRAAD_BUILD_TESTS)
    add_test(NAME python_tests COMMAND sh -c "echo 'SKIP: the traad Python package was not built (needs pybind11-dev, python3-dev: scripts/install-deps.sh)'; exit 77")
    set_tests_properties(python_tests PROPERTIES SKIP_RETURN_CODE 77 LABELS python)
  endif()
  return()
endif()

# NO_EXTRAS: no link-time optimisation or stripping, which would double the build time.
pybind11_add_module(traad_python MODULE NO_EXTRAS src/module.cpp src/envs.cpp src/simulation.cpp)
target_link_libraries(traad_python PRIVATE traad::traad)
if(TARGET traad_project_warnings)
  target_link_libraries(traad_python PRIVATE traad_project_warnings)
endif()
if(TRAAD_NATIVE)  # the module for this machine only (docs/python.md, "Speed from Python")
  target_compile_options(traad_python PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-march=native>)
endif()
set_target_properties(traad_python PROPERTIES
  OUTPUT_NAME _traad
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/python/traad")

file(GLOB _traad_python_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/traad/*.py")
foreach(_file IN LISTS _traad_python_sources)
  get_filename_component(_name "${_file}" NAME)
  configure_file("${_file}" "${PROJECT_BINARY_DIR}/python/traad/${_name}" COPYONLY)
endforeach()

if(TRAAD_BUILD_TESTS)
  add_test(NAME python_tests
    COMMAND "${Python3_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${PROJECT_SOURCE_DIR}/tests/python")
  set(_traad_python_env "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  if(TARGET traad-sim)  # tests/python/test_scenario.py runs it
    list(APPEND _traad_python_env "TRAAD_SIM=$<TARGET_FILE:traad-sim>")
  endif()
  set_tests_properties(python_tests PROPERTIES
    ENVIRONMENT "${_traad_python_env}"
    SKIP_RETURN_CODE 77 LABELS python TIMEOUT 600)
endif()
