# One fuzz test (tests/fuzz/CMakeLists.txt): runs FUZZER for SECONDS on a fresh corpus WORK/corpus
# (where libFuzzer writes the new inputs it finds) and the committed seeds SEEDS (only read),
# with the dictionary DICT when it exists. Fails, naming the input libFuzzer saved in WORK and
# the command that replays it, on any finding.
foreach(_v FUZZER SEEDS WORK SECONDS)
  if(NOT DEFINED ${_v})
    message(FATAL_ERROR "run_fuzzer.cmake: -D${_v}=... is required")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}/corpus")
set(_dict "")
if(DEFINED DICT AND EXISTS "${DICT}")
  set(_dict "-dict=${DICT}")
endif()
# -close_fd_mask=3: the readers' own output (traad-sim's error messages) is not shown; libFuzzer
# and the sanitizers still report on a duplicate of stderr.
set(_command "${FUZZER}" -max_total_time=${SECONDS} -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=60
  -max_len=8192 -close_fd_mask=3 -print_final_stats=1 -artifact_prefix=${WORK}/ ${_dict}
  "${WORK}/corpus" "${SEEDS}")
string(REPLACE ";" " " _shown "${_command}")
message(STATUS "${_shown}")
# The targets' scratch files (fuzz_support.hpp) go below WORK, removed by the next run: libFuzzer
# ends with _Exit, so the targets cannot remove them themselves.
file(MAKE_DIRECTORY "${WORK}/tmp")
set(ENV{TMPDIR} "${WORK}/tmp")
execute_process(COMMAND ${_command} WORKING_DIRECTORY "${WORK}" RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0)
  file(GLOB _found "${WORK}/crash-*" "${WORK}/leak-*" "${WORK}/oom-*" "${WORK}/timeout-*" "${WORK}/slow-unit-*")
  set(_replay "")
  foreach(_f IN LISTS _found)
    string(APPEND _replay "\n  ${FUZZER} ${_f}")
  endforeach()
  message(FATAL_ERROR "the fuzzer stopped with status ${_rc}. Replay the input with:${_replay}\n"
    "Fix the reader (a clear error naming the field), add a test, and commit the input to ${SEEDS}/ "
    "(docs/fuzzing.md).")
endif()
