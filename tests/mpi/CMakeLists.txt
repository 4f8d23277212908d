# The MPI tests (label mpi), registered only with traad::mpi (tests/CMakeLists.txt). Each runs
# under `mpirun -n 2 --oversubscribe` (OpenMPI; with --allow-run-as-root, as CI runs as root).
#   mpi_sweep            traad-sweep (tools/traad_sweep.cpp): check_sweep.cmake
#   mpi_data_parallel    PPO and TRPO with their environments on 2 ranks against 1 (data_parallel.cpp)
set(_traad_mpiexec_flags ${MPIEXEC_PREFLAGS})
execute_process(COMMAND "${MPIEXEC_EXECUTABLE}" --version OUTPUT_VARIABLE _traad_mpi_version ERROR_QUIET)
if(_traad_mpi_version MATCHES "Open MPI|OpenRTE")
  list(APPEND _traad_mpiexec_flags --oversubscribe --allow-run-as-root)
endif()
string(JOIN " " _traad_mpiexec_flags_text ${_traad_mpiexec_flags})

if(TARGET traad-sweep AND TARGET traad-sim)
  add_test(NAME mpi_sweep
    COMMAND "${CMAKE_COMMAND}"
      "-DSWEEP=$<TARGET_FILE:traad-sweep>" "-DSIM=$<TARGET_FILE:traad-sim>"
      "-DMPIEXEC=${MPIEXEC_EXECUTABLE}" "-DMPIFLAGS=${_traad_mpiexec_flags_text}"
      "-DSCENARIO=${PROJECT_SOURCE_DIR}/tests/traad_sim/good/ring_euler.txt"
      "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/sweep"
      -P "${CMAKE_CURRENT_SOURCE_DIR}/check_sweep.cmake")
  # COST: the longest test of the suite starts first (ctest -j packs the rest around it).
  set_tests_properties(mpi_sweep PROPERTIES LABELS mpi TIMEOUT 120 COST 2000)
endif()

# Data-parallel PPO and TRPO on 2 ranks against one process (data_parallel.cpp).
find_package(doctest 2.4 REQUIRED CONFIG)
add_executable(traad_tests_mpi data_parallel.cpp)
target_link_libraries(traad_tests_mpi PRIVATE traad::mpi doctest::doctest traad_project_warnings traad_project_sanitize
  traad_project_test_optimization traad_project_instances)
target_include_directories(traad_tests_mpi PRIVATE "${PROJECT_SOURCE_DIR}/tests/support")
add_test(NAME mpi_data_parallel
  COMMAND "${MPIEXEC_EXECUTABLE}" ${_traad_mpiexec_flags} ${MPIEXEC_NUMPROC_FLAG} 2
    $<TARGET_FILE:traad_tests_mpi> --no-intro=true)
set_tests_properties(mpi_data_parallel PROPERTIES LABELS mpi TIMEOUT 120)

# Not a test: the timing program of docs/mpi.md's scaling model (bench/mpi/timing.cpp), built on
# request only: cmake --build <build> --target mpi_timing; mpirun -n K <build>/bench/mpi/mpi_timing
add_executable(mpi_timing EXCLUDE_FROM_ALL "${PROJECT_SOURCE_DIR}/bench/mpi/timing.cpp")
target_link_libraries(mpi_timing PRIVATE traad::mpi traad_project_warnings)
set_target_properties(mpi_timing PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bench/mpi")

# Sanitized builds: OpenMPI's own allocations that it never frees are not traad's leaks.
if(TRAAD_SANITIZE)
  foreach(_t IN ITEMS mpi_sweep mpi_data_parallel)
    if(TEST ${_t})
      set_tests_properties(${_t} PROPERTIES ENVIRONMENT
        "ASAN_OPTIONS=abort_on_error=0:detect_leaks=0;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
    endif()
  endforeach()
endif()
