# Compile options shared by the project's own targets, linked PRIVATE so that
# nothing leaks into a consumer's build. No architecture flag (-march=...): Debian's OpenGV
# is generic x86-64 and mixing the two breaks Eigen's alignment assumptions.
add_library(rsslam_options INTERFACE)
target_compile_features(rsslam_options INTERFACE cxx_std_17)
target_compile_options(rsslam_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wno-deprecated-declarations>)
if(RSSLAM_SANITIZE)
  target_compile_options(rsslam_options INTERFACE
    -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(rsslam_options INTERFACE -fsanitize=address,undefined)
  # Under ASan, Eigen stops trusting malloc's 16-byte alignment and frees
  # aligned_allocator memory through its own header (Memory.h, on
  # __SANITIZE_ADDRESS__), while the prebuilt OpenGV allocates with plain
  # malloc: freeing OpenGV's complexEssentials_t read 8 bytes before the block.
  # Keep the uninstrumented libraries' scheme (ASan's malloc is 16-aligned;
  # Eigen's alignment assertions stay on in these Debug builds).
  target_compile_definitions(rsslam_options INTERFACE EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
if(RSSLAM_FUZZ)  # coverage for libFuzzer in every library; the targets add -fsanitize=fuzzer
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RSSLAM_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++), not "
                        "${CMAKE_CXX_COMPILER_ID}")
  endif()
  target_compile_options(rsslam_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(rsslam_options INTERFACE -fsanitize=address,undefined)
  target_compile_definitions(rsslam_options INTERFACE EIGEN_MALLOC_ALREADY_ALIGNED=1)  # as above
endif()

# rsslam_add_library(NAME folder ...): one library per top-level folder, sources
# from its src/, public headers from its include/, alias rsslam::NAME.
function(rsslam_add_library name)
  file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
  add_library(rsslam_${name} STATIC ${_sources})
  add_library(rsslam::${name} ALIAS rsslam_${name})
  set_target_properties(rsslam_${name} PROPERTIES EXPORT_NAME ${name}
                        POSITION_INDEPENDENT_CODE ON)
  target_compile_features(rsslam_${name} PUBLIC cxx_std_17)
  target_include_directories(rsslam_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(rsslam_${name} PRIVATE $<BUILD_INTERFACE:rsslam_options>)
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set_property(GLOBAL APPEND PROPERTY RSSLAM_EXPORTED_TARGETS rsslam_${name})
endfunction()
