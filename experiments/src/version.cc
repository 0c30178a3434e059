#include "rsslam/experiments/version.h"

#include <opencv2/core/version.hpp>
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <sstream>

#ifndef RSSLAM_GIT_REVISION
#define RSSLAM_GIT_REVISION "unknown"
#endif
#ifndef RSSLAM_BUILD_TYPE
#define RSSLAM_BUILD_TYPE "unknown"
#endif

namespace rsslam {

BuildInfo GetBuildInfo() {
  BuildInfo info;
  info.version = RSSLAM_VERSION;
  info.git_revision = RSSLAM_GIT_REVISION;
  info.build_type = RSSLAM_BUILD_TYPE;
  std::ostringstream eigen;
  eigen << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION;
  info.dependencies = {{"eigen", eigen.str()}, {"opencv", CV_VERSION}};
  return info;
}

}  // namespace rsslam
