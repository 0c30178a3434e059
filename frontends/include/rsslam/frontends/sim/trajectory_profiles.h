// Ground-truth camera trajectories for the simulator (issue 3, item 2).
//
// Every profile is a C2 curve: position is a uniform cubic B-spline and
// orientation a cumulative cubic B-spline on SO(3) over the same knots
// (Kim, Kim, Shin, SIGGRAPH 1995; Lovegrove, Patron-Perez, Sibley, BMVC 2013,
// "Spline Fusion"). Pose, velocity, acceleration, angular velocity and
// angular acceleration are the spline's exact derivatives, so an IMU made
// from them (imu_simulator.h) integrates back to the poses.
//
// Frames. The profile is built in its start frame s: origin at the camera
// position at t = 0 (uav: the ground point below it), x the initial direction
// of travel, z up (against gravity). T_w_start places s in the world; identity
// means a z-up world. For a world in camera convention (y down, z forward,
// e.g. the first camera of a KITTI sequence), use StartFrameForCameraWorld().
// The camera looks along the direction of travel (z forward, x right, y down),
// tilted down by camera_tilt_deg.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

enum class TrajectoryProfile { kSmooth, kErratic, kStatic, kPureRotation, kLoop, kUav };
// "smooth", "erratic", "static", "pure_rotation", "loop", "uav".
const char* ToString(TrajectoryProfile profile);
// Throws std::invalid_argument listing the known names.
TrajectoryProfile TrajectoryProfileFromString(const std::string& name);

struct TrajectoryOptions {
  TrajectoryProfile profile = TrajectoryProfile::kSmooth;
  double duration_s = 25.0;  // s, > 0
  double rate_hz = 20.0;     // Hz, camera rate used by Sample()
  double speed = 1.5;        // m/s, cruise speed (smooth, erratic, loop, uav)
  // erratic: scale of the sudden changes (0 = none). A change alters the
  // speed by up to jerk * speed (including full stops) or the heading by up to
  // jerk * 60 deg, and shakes the camera by up to jerk * 5 deg, each within
  // about one knot interval.
  double jerk = 1.0;
  // m, loop: mean radius of the closed circuit. The loop's speed is adjusted
  // so that a whole number of laps fills duration_s and the end pose equals
  // the start pose.
  double radius = 5.0;
  double altitude = 10.0;  // m, uav: start height above the start frame's origin
  double max_turn_rate = 0.3;    // rad/s, smooth/uav: bound on the yaw rate of gentle turns
  double angular_rate = 0.5;     // rad/s, pure_rotation: peak pan/tilt rate
  double static_jitter = 0.0;    // m and rad, static: std of the control-point jitter
  double camera_tilt_deg = 0.0;  // camera pitched down from the travel direction (90: nadir)
  // Spacing of the spline knots, s. Smaller knots make the erratic changes
  // sharper (peak acceleration ~ jerk * speed / knot_interval_s).
  double knot_interval_s = 0.1;
  SE3 T_w_start;      // the start frame s in the world (see the file comment)
  uint64_t seed = 0;  // the same seed gives the same trajectory, bit for bit

  bool IsValid(std::string* error) const;
};

// R_w_s for a world in camera convention: the start frame's x (travel) is the
// world's z, its z (up) the world's -y.
SE3 StartFrameForCameraWorld(const Eigen::Vector3d& origin_w = Eigen::Vector3d::Zero());

// The full kinematic state of the camera at one time.
struct TrajectoryState {
  double t = 0;  // s
  SE3 T_w_c;
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();  // m/s, velocity of the camera centre, world
  Eigen::Vector3d a_w = Eigen::Vector3d::Zero();  // m/s^2, its acceleration, world
  // rad/s, body (camera) frame: d/dt R_w_c = R_w_c Hat(omega_c).
  Eigen::Vector3d omega_c = Eigen::Vector3d::Zero();
  Eigen::Vector3d alpha_c = Eigen::Vector3d::Zero();  // rad/s^2, d/dt omega_c
};

class ContinuousTrajectory {
 public:
  // Throws std::invalid_argument with IsValid's message for bad options.
  explicit ContinuousTrajectory(const TrajectoryOptions& options);

  const TrajectoryOptions& options() const { return options_; }
  double duration() const { return options_.duration_s; }

  // t is clamped to [0, duration]. Exact spline values and derivatives.
  TrajectoryState State(double t) const;
  SE3 Pose(double t) const { return State(t).T_w_c; }

  // Camera poses at t_k = k / rate_hz, k = 0 .. floor(duration * rate_hz).
  Trajectory Sample() const { return Sample(options_.rate_hz); }
  Trajectory Sample(double rate_hz) const;

  // Unit "up" of the start frame in the world, and gravity -g * up.
  Eigen::Vector3d UpWorld() const { return options_.T_w_start.rotation().col(2); }
  Eigen::Vector3d GravityWorld(double g = 9.81) const { return -g * UpWorld(); }

  // The spline itself, in the world frame: control point k belongs to time
  // (k - 1) * knot_interval(). For inspection and tests.
  double knot_interval() const { return dt_; }
  const std::vector<Eigen::Vector3d>& control_positions() const { return P_; }
  const std::vector<Eigen::Matrix3d>& control_rotations() const { return R_; }

 private:
  TrajectoryOptions options_;
  double dt_ = 0.1;
  std::vector<Eigen::Vector3d> P_;  // control positions, world
  std::vector<Eigen::Matrix3d> R_;  // control rotations R_w_c
  std::vector<Eigen::Vector3d> d_;  // d_[k] = Log(R_[k-1]^T R_[k]), d_[0] unused
};

}  // namespace rsslam
