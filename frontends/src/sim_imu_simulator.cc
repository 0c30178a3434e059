#include "rsslam/frontends/sim/imu_simulator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {

bool ImuOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  auto nonneg = [](double x) { return std::isfinite(x) && x >= 0; };
  if (!(std::isfinite(rate_hz) && rate_hz > 0)) return fail("rate_hz must be positive");
  if (!nonneg(gyro_noise_density)) return fail("gyro_noise_density must be non-negative");
  if (!nonneg(accel_noise_density)) return fail("accel_noise_density must be non-negative");
  if (!nonneg(gyro_bias_random_walk)) return fail("gyro_bias_random_walk must be non-negative");
  if (!nonneg(accel_bias_random_walk)) return fail("accel_bias_random_walk must be non-negative");
  if (!initial_gyro_bias.allFinite() || !initial_accel_bias.allFinite())
    return fail("initial biases must be finite");
  if (gravity_w && !gravity_w->allFinite()) return fail("gravity_w must be finite");
  if (!T_b_c.translation().allFinite() || !IsRotation(T_b_c.rotation(), 1e-6))
    return fail("T_b_c must be a finite rigid transform");
  return true;
}

ImuSimulator::ImuSimulator(const ImuOptions& options, const ContinuousTrajectory& trajectory)
    : options_(options), trajectory_(trajectory) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("ImuOptions: " + error);
  gravity_w_ = options_.gravity_w ? *options_.gravity_w : trajectory_.GravityWorld(9.81);

  // Discrete-time equivalents of the continuous densities (Kalibr IMU noise
  // model): white noise sigma_d = sigma_c sqrt(rate), random walk
  // sigma_bd = sigma_bc sqrt(1 / rate).
  const double sqrt_rate = std::sqrt(options_.rate_hz);
  const double sg = options_.gyro_noise_density * sqrt_rate;
  const double sa = options_.accel_noise_density * sqrt_rate;
  const double sbg = options_.gyro_bias_random_walk / sqrt_rate;
  const double sba = options_.accel_bias_random_walk / sqrt_rate;

  SimRandom rng(MixSeed(options_.seed, 0x1A5E));
  const long n = static_cast<long>(std::floor(trajectory_.duration() * options_.rate_hz + 1e-9));
  samples_.reserve(n + 1);
  truth_.reserve(n + 1);
  Eigen::Vector3d bg = options_.initial_gyro_bias, ba = options_.initial_accel_bias;
  for (long k = 0; k <= n; ++k) {
    ImuTruth truth = TrueState(static_cast<double>(k) / options_.rate_hz);
    truth.gyro_bias = bg;
    truth.accel_bias = ba;
    ImuSample s;
    s.timestamp = truth.timestamp;
    // Draw order fixed (gyro noise, accel noise, gyro walk, accel walk) so a
    // zero density never shifts the other streams.
    const Eigen::Vector3d ng = rng.Normal3(), na = rng.Normal3();
    const Eigen::Vector3d wg = rng.Normal3(), wa = rng.Normal3();
    s.gyro = truth.omega_b + bg + sg * ng;
    s.accel = truth.specific_force_b + ba + sa * na;
    samples_.push_back(s);
    truth_.push_back(truth);
    bg += sbg * wg;
    ba += sba * wa;
  }
}

ImuTruth ImuSimulator::TrueState(double t) const {
  const TrajectoryState s = trajectory_.State(t);
  const SE3 T_c_b = options_.T_b_c.Inverse();
  const Eigen::Vector3d& r_c = T_c_b.translation();  // IMU origin in the camera frame
  const Eigen::Matrix3d& R_w_c = s.T_w_c.rotation();
  ImuTruth out;
  out.timestamp = s.t;
  out.T_w_b = s.T_w_c * T_c_b;
  // Rigid body: v_b = v_c + R (w x r), a_b = a_c + R (alpha x r + w x (w x r)).
  out.v_w_b = s.v_w + R_w_c * s.omega_c.cross(r_c);
  const Eigen::Vector3d a_w_b =
      s.a_w + R_w_c * (s.alpha_c.cross(r_c) + s.omega_c.cross(s.omega_c.cross(r_c)));
  const Eigen::Matrix3d& R_b_c = options_.T_b_c.rotation();
  out.omega_b = R_b_c * s.omega_c;
  out.specific_force_b = out.T_w_b.rotation().transpose() * (a_w_b - gravity_w_);
  out.gyro_bias = options_.initial_gyro_bias;
  out.accel_bias = options_.initial_accel_bias;
  return out;
}

std::vector<ImuSample> ImuSimulator::Between(double t_prev, double t_curr) const {
  auto first = std::upper_bound(samples_.begin(), samples_.end(), t_prev,
                                [](double t, const ImuSample& s) { return t < s.timestamp; });
  auto last = std::upper_bound(samples_.begin(), samples_.end(), t_curr,
                               [](double t, const ImuSample& s) { return t < s.timestamp; });
  if (last <= first) return {};
  return std::vector<ImuSample>(first, last);
}

}  // namespace rsslam
