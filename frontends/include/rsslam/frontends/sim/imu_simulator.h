// IMU simulator (issue 3, item 3): gyro and accelerometer samples consistent
// with a ContinuousTrajectory's exact derivatives, with white noise and
// random-walk biases in the continuous-time model of Kalibr / OpenVINS
// ("IMU Noise Model", Furgale et al.):
//   gyro  = omega_b + b_g + n_g,              n_g ~ N(0, gyro_noise_density^2 * rate_hz)
//   accel = R_w_b^T (a_w_b - g_w) + b_a + n_a, n_a ~ N(0, accel_noise_density^2 * rate_hz)
//   b_{k+1} = b_k + random_walk * sqrt(1 / rate_hz) * N(0, I)
// The IMU (body b) is rigidly attached to the camera: T_b_c, so with a lever
// arm the IMU's acceleration includes alpha x r + omega x (omega x r).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/se3.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {

struct ImuOptions {
  double rate_hz = 200.0;  // Hz
  // Continuous-time densities; defaults: the EuRoC ADIS16448 (sensor.yaml).
  double gyro_noise_density = 1.6968e-4;      // rad/s/sqrt(Hz)
  double accel_noise_density = 2.0e-3;        // m/s^2/sqrt(Hz)
  double gyro_bias_random_walk = 1.9393e-5;   // rad/s^2/sqrt(Hz)
  double accel_bias_random_walk = 3.0e-3;     // m/s^3/sqrt(Hz)
  Eigen::Vector3d initial_gyro_bias = Eigen::Vector3d::Zero();   // rad/s
  Eigen::Vector3d initial_accel_bias = Eigen::Vector3d::Zero();  // m/s^2
  // Gravity in the world frame, m/s^2. Unset: trajectory.GravityWorld(9.81),
  // i.e. against the start frame's up (z up world: (0, 0, -9.81)).
  std::optional<Eigen::Vector3d> gravity_w;
  SE3 T_b_c;          // camera in the IMU frame, p_b = T_b_c p_c; identity: co-located
  uint64_t seed = 0;  // noise and bias stream

  bool IsValid(std::string* error) const;
};

// Ground truth behind one sample.
struct ImuTruth {
  double timestamp = 0;  // s
  SE3 T_w_b;
  Eigen::Vector3d v_w_b = Eigen::Vector3d::Zero();     // m/s, IMU velocity, world
  Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();   // rad/s, noise- and bias-free gyro
  Eigen::Vector3d specific_force_b = Eigen::Vector3d::Zero();  // m/s^2, noise- and bias-free accel
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();
};

class ImuSimulator {
 public:
  // Generates every sample at t_k = k / rate_hz in [0, duration] at once (the
  // biases are a sequential random walk), so queries are cheap and do not
  // depend on their order. Throws std::invalid_argument for bad options.
  ImuSimulator(const ImuOptions& options, const ContinuousTrajectory& trajectory);

  const ImuOptions& options() const { return options_; }
  const Eigen::Vector3d& gravity_w() const { return gravity_w_; }
  const std::vector<ImuSample>& samples() const { return samples_; }
  const std::vector<ImuTruth>& truth() const { return truth_; }
  // Samples with t_prev < timestamp <= t_curr (FrameMeasurements::imu).
  std::vector<ImuSample> Between(double t_prev, double t_curr) const;
  // The exact IMU kinematics at any time t in [0, duration]; its biases are
  // the initial ones (truth()[k] holds the random-walk biases of sample k).
  ImuTruth TrueState(double t) const;

 private:
  ImuOptions options_;
  ContinuousTrajectory trajectory_;  // a copy: small (the spline's control points)
  Eigen::Vector3d gravity_w_;
  std::vector<ImuSample> samples_;
  std::vector<ImuTruth> truth_;
};

}  // namespace rsslam
