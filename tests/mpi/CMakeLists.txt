# The MPI tests (label mpi), registered only with traad::mpi (tests/CMakeLists.txt). Each runs
# under `mpirun -n 2 --oversubscribe` (OpenMPI; with --allow-run-as-root, as CI runs as root).
#   mpi_sweep            traad-sweep (tools/traad_sweep.cpp): check_sweep.cmake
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
  set_tests_properties(mpi_sweep PROPERTIES LABELS mpi TIMEOUT 120)
endif()
