# traad tests.
#
#   tests/<family>/**.test.cpp  -> one executable traad_tests_<family> per folder, one CTest
#                                  entry of the same name (or one per test case with
#                                  TRAAD_TEST_DISCOVERY=ON). Folders are found by glob with
#                                  CONFIGURE_DEPENDS: a new file or folder needs no CMake edit.
#   tests/support/doctest_main.cpp  the one doctest main, compiled once (object library).
#   tests/headers/              one translation unit per public umbrella header, the header first
#                               (self-contained); not part of the unity build.
#   tests/support/*.hpp         shared helpers: #include "support/x.hpp" or "x.hpp".
#   TRAAD_TESTS_DIR             defined in every family: this folder, where committed golden files
#                               are read (tests/sumo/golden/ by tests/sumo_golden/, tests/peers/golden/).
#   A folder named cvodes, or a test file whose name contains "cvodes", links traad::cvodes
#   (skipped when traad::cvodes is not available).
#   consumer_find_package / consumer_add_subdirectory  build tests/consumer/ against an
#                                  installed traad and against traad as a subdirectory.
find_package(doctest 2.4 REQUIRED CONFIG)
if(TRAAD_TEST_DISCOVERY)
  include(doctest)
endif()

add_library(traad_doctest_main OBJECT support/doctest_main.cpp)
target_link_libraries(traad_doctest_main PUBLIC
  doctest::doctest traad_project_warnings traad_project_sanitize traad_project_test_optimization)
# Every assertion one function call instead of an inline try/ResultBuilder block: 6-12 % less
# compile time per test file. An exception inside an asserted expression then fails the whole
# test case (doctest reports it there) instead of only that assertion.
target_compile_definitions(traad_doctest_main PUBLIC DOCTEST_CONFIG_SUPER_FAST_ASSERTS)

# ---------------------------------------------------------------------------------------------
# Collect the families
# ---------------------------------------------------------------------------------------------
file(GLOB_RECURSE _traad_test_sources CONFIGURE_DEPENDS
  RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}"
  "${CMAKE_CURRENT_SOURCE_DIR}/*.test.cpp")

set(_traad_families "")
foreach(_rel IN LISTS _traad_test_sources)
  if(NOT _rel MATCHES "^([^/]+)/")
    message(WARNING "traad: tests/${_rel} is not inside a family folder; ignored")
    continue()
  endif()
  set(_folder "${CMAKE_MATCH_1}")
  if(_folder MATCHES "^(support|consumer|consumer_subdir)$")
    continue()
  endif()
  string(MAKE_C_IDENTIFIER "${_folder}" _family)
  list(APPEND _traad_families "${_family}")
  list(APPEND _traad_family_sources_${_family} "${CMAKE_CURRENT_SOURCE_DIR}/${_rel}")
  if(_folder STREQUAL "cvodes" OR _rel MATCHES "cvodes[^/]*$")
    set(_traad_family_cvodes_${_family} ON)
  endif()
endforeach()
list(REMOVE_DUPLICATES _traad_families)

# ---------------------------------------------------------------------------------------------
# One executable per family
# ---------------------------------------------------------------------------------------------
foreach(_family IN LISTS _traad_families)
  set(_target traad_tests_${_family})
  set(_libs traad::traad)
  if(_traad_family_cvodes_${_family})
    if(NOT TARGET traad::cvodes)
      message(STATUS "traad: skipping tests of ${_family} (needs traad::cvodes)")
      continue()
    endif()
    set(_libs traad::cvodes)
  endif()

  add_executable(${_target} ${_traad_family_sources_${_family}})
  # tests/headers/: each public umbrella header first in a translation unit of its own, so never
  # batched (a unity file would compile them after one another and hide a missing include).
  if(TRAAD_TEST_UNITY_BATCH GREATER 0 AND NOT _family STREQUAL "headers")
    set_target_properties(${_target} PROPERTIES
      UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE ${TRAAD_TEST_UNITY_BATCH})
  endif()
  target_link_libraries(${_target} PRIVATE
    traad_doctest_main ${_libs} doctest::doctest traad_project_warnings traad_project_sanitize
    traad_project_test_optimization traad_project_instances)
  target_include_directories(${_target} PRIVATE
    "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/support")
  # Committed data (golden files) is read from the source tree: TRAAD_TESTS_DIR "/sumo/golden/…".
  target_compile_definitions(${_target} PRIVATE TRAAD_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

  if(TRAAD_TEST_DISCOVERY)
    set(_props LABELS unit TIMEOUT 600)
    if(TRAAD_SANITIZE)
      # doctest.cmake flattens PROPERTIES into one list, so ENVIRONMENT can carry one
      # variable only: the UBSan one (ASan's defaults are fine).
      list(APPEND _props ENVIRONMENT "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
    endif()
    doctest_discover_tests(${_target}
      TEST_PREFIX "${_family}/"
      EXTRA_ARGS --no-intro=true
      WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}"
      PROPERTIES ${_props})
  else()
    add_test(NAME ${_target} COMMAND ${_target} --no-intro=true
      WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
    set_tests_properties(${_target} PROPERTIES LABELS unit TIMEOUT 600)
    if(TRAAD_SANITIZE)
      set_tests_properties(${_target} PROPERTIES ENVIRONMENT "${TRAAD_SANITIZE_TEST_ENV}")
    endif()
  endif()
endforeach()

# ---------------------------------------------------------------------------------------------
# Consumer projects (tests/consumer/run_consumer_test.cmake does the steps)
# ---------------------------------------------------------------------------------------------
set(_traad_consumer_args
  "-DGENERATOR=${CMAKE_GENERATOR}"
  "-DMAKE_PROGRAM=${CMAKE_MAKE_PROGRAM}"
  "-DCXX_COMPILER=${CMAKE_CXX_COMPILER}"
  "-DCOMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}"
  "-DBUILD_TYPE=$<CONFIG>"
  "-DWITH_CVODES=${TRAAD_WITH_CVODES}")

if(TRAAD_INSTALL)
  add_test(NAME consumer_find_package
    COMMAND "${CMAKE_COMMAND}" ${_traad_consumer_args}
      -DMODE=find_package
      "-DTRAAD_BUILD_DIR=${PROJECT_BINARY_DIR}"
      "-DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer"
      "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_find_package"
      -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake")
  set_tests_properties(consumer_find_package PROPERTIES LABELS consumer TIMEOUT 300)
  # The headers-only install of README: a fresh tree configured without tests and examples
  # (the tools left on) and installed without building anything; the consumer is configured
  # against it (find_package), not built (consumer_find_package compiles against the same headers).
  add_test(NAME consumer_find_package_unbuilt
    COMMAND "${CMAKE_COMMAND}" ${_traad_consumer_args} -DWITH_CVODES=OFF -DCONFIGURE_ONLY=ON
      -DMODE=find_package
      "-DTRAAD_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      "-DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer"
      "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_find_package_unbuilt"
      -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake")
  set_tests_properties(consumer_find_package_unbuilt PROPERTIES LABELS consumer TIMEOUT 300)
endif()

add_test(NAME consumer_add_subdirectory
  COMMAND "${CMAKE_COMMAND}" ${_traad_consumer_args}
    -DMODE=add_subdirectory
    "-DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer_subdir"
    "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_add_subdirectory"
    -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake")
set_tests_properties(consumer_add_subdirectory PROPERTIES LABELS consumer TIMEOUT 300)

# ---------------------------------------------------------------------------------------------
# Wrong pairings fail to compile, at traad::step, naming the concept (tests/compile_fail/,
# label compile_fail; sim/concepts.hpp). GCC says "required for the satisfaction of 'C<…>'",
# Clang "because 'C<…>' evaluated to false"; a file that compiles, or fails for another reason,
# does not match.
# ---------------------------------------------------------------------------------------------
foreach(_case map_model_with_ode_integrator:IntegratorFor analytic_policy_with_rk4:JacobianPolicyFor)
  string(REPLACE ":" ";" _pair "${_case}")
  list(GET _pair 0 _file)
  list(GET _pair 1 _concept)
  add_test(NAME compile_fail_${_file}
    COMMAND "${CMAKE_CXX_COMPILER}" -std=c++20 -fsyntax-only "-I${PROJECT_SOURCE_DIR}/include"
      "-I$<JOIN:$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>,;-I>"
      "${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/${_file}.cpp"
    COMMAND_EXPAND_LISTS)
  set_tests_properties(compile_fail_${_file} PROPERTIES LABELS compile_fail
    PASS_REGULAR_EXPRESSION "(satisfaction of|because) [^ ]*${_concept}<")
endforeach()

# ---------------------------------------------------------------------------------------------
# PyTorch agreement (bench/torch_agreement.py): after traad_tests_peers has written the state and
# Jacobian, PyTorch autograd must reproduce them; skipped (exit 77) where python3-torch is absent.
# ---------------------------------------------------------------------------------------------
if(TARGET traad_tests_peers AND NOT TRAAD_TEST_DISCOVERY)
  find_program(TRAAD_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(TRAAD_PYTHON3)
    set_tests_properties(traad_tests_peers PROPERTIES FIXTURES_SETUP peers_export)
    add_test(NAME peers_torch_agreement
      COMMAND "${TRAAD_PYTHON3}" "${PROJECT_SOURCE_DIR}/bench/torch_agreement.py" "${CMAKE_CURRENT_BINARY_DIR}")
    set_tests_properties(peers_torch_agreement PROPERTIES
      FIXTURES_REQUIRED peers_export SKIP_RETURN_CODE 77 LABELS peers TIMEOUT 300)
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# traad-sim (tests/traad_sim/, label traad_sim) and agreement with SUMO (tests/sumo/, label sumo,
# skipped without SUMO): CTest runs the command-line simulator. Neither folder holds *.test.cpp,
# so neither is a doctest family.
# ---------------------------------------------------------------------------------------------
# A test that needs python3 where python3 is missing is registered all the same: it prints why
# and exits 77, which CTest reports as skipped, so it is never silently absent.
#   traad_add_python_skip(<test name> "<what it checks>" [<more test properties>...])
function(traad_add_python_skip name what)
  add_test(NAME ${name} COMMAND sh -c "echo 'SKIP: python3 not found; ${what} needs it'; exit 77")
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 ${ARGN})
endfunction()

if(TARGET traad-sim)
  add_subdirectory(traad_sim)
  add_subdirectory(sumo)
endif()

# traad-evaluate (tests/traad_evaluate/, label traad_evaluate): its JSON and its bad-input errors.
if(TARGET traad-evaluate)
  add_subdirectory(traad_evaluate)
endif()

# MPI (tests/mpi/, label mpi; only with traad::mpi): traad-sweep and the data-parallel learner
# under mpirun -n 2 (docs/mpi.md).
if(TARGET traad::mpi)
  add_subdirectory(mpi)
endif()

# Fuzzing (tests/fuzz/, label fuzz; docs/fuzzing.md): libFuzzer targets for the policy, student,
# dataset and checkpoint readers and traad-sim's input, built with clang++-14 beside the main
# build, each run for a few seconds on the committed seeds; skipped (exit 77) without libFuzzer.
add_subdirectory(fuzz)
