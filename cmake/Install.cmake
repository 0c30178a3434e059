# Install and export, so that another project can find_package(rsslam) and
# link rsslam::core (tests/install_consumer checks this).
include(CMakePackageConfigHelpers)
get_property(_targets GLOBAL PROPERTY RSSLAM_EXPORTED_TARGETS)
install(TARGETS ${_targets} EXPORT rsslamTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT rsslamTargets NAMESPACE rsslam::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rsslam)
configure_package_config_file(cmake/rsslamConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/rsslamConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rsslam)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/rsslamConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/rsslamConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/rsslamConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rsslam)
