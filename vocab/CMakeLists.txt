# Vocabulary tree, inverted-index database and loop detector (issue 7).
# FLANN stays in the .cc files; the RANSAC engine (proposals) verifies loops.
rsslam_add_library(vocab)
target_link_libraries(rsslam_vocab
  PUBLIC rsslam::core rsslam::proposals
  PRIVATE flann::flann_cpp PkgConfig::LZ4)
