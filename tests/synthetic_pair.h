// Synthetic two-view fixtures for the hypothesis-engine tests: points in
// front of camera 1, a known T_1_2, pixel noise and outliers, all seeded.
#pragma once

#include <Eigen/Core>
#include <random>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam::testing {

inline PinholeCamera TestCamera() {
  PinholeCamera c;
  c.fx = c.fy = 500;
  c.cx = 320;
  c.cy = 240;
  c.width = 640;
  c.height = 480;
  return c;
}

struct SyntheticPair {
  SE3 T_1_2;
  std::vector<Eigen::Vector3d> p_1;         // true points, camera 1
  std::vector<Eigen::Vector2d> uv_1, uv_2;  // noisy pixels
  std::vector<Eigen::Vector3d> f_1, f_2;    // their bearings
  std::vector<bool> outlier;
};

// n correspondences, a fraction `outlier_ratio` of them (exactly round(n eps))
// with the camera-2 pixel replaced by a uniform random one.
inline SyntheticPair MakeSyntheticPair(const SE3& T_1_2, int n, double outlier_ratio,
                                       double sigma_px, uint64_t seed,
                                       uint64_t noise_seed = 0) {
  const PinholeCamera cam = TestCamera();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> noise(0, sigma_px);
  // The scene from `seed`, the pixel noise from `noise_seed` (if given): a
  // fixed scene under many noise draws.
  std::mt19937_64 noise_rng(noise_seed ? noise_seed : seed ^ 0x5bd1e995u);
  SyntheticPair s;
  s.T_1_2 = T_1_2;
  const SE3 T_2_1 = T_1_2.Inverse();
  const int n_out = static_cast<int>(std::lround(n * outlier_ratio));
  while (static_cast<int>(s.p_1.size()) < n) {
    const Eigen::Vector2d uv(30 + 580 * u01(rng), 30 + 420 * u01(rng));
    const Eigen::Vector3d p_1 = cam.Backproject(uv, 4 + 8 * u01(rng));
    const Eigen::Vector3d p_2 = T_2_1 * p_1;
    if (p_2.z() < 1 || !cam.InImage(cam.Project(p_2), 5)) continue;
    const bool out = static_cast<int>(s.p_1.size()) < n_out;
    Eigen::Vector2d uv2 = cam.Project(p_2);
    if (out) uv2 = Eigen::Vector2d(640 * u01(rng), 480 * u01(rng));
    const Eigen::Vector2d uv1 = uv + Eigen::Vector2d(noise(noise_rng), noise(noise_rng));
    uv2 += Eigen::Vector2d(noise(noise_rng), noise(noise_rng));
    s.p_1.push_back(p_1);
    s.uv_1.push_back(uv1);
    s.uv_2.push_back(uv2);
    s.f_1.push_back(cam.Bearing(uv1));
    s.f_2.push_back(cam.Bearing(uv2));
    s.outlier.push_back(out);
  }
  return s;
}

// A sideways-and-forward motion with a few degrees of rotation.
inline SE3 TestMotion() {
  return SE3(ExpSO3(Eigen::Vector3d(0.02, -0.06, 0.03)), Eigen::Vector3d(0.5, 0.1, 0.3));
}

inline double RotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return RotationAngle(a.transpose() * b) * 180.0 / M_PI;
}
inline double DirectionErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

}  // namespace rsslam::testing
