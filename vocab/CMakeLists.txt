# The vocabulary tree and loop detector (issue 7) have not landed yet: until
# they do, rsslam::vocab is an interface target so that the layering (and the
# exported package) is already the final one.
add_library(rsslam_vocab INTERFACE)
add_library(rsslam::vocab ALIAS rsslam_vocab)
set_target_properties(rsslam_vocab PROPERTIES EXPORT_NAME vocab)
target_link_libraries(rsslam_vocab INTERFACE rsslam::core)
set_property(GLOBAL APPEND PROPERTY RSSLAM_EXPORTED_TARGETS rsslam_vocab)
