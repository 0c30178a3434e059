// Feature-level simulator (issue 3, item 5): world points projected into a
// ground-truth trajectory with pixel noise, outliers and known associations,
// for fast estimator tests without images.
//
// Frame(i) depends only on (options, truth, i): its noise comes from a
// per-frame generator seeded with MixSeed(seed, i), so frames can be made in
// any order or in parallel and stay bit-identical.
//
// Inliers: track_id = true_point_id = the point's index in points_w().
// Outliers (each selected feature independently with probability
// outlier_ratio): true_point_id = -1 and a uniformly random pixel (stereo: a
// random disparity; RGB-D: a random depth in the valid range), with
//   kMismatch   (default): track_id kept, i.e. a wrong association of a real
//               landmark, the kind RANSAC must reject;
//   kFreshTrack: track_id = num_points + i * num_points + j (j the slot in the
//               frame), an id that never repeats: a spurious new track.
// Near mismatches (each feature of a frame independently with probability
// near_outlier_ratio, after the above): the observation moved by
// near_outlier_min_px to near_outlier_max_px in a random direction, track
// kept, true_point_id = -1: a wrong match on a repeated texture, which falls
// inside a filter's search ellipse so that only RANSAC can reject it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

enum class PointLayout {
  kFrustum,   // in the view frusta of random frames (depth in [min_depth, max_depth]): always seen
  kBox,       // uniform in the trajectory's bounding box grown by box_margin (use ~max_depth / 2)
  kRoomWalls, // on the 6 faces of the trajectory's bounding box grown by box_margin
  kCorridor,  // on walls at +-corridor_half_width beside the path (continued max_depth past
              // its ends), heights within +-corridor_half_height of the camera
};
// "frustum", "box", "room_walls", "corridor".
const char* ToString(PointLayout layout);
// Throws std::invalid_argument listing the known names.
PointLayout PointLayoutFromString(const std::string& name);

enum class OutlierKind { kMismatch, kFreshTrack };
const char* ToString(OutlierKind kind);  // "mismatch", "fresh_track"
OutlierKind OutlierKindFromString(const std::string& name);

struct FeatureSimOptions {
  SensorKind sensor = SensorKind::kMono;
  // Defaults: a 640x480 camera with a 65 deg horizontal field of view.
  PinholeCamera camera{500.0, 500.0, 319.5, 239.5, 640, 480};
  double baseline = 0.12;       // m, stereo
  DepthNoiseModel depth_noise;  // RGB-D depth noise, sigma(z) = sigma_0 + k z^2
  double min_depth = 0.5;       // m, a point nearer than this is not seen
  double max_depth = 20.0;      // m, nor one farther
  double min_disparity_px = 0.5;  // stereo: below this the stereo part is dropped (mono feature)
  double pixel_sigma = 1.0;     // px, Gaussian noise on u, v (and u_right)
  double outlier_ratio = 0.0;   // epsilon in [0, 1)
  OutlierKind outlier_kind = OutlierKind::kMismatch;
  double near_outlier_ratio = 0.0;  // in [0, 1)
  double near_outlier_min_px = 3.0;
  double near_outlier_max_px = 8.0;
  int num_points = 4000;
  PointLayout layout = PointLayout::kFrustum;
  double box_margin = 3.0;             // m, kBox / kRoomWalls
  double corridor_half_width = 4.0;    // m, kCorridor
  double corridor_half_height = 3.0;   // m, kCorridor (about the path)
  // Up in the world, for kCorridor (walls are vertical, i.e. along up).
  Eigen::Vector3d up_w = Eigen::Vector3d::UnitZ();
  // At most this many features a frame (0: no limit). The points kept are those
  // with the highest fixed per-point priority, so tracks persist across frames.
  int max_features_per_frame = 300;
  uint64_t seed = 0;

  bool IsValid(std::string* error) const;
};

class FeatureSimulator {
 public:
  // Generates the world points. Throws std::invalid_argument for bad options
  // or an empty trajectory.
  FeatureSimulator(const FeatureSimOptions& options, const Trajectory& truth);

  const FeatureSimOptions& options() const { return options_; }
  size_t num_frames() const { return truth_.size(); }
  const Trajectory& truth() const { return truth_; }
  const std::vector<Eigen::Vector3d>& points_w() const { return points_w_; }

  // The measurements of frame i < num_frames(). For stereo each feature
  // carries u_right and p_c = StereoRig::Triangulate(uL, uR, v) with
  // cov_p_c = J diag(sigma^2) J^T; for RGB-D depth and p_c =
  // RgbdCamera::Backproject(u, v, d) with cov_p_c = J diag(s^2, s^2, sigma_z^2) J^T.
  // Visibility is decided on the true point (depth range, in the image, for
  // stereo also in the right image) and the noisy pixel must be in the image.
  FrameMeasurements Frame(size_t i) const;

  // Ids of the points visible in frame i (before the per-frame cap), sorted.
  std::vector<int64_t> VisiblePoints(size_t i) const;

 private:
  // Counter-based stream of the near mismatches, kept apart from the frame's
  // noise stream so that enabling them leaves every other draw as it was.
  static constexpr uint32_t kNearOutlierStream = 31;
  void AddNearMismatches(size_t i, const StereoRig& rig, const RgbdCamera& rgbd,
                         FrameMeasurements* frame) const;

  FeatureSimOptions options_;
  Trajectory truth_;
  std::vector<Eigen::Vector3d> points_w_;
  std::vector<uint64_t> priority_;  // fixed random rank of each point for the cap
};

}  // namespace rsslam
