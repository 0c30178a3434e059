rsslam_add_library(experiments)
target_link_libraries(rsslam_experiments
  PUBLIC rsslam::core rsslam::proposals rsslam::frontends rsslam::vocab yaml-cpp)

# The command-line tool: rsslam run | sweep | eval | simulate | bench | plot.
file(GLOB _app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/*.cc)
add_executable(rsslam ${_app_sources})
target_link_libraries(rsslam PRIVATE rsslam::experiments CLI11::CLI11 rsslam_options)
if(TARGET PkgConfig::JEMALLOC)
  target_link_libraries(rsslam PRIVATE PkgConfig::JEMALLOC)
endif()
# `rsslam bench rgbd` compares with OpenCV contrib's RGB-D odometries
# (libopencv-contrib-dev); OpenCV's package defines every installed module.
if(TARGET opencv_rgbd)
  target_link_libraries(rsslam PRIVATE opencv_rgbd)
  target_compile_definitions(rsslam PRIVATE RSSLAM_HAVE_OPENCV_RGBD=1)
endif()
install(TARGETS rsslam RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE _git_rev
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT _git_rev)
  set(_git_rev "unknown")
endif()
set_source_files_properties(src/version.cc PROPERTIES COMPILE_DEFINITIONS
  "RSSLAM_VERSION=\"${PROJECT_VERSION}\";RSSLAM_GIT_REVISION=\"${_git_rev}\";RSSLAM_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\"")
