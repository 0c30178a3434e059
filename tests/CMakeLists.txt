include(GoogleTest)

# Real-data tests read ../shared/data (or $RSSLAM_SHARED_DATA) and skip with a
# message where it is absent (tests/test_data.h).
set(RSSLAM_SHARED_DATA_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data")

# One test executable per *_test.cc: a failing suite names its unit. Each
# links the rsslam libraries whose headers it includes (and depends on the
# rsslam tool only if it runs it), so a change in one folder rebuilds only the
# tests of that folder.
file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(_src ${_tests})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  file(READ ${_src} _text)
  # Local helper headers (tests/*.h) count with what they include.
  string(REGEX MATCHALL "#include \"[a-z_]+\\.h\"" _local "${_text}")
  foreach(_inc ${_local})
    string(REGEX REPLACE "#include \"([a-z_]+\\.h)\"" "\\1" _file "${_inc}")
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_file})
      file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${_file} _more)
      string(APPEND _text "${_more}")
    endif()
  endforeach()
  set(_libs rsslam::core)
  foreach(_lib proposals frontends vocab experiments)
    if(_text MATCHES "rsslam/${_lib}/")
      list(APPEND _libs rsslam::${_lib})
    endif()
  endforeach()
  target_link_libraries(${_name} PRIVATE
    ${_libs} GTest::gtest GTest::gtest_main GTest::gmock rsslam_options)
  target_include_directories(${_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${_name} PRIVATE
    RSSLAM_SHARED_DATA_DEFAULT="${RSSLAM_SHARED_DATA_DEFAULT}"
    RSSLAM_CLI="$<TARGET_FILE:rsslam>"
    RSSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(_text MATCHES "RSSLAM_CLI")
    add_dependencies(${_name} rsslam)
  endif()
  gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# find_package(rsslam) from an install tree works for another project.
add_test(NAME install_consumer
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_consumer PROPERTIES PASS_REGULAR_EXPRESSION "consumer ok" TIMEOUT 300)
