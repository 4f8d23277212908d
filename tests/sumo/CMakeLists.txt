# Agreement with SUMO (label sumo): sumo_ring.py builds a single-lane ring in SUMO 1.15 and the
# same ring in traad-sim, with SUMO's IDM (integrator = sumo) or SUMO's Krauss (model = krauss),
# runs both from the same initial state and requires every position and speed to agree within
# 1e-5 m and 1e-5 m/s over 3000 steps. Krauss with sigma = 0.5 draws different random numbers
# in the two simulators, so that case compares distributions: over 10 seeds each, the
# time-averaged mean and standard deviation of the speeds (t >= 100 s) must agree within 1 %
# (measured: about 0.004 % and 0.4 %, the replicas' standard errors about 0.002 % and 0.1 %).
# `make test` installs SUMO and runs them. Without `sumo` the script exits 77 and CTest reports
# the tests as skipped, unless TRAAD_REQUIRE_SUMO=1 (.ci/run) makes that a failure; without
# python3 they are registered as skipped. tests/sumo_golden/ replays SUMO's committed traces of
# the sigma = 0 cases (golden/, written by `sumo_ring.py --golden`) without SUMO or python3.
find_package(Python3 COMPONENTS Interpreter QUIET)

# name | arguments of sumo_ring.py (separated by ^); K = max(1, int(0.1/stepping + 0.5))
set(_cases
  "idm_k1|--stepping^0.25"
  "idm_k4|--stepping^0.025"
  "idm_k1_moving|--stepping^0.25^--speed^8"
  "idm_k4_dense_moving|--stepping^0.025^--vehicles^30^--length^300^--edges^12^--speed^6"
  "krauss|--model^krauss"
  "krauss_moving|--model^krauss^--speed^8"
  "krauss_dense_moving|--model^krauss^--vehicles^33^--length^260^--edges^12^--speed^6"
  "krauss_jammed|--model^krauss^--vehicles^36^--length^260^--edges^12^--speed^6"
  "krauss_sigma05_distribution|--model^krauss^--sigma^0.5^--replicas^10^--warmup^100^--relative-tolerance^0.01")
foreach(_case IN LISTS _cases)
  string(REPLACE "|" ";" _fields "${_case}")
  list(GET _fields 0 _name)
  list(GET _fields 1 _args)
  string(REPLACE "^" ";" _fields "${_args}")
  if(NOT Python3_Interpreter_FOUND)
    traad_add_python_skip(sumo_${_name} "the SUMO agreement" LABELS sumo)
    continue()
  endif()
  add_test(NAME sumo_${_name}
    COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/sumo_ring.py"
      --traad-sim "$<TARGET_FILE:traad-sim>" --work "${CMAKE_CURRENT_BINARY_DIR}/${_name}"
      --steps 3000 --tolerance 1e-5 ${_fields})
  set_tests_properties(sumo_${_name} PROPERTIES LABELS sumo SKIP_RETURN_CODE 77 TIMEOUT 600)
  if(_name MATCHES "distribution")
    # 20 runs (about a minute): started first under `ctest -j`, so it does not finish last.
    set_tests_properties(sumo_${_name} PROPERTIES COST 1000)
  endif()
  if(TRAAD_SANITIZE)
    set_tests_properties(sumo_${_name} PROPERTIES ENVIRONMENT "${TRAAD_SANITIZE_TEST_ENV}")
  endif()
endforeach()

# examples/figure_eight_sumo.py (FLOW's figureeight0 rebuilt in SUMO, docs/reproduction.md) runs
# its controllers for 300 steps and fails if IDM-only traffic collides or stands still.
if(Python3_Interpreter_FOUND)
  add_test(NAME sumo_figure_eight_study
    COMMAND "${Python3_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/examples/figure_eight_sumo.py" --smoke --jobs 1)
  set_tests_properties(sumo_figure_eight_study PROPERTIES LABELS sumo SKIP_RETURN_CODE 77 TIMEOUT 300)
else()
  traad_add_python_skip(sumo_figure_eight_study "the SUMO figure-eight study" LABELS sumo)
endif()
