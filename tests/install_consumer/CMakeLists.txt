# A downstream project: find_package(rsslam) from an install tree and link
# rsslam::core (run by the install_consumer test, tests/CMakeLists.txt).
cmake_minimum_required(VERSION 3.16)
project(rsslam_consumer LANGUAGES CXX)
find_package(rsslam REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE rsslam::core)
