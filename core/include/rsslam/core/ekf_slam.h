// EKF monocular SLAM with 1-point RANSAC (Civera, Grasa, Davison, Montiel,
// "1-Point RANSAC for EKF Filtering", JFR 2010) and optional IMU-driven
// prediction (the UAV seed paper, eq. 4). DESIGN.md, "The systems it
// implements"; issue 8.
//
// Step(frame), for each frame:
//  1. Prediction: constant velocity (ekf_slam_model.h), or, when the frame
//     carries IMU samples and the motion model is kImu, the samples
//     integrated one interval at a time (the signal interpolated linearly to
//     the middle of each interval, the last sample held to the frame time).
//  2. Active search: every feature predicted in the image gets its
//     predicted pixel h and innovation covariance S = H P H^T + R; the
//     frontend's feature with the same track id is the candidate match, and
//     it is kept when nu^T S^-1 nu is below the chi-square quantile
//     (search_probability, 2 dof): the "individually compatible" matches.
//  3. Outlier rejection (a strategy, ekf_ransac.h; default 1-point RANSAC):
//     the low-innovation inliers. EKF update with them (optionally a
//     consider update for the features whose depth is still unknown).
//  4. Rescue: each other compatible match is tested on the updated state,
//     nu^T S^-1 nu < chi-square(rescue_probability, 2) with S = H P H^T + R;
//     a second EKF update with the rescued ones (Civera 2010 Algorithm 1).
//  5. Map management: features predicted in view at least
//     deletion_min_predicted times but measured in fewer than
//     deletion_min_ratio of them are deleted (and, with delete_out_of_view,
//     features predicted outside the image); inverse-depth features whose
//     linearity index (Civera 2008 eq. 21) is below linearity_threshold
//     become XYZ; new inverse-depth features, chosen to fill the emptiest
//     cells of an image grid, bring the count of features in view back to
//     target_visible_features.
// The frame is the world's, T_w_c; the first frame only initialises features.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/ekf_ransac.h"
#include "rsslam/core/ekf_slam_state.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

enum class EkfMotionModel { kConstantVelocity, kImu };
// "constant_velocity", "imu".
const char* ToString(EkfMotionModel model);
// Throws std::invalid_argument listing the known names.
EkfMotionModel EkfMotionModelFromString(const std::string& name);

struct EkfSlamOptions {
  EkfMotionModel motion_model = EkfMotionModel::kConstantVelocity;

  // Constant velocity: std of the unknown linear and angular accelerations
  // (the impulses V = a dt, Omega = alpha dt of Civera 2010 eq. 1).
  double sigma_linear_acceleration = 2.0;   // m/s^2
  double sigma_angular_acceleration = 2.0;  // rad/s^2

  // IMU (used on frames with IMU samples when motion_model is kImu; frames
  // without samples fall back to constant velocity): white-noise densities of
  // the accelerometer and gyro errors n_a, n_w (their discrete std over an
  // interval dt is density / sqrt(dt)). No bias is estimated: a bias must be
  // covered by these densities.
  double accel_noise_density = 0.02;  // m/s^2/sqrt(Hz)
  double gyro_noise_density = 0.002;  // rad/s/sqrt(Hz)
  Eigen::Vector3d gravity_w = Eigen::Vector3d(0, 0, -9.81);  // m/s^2, world frame
  // Axes of the IMU in the camera frame: f_c = R_c_b f_b, omega_c = R_c_b
  // omega_b. The IMU is taken as co-located with the camera (no lever arm).
  Eigen::Matrix3d R_c_b = Eigen::Matrix3d::Identity();

  // Camera prior at Initialize(): std of the position and orientation (0: the
  // first camera defines the world, Civera 2010), velocity and angular rate.
  double initial_sigma_position = 0.0;     // m
  double initial_sigma_orientation = 0.0;  // rad
  double initial_sigma_velocity = 0.1;     // m/s
  double initial_sigma_angular_velocity = 0.1;  // rad/s

  // Image noise std; 0: each frame's FrameMeasurements::pixel_sigma.
  double pixel_sigma = 0.0;  // px
  // Active search: the innovation ellipse holding this probability.
  double search_probability = 0.95;
  // Rescue of the high-innovation matches after the first update, and the
  // chi-square probability of its test (Civera 2010 Algorithm 1: chi2_{2,0.01}).
  bool rescue = true;
  double rescue_probability = 0.99;
  // Add the second-order term of the inverse-depth measurements to their
  // noise (EkfSlamState::SecondOrderNoise). The first-order EKF takes a new
  // feature's zero parallax as a fix of the camera position with the lever
  // rho linearised at rho0, while sigma_rho >> rho; on the UAV simulation
  // (hovering, Civera's prior) this term halved the pose NEES. false:
  // Civera's first-order EKF.
  bool second_order_inverse_depth = true;
  // Immature inverse-depth features (sigma_rho above mature_sigma_rho_ratio
  // times rho, or rho <= 0) update the filter by a consider update
  // (EkfSlamState::ConsiderUpdate): they refine their own depth and the
  // orientation but leave the camera position and velocity alone, whose
  // lever on them, rho, is still a guess. false: every feature updates
  // everything (Civera's EKF). On the UAV simulation with the scene's depth
  // prior it lowers the drift (bench ekf); with Civera's vague prior it does not.
  bool consider_immature_features = false;
  double mature_sigma_rho_ratio = 0.1;

  // Map management.
  int target_visible_features = 100;  // features predicted in view to keep
  int max_new_features_per_frame = 0;  // 0: no limit
  int init_grid_cols = 8, init_grid_rows = 6;  // new features go to the emptiest cells
  double border_px = 8.0;  // predictions this close to the edge are not in view
  double inverse_depth_rho0 = 0.1;    // 1/m, Civera 2008 sec. III-C
  double inverse_depth_sigma = 0.5;   // 1/m
  double linearity_threshold = 0.1;   // Civera 2008 sec. IV: switch to XYZ below 10%
  // > 0: a feature that comes with a depth (Feature::depth: RGB-D, or the
  // simulator's truth in tests) starts at rho0 = 1 / distance along its ray
  // with this relative std; 0: depths are ignored (monocular).
  double feature_depth_sigma_ratio = 0.0;
  int deletion_min_predicted = 5;
  double deletion_min_ratio = 0.5;    // measured in fewer than half: deleted
  // Delete the features predicted outside the image, so the state holds
  // only the features in view and the cost per frame stays bounded (the
  // visual-odometry use of Civera 2010); false keeps them (SLAM).
  bool delete_out_of_view = true;

  uint64_t seed = 1;  // the RANSAC stream

  bool IsValid(std::string* error) const;
};

// What one EkfSlam::Step() did (STYLE.md rule 5), one row of steps.csv.
struct EkfStepSummary {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  int step = 0;
  int frame_index = 0;
  double timestamp = 0;  // s
  bool first_frame = false;
  std::string prediction;  // "imu", "constant_velocity" ("" on the first frame)
  std::string rejection;   // the strategy's name

  int num_features = 0;        // in the frame
  int predicted_visible = 0;   // map features predicted in the image
  int matched = 0;             // of those, with a measurement of their track in the frame
  int compatible = 0;          // of those, inside the search ellipse
  int hypotheses = 0;          // RANSAC hypotheses (minimal samples) run
  int models = 0;              // models scored
  int low_innovation_inliers = 0;  // used by the first update
  int rescued = 0;                 // used by the second update
  int rejected = 0;                // compatible but neither
  double inlier_ratio = 0;         // (low_innovation_inliers + rescued) / compatible
  // RMS over the matched features of the second-order noise std (px,
  // sqrt(trace / 2) of EkfSlamState::SecondOrderNoise); 0 when disabled.
  double second_order_px = 0;
  bool rejection_success = false;
  std::string degeneracy;          // the strategy's, when it failed
  bool update_failed = false;      // an update was refused (S not positive definite)
  std::vector<int64_t> compatible_tracks;  // track ids of the compatible matches
  std::vector<int64_t> used_tracks;        // track ids of the measurements the updates used

  int features_in_state = 0;  // after map management
  int inverse_depth_features = 0;
  int xyz_features = 0;
  int state_size = 0;
  int new_features = 0;
  int deleted_features = 0;
  int converted_features = 0;

  SE3 T_w_c;  // the estimate after the update
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();

  // With the ground-truth pose: e = (p_true - p_est, dtheta), R_true =
  // R_est Exp(dtheta); NEES e^T Sigma^-1 e against the filter's 6x6 pose
  // covariance, and its position (3) and orientation (3) parts.
  bool has_ground_truth = false;
  double nees = kNaN;
  double nees_position = kNaN;
  double nees_orientation = kNaN;
  double position_error = kNaN;     // m
  double orientation_error = kNaN;  // rad

  // Wall time, ms.
  double predict_ms = 0;
  double search_ms = 0;
  double ransac_ms = 0;
  double update_ms = 0;  // the first update
  double rescue_ms = 0;  // the test and the second update
  double map_ms = 0;
  double total_ms = 0;
};

class EkfSlam {
 public:
  // Throws std::invalid_argument for invalid options or camera. A null
  // rejection means 1-point RANSAC with default options.
  EkfSlam(const EkfSlamOptions& options, const PinholeCamera& camera,
          std::shared_ptr<const EkfOutlierRejection> rejection = nullptr);

  // The camera state before the first frame (default: identity, at rest),
  // with the prior of the options. omega_c in the camera frame. Restarts the
  // filter.
  void Initialize(const SE3& T_w_c0, const Eigen::Vector3d& v_w0 = Eigen::Vector3d::Zero(),
                  const Eigen::Vector3d& omega_c0 = Eigen::Vector3d::Zero());

  // One frame; T_w_c_true only feeds the summary's errors and NEES.
  EkfStepSummary Step(const FrameMeasurements& frame,
                      const std::optional<SE3>& T_w_c_true = std::nullopt);

  const EkfSlamState& state() const { return state_; }
  const EkfSlamOptions& options() const { return options_; }
  const EkfOutlierRejection& rejection() const { return *rejection_; }
  SE3 pose() const { return state_.pose(); }
  const Trajectory& trajectory() const { return trajectory_; }  // one pose per Step

 private:
  class Hypotheses;
  void Predict(const FrameMeasurements& frame, double dt, EkfStepSummary* summary);
  // One EKF update with `batch` (full for mature features, consider for
  // the immature ones), quaternion normalised; false when refused.
  bool ApplyUpdate(const std::vector<EkfMeasurement>& batch);
  void ManageMap(const FrameMeasurements& frame, const std::vector<bool>& in_view,
                 double pixel_sigma, EkfStepSummary* summary);

  EkfSlamOptions options_;
  PinholeCamera camera_;
  std::shared_ptr<const EkfOutlierRejection> rejection_;
  EkfSlamState state_;
  Trajectory trajectory_;
  std::unordered_map<int64_t, Eigen::Vector2d> previous_uv_;  // track id -> pixel, last frame
  std::optional<ImuSample> last_imu_;  // the last sample of the previous frame
  double previous_timestamp_ = 0;
  int step_ = 0;
  double chi2_search_ = 0, chi2_rescue_ = 0;
};

}  // namespace rsslam
