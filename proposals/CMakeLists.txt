rsslam_add_library(proposals)
target_link_libraries(rsslam_proposals
  PUBLIC rsslam::core
  PRIVATE opengv)
