rsslam_add_library(frontends)
target_link_libraries(rsslam_frontends
  PUBLIC rsslam::core ${OpenCV_LIBS} yaml-cpp
  PRIVATE flann::flann_cpp PkgConfig::LZ4)
target_include_directories(rsslam_frontends SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
