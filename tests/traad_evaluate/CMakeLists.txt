# CTest runs traad-evaluate (tools/traad_evaluate.cpp) through check_evaluate.py (label traad_evaluate):
#   traad_evaluate_ring    the FollowerStopper on short ring episodes, and ring_linear.policy.txt:
#                          valid JSON (python3 -m json.tool), every key, finite values, consistent
#                          reductions, the derived seeds, the --json file, the same output on 2 threads,
#                          the figure-eight's two starts
#   traad_evaluate_errors  bad flags, values and policy files (bad/): exit status 2 and a message
#                          naming the flag or the file (the cases are listed in check_evaluate.py)
# Without python3 both are registered as skipped (traad_add_python_skip, tests/CMakeLists.txt).
find_package(Python3 COMPONENTS Interpreter QUIET)
if(NOT Python3_Interpreter_FOUND)
  foreach(_name traad_evaluate_ring traad_evaluate_errors)
    traad_add_python_skip(${_name} "check_evaluate.py" LABELS traad_evaluate)
  endforeach()
  return()
endif()
set(_exe "$<TARGET_FILE:traad-evaluate>")
set(_check "${CMAKE_CURRENT_SOURCE_DIR}/check_evaluate.py")

add_test(NAME traad_evaluate_ring
  COMMAND "${Python3_EXECUTABLE}" "${_check}" good "${_exe}" "${CMAKE_CURRENT_BINARY_DIR}/out"
    "${CMAKE_CURRENT_SOURCE_DIR}/ring_linear.policy.txt")
add_test(NAME traad_evaluate_errors
  COMMAND "${Python3_EXECUTABLE}" "${_check}" bad "${_exe}" "${CMAKE_CURRENT_SOURCE_DIR}/bad")
set_tests_properties(traad_evaluate_ring traad_evaluate_errors PROPERTIES LABELS traad_evaluate TIMEOUT 300)
if(TRAAD_SANITIZE)
  set_tests_properties(traad_evaluate_ring traad_evaluate_errors PROPERTIES ENVIRONMENT "${TRAAD_SANITIZE_TEST_ENV}")
endif()
