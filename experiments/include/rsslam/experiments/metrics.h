// Trajectory error metrics, defined as the evo tool defines them (Grupp,
// github.com/MichaelGrupp/evo, evo/core/metrics.py), so numbers here can be
// compared with published evo numbers:
//
//   ATE  absolute trajectory error, translation part: |p_est' - p_ref| after
//        aligning the estimate by Umeyama (SE(3), Sim(3)) or not at all.
//   RPE  relative pose error, translation part of
//        E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) (Sturm et al., IROS 2012) over
//        consecutive pairs (i, j) that are `delta` frames or `delta` metres of
//        path apart, the pairs chosen on the estimate's path as evo does.
//   KITTI odometry: the devkit's mean translational (%) and rotational
//        (deg/m) error over all 100, 200, ..., 800 m segments starting every
//        10 frames (Geiger et al., CVPR 2012; devkit evaluate_odometry.cpp).
//   Drift: end-point position error in % of the reference path length.
//
// All functions take two equally long pose lists, pose k of the estimate
// corresponding to pose k of the reference (after association).
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "rsslam/core/se3.h"

namespace rsslam {

enum class Alignment { kNone, kSE3, kSim3 };
const char* ToString(Alignment alignment);
// Throws std::invalid_argument listing the known names (none, se3, sim3).
Alignment AlignmentFromString(const std::string& name);

enum class DeltaUnit { kFrames, kMeters };
const char* ToString(DeltaUnit unit);
// Accepts "f"/"frames" and "m"/"meters"/"metres"; throws
// std::invalid_argument listing them otherwise.
DeltaUnit DeltaUnitFromString(const std::string& name);

// Statistics of an error vector, as evo (numpy) computes them: std is the
// population standard deviation, median the mean of the two middle values
// for an even count.
struct Statistics {
  size_t count = 0;
  double rmse = 0;
  double mean = 0;
  double median = 0;
  double std = 0;
  double min = 0;
  double max = 0;
  // {"rmse": ..., "mean": ..., "median": ..., "std": ..., "min": ...,
  //  "max": ..., "count": ...} with round-trip precision.
  std::string ToJson() const;
};
// Throws std::invalid_argument for an empty vector.
Statistics ComputeStatistics(const std::vector<double>& errors);

// A similarity transform: p -> scale * R * p + t.
struct Sim3 {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double scale = 1;
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return scale * (R * p) + t; }
  // Applied to a pose: rotation R * R_w_c, position scale * R * p + t.
  SE3 operator*(const SE3& T_w_c) const;
};

struct UmeyamaResult {
  bool success = false;  // false for fewer than 3 points or coincident points
  Sim3 T_to_from;        // maps `from` points onto `to` points
};
// Least-squares similarity (with_scale) or rigid transform mapping `from`
// onto `to` (Umeyama, PAMI 1991, eqs. 34-43).
UmeyamaResult UmeyamaAlignment(const std::vector<Eigen::Vector3d>& from,
                               const std::vector<Eigen::Vector3d>& to, bool with_scale);

// The estimate aligned to the reference by `alignment` (identity for kNone).
struct AlignedEstimate {
  bool success = false;
  Sim3 T_ref_est;
  std::vector<SE3> poses;
};
AlignedEstimate AlignEstimate(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                              Alignment alignment);

struct AteResult {
  bool success = false;  // false when the alignment is degenerate
  Sim3 T_ref_est;
  std::vector<double> errors;  // m, one per pose
  Statistics stats;
};
// Throws std::invalid_argument when the lists differ in length or are empty.
AteResult ComputeAte(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                     Alignment alignment);

struct RpeOptions {
  double delta = 1;  // frames (a positive integer) or metres of path
  DeltaUnit delta_unit = DeltaUnit::kFrames;
  // Choose the pairs on the reference path instead of the estimate's (evo's
  // --pairs_from_reference); evo's default is the estimate.
  bool pairs_from_reference = false;
  // Applied before the RPE; only Sim(3) changes it (the scale).
  Alignment alignment = Alignment::kNone;
  bool IsValid(std::string* error) const;
};

// Consecutive index pairs (evo's filter_pairs_by_index / filter_pairs_by_path
// with all_pairs = false): frames: (0, d), (d, 2d), ...; metres: the indices
// at which the path accumulated since the previous index first reaches
// delta, paired consecutively.
std::vector<std::pair<size_t, size_t>> ConsecutivePairs(const std::vector<SE3>& poses,
                                                        double delta, DeltaUnit unit);

struct RpeResult {
  bool success = false;  // false when no pair fits or the alignment fails
  std::string message;   // why, when !success
  std::vector<std::pair<size_t, size_t>> pairs;
  std::vector<double> errors;  // m, one per pair
  Statistics stats;
};
// Throws std::invalid_argument for invalid options or mismatched lists.
RpeResult ComputeRpe(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                     const RpeOptions& options);

struct KittiSegmentErrors {
  double length = 0;  // m
  size_t segments = 0;
  double translation_percent = 0;
  double rotation_deg_per_m = 0;
};

struct KittiOdometryResult {
  // False when the reference path is shorter than the shortest segment
  // (100 m): `message` says so and the error fields are 0.
  bool success = false;
  std::string message;
  double path_length = 0;  // m, of the reference
  size_t segments = 0;
  double translation_percent = 0;  // mean over all segments
  double rotation_deg_per_m = 0;
  std::vector<KittiSegmentErrors> per_length;  // the lengths that fit
};
// Poses are expected every frame (the devkit starts a segment every 10th).
KittiOdometryResult ComputeKittiOdometryError(const std::vector<SE3>& reference,
                                              const std::vector<SE3>& estimate);

struct DriftResult {
  bool success = false;  // false for a zero-length reference path or a failed alignment
  double path_length = 0;        // m, of the reference
  double end_point_error = 0;    // m
  double drift_percent = 0;      // 100 * end_point_error / path_length
};
DriftResult ComputeEndPointDrift(const std::vector<SE3>& reference,
                                 const std::vector<SE3>& estimate,
                                 Alignment alignment = Alignment::kNone);

// Sum of the distances between consecutive positions.
double PathLength(const std::vector<SE3>& poses);

}  // namespace rsslam
