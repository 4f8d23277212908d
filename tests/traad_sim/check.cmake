# Runs traad-sim once and checks its exit status and its standard error.
#   cmake -DEXE=<traad-sim> -DARGS=<arguments separated by ^> -DCODE=<expected status>
#         [-DSTDERR_REGEX=<regex>] [-DSTDOUT_REGEX=<regex>]
#         [-DSTALE=<path>] [-DPARTIAL_REGEX=<regex>] -P check.cmake
# STALE: a file written before the run that must be gone after it (the -o OUTPUT of a failed
# run); PARTIAL_REGEX: what <STALE>.partial (the rows of the failed run) must match.
foreach(_var EXE ARGS CODE)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "check.cmake: ${_var} is not set")
  endif()
endforeach()
string(REPLACE "^" ";" _args "${ARGS}")
if(DEFINED STALE)
  file(WRITE "${STALE}" "an older run's output\n")
  file(REMOVE "${STALE}.partial")
endif()
execute_process(COMMAND "${EXE}" ${_args}
  RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
if(NOT _rc STREQUAL "${CODE}")
  message(FATAL_ERROR "traad-sim ${_args}: exit status ${_rc}, expected ${CODE}\nstderr: ${_err}")
endif()
if(DEFINED STDERR_REGEX AND NOT _err MATCHES "${STDERR_REGEX}")
  message(FATAL_ERROR "traad-sim ${_args}: stderr does not match '${STDERR_REGEX}':\n${_err}")
endif()
if(DEFINED STDOUT_REGEX AND NOT _out MATCHES "${STDOUT_REGEX}")
  message(FATAL_ERROR "traad-sim ${_args}: stdout does not match '${STDOUT_REGEX}':\n${_out}")
endif()
if(DEFINED STALE)
  if(EXISTS "${STALE}")
    message(FATAL_ERROR "traad-sim ${_args}: ${STALE} still exists after the failed run")
  endif()
  file(READ "${STALE}.partial" _partial)
  if(NOT _partial MATCHES "${PARTIAL_REGEX}")
    message(FATAL_ERROR "traad-sim ${_args}: ${STALE}.partial does not match '${PARTIAL_REGEX}':\n${_partial}")
  endif()
endif()
message(STATUS "traad-sim ${_args}: status ${_rc}: ${_err}")
