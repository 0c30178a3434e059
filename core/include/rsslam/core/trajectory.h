// A trajectory: camera poses T_w_c with timestamps, sorted by time.
// Reading and writing the TUM, KITTI and EuRoC formats: trajectory_io.h.
#pragma once

#include <vector>

#include "rsslam/core/se3.h"

namespace rsslam {

struct StampedPose {
  double timestamp = 0;  // s
  SE3 T_w_c;
};

using Trajectory = std::vector<StampedPose>;

}  // namespace rsslam
