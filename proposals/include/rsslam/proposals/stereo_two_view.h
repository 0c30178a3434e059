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
// shared-keypoint noise it uses rig 1's precise disparity only through p_1.
// Over 1000 noise draws on a KITTI-like rig driving 1 m past 150 points 3-60
// m away (the scene of tests/stereo_two_view_test.cc, which runs 300-400
// draws): with independent 1 px noise the forward error's motion is 0.30% +-
// 0.02% short, this one's 0.00% +- 0.02%; with the shared-keypoint noise (1
// px, 0.15 px on the disparity) both are unbiased, but the std along the
// motion is 0.47% for the forward error against 0.23% here.
//
// The covariance is that of T_1_2 with the points marginalised,
// sigma^2 (V - sum_i C_i U_i^-1 C_i^T)^-1 (V: the motion's block of the
// normal equations, U_i point i's, C_i theirs), in the right perturbation
// T_1_2 Exp(xi), xi = [rho; phi].
#pragma once

#include <vector>

#include <Eigen/Core>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam {

struct StereoTwoViewOptions {
  // Marquardt-damped; from the 3-point refinement's motion it converges in
  // 3-5 (tests/stereo_two_view_test.cc). With the Huber weights of many
  // wrong matches active the convergence is linear: 6 in 60 take 36
  // iterations, and 10 leave the motion 0.15 mm (of 2.2) from the end.
  int max_iterations = 10;
  // A point's residual in one rig, whitened (pixel_sigma times its
  // Mahalanobis norm, px), is down-weighted above this norm (Huber), so that
  // a wrong match the RANSAC let in counts less.
  double huber_px = 3.0;
};

// success false, T_1_2 and the covariance untouched: fewer than 3 inliers, a
// covariance S that is not positive definite, a point not in front of both
// rigs at the start, a step that is not finite, or a motion the points do
// not fix (the reduced system's eigenvalues more than 1e12 apart).
struct StereoTwoViewResult {
  bool success = false;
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
