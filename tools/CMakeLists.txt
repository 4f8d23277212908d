# traad-sim: the command-line simulator (tools/traad_sim.cpp, docs/traad-sim.md).
#   <build>/tools/traad-sim; installed to <prefix>/bin with the package (TRAAD_INSTALL).
add_executable(traad-sim traad_sim.cpp)
target_link_libraries(traad-sim PRIVATE traad::traad traad_project_warnings traad_project_sanitize)

if(TRAAD_INSTALL)
  install(TARGETS traad-sim RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
endif()
