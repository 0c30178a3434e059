// The simulated flights of the EKF SLAM experiments (issue 8), shared by
// `rsslam bench ekf`, `rsslam ekf-compare` and tests/ekf_*_test.cc, so that
// the tests check the very runs the figures show: a trajectory profile, the
// feature-level simulator (frontends/sim/feature_simulator.h) at 640x480,
// an IMU (imu_simulator.h), and, on top of the simulator's own
// mismatches (a uniformly random pixel, which the search ellipse rejects),
// "near" mismatches: a feature moved by a few pixels, the kind of wrong
// match (a repeated texture) that falls inside the ellipse and only RANSAC
// can reject.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/rng.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam::ekf_scenario {

struct Options {
  TrajectoryOptions trajectory;
  FeatureSimOptions features;
  ImuOptions imu;
  int frames = 0;  // 0: the whole trajectory
};

// The UAV flight of experiments/worlds/uav_field.yaml at feature level:
// 20 Hz, fx = 450 at 640x480, 12 m altitude, 3 m/s, camera 60 deg down,
// IMU at 200 Hz with the EuRoC ADIS16448 noise; image noise 0.5 px (the
// seed paper's). Points 8-30 m in front of the cameras: the field seen from
// 6-18 m of altitude through the tilted camera, and the boxes on it.
inline Options Uav(uint64_t seed, double duration_s = 30.0) {
  Options o;
  o.trajectory.profile = TrajectoryProfile::kUav;
  o.trajectory.duration_s = duration_s;
  o.trajectory.rate_hz = 20.0;
  o.trajectory.speed = 3.0;
  o.trajectory.altitude = 12.0;
  o.trajectory.camera_tilt_deg = 60.0;
  o.trajectory.seed = seed;
  o.features.sensor = SensorKind::kMono;
  o.features.camera = PinholeCamera{450.0, 450.0, 319.5, 239.5, 640, 480};
  o.features.pixel_sigma = 0.5;
  o.features.min_depth = 8.0;
  o.features.max_depth = 30.0;
  o.features.num_points = 30000;
  o.features.max_features_per_frame = 300;
  o.features.outlier_ratio = 0.05;
  o.features.seed = seed + 1000;
  o.imu.rate_hz = 200.0;
  o.imu.seed = seed + 2000;
  return o;
}

// Erratic flight: the erratic profile (sudden stops, accelerations and
// sharp turns of 30-60 deg within 0.4 s, camera shaken by up to 5 deg) at
// UAV speed, camera tilted down.
inline Options Erratic(uint64_t seed, double duration_s = 15.0) {
  Options o = Uav(seed, duration_s);
  o.trajectory.profile = TrajectoryProfile::kErratic;
  o.trajectory.jerk = 1.0;
  o.trajectory.speed = 3.0;
  o.trajectory.camera_tilt_deg = 30.0;
  return o;
}

// The filter for these flights: IMU-driven prediction, the start velocity
// known (the runs start from the true state), and an inverse-depth prior
// for the scene: rho0 = 0.06 (about the ground along the optical axis at
// 12 m of altitude, 14 m) with sigma 0.07, so that the 95% interval spans
// 5 m to infinity (Civera 2008 sec. III-C; their 0.1 +- 0.5 suits a
// hand-held camera indoors). Features whose depth is still unknown update
// by the consider update (ekf_slam.h).
inline EkfSlamOptions FilterOptions(EkfMotionModel motion = EkfMotionModel::kImu) {
  EkfSlamOptions o;
  o.motion_model = motion;
  o.initial_sigma_velocity = 0.01;
  o.initial_sigma_angular_velocity = 0.01;
  o.inverse_depth_rho0 = 0.06;
  o.inverse_depth_sigma = 0.07;
  o.consider_immature_features = true;
  return o;
}

class Scenario {
 public:
  explicit Scenario(const Options& options)
      : options_(options), trajectory_(options.trajectory), truth_(trajectory_.Sample()) {
    if (options_.frames > 0 && static_cast<size_t>(options_.frames) < truth_.size())
      truth_.resize(options_.frames);
    features_ = std::make_unique<FeatureSimulator>(options_.features, truth_);
    imu_ = std::make_unique<ImuSimulator>(options_.imu, trajectory_);
  }

  size_t size() const { return truth_.size(); }
  const PinholeCamera& camera() const { return options_.features.camera; }
  const Options& options() const { return options_; }
  const Trajectory& truth() const { return truth_; }
  TrajectoryState State(size_t i) const { return trajectory_.State(truth_[i].timestamp); }
  const ImuSimulator& imu() const { return *imu_; }
  const FeatureSimulator& features() const { return *features_; }

  // Frame i with the IMU samples since frame i - 1 (the near mismatches are
  // the simulator's, features.near_outlier_ratio).
  FrameMeasurements Frame(size_t i) const {
    FrameMeasurements f = features_->Frame(i);
    if (i > 0) f.imu = imu_->Between(truth_[i - 1].timestamp, truth_[i].timestamp);
    return f;
  }

 private:
  Options options_;
  ContinuousTrajectory trajectory_;
  Trajectory truth_;
  std::unique_ptr<FeatureSimulator> features_;
  std::unique_ptr<ImuSimulator> imu_;
};

// One run from the true initial pose and velocity (the scale of monocular
// SLAM comes from them, and from the accelerometer with IMU prediction).
// With `divergence_m`, the run stops at the first frame whose position
// error exceeds it (the remaining frames are not run).
inline std::vector<EkfStepSummary> Run(const Scenario& scenario, const EkfSlamOptions& options,
                                       std::shared_ptr<const EkfOutlierRejection> rejection,
                                       std::optional<double> divergence_m = std::nullopt) {
  EkfSlam slam(options, scenario.camera(), std::move(rejection));
  const TrajectoryState s0 = scenario.State(0);
  slam.Initialize(s0.T_w_c, s0.v_w, s0.omega_c);
  std::vector<EkfStepSummary> steps;
  steps.reserve(scenario.size());
  for (size_t i = 0; i < scenario.size(); ++i) {
    steps.push_back(slam.Step(scenario.Frame(i), scenario.truth()[i].T_w_c));
    if (divergence_m && steps.back().position_error > *divergence_m) break;
  }
  return steps;
}

}  // namespace rsslam::ekf_scenario
