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
if(RSSLAM_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(RSSLAM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
