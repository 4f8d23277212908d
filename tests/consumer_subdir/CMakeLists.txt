# The same consumer program, with traad pulled in by add_subdirectory (as FetchContent would).
cmake_minimum_required(VERSION 3.21)
project(traad_consumer_subdir LANGUAGES CXX)

add_subdirectory("${CMAKE_CURRENT_LIST_DIR}/../.." traad)

# A subproject builds no tests, examples or install rules, and pushes no warning flags.
foreach(_target traad_doctest_main traad_project_warnings)
  if(TARGET ${_target})
    message(FATAL_ERROR "traad as a subdirectory created the internal target ${_target}")
  endif()
endforeach()
get_target_property(_opts traad INTERFACE_COMPILE_OPTIONS)
if(_opts)
  message(FATAL_ERROR "traad::traad propagates compile options: ${_opts}")
endif()

add_executable(app "${CMAKE_CURRENT_LIST_DIR}/../consumer/main.cpp")
target_link_libraries(app PRIVATE traad::traad)

if(TARGET traad::cvodes)
  add_executable(app_cvodes "${CMAKE_CURRENT_LIST_DIR}/../consumer/cvodes_main.cpp")
  target_link_libraries(app_cvodes PRIVATE traad::cvodes)
endif()
