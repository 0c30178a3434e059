cmake_minimum_required(VERSION 3.16)
project(rsslam VERSION 0.1.0 LANGUAGES CXX)

# No global flags: every setting below is attached to a target.
option(RSSLAM_SANITIZE "Build with -fsanitize=address,undefined (Debug builds)" OFF)
option(RSSLAM_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RSSLAM_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(RSSLAM_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; scripts/fuzz.sh)" OFF)
option(RSSLAM_JEMALLOC "Link the rsslam tool with jemalloc when found (not with sanitizers)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(cmake/Dependencies.cmake)
include(cmake/Options.cmake)

add_subdirectory(core)
add_subdirectory(proposals)
add_subdirectory(frontends)
add_subdirectory(vocab)
add_subdirectory(experiments)

if(RSSLAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RSSLAM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

include(cmake/Install.cmake)
