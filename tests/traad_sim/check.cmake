# Runs traad-sim once and checks its exit status and its standard error.
#   cmake -DEXE=<traad-sim> -DARGS=<arguments separated by ^> -DCODE=<expected status>
#         [-DSTDERR_REGEX=<regex>] -P check.cmake
foreach(_var EXE ARGS CODE)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "check.cmake: ${_var} is not set")
  endif()
endforeach()
string(REPLACE "^" ";" _args "${ARGS}")
execute_process(COMMAND "${EXE}" ${_args}
  RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
if(NOT _rc STREQUAL "${CODE}")
  message(FATAL_ERROR "traad-sim ${_args}: exit status ${_rc}, expected ${CODE}\nstderr: ${_err}")
endif()
if(DEFINED STDERR_REGEX AND NOT _err MATCHES "${STDERR_REGEX}")
  message(FATAL_ERROR "traad-sim ${_args}: stderr does not match '${STDERR_REGEX}':\n${_err}")
endif()
message(STATUS "traad-sim ${_args}: status ${_rc}: ${_err}")
