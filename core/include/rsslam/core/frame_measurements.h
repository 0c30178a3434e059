// What a frontend hands an estimator for one frame (DESIGN.md, "Main types").
// Plain data, no OpenCV: descriptors stay in the frontend and are referred to
// by row.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rsslam {

enum class SensorKind { kMono, kStereo, kRgbd };
const char* ToString(SensorKind kind);
// Throws std::invalid_argument listing the known names.
SensorKind SensorKindFromString(const std::string& name);

struct ImuSample {
  double timestamp = 0;                             // s
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // rad/s, body (IMU) frame
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // m/s^2, specific force, body frame
};

struct Feature {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

  int64_t track_id = -1;  // stable across frames for the same physical point
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();  // undistorted pixel in the (left) image
  Eigen::Vector3d bearing = Eigen::Vector3d::UnitZ();  // unit vector, camera frame
  double u_right = kNone;  // stereo: column in the rectified right image
  double depth = kNone;    // RGB-D: depth along the optical axis, m
  // Stereo / RGB-D: the point in the camera frame and its covariance (m^2).
  std::optional<Eigen::Vector3d> p_c;
  Eigen::Matrix3d cov_p_c = Eigen::Matrix3d::Zero();
  int descriptor_row = -1;  // row in the frontend's descriptor matrix, -1 if none
  // Simulation only: the id of the true world point, for tests of tracking
  // and association (-1 for outliers and real data).
  int64_t true_point_id = -1;

  bool HasStereo() const { return u_right == u_right; }
  bool HasDepth() const { return depth == depth; }
};

// Per-stage wall time of the frontend, in milliseconds, in pipeline order.
struct StageTimings {
  std::vector<std::pair<std::string, double>> ms;
  void Add(const std::string& stage, double milliseconds) { ms.emplace_back(stage, milliseconds); }
  double Get(const std::string& stage) const;  // 0 when absent
};

struct FrameMeasurements {
  int frame_index = 0;
  double timestamp = 0;  // s
  SensorKind sensor = SensorKind::kMono;
  std::vector<Feature> features;
  std::vector<ImuSample> imu;  // samples in (previous frame, this frame]
  double pixel_sigma = 1.0;    // px, image measurement noise assumed by the frontend
  // Stereo: the disparity's own noise (px) when the right column was found
  // from the left keypoint (camera.h StereoMeasurementCovariance); NaN: the
  // right column's error is independent of the left's (pixel_sigma).
  double disparity_sigma = Feature::kNone;
  bool skipped = false;        // optical-flow gate: too little motion, nothing measured
  StageTimings timings;
};

}  // namespace rsslam
