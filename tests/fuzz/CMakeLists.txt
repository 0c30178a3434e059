# libFuzzer targets, one a parser (fuzz_harness.h lists them), built with
# -DRSSLAM_FUZZ=ON and clang; cmake/Options.cmake instruments the libraries
# for coverage and ASan + UBSan. scripts/fuzz.sh builds and runs them.
add_library(rsslam_fuzz_harness STATIC fuzz_harness.cc)
target_link_libraries(rsslam_fuzz_harness PUBLIC
  rsslam::core rsslam::frontends rsslam::vocab rsslam::experiments rsslam_options)

file(READ ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_harness.h _harness)
string(REGEX MATCHALL "\\{\"[a-z_]+\", [A-Za-z]+\\}" _entries "${_harness}")
set(_fuzzers)
foreach(_entry ${_entries})
  string(REGEX REPLACE "\\{\"([a-z_]+)\".*" "\\1" _name "${_entry}")
  add_executable(fuzz_${_name} fuzz_target.cc)
  target_compile_definitions(fuzz_${_name} PRIVATE RSSLAM_FUZZ_NAME="${_name}")
  target_link_libraries(fuzz_${_name} PRIVATE rsslam_fuzz_harness)
  target_link_options(fuzz_${_name} PRIVATE -fsanitize=fuzzer)
  list(APPEND _fuzzers fuzz_${_name})
endforeach()
if(NOT _fuzzers)
  message(FATAL_ERROR "tests/fuzz: no targets found in fuzz_harness.h")
endif()

add_executable(fuzz_make_seeds make_seeds.cc)
target_link_libraries(fuzz_make_seeds PRIVATE
  rsslam::core rsslam::frontends rsslam::vocab rsslam::experiments rsslam_options)

add_custom_target(fuzz_all DEPENDS ${_fuzzers} fuzz_make_seeds)
