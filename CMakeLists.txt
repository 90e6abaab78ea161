cmake_minimum_required(VERSION 3.20)
project(teleintent VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# Static libraries and executables share the torch PCH, so they must agree on
# -fPIC/-fPIE: leave both at the compiler default (no shared libraries are built).
set(CMAKE_POSITION_INDEPENDENT_CODE OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# ccache when present: rebuilds of unchanged translation units (torch ones cost
# seconds each) become cache hits.
find_program(CCACHE_PROGRAM ccache)
# Translation units that use the shared torch PCH are cacheable only with
# this sloppiness (ccache manual, "Precompiled headers"); without it ccache
# skips every one of them ("could not use precompiled header").
# CCACHE_BASEDIR makes the paths under the checkout relative in what ccache
# hashes, so a second clone (CI checks out afresh each run) hits the cache of
# the first; the Release build has no debug info that would keep the old path.
if(CCACHE_PROGRAM)
  set(TELEINTENT_CCACHE env CCACHE_SLOPPINESS=pch_defines,time_macros "CCACHE_BASEDIR=${PROJECT_SOURCE_DIR}"
      "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER ${TELEINTENT_CCACHE})
  set(CMAKE_C_COMPILER_LAUNCHER ${TELEINTENT_CCACHE})
endif()

# The pyenv python first on PATH breaks CMake helpers of some Debian packages.
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()

find_package(Torch REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(yaml-cpp REQUIRED)
# JSON (the stdin protocol, JSON outputs): Debian nlohmann-json3-dev, header-only
find_package(nlohmann_json 3.2 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# minizip: the CRC-32 check of a checkpoint's zip entries before libtorch parses them (runs/checkpoint.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MINIZIP REQUIRED IMPORTED_TARGET minizip)

option(TELEINTENT_SANITIZE "build with -fsanitize=address,undefined (scripts/sanitize.sh)" OFF)

# ROS 1 (Debian's catkin-built packages: each config sets <pkg>_INCLUDE_DIRS
# and <pkg>_LIBRARIES). Needs Python3_EXECUTABLE=/usr/bin/python3 (above).
option(TELEINTENT_ROS "build rosbag import and the teleintent_ros node when ROS 1 is found" ON)
set(TELEINTENT_HAVE_ROS OFF)
if(TELEINTENT_ROS)
  # Every ROS package whose headers the sources include (src/teleintent/ros,
  # apps/teleintent_ros, tests): a missing one turns ROS off with a message
  # instead of failing the build on a missing header.
  set(TELEINTENT_ROS_PACKAGES roscpp rosbag_storage topic_tools std_msgs geometry_msgs
    sensor_msgs visualization_msgs)
  set(TELEINTENT_HAVE_ROS ON)
  foreach(pkg IN LISTS TELEINTENT_ROS_PACKAGES)
    find_package(${pkg} CONFIG QUIET)
    if(NOT ${pkg}_FOUND)
      set(TELEINTENT_HAVE_ROS OFF)
      set(TELEINTENT_ROS_MISSING ${pkg})
      message(STATUS "ROS package ${pkg} not found: no import rosbag, no teleintent_ros (scripts/setup.sh installs them)")
      break()
    endif()
  endforeach()
  find_program(ROSCORE_EXECUTABLE roscore)
endif()
message(STATUS "teleintent: ROS 1 support ${TELEINTENT_HAVE_ROS}")
# In CI the ROS tests must not vanish silently: ROS off or no roscore is an error
# (except in the sanitizer build, which runs the unit label only: no ROS test).
if("$ENV{CI}" STREQUAL "true" AND NOT TELEINTENT_SANITIZE)
  if(NOT TELEINTENT_HAVE_ROS)
    if(TELEINTENT_ROS)
      message(FATAL_ERROR "CI=true: ROS 1 support is off (package ${TELEINTENT_ROS_MISSING} not found); "
        "scripts/setup.sh installs it")
    else()
      message(FATAL_ERROR "CI=true: configured with -DTELEINTENT_ROS=OFF; CI must build and test the ROS layer")
    endif()
  endif()
  if(NOT ROSCORE_EXECUTABLE)
    message(FATAL_ERROR "CI=true: roscore not found (package python3-roslaunch); the ROS node test would not run")
  endif()
endif()

# Warnings; never -ffast-math (NaN detection must keep working).
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Fuzz build (scripts/fuzz.sh, tests/fuzz/README.md): clang, every translation
# unit instrumented for libFuzzer's coverage and for ASan and UBSan (a UBSan
# finding aborts, so the fuzzer reports it); build only the target fuzz_all.
option(TELEINTENT_FUZZ "build the libFuzzer targets of tests/fuzz (clang only)" OFF)
if(TELEINTENT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TELEINTENT_FUZZ=ON needs clang (scripts/fuzz.sh sets CMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Sanitizer test build (scripts/sanitize.sh, what .ci/run runs): the project's
# code under AddressSanitizer and UndefinedBehaviorSanitizer, any compiler; a
# UBSan finding aborts so that the test fails. Third-party libraries (libtorch,
# HDF5, OpenBLAS) are not instrumented.
if(TELEINTENT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

execute_process(COMMAND git -C "${CMAKE_SOURCE_DIR}" rev-parse --short=12 HEAD
  OUTPUT_VARIABLE TELEINTENT_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT TELEINTENT_GIT_COMMIT)
  set(TELEINTENT_GIT_COMMIT unknown)
endif()

include(CTest)
add_subdirectory(src/teleintent)
add_subdirectory(apps/teleintent)
if(TELEINTENT_HAVE_ROS)
  add_subdirectory(apps/teleintent_ros)
endif()
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
