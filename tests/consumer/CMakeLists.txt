# A project outside the tree that uses simbelief either through an installed package
# (find_package, the default) or through add_subdirectory (-DSIMBELIEF_SOURCE_DIR=...).
cmake_minimum_required(VERSION 3.22)
project(simbelief_consumer LANGUAGES CXX)
if(SIMBELIEF_SOURCE_DIR)
  add_subdirectory(${SIMBELIEF_SOURCE_DIR} simbelief)
else()
  find_package(simbelief CONFIG REQUIRED)
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE simbelief::simbelief)
# The README's user program (examples/user_program.cpp), built against the same package; CI runs it
# (configure with -DCMAKE_BUILD_TYPE=Release: unoptimised Eigen code trains about 50 times slower).
add_executable(user_program ${CMAKE_CURRENT_SOURCE_DIR}/../../examples/user_program.cpp)
target_link_libraries(user_program PRIVATE simbelief::simbelief)
