# A minimal downstream project: uses an installed traad through find_package.
#   cmake -S tests/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<traad prefix>
# With -DTRAAD_CONSUMER_WITH_CVODES=ON it also asks for the cvodes component.
cmake_minimum_required(VERSION 3.21)
project(traad_consumer LANGUAGES CXX)

option(TRAAD_CONSUMER_WITH_CVODES "Also use the cvodes component" OFF)

if(TRAAD_CONSUMER_WITH_CVODES)
  find_package(traad 0.1 CONFIG REQUIRED COMPONENTS cvodes)
else()
  find_package(traad 0.1 CONFIG REQUIRED)
endif()

add_executable(app main.cpp)
target_link_libraries(app PRIVATE traad::traad)

if(TRAAD_CONSUMER_WITH_CVODES)
  add_executable(app_cvodes cvodes_main.cpp)
  target_link_libraries(app_cvodes PRIVATE traad::cvodes)
endif()
