// The harness compiled once for every fuzz target (fuzz_target.cc). Bad
// input must end in an InputError (turned into a verdict by the harness); any
// other exception escaping is a finding, so it aborts and libFuzzer keeps the
// input.
#include "fuzz_harness.h"

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <typeinfo>

namespace rsslam::fuzz {

void RunTargetOrAbort(const char* name, const std::string& input) {
  static const Target* target = [name] {
    for (const Target& t : Targets()) {
      if (std::string(t.name) == name) return &t;
    }
    std::fprintf(stderr, "rsslam fuzz: no target named %s\n", name);
    std::abort();
  }();
  try {
    target->run(input);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rsslam fuzz %s: %s escaped: %s\n", target->name, typeid(e).name(),
                 e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "rsslam fuzz %s: a non-std exception escaped\n", target->name);
    std::abort();
  }
}

}  // namespace rsslam::fuzz
