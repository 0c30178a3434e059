// `rsslam version`: the build and dependency versions a manifest records.
#include <iostream>

#include "command.h"
#include "rsslam/experiments/version.h"

namespace rsslam::app {
namespace {

const bool kRegistered = RegisterCommand(
    {"version", "Print the rsslam version, git revision and dependency versions",
     [](CLI::App*) -> std::function<int()> {
       return [] {
         const BuildInfo info = GetBuildInfo();
         std::cout << "rsslam " << info.version << " (" << info.git_revision << ", "
                   << info.build_type << ")\n";
         for (const auto& [name, version] : info.dependencies)
           std::cout << "  " << name << " " << version << "\n";
         return 0;
       };
     }});

}  // namespace
}  // namespace rsslam::app
