# libFuzzer targets (SIMBELIEF_BUILD_FUZZERS=ON): clang only, one translation unit each.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SIMBELIEF_BUILD_FUZZERS needs clang (libFuzzer); configure with CXX=clang++")
endif()
add_executable(fuzz_checkpoint fuzz_checkpoint.cpp)
target_link_libraries(fuzz_checkpoint PRIVATE simbelief::simbelief)
target_compile_options(fuzz_checkpoint PRIVATE -g -O1 -Wall -Wextra -fsanitize=fuzzer,address,undefined
                       -fno-sanitize-recover=undefined)
target_link_options(fuzz_checkpoint PRIVATE -fsanitize=fuzzer,address,undefined)
