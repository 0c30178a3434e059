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

struct TrajectoryReadOptions {
  // KITTI: project each accepted, print-rounded rotation onto SO(3) (SVD).
  // false keeps the matrices exactly as read, as evo does; `rsslam eval`
  // reads that way because projecting moves evo's RPE values by ~1e-6
  // (relative). Quaternions (TUM, EuRoC) are always normalised, as in evo.
  bool orthonormalize_rotations = true;
  // TUM / EuRoC: accept a timestamp equal to the previous one and keep both
  // poses, as evo does (real files have them: TUM fr2/desk groundtruth.txt
  // repeats 1311868229.5760, evo's V102.txt repeats four stamps). A stamp
  // smaller than the previous one is always an error.
  bool allow_duplicate_timestamps = false;
};

Trajectory ReadTumTrajectory(const std::string& path);
Trajectory ReadTumTrajectory(const std::string& path, const TrajectoryReadOptions& options);
// Timestamps: from `times` when given (one per pose, e.g. KITTI times.txt),
// otherwise the frame index.
Trajectory ReadKittiTrajectory(const std::string& path, const std::vector<double>& times = {});
Trajectory ReadKittiTrajectory(const std::string& path, const std::vector<double>& times,
                               const TrajectoryReadOptions& options);
Trajectory ReadEurocTrajectory(const std::string& path);
Trajectory ReadEurocTrajectory(const std::string& path, const TrajectoryReadOptions& options);
Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format);
Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format,
                          const TrajectoryReadOptions& options);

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
// time. Both inputs must be sorted by time (repeated stamps allowed).
std::vector<std::pair<size_t, size_t>> AssociateByTimestamp(const Trajectory& reference,
                                                            const Trajectory& estimate,
                                                            double max_difference);

}  // namespace rsslam
