rsslam_add_library(frontends)
target_link_libraries(rsslam_frontends
  PUBLIC rsslam::core ${OpenCV_LIBS} yaml-cpp
  PRIVATE flann::flann_cpp PkgConfig::LZ4)
target_include_directories(rsslam_frontends SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
if(LIBDEFLATE_FOUND)
  target_link_libraries(rsslam_frontends PRIVATE PkgConfig::LIBDEFLATE)
  target_compile_definitions(rsslam_frontends PRIVATE RSSLAM_HAVE_LIBDEFLATE)
endif()
# FLANN's LSH tables negate a ptrdiff_t that can be INT64_MIN
# (flann/util/lsh_table.h:419, the lowest set bit of a mask block): undefined
# behaviour that UBSan aborts on, harmless on two's complement. The templates
# are instantiated here only, so the sanitizer build exempts this file from
# that one check instead of the whole project.
if(RSSLAM_SANITIZE)
  set_source_files_properties(src/matching.cc PROPERTIES
    COMPILE_OPTIONS -fno-sanitize=signed-integer-overflow)
endif()
# The Shi-Tomasi eigenvalue loop takes a square root per pixel of a value that
# is never negative; without errno semantics GCC vectorises it (4x faster).
set_source_files_properties(src/shi_tomasi.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
