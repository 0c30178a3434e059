// Point maps as ASCII PLY (x, y, z and one integer count a point), the
// map.ply of the landmark-based estimators (FastSLAM's best particle, the
// EKF's features); the RGB-D voxel map writes its own (voxel_map.h).
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

namespace rsslam {

// `count_name` names the integer property ("num_observed"). Throws
// InputError when the file cannot be written.
void WritePointsPly(const std::vector<std::pair<Eigen::Vector3d, int>>& points,
                    const std::string& count_name, const std::string& path);

}  // namespace rsslam
