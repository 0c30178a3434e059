// What a run's manifest.json records about the build.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace rsslam {

struct BuildInfo {
  std::string version;       // project version
  std::string git_revision;  // at configure time
  std::string build_type;    // Release, Debug, ...
  std::vector<std::pair<std::string, std::string>> dependencies;  // name, version
};

BuildInfo GetBuildInfo();

}  // namespace rsslam
