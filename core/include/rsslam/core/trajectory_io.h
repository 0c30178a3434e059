// Trajectory files in the three formats the datasets and evo use, and
// timestamp association between two trajectories.
//
//   TUM:   "timestamp tx ty tz qx qy qz qw" per line, '#' comments.
//   KITTI: 12 values per line, the row-major 3x4 [R | t] of T_w_c; no
//          timestamps in the file (the frame index, or times.txt, gives them).
//   EuRoC: csv "timestamp_ns, px, py, pz, qw, qx, qy, qz[, ...]" with a '#'
//          header; state_groundtruth_estimate0/data.csv has 17 columns
//          (velocity and biases follow), estimates often only the first 8.
//
// Readers check every line (column count, finite numbers, orthonormal
// rotation or unit quaternion, strictly increasing timestamps) and throw
// InputError naming the file, the line and what was expected.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "rsslam/core/trajectory.h"

namespace rsslam {

enum class TrajectoryFormat { kTum, kKitti, kEuroc };
const char* ToString(TrajectoryFormat format);
// Throws std::invalid_argument listing the known names (tum, kitti, euroc).
TrajectoryFormat TrajectoryFormatFromString(const std::string& name);

Trajectory ReadTumTrajectory(const std::string& path);
// Timestamps: from `times` when given (one per pose, e.g. KITTI times.txt),
// otherwise the frame index.
Trajectory ReadKittiTrajectory(const std::string& path, const std::vector<double>& times = {});
Trajectory ReadEurocTrajectory(const std::string& path);
Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format);

// KITTI times.txt: one timestamp (s) per line, strictly increasing.
std::vector<double> ReadTimestamps(const std::string& path);

// Writers print every value with the shortest text that reads back to the
// same double (EuRoC: integer ns) and write atomically: to PATH.tmp, then
// rename, so a reader never sees half a file.
void WriteTumTrajectory(const std::string& path, const Trajectory& trajectory);
void WriteKittiTrajectory(const std::string& path, const Trajectory& trajectory);
void WriteEurocTrajectory(const std::string& path, const Trajectory& trajectory);
void WriteTrajectory(const std::string& path, const Trajectory& trajectory,
                     TrajectoryFormat format);

// Pairs (i_ref, i_est) of poses whose timestamps differ by at most
// max_difference seconds, as evo's associate_trajectories: each pose of the
// shorter trajectory is paired with the nearest pose of the longer one (so a
// pose of the longer one can, rarely, appear twice). Pairs are sorted by
// time. Both inputs must be sorted by time.
std::vector<std::pair<size_t, size_t>> AssociateByTimestamp(const Trajectory& reference,
                                                            const Trajectory& estimate,
                                                            double max_difference);

}  // namespace rsslam
