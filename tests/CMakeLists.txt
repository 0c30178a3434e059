include(GoogleTest)

# Real-data tests read ../shared/data (or $RSSLAM_SHARED_DATA) and skip with a
# message where it is absent (tests/test_data.h).
set(RSSLAM_SHARED_DATA_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data")

# One test executable per *_test.cc: a failing suite names its unit.
file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(_src ${_tests})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  target_link_libraries(${_name} PRIVATE
    rsslam::experiments GTest::gtest GTest::gtest_main GTest::gmock rsslam_options)
  target_include_directories(${_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${_name} PRIVATE
    RSSLAM_SHARED_DATA_DEFAULT="${RSSLAM_SHARED_DATA_DEFAULT}"
    RSSLAM_CLI="$<TARGET_FILE:rsslam>"
    RSSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${_name} rsslam)
  gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# find_package(rsslam) from an install tree works for another project.
add_test(NAME install_consumer
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_consumer PROPERTIES PASS_REGULAR_EXPRESSION "consumer ok" TIMEOUT 300)
