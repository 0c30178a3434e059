// Every config and sweep in experiments/configs loads, validates and
// expands: the README's commands name them, and a renamed option must not
// leave one of them broken until someone runs it.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/sweep.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

TEST(ShippedConfigs, EveryConfigAndSweepLoads) {
  const fs::path dir = fs::path(RSSLAM_SOURCE_DIR) / "experiments" / "configs";
  int configs = 0, sweeps = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string path = entry.path().string();
    if (!EndsWith(path, ".yaml")) continue;
    try {
      if (EndsWith(path, ".sweep.yaml")) {
        const Sweep sweep = LoadSweep(path);
        EXPECT_FALSE(sweep.runs.empty()) << path;
        ++sweeps;
      } else {
        LoadExperimentConfig(path);
        ++configs;
      }
    } catch (const InputError& e) {
      ADD_FAILURE() << path << ": " << e.what();
    }
  }
  EXPECT_GT(configs, 5);
  EXPECT_GT(sweeps, 3);
}

}  // namespace
}  // namespace rsslam
