rsslam_add_library(core)
target_link_libraries(rsslam_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE Ceres::ceres)
