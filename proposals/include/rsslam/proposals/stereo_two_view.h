// Two-view maximum-likelihood refinement of a stereo rig's motion: T_1_2 and
// every point X_i (rig 1's left frame) minimise
//   sum_i |z_1[i] - P(X_i)|^2_S + |z_2[i] - P(T_1_2^-1 X_i)|^2_S
// over the inliers, with S the pixels' covariance (StereoMeasurementCovariance)
// in both frames: Hartley & Zisserman's Gold Standard (ch. 11, there for F)
// with stereo pixels, solved by sparse Levenberg-Marquardt on the points'
// Schur complement (their appendix A6.3).
//
// Why: the 3-point estimator's error (estimators.h) reprojects p_1, which is
// triangulated from rig 1's noisy pixels, as if it were exact. Its refined
// motion is biased short by about the disparity noise squared, and with the
// shared-keypoint noise it cannot use rig 1's precise disparity. Over 1000
// noise draws on a KITTI-like rig driving 1 m past 150 points 3-60 m away
// (the scene of tests/stereo_two_view_test.cc, which runs 300-400 draws):
// independent 1 px noise, the forward error's motion -0.30% +- 0.02% short,
// this 0.00% +- 0.02%; shared-keypoint noise (1 px, 0.15 px on the
// disparity), both unbiased, but the std along the motion is 0.47% for the
// forward error against 0.23% here.
//
// The covariance is that of T_1_2 with the points marginalised,
// sigma^2 (V - sum_i W_i U_i^-1 W_i^T)^-1, in the right perturbation
// T_1_2 Exp(xi), xi = [rho; phi].
#pragma once

#include <vector>

#include <Eigen/Core>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam {

struct StereoTwoViewOptions {
  int max_iterations = 10;
  // Whitened residuals (units of pixel_sigma) with a squared norm above
  // this many pixel_sigma^2 are down-weighted (Huber), so that a wrong match
  // the RANSAC let in moves the motion little.
  double huber_px = 3.0;
};

struct StereoTwoViewResult {
  bool success = false;  // false: singular normal equations or no finite step
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;  // 0.5 sum of the robust whitened residuals^2, px^2
};

// z_1, z_2: (uL, uR, v) of the same points in rigs 1 and 2; points_1: their
// start in rig 1 (the triangulation of z_1). cov_z: S, px^2; pixel_sigma:
// the unit of the whitened residuals and of the covariance's sigma.
// T_1_2: the start, replaced by the estimate.
StereoTwoViewResult RefineStereoTwoView(const std::vector<Eigen::Vector3d>& z_1,
                                        const std::vector<Eigen::Vector3d>& z_2,
                                        const std::vector<Eigen::Vector3d>& points_1,
                                        const std::vector<int>& inliers, const StereoRig& rig,
                                        const Eigen::Matrix3d& cov_z, double pixel_sigma,
                                        const StereoTwoViewOptions& options, SE3* T_1_2,
                                        Matrix6d* covariance);

}  // namespace rsslam
