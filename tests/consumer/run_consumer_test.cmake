# Builds and runs a downstream project against traad (run by CTest through cmake -P).
#
#   MODE=find_package      install TRAAD_BUILD_DIR into WORK_DIR/prefix, then configure
#                          SOURCE_DIR (tests/consumer) with CMAKE_PREFIX_PATH=WORK_DIR/prefix
#                          and check that traad_DIR really is inside that prefix. With
#                          TRAAD_SOURCE_DIR instead of TRAAD_BUILD_DIR: first configure that
#                          source tree without tests, examples and the Python package, and
#                          install it unbuilt (README's headers-only install).
# CONFIGURE_ONLY=ON: stop after configuring the consumer (find_package resolved in the prefix).
#   MODE=add_subdirectory  configure SOURCE_DIR (tests/consumer_subdir), which adds the repo.
# Common: GENERATOR, CXX_COMPILER, and optional MAKE_PROGRAM, COMPILER_LAUNCHER, BUILD_TYPE,
# WITH_CVODES (ON: also build and run app_cvodes).
foreach(_var MODE SOURCE_DIR WORK_DIR GENERATOR CXX_COMPILER)
  if(NOT DEFINED ${_var} OR "${${_var}}" STREQUAL "")
    message(FATAL_ERROR "run_consumer_test.cmake: ${_var} is not set")
  endif()
endforeach()

function(traad_run step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _rc)
  if(NOT _rc STREQUAL "0")
    message(FATAL_ERROR "consumer test (${MODE}): ${step} failed (${_rc})")
  endif()
endfunction()

file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
set(_build "${WORK_DIR}/build")

set(_config_args "")
set(_build_args "")
if(NOT "${BUILD_TYPE}" STREQUAL "")
  list(APPEND _config_args "-DCMAKE_BUILD_TYPE=${BUILD_TYPE}")
  list(APPEND _build_args --config "${BUILD_TYPE}")
endif()
if(NOT "${MAKE_PROGRAM}" STREQUAL "")
  list(APPEND _config_args "-DCMAKE_MAKE_PROGRAM=${MAKE_PROGRAM}")
endif()
if(NOT "${COMPILER_LAUNCHER}" STREQUAL "")
  list(APPEND _config_args "-DCMAKE_CXX_COMPILER_LAUNCHER=${COMPILER_LAUNCHER}")
endif()

if(MODE STREQUAL "find_package")
  if(DEFINED TRAAD_SOURCE_DIR)
    set(TRAAD_BUILD_DIR "${WORK_DIR}/traad")
    traad_run("configure traad" "${CMAKE_COMMAND}" -S "${TRAAD_SOURCE_DIR}" -B "${TRAAD_BUILD_DIR}" -G "${GENERATOR}"
      "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}" ${_config_args}
      -DTRAAD_BUILD_TESTS=OFF -DTRAAD_BUILD_EXAMPLES=OFF -DTRAAD_BUILD_PYTHON=OFF)
  endif()
  if(NOT DEFINED TRAAD_BUILD_DIR)
    message(FATAL_ERROR "run_consumer_test.cmake: TRAAD_BUILD_DIR is not set")
  endif()
  set(_prefix "${WORK_DIR}/prefix")
  set(_install_args "")
  if(NOT "${BUILD_TYPE}" STREQUAL "")
    set(_install_args --config "${BUILD_TYPE}")
  endif()
  execute_process(
    COMMAND "${CMAKE_COMMAND}" --install "${TRAAD_BUILD_DIR}" --prefix "${_prefix}" ${_install_args}
    OUTPUT_VARIABLE _install_log ERROR_VARIABLE _install_log
    RESULT_VARIABLE _rc)
  if(NOT _rc STREQUAL "0")
    message(FATAL_ERROR "consumer test: cmake --install failed (${_rc}):\n${_install_log}")
  endif()
  list(APPEND _config_args
    "-DCMAKE_PREFIX_PATH=${_prefix}"
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
  if(WITH_CVODES)
    list(APPEND _config_args -DTRAAD_CONSUMER_WITH_CVODES=ON)
  endif()
elseif(MODE STREQUAL "add_subdirectory")
  if(WITH_CVODES)
    list(APPEND _config_args -DTRAAD_WITH_CVODES=ON)
  else()
    list(APPEND _config_args -DTRAAD_WITH_CVODES=OFF)
  endif()
else()
  message(FATAL_ERROR "run_consumer_test.cmake: unknown MODE '${MODE}'")
endif()

traad_run(configure "${CMAKE_COMMAND}" -S "${SOURCE_DIR}" -B "${_build}" -G "${GENERATOR}"
  "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}" ${_config_args})

if(MODE STREQUAL "find_package")
  # The package must come from the fresh prefix, not from some other traad on the machine.
  file(STRINGS "${_build}/CMakeCache.txt" _traad_dir REGEX "^traad_DIR:")
  string(REGEX REPLACE "^traad_DIR:[A-Z]*=" "" _traad_dir "${_traad_dir}")
  file(REAL_PATH "${_prefix}" _real_prefix)
  file(REAL_PATH "${_traad_dir}" _real_traad_dir)
  string(FIND "${_real_traad_dir}/" "${_real_prefix}/" _pos)
  if(NOT _pos EQUAL 0)
    message(FATAL_ERROR "consumer test: traad found in '${_traad_dir}', not under '${_prefix}'")
  endif()
endif()

if(CONFIGURE_ONLY)
  return()
endif()
traad_run(build "${CMAKE_COMMAND}" --build "${_build}" ${_build_args})

set(_apps app)
if(WITH_CVODES)
  list(APPEND _apps app_cvodes)
endif()
foreach(_app IN LISTS _apps)
  set(_exe "")
  foreach(_candidate "${_build}/${_app}" "${_build}/${_app}.exe"
                     "${_build}/${BUILD_TYPE}/${_app}" "${_build}/${BUILD_TYPE}/${_app}.exe")
    if(EXISTS "${_candidate}" AND NOT IS_DIRECTORY "${_candidate}")
      set(_exe "${_candidate}")
      break()
    endif()
  endforeach()
  if(_exe STREQUAL "")
    message(FATAL_ERROR "consumer test: ${_app} was not built in ${_build}")
  endif()
  traad_run("running ${_app}" "${_exe}")
endforeach()
