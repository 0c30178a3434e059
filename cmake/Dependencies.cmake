# Every third-party dependency, found once. Versions and pitfalls:
# third_party_notes.md.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d video flann)
find_package(opengv REQUIRED)
find_package(flann REQUIRED)
find_package(Ceres 2.0 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# FLANN 1.9's headers include lz4.h and its serialisation needs liblz4 at link
# time, but its CMake package does not say so (third_party_notes.md).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
# jemalloc for the rsslam tool: FastSLAM's persistent landmark maps allocate
# and free ~1e5 small nodes a frame, and glibc's malloc and free were a fifth
# of a KITTI frame (third_party_notes.md). Optional; never with the
# sanitizers, which bring their own allocator.
if(RSSLAM_JEMALLOC AND NOT RSSLAM_SANITIZE AND NOT RSSLAM_FUZZ)
  pkg_check_modules(JEMALLOC IMPORTED_TARGET jemalloc)
  if(NOT JEMALLOC_FOUND)
    message(STATUS "jemalloc not found (libjemalloc-dev): the rsslam tool uses glibc's malloc")
  endif()
endif()
# libdeflate decodes the datasets' grey PNGs about twice as fast as libpng's
# zlib (frontends/image_io.h). Optional: without it cv::imdecode does.
pkg_check_modules(LIBDEFLATE IMPORTED_TARGET libdeflate)
if(NOT LIBDEFLATE_FOUND)
  message(STATUS "libdeflate not found (libdeflate-dev): PNGs are decoded by OpenCV")
endif()
if(RSSLAM_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(RSSLAM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
