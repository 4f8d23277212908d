# Smoke test of one example: run `EXECUTABLE --smoke` in a fresh, empty WORK_DIR
# (examples write their results to out/ relative to the working directory).
#   cmake -DEXECUTABLE=<path> -DWORK_DIR=<dir> [-DARGS="--smoke --flag value"] -P run_example_smoke.cmake
foreach(_var EXECUTABLE WORK_DIR)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "run_example_smoke.cmake: ${_var} is not set")
  endif()
endforeach()
if(NOT DEFINED ARGS)
  set(ARGS --smoke)
endif()

separate_arguments(_args UNIX_COMMAND "${ARGS}")

file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

execute_process(
  COMMAND "${EXECUTABLE}" ${_args}
  WORKING_DIRECTORY "${WORK_DIR}"
  RESULT_VARIABLE _rc)
if(NOT _rc STREQUAL "0")
  message(FATAL_ERROR "${EXECUTABLE} ${ARGS} (in ${WORK_DIR}) failed: ${_rc}")
endif()
