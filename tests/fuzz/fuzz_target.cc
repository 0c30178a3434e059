// libFuzzer entry point of one parser. tests/fuzz/CMakeLists.txt compiles
// this file once per target with RSSLAM_FUZZ_NAME, the target's name in
// rsslam::fuzz::Targets(); the harness itself is compiled once
// (fuzz_harness.cc).
#include <cstddef>
#include <cstdint>
#include <string>

namespace rsslam::fuzz {
void RunTargetOrAbort(const char* name, const std::string& input);
}  // namespace rsslam::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rsslam::fuzz::RunTargetOrAbort(RSSLAM_FUZZ_NAME,
                                 std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
