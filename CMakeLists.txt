# traad — header-only C++20 library for differentiable microscopic traffic simulation.
#
# Targets for consumers
#   traad::traad   INTERFACE: include/, C++20, Eigen3::Eigen.
#   traad::cvodes  INTERFACE: traad::traad + SUNDIALS CVODES (only when TRAAD_WITH_CVODES).
#   traad::mpi     INTERFACE: traad::traad + MPI (only when TRAAD_WITH_MPI): include/traad/mpi/.
#
# Options (defaults in brackets)
#   TRAAD_BUILD_TESTS      [top level]  doctest executables tests/<family>/ + consumer tests
#   TRAAD_BUILD_EXAMPLES   [top level]  examples/*.cpp, each with a CTest smoke test (--smoke)
#   TRAAD_BUILD_BENCHMARKS [OFF]        bench/*.cpp against Google Benchmark
#   TRAAD_BUILD_TOOLS      [top level]  tools/: the traad-sim command-line simulator (installed)
#   TRAAD_BUILD_PYTHON     [top level]  python/: the `traad` Python package (pybind11), its pytest suite
#   TRAAD_WITH_CVODES      [ON if SUNDIALS is found]  define traad::cvodes
#   TRAAD_WITH_MPI         [ON if MPI is found]       define traad::mpi, traad-sweep, the mpi tests
#   TRAAD_SANITIZE         [OFF]        ASan + UBSan on tests and examples
#   TRAAD_NATIVE           [OFF]        -march=native on benchmarks and the Python module
#   TRAAD_WERROR           [top level]  -Werror on project-built targets
#   TRAAD_TEST_DISCOVERY   [OFF]        one CTest entry per doctest case instead of per executable
#   TRAAD_TEST_OPTIMIZATION [-Og]       optimisation flag of the test programs
#   TRAAD_TEST_UNITY_BATCH [4]          test files per unity translation unit (0: one per file)
#   TRAAD_INSTALL          [top level]  install rules and package config
#   TRAAD_USE_CCACHE       [ON]         ccache as compiler launcher when found (top level only)
#
# Warnings, sanitizers and -march=native go through private helper targets; nothing of that
# reaches a consumer of traad::traad.
cmake_minimum_required(VERSION 3.21)

project(traad
  VERSION 0.1.0
  DESCRIPTION "Header-only C++20 library for differentiable microscopic traffic simulation"
  LANGUAGES CXX)

include(GNUInstallDirs)

# ---------------------------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------------------------
option(TRAAD_BUILD_TESTS "Build the traad tests" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_BUILD_EXAMPLES "Build the traad examples (and their smoke tests)" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_BUILD_BENCHMARKS "Build the traad benchmarks (needs Google Benchmark)" OFF)
option(TRAAD_BUILD_TOOLS "Build the traad-sim command-line simulator" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_BUILD_PYTHON "Build the traad Python package (python/; needs pybind11)" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_SANITIZE "Build tests and examples with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(TRAAD_NATIVE "Compile benchmarks with -march=native" OFF)
option(TRAAD_WERROR "Treat warnings as errors in traad's own tests, examples and benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_TEST_DISCOVERY "Register every doctest test case as its own CTest test" OFF)
option(TRAAD_INSTALL "Generate install rules and the traad package config" ${PROJECT_IS_TOP_LEVEL})
option(TRAAD_USE_CCACHE "Use ccache as compiler launcher when it is found" ON)
# The test programs' optimisation level, after the build type's flags (the last -O wins). -Og
# keeps the suite's build about 40 % cheaper than -O2 (the Jacobian tests instantiate every
# model x road x policy, and GCC's -O2 inlining of the dual arithmetic is most of their compile
# time) at a run-time cost of about 1.3x; examples, tools and the Python module keep the build
# type's flags. Empty: the build type's flags. Ignored with TRAAD_SANITIZE (its -O1 applies).
set(TRAAD_TEST_OPTIMIZATION "-Og" CACHE STRING "Optimisation flag of the test programs (empty: the build type's)")
# The test files of one family compile this many at a time as one translation unit (CMake's unity
# build): they share the parse of Eigen, doctest and traad and most instantiations, which saves
# about a third of the suite's compile time. 0: each file alone (what an edit-compile loop on
# one test file may prefer).
set(TRAAD_TEST_UNITY_BATCH 4 CACHE STRING "Test files per unity translation unit (0: no unity build)")

if(PROJECT_IS_TOP_LEVEL)
  if(TRAAD_USE_CCACHE AND NOT DEFINED CMAKE_CXX_COMPILER_LAUNCHER)
    find_program(TRAAD_CCACHE_PROGRAM ccache)
    mark_as_advanced(TRAAD_CCACHE_PROGRAM)
    if(TRAAD_CCACHE_PROGRAM)
      set(CMAKE_CXX_COMPILER_LAUNCHER "${TRAAD_CCACHE_PROGRAM}")
    endif()
  endif()
  # traad's own targets build as standard C++20 (-std=c++20, not gnu++20); consumers choose.
  if(NOT DEFINED CMAKE_CXX_EXTENSIONS)
    set(CMAKE_CXX_EXTENSIONS OFF)
  endif()
  if(NOT DEFINED CMAKE_EXPORT_COMPILE_COMMANDS)
    set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# traad::traad
# ---------------------------------------------------------------------------------------------
if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
endif()

add_library(traad INTERFACE)
add_library(traad::traad ALIAS traad)
set_target_properties(traad PROPERTIES EXPORT_NAME traad)
target_compile_features(traad INTERFACE cxx_std_20)
target_include_directories(traad INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(traad INTERFACE Eigen3::Eigen)

# ---------------------------------------------------------------------------------------------
# traad::cvodes (SUNDIALS CVODES; Debian's 6.4.1 provides SUNDIALS::cvodes and
# SUNDIALS::nvecserial — libsundials_cvodes already contains the dense/band/GMRES solvers —
# and SUNDIALS::sunlinsolklu, linked when present)
# ---------------------------------------------------------------------------------------------
if(NOT DEFINED TRAAD_WITH_CVODES OR TRAAD_WITH_CVODES)
  if(NOT TARGET SUNDIALS::cvodes)
    find_package(SUNDIALS CONFIG QUIET)
  endif()
endif()
set(_traad_have_sundials OFF)
if(TARGET SUNDIALS::cvodes AND TARGET SUNDIALS::nvecserial)
  set(_traad_have_sundials ON)
endif()
option(TRAAD_WITH_CVODES "Provide traad::cvodes (needs SUNDIALS CVODES)" ${_traad_have_sundials})
set(TRAAD_CVODES_KLU OFF)

if(TRAAD_WITH_CVODES)
  if(NOT _traad_have_sundials)
    message(FATAL_ERROR
      "traad: TRAAD_WITH_CVODES is ON but SUNDIALS (targets SUNDIALS::cvodes and "
      "SUNDIALS::nvecserial) was not found. Install libsundials-dev, point SUNDIALS_DIR at "
      "its cmake config, or configure with -DTRAAD_WITH_CVODES=OFF.")
  endif()
  add_library(traad_cvodes INTERFACE)
  add_library(traad::cvodes ALIAS traad_cvodes)
  set_target_properties(traad_cvodes PROPERTIES EXPORT_NAME cvodes)
  target_link_libraries(traad_cvodes INTERFACE traad SUNDIALS::cvodes SUNDIALS::nvecserial)
  # The sparse KLU linear solver (CvodesLinearSolver::klu) when this SUNDIALS has it (Debian's does).
  if(TARGET SUNDIALS::sunlinsolklu)
    set(TRAAD_CVODES_KLU ON)
    target_link_libraries(traad_cvodes INTERFACE SUNDIALS::sunlinsolklu)
    target_compile_definitions(traad_cvodes INTERFACE TRAAD_CVODES_HAVE_KLU)
  endif()
  if(DEFINED SUNDIALS_VERSION)
    message(STATUS "traad: traad::cvodes enabled (SUNDIALS ${SUNDIALS_VERSION})")
  endif()
else()
  message(STATUS "traad: traad::cvodes disabled (SUNDIALS not found or TRAAD_WITH_CVODES=OFF)")
endif()

# ---------------------------------------------------------------------------------------------
# traad::mpi (MPI, e.g. Debian's OpenMPI: libopenmpi-dev, openmpi-bin; docs/mpi.md): the
# data-parallel learners' reducer (include/traad/mpi/) and, with the tools, traad-sweep.
# ---------------------------------------------------------------------------------------------
if(NOT DEFINED TRAAD_WITH_MPI OR TRAAD_WITH_MPI)
  if(NOT TARGET MPI::MPI_CXX)
    find_package(MPI QUIET COMPONENTS CXX)
  endif()
endif()
set(_traad_have_mpi OFF)
if(TARGET MPI::MPI_CXX)
  set(_traad_have_mpi ON)
endif()
option(TRAAD_WITH_MPI "Provide traad::mpi (needs MPI's C++ compiler wrapper libraries)" ${_traad_have_mpi})
if(TRAAD_WITH_MPI)
  if(NOT _traad_have_mpi)
    message(FATAL_ERROR
      "traad: TRAAD_WITH_MPI is ON but MPI (target MPI::MPI_CXX) was not found. Install "
      "libopenmpi-dev and openmpi-bin, or configure with -DTRAAD_WITH_MPI=OFF.")
  endif()
  add_library(traad_mpi INTERFACE)
  add_library(traad::mpi ALIAS traad_mpi)
  set_target_properties(traad_mpi PROPERTIES EXPORT_NAME mpi)
  target_link_libraries(traad_mpi INTERFACE traad MPI::MPI_CXX)
  message(STATUS "traad: traad::mpi enabled (MPI ${MPI_CXX_VERSION}, ${MPIEXEC_EXECUTABLE})")
else()
  message(STATUS "traad: traad::mpi disabled (MPI not found or TRAAD_WITH_MPI=OFF)")
endif()

# ---------------------------------------------------------------------------------------------
# Private helper targets for what traad builds itself (never installed or exported)
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_TESTS OR TRAAD_BUILD_EXAMPLES OR TRAAD_BUILD_BENCHMARKS OR TRAAD_BUILD_TOOLS)
  add_library(traad_project_warnings INTERFACE)
  target_compile_options(traad_project_warnings INTERFACE
    $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra -Wpedantic>
    $<$<AND:$<CXX_COMPILER_ID:GNU,Clang,AppleClang>,$<BOOL:${TRAAD_WERROR}>>:-Werror>
    $<$<CXX_COMPILER_ID:MSVC>:/W4 /permissive->
    $<$<AND:$<CXX_COMPILER_ID:MSVC>,$<BOOL:${TRAAD_WERROR}>>:/WX>)

  add_library(traad_project_sanitize INTERFACE)
  if(TRAAD_SANITIZE)
    set(_traad_sanitize_flags
      -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_compile_options(traad_project_sanitize INTERFACE ${_traad_sanitize_flags})
    target_link_options(traad_project_sanitize INTERFACE ${_traad_sanitize_flags})
    # Environment for every sanitized test (CTest ENVIRONMENT list).
    set(TRAAD_SANITIZE_TEST_ENV
      "ASAN_OPTIONS=abort_on_error=0:detect_stack_use_after_return=1:strict_init_order=1"
      "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  endif()

  add_library(traad_project_test_optimization INTERFACE)
  if(TRAAD_TEST_OPTIMIZATION AND NOT TRAAD_SANITIZE)
    target_compile_options(traad_project_test_optimization INTERFACE
      $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:${TRAAD_TEST_OPTIMIZATION}>)
  endif()

  # src/instances.cpp: what the tests, examples and tools instantiate once instead of in every
  # translation unit (traad::Mlp's passes); they compile with TRAAD_EXTERN_TEMPLATES. Not for the
  # benchmarks (their own -march) nor the Python module (it does not use the networks).
  add_library(traad_project_instances OBJECT "${PROJECT_SOURCE_DIR}/src/instances.cpp")
  target_link_libraries(traad_project_instances PUBLIC traad::traad)
  target_link_libraries(traad_project_instances PRIVATE traad_project_warnings traad_project_sanitize)
  target_compile_definitions(traad_project_instances PUBLIC TRAAD_EXTERN_TEMPLATES)

  add_library(traad_project_native INTERFACE)
  if(TRAAD_NATIVE)
    target_compile_options(traad_project_native INTERFACE
      $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-march=native>)
  endif()
endif()

if(TRAAD_BUILD_TESTS OR TRAAD_BUILD_EXAMPLES)
  enable_testing()
endif()

# ---------------------------------------------------------------------------------------------
# Tools (tools/CMakeLists.txt): traad-sim, installed with the package. Before the tests, which
# run it (tests/traad_sim/, tests/sumo/).
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_TOOLS)
  add_subdirectory(tools)
endif()

# ---------------------------------------------------------------------------------------------
# The Python package (python/CMakeLists.txt): skipped, and said so, without pybind11.
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# ---------------------------------------------------------------------------------------------
# Tests (tests/CMakeLists.txt)
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_TESTS)
  add_subdirectory(tests)
endif()

# ---------------------------------------------------------------------------------------------
# Examples: examples/<name>.cpp -> executable <name> in <build>/examples/, plus the CTest
# smoke test example_<name> (runs `<name> --smoke` in a fresh scratch directory).
# Names containing "sensitivity" or "cvodes" link traad::cvodes (skipped without it).
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_EXAMPLES)
  file(GLOB _traad_example_sources CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/examples/*.cpp")
  foreach(_src IN LISTS _traad_example_sources)
    get_filename_component(_name "${_src}" NAME_WE)
    set(_libs traad::traad)
    if(_name MATCHES "sensitivity|cvodes")
      if(NOT TARGET traad::cvodes)
        message(STATUS "traad: skipping example ${_name} (needs traad::cvodes)")
        continue()
      endif()
      set(_libs traad::cvodes)
    endif()
    add_executable(${_name} "${_src}")
    target_link_libraries(${_name} PRIVATE ${_libs} traad_project_warnings traad_project_sanitize
      traad_project_instances)
    set_target_properties(${_name} PROPERTIES
      RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/examples")
    add_test(NAME example_${_name}
      COMMAND "${CMAKE_COMMAND}"
        "-DEXECUTABLE=$<TARGET_FILE:${_name}>"
        "-DWORK_DIR=${PROJECT_BINARY_DIR}/examples/smoke/${_name}"
        -P "${PROJECT_SOURCE_DIR}/cmake/run_example_smoke.cmake")
    set_tests_properties(example_${_name} PROPERTIES LABELS example TIMEOUT 600)
    if(TRAAD_SANITIZE)
      set_tests_properties(example_${_name} PROPERTIES ENVIRONMENT "${TRAAD_SANITIZE_TEST_ENV}")
    endif()
  endforeach()
  # ring_bptt's second environment type: desired_velocity at a fraction of the equilibrium speed
  # plus the speed-spread term (objectives/weighted_sum.hpp).
  add_test(NAME example_ring_bptt_spread
    COMMAND "${CMAKE_COMMAND}"
      "-DEXECUTABLE=$<TARGET_FILE:ring_bptt>"
      "-DWORK_DIR=${PROJECT_BINARY_DIR}/examples/smoke/ring_bptt_spread"
      "-DARGS=--smoke --spread-weight 0.5 --target-fraction 0.7"
      -P "${PROJECT_SOURCE_DIR}/cmake/run_example_smoke.cmake")
  set_tests_properties(example_ring_bptt_spread PROPERTIES LABELS example TIMEOUT 600)
  if(TRAAD_SANITIZE)
    set_tests_properties(example_ring_bptt_spread PROPERTIES ENVIRONMENT "${TRAAD_SANITIZE_TEST_ENV}")
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# Benchmarks: bench/<name>.cpp -> target bench_<name>, program <build>/bench/<name>.
# ---------------------------------------------------------------------------------------------
if(TRAAD_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED CONFIG)
  file(GLOB _traad_bench_sources CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/bench/*.cpp")
  foreach(_src IN LISTS _traad_bench_sources)
    get_filename_component(_name "${_src}" NAME_WE)
    string(REGEX REPLACE "^bench_" "" _stem "${_name}")
    set(_target bench_${_stem})
    set(_libs traad::traad)
    if(_name MATCHES "sensitivity|cvodes")
      if(NOT TARGET traad::cvodes)
        message(STATUS "traad: skipping benchmark ${_name} (needs traad::cvodes)")
        continue()
      endif()
      set(_libs traad::cvodes)
    endif()
    add_executable(${_target} "${_src}")
    target_link_libraries(${_target} PRIVATE
      ${_libs} benchmark::benchmark traad_project_warnings traad_project_native)
    set_target_properties(${_target} PROPERTIES
      OUTPUT_NAME "${_name}"
      RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bench")
    if(_name STREQUAL "forward_throughput")
      # The Krauss step (models/krauss.hpp) vectorises with GCC only when sqrt need not set errno
      # and a float-to-integer conversion may not trap; both are true of traad's inputs (the
      # discriminant is clamped at 0, the conversions are clamped to ±2^52). Only this target:
      # the library's users choose their own flags, and the other benchmarks keep the defaults.
      target_compile_options(${_target} PRIVATE
        $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno -fno-trapping-math>)
    endif()
    if(_name STREQUAL "training_throughput" AND TRAAD_NATIVE)
      # GCC 12 reports false (maybe-)uninitialized warnings inside its own avx512fintrin.h when Eigen's
      # matrix products (the networks) are compiled for AVX-512; the warning is about the
      # intrinsic's masked-off lanes, not traad's or Eigen's values. Source options come after the
      # target's warning flags on the command line, so these win.
      set_source_files_properties("${_src}" PROPERTIES COMPILE_OPTIONS
        "$<$<CXX_COMPILER_ID:GNU>:-Wno-uninitialized;-Wno-maybe-uninitialized>")
    endif()
  endforeach()
endif()

# ---------------------------------------------------------------------------------------------
# Install and package config: find_package(traad [COMPONENTS cvodes])
# ---------------------------------------------------------------------------------------------
if(TRAAD_INSTALL)
  include(CMakePackageConfigHelpers)
  set(TRAAD_INSTALL_CMAKEDIR "${CMAKE_INSTALL_DATADIR}/cmake/traad"
    CACHE STRING "Where traadConfig.cmake is installed, relative to the prefix")
  mark_as_advanced(TRAAD_INSTALL_CMAKEDIR)

  install(DIRECTORY "${PROJECT_SOURCE_DIR}/include/"
    DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
    FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h" PATTERN "*.ipp" PATTERN "*.inl")

  install(TARGETS traad EXPORT traadTargets)
  install(EXPORT traadTargets
    NAMESPACE traad::
    FILE traadTargets.cmake
    DESTINATION "${TRAAD_INSTALL_CMAKEDIR}")

  set(TRAAD_CVODES_INSTALLED OFF)
  if(TARGET traad_cvodes)
    set(TRAAD_CVODES_INSTALLED ON)
    install(TARGETS traad_cvodes EXPORT traadCvodesTargets)
    install(EXPORT traadCvodesTargets
      NAMESPACE traad::
      FILE traadCvodesTargets.cmake
      DESTINATION "${TRAAD_INSTALL_CMAKEDIR}")
  endif()

  set(TRAAD_MPI_INSTALLED OFF)
  if(TARGET traad_mpi)
    set(TRAAD_MPI_INSTALLED ON)
    install(TARGETS traad_mpi EXPORT traadMpiTargets)
    install(EXPORT traadMpiTargets
      NAMESPACE traad::
      FILE traadMpiTargets.cmake
      DESTINATION "${TRAAD_INSTALL_CMAKEDIR}")
  endif()

  configure_package_config_file(
    "${PROJECT_SOURCE_DIR}/cmake/traadConfig.cmake.in"
    "${PROJECT_BINARY_DIR}/traadConfig.cmake"
    INSTALL_DESTINATION "${TRAAD_INSTALL_CMAKEDIR}"
    NO_SET_AND_CHECK_MACRO)
  write_basic_package_version_file(
    "${PROJECT_BINARY_DIR}/traadConfigVersion.cmake"
    VERSION ${PROJECT_VERSION}
    COMPATIBILITY SameMajorVersion
    ARCH_INDEPENDENT)
  install(FILES
    "${PROJECT_BINARY_DIR}/traadConfig.cmake"
    "${PROJECT_BINARY_DIR}/traadConfigVersion.cmake"
    DESTINATION "${TRAAD_INSTALL_CMAKEDIR}")
endif()
