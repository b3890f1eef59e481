cmake_minimum_required(VERSION 3.22)
project(simbelief VERSION 0.1.0 DESCRIPTION "SimBelief meta-RL, header-only C++20" LANGUAGES CXX)

set(SIMBELIEF_TOP_LEVEL OFF)
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(SIMBELIEF_TOP_LEVEL ON)
endif()

option(SIMBELIEF_BUILD_TESTS "Build the doctest suite" ${SIMBELIEF_TOP_LEVEL})
option(SIMBELIEF_BUILD_BENCHMARKS "Build the Google Benchmark binaries" ${SIMBELIEF_TOP_LEVEL})
option(SIMBELIEF_BUILD_EXAMPLES "Build the examples" ${SIMBELIEF_TOP_LEVEL})
option(SIMBELIEF_BUILD_FUZZERS "Build the libFuzzer targets (clang only; see docs/testing.md)" OFF)
option(SIMBELIEF_WITH_MUJOCO "MuJoCo task suites (Cheetah-Vel-Sparse, Walker-Rand-Params)" OFF)
option(SIMBELIEF_WITH_BULLET "Bullet task suites (Panda-Reach, Panda-Push, Panda-Pick-And-Place)" OFF)
option(SIMBELIEF_WERROR "Treat warnings as errors in our own targets" OFF)
option(SIMBELIEF_NATIVE "Compile our own targets with -march=native (never applied to consumers)" ON)
option(SIMBELIEF_FP_CONTRACT_OFF
  "Compile our own targets with -ffp-contract=off, so that their results do not depend on the CPU the compiler tunes for (docs/fidelity.md)"
  OFF)

if(SIMBELIEF_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
include(GNUInstallDirs)  # before the target: its install interface names CMAKE_INSTALL_INCLUDEDIR

add_library(simbelief INTERFACE)
add_library(simbelief::simbelief ALIAS simbelief)
target_include_directories(simbelief INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(simbelief INTERFACE cxx_std_20)
target_link_libraries(simbelief INTERFACE Eigen3::Eigen)

if(SIMBELIEF_WITH_MUJOCO)
  # Not REQUIRED, so that the error can name the Debian packages (mujocoConfig.cmake also needs OpenGL).
  find_package(mujoco 2.2 CONFIG)
  if(NOT mujoco_FOUND)
    message(FATAL_ERROR "SIMBELIEF_WITH_MUJOCO=ON but MuJoCo >= 2.2 (CMake package 'mujoco') was not found. "
                        "On Debian 12: apt-get install -y --no-install-recommends libmujoco-dev libqhull-dev libgl-dev "
                        "(or configure with -DSIMBELIEF_WITH_MUJOCO=OFF)")
  endif()
  # Debian's mujoco::mujoco lists /usr/include/libqhull_r/, which exists only with libqhull-dev; keep
  # only the include directories that exist, so configure works either way (docs/environments.md §1).
  get_target_property(_simbelief_mj_inc mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  if(_simbelief_mj_inc)
    set(_simbelief_mj_kept "")
    foreach(_dir IN LISTS _simbelief_mj_inc)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _simbelief_mj_kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_simbelief_mj_kept}")
  endif()
  # The MuJoCo task suites (headers under include/simbelief/adapters/mujoco/): link this target.
  add_library(simbelief_mujoco INTERFACE)
  add_library(simbelief::mujoco ALIAS simbelief_mujoco)
  target_link_libraries(simbelief_mujoco INTERFACE simbelief mujoco::mujoco)
  target_compile_definitions(simbelief_mujoco INTERFACE SIMBELIEF_WITH_MUJOCO=1)
endif()
if(SIMBELIEF_WITH_BULLET)
  # pkg-config, not BulletConfig.cmake (its include path is relative and it lists BulletInverseDynamics from
  # the -extras package; docs/environments.md §1). The double-precision build, as pybullet uses. Not REQUIRED, so
  # that the error can name the Debian package.
  find_package(PkgConfig)
  if(PKG_CONFIG_FOUND)
    pkg_check_modules(BULLET IMPORTED_TARGET bullet-float64)
  endif()
  if(NOT BULLET_FOUND)
    message(FATAL_ERROR "SIMBELIEF_WITH_BULLET=ON but Bullet (pkg-config module 'bullet-float64') was not found. "
                        "On Debian 12: apt-get install -y --no-install-recommends libbullet-dev pkg-config "
                        "(or configure with -DSIMBELIEF_WITH_BULLET=OFF)")
  endif()
  # The Bullet Panda backend (headers under include/simbelief/adapters/bullet/): link this target.
  add_library(simbelief_bullet INTERFACE)
  add_library(simbelief::bullet ALIAS simbelief_bullet)
  target_link_libraries(simbelief_bullet INTERFACE simbelief PkgConfig::BULLET)
  target_compile_definitions(simbelief_bullet INTERFACE SIMBELIEF_WITH_BULLET=1)
endif()

# Flags for the project's own test, benchmark and example targets only; never put on the INTERFACE target.
function(simbelief_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -fconcepts-diagnostics-depth=2)  # a GCC option; clang rejects it
  endif()
  if(SIMBELIEF_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(SIMBELIEF_FP_CONTRACT_OFF)
    # Under -std=gnu++20 GCC fuses a * b + c into one FMA wherever it sees fit, and whether it does
    # depends on the tuning -march=native picks (Zen tunings avoid FMA chains up to 256 bits): the
    # same seed then trains differently on two CPU models. Off, only the library's explicit FMAs fuse.
    target_compile_options(${target} PRIVATE -ffp-contract=off)
  elseif(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    # clang fuses only within one expression by default; the tests that check the library's bits
    # against scalar recurrences (e.g. Adam's) assume GCC's default, fusing across statements.
    target_compile_options(${target} PRIVATE -ffp-contract=fast)
  endif()
  if(SIMBELIEF_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
    # GCC 12's own AVX-512 intrinsic headers trip -W(maybe-)uninitialized inside Eigen's GEMM kernels
    # (GCC PR 105593, fixed in GCC 13); the warning is about the compiler's headers, not our code.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      # Its -Warray-bounds likewise flags the dead AVX-512 packet path of small fixed-size copies.
      target_compile_options(${target} PRIVATE -Wno-uninitialized -Wno-maybe-uninitialized -Wno-array-bounds)
    endif()
  endif()
endfunction()

include(CMakePackageConfigHelpers)
install(TARGETS simbelief EXPORT simbeliefTargets)
install(DIRECTORY include/simbelief DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT simbeliefTargets NAMESPACE simbelief:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/simbelief)
configure_package_config_file(cmake/simbeliefConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/simbeliefConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/simbelief)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/simbeliefConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/simbeliefConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/simbeliefConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/simbelief)

if(SIMBELIEF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SIMBELIEF_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
if(SIMBELIEF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(SIMBELIEF_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
