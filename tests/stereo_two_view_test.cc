// The two-view maximum-likelihood stereo refinement (stereo_two_view.h)
// against the 3-point estimator's forward error, over Monte-Carlo noise
// draws on a fixed scene: a KITTI-like rig driving 1 m past 150 points
// 3-60 m away.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "rsslam/core/camera.h"
#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/stereo_two_view.h"

namespace rsslam {
namespace {

StereoRig KittiLikeRig() {
  StereoRig rig;
  rig.left.fx = rig.left.fy = 718;
  rig.left.cx = 607;
  rig.left.cy = 185;
  rig.left.width = 1241;
  rig.left.height = 376;
  rig.baseline = 0.54;
  return rig;
}

struct MonteCarlo {
  double forward_mean = 0, forward_var = 0;  // of the error along the motion, m
  Matrix6d empirical = Matrix6d::Zero(), predicted = Matrix6d::Zero();
  double iterations = 0;  // mean
  int at_limit = 0;       // draws that used every iteration allowed
};

// The 3-point refinement from the true motion and the two-view one from its
// result with the default iterations, as RsStereo3ptProposal runs them,
// `draws` times; disparity_sigma NaN: independent pixel noise.
void RunMonteCarlo(double sigma, double disparity_sigma, int draws, MonteCarlo* forward,
                   MonteCarlo* two_view) {
  const StereoRig rig = KittiLikeRig();
  const SE3 T_1_2(ExpSO3(Eigen::Vector3d(0.002, 0.01, -0.001)), Eigen::Vector3d(0.02, -0.01, 1.0));
  std::mt19937_64 scene_rng(21);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<Eigen::Vector3d> points;
  while (points.size() < 150) {
    const Eigen::Vector3d p = rig.left.Backproject(
        Eigen::Vector2d(rig.left.width * u01(scene_rng), rig.left.height * u01(scene_rng)),
        3 + 57 * u01(scene_rng));
    const Eigen::Vector3d p_2 = T_1_2.Inverse() * p;
    if (p_2.z() > 2 && rig.left.InImage(rig.left.Project(p_2), 10)) points.push_back(p);
  }
  const Eigen::Matrix3d S = StereoMeasurementCovariance(sigma, disparity_sigma);
  std::mt19937_64 rng(22);
  std::normal_distribution<double> n01(0, 1);
  auto noisy = [&](const Eigen::Vector3d& z) {  // the model S describes
    const double k = sigma * n01(rng);
    const double u_right = std::isnan(disparity_sigma) ? z.y() + sigma * n01(rng)
                                                       : z.y() + k + disparity_sigma * n01(rng);
    return Eigen::Vector3d(z.x() + k, u_right, z.z() + sigma * n01(rng));
  };
  for (int d = 0; d < draws; ++d) {
    std::vector<Eigen::Vector3d> p1, p2, z1, z2;
    for (const Eigen::Vector3d& p : points) {
      z1.push_back(noisy(rig.Project(p)));
      z2.push_back(noisy(rig.Project(T_1_2.Inverse() * p)));
      p1.push_back(rig.Triangulate(z1.back()));
      p2.push_back(rig.Triangulate(z2.back()));
    }
    std::vector<int> all(p1.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    SE3 T_forward = T_1_2;
    Eigen::MatrixXd cov_forward;
    ASSERT_TRUE(StereoThreePointEstimator(&p1, &p2, &z2, rig).Refine(all, sigma, 30, &T_forward,
                                                                     &cov_forward));
    SE3 T_two_view = T_forward;
    Matrix6d cov_two_view;
    StereoTwoViewOptions options;
    options.huber_px = 1e9;  // no outliers here: the plain likelihood
    const StereoTwoViewResult r =
        RefineStereoTwoView(z1, z2, p1, all, rig, S, sigma, options, &T_two_view, &cov_two_view);
    ASSERT_TRUE(r.success);
    two_view->iterations += static_cast<double>(r.iterations) / draws;
    two_view->at_limit += r.iterations == options.max_iterations;
    for (auto [run, T, cov] : {std::tuple<MonteCarlo*, SE3, Matrix6d>{forward, T_forward, cov_forward},
                               {two_view, T_two_view, cov_two_view}}) {
      const Vector6d e = (T_1_2.Inverse() * T).Log();
      run->empirical += e * e.transpose() / draws;
      run->predicted += cov / draws;
      const double f = T.translation().z() - T_1_2.translation().z();
      run->forward_mean += f / draws;
      run->forward_var += f * f / draws;
    }
  }
  for (MonteCarlo* run : {forward, two_view}) run->forward_var -= run->forward_mean * run->forward_mean;
}

double StandardError(const MonteCarlo& m, int draws) { return std::sqrt(m.forward_var / draws); }

// Independent 1 px noise: the disparity's noise (1.4 px) makes the forward
// error's motion short (-0.30% over 1000 draws); the two-view estimate is
// unbiased and its covariance, the points marginalised, is the empirical one.
TEST(StereoTwoView, UnbiasedWhereTheForwardErrorIsShort) {
  const int draws = 400;
  MonteCarlo forward, two_view;
  RunMonteCarlo(1.0, std::nan(""), draws, &forward, &two_view);
  std::cout << "[two-view stereo, independent noise] along the motion: forward "
            << 100 * forward.forward_mean << "% +- " << 100 * StandardError(forward, draws)
            << "% (std " << 100 * std::sqrt(forward.forward_var) << "%), two-view "
            << 100 * two_view.forward_mean << "% +- " << 100 * StandardError(two_view, draws)
            << "% (std " << 100 * std::sqrt(two_view.forward_var) << "%); two-view trace empirical / predicted "
            << two_view.empirical.trace() / two_view.predicted.trace() << ", " << two_view.iterations
            << " iterations (" << two_view.at_limit << " draws at the limit)\n";
  EXPECT_LT(forward.forward_mean, -5 * StandardError(forward, draws));
  EXPECT_LT(std::abs(two_view.forward_mean), 3 * StandardError(two_view, draws));
  EXPECT_NEAR(two_view.empirical.trace() / two_view.predicted.trace(), 1.0, 0.25);
  EXPECT_NEAR(two_view.empirical.topLeftCorner(3, 3).trace() /
                  two_view.predicted.topLeftCorner(3, 3).trace(), 1.0, 0.25);
  EXPECT_NEAR(two_view.empirical.bottomRightCorner(3, 3).trace() /
                  two_view.predicted.bottomRightCorner(3, 3).trace(), 1.0, 0.25);
}

// The shared-keypoint noise (here 0.5 px, 0.075 px on the disparity, so a
// sigma other than 1 is checked too): both are unbiased, but the forward
// error counts rig 1's precise disparity only through p_1 and the fine
// disparity of rig 2 no more than the coarse column; the two-view
// estimate's std along the motion is half of it (at 1 px and 0.15 px, 0.23%
// against 0.47% over 1000 draws).
TEST(StereoTwoView, TwiceAsPreciseWithTheSharedKeypointNoise) {
  const int draws = 300;
  MonteCarlo forward, two_view;
  RunMonteCarlo(0.5, 0.075, draws, &forward, &two_view);
  std::cout << "[two-view stereo, shared-keypoint noise] along the motion: std forward "
            << 100 * std::sqrt(forward.forward_var) << "%, two-view "
            << 100 * std::sqrt(two_view.forward_var) << "%; two-view bias " << 100 * two_view.forward_mean
            << "% +- " << 100 * StandardError(two_view, draws) << "%, trace empirical / predicted "
            << two_view.empirical.trace() / two_view.predicted.trace() << ", " << two_view.iterations
            << " iterations (" << two_view.at_limit << " draws at the limit)\n";
  EXPECT_LT(two_view.forward_var, 0.35 * forward.forward_var);
  EXPECT_LT(std::abs(two_view.forward_mean), 3 * StandardError(two_view, draws));
  EXPECT_NEAR(two_view.empirical.trace() / two_view.predicted.trace(), 1.0, 0.25);
  EXPECT_NEAR(two_view.empirical.topLeftCorner(3, 3).trace() /
                  two_view.predicted.topLeftCorner(3, 3).trace(), 1.0, 0.25);
}

// Wrong matches inside the consensus set move the Huber-weighted estimate
// less, and too few points or a degenerate scene fail rather than return a
// made-up motion.
TEST(StereoTwoView, AWrongMatchIsDownWeightedAndTooFewPointsFail) {
  const StereoRig rig = KittiLikeRig();
  const SE3 T_1_2(ExpSO3(Eigen::Vector3d(0, 0.01, 0)), Eigen::Vector3d(0, 0, 1.0));
  std::vector<Eigen::Vector3d> z1, z2, p1;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0, 1);
  while (z1.size() < 60) {
    const Eigen::Vector3d p = rig.left.Backproject(Eigen::Vector2d(100 + 1000 * u01(rng), 50 + 280 * u01(rng)),
                                                   4 + 30 * u01(rng));
    z1.push_back(rig.Project(p));
    z2.push_back(rig.Project(T_1_2.Inverse() * p));
    p1.push_back(p);
  }
  // Wrong disparities, 1.5 px too large: 1.2 px of forward error, inside the
  // RANSAC's threshold, but 10 disparity sigmas off.
  for (int i = 0; i < 60; i += 10) z2[i] += Eigen::Vector3d(0.5, -1.0, 0.5);
  std::vector<int> all(z1.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const Eigen::Matrix3d S = StereoMeasurementCovariance(1.0, 0.15);
  double error_mm[2];
  for (int k = 0; k < 2; ++k) {
    StereoTwoViewOptions options;
    if (k == 1) options.huber_px = 1e9;  // the plain likelihood
    SE3 T = T_1_2;
    Matrix6d cov;
    const StereoTwoViewResult r = RefineStereoTwoView(z1, z2, p1, all, rig, S, 1.0, options, &T, &cov);
    ASSERT_TRUE(r.success);
    // The plain likelihood converges in 3; with the Huber weights active the
    // convergence is linear (36 iterations to the end, 10 leave the motion
    // 0.15 mm from it).
    if (k == 1) {
      EXPECT_LT(r.iterations, options.max_iterations) << "converged";
    }
    error_mm[k] = 1000 * (T.translation() - T_1_2.translation()).norm();
  }
  std::cout << "[two-view stereo, 6 wrong disparities in 60] motion error " << error_mm[0]
            << " mm with the Huber weight, " << error_mm[1] << " mm without\n";
  EXPECT_LT(error_mm[0], 0.7 * error_mm[1]);

  // Too few points; all points on one ray of rig 1 (the rotation about it
  // is free): failures, the motion untouched.
  const SE3 start(ExpSO3(Eigen::Vector3d(0.01, 0.02, 0.03)), Eigen::Vector3d(0.1, 0, 0.9));
  SE3 T = start;
  EXPECT_FALSE(RefineStereoTwoView(z1, z2, p1, {0, 1}, rig, S, 1.0, StereoTwoViewOptions(), &T,
                                   nullptr)
                   .success);
  EXPECT_EQ(T.Matrix(), start.Matrix());
  std::vector<Eigen::Vector3d> ray_z1, ray_z2, ray_p1;
  for (double depth : {5.0, 8.0, 12.0, 20.0}) {
    const Eigen::Vector3d p = rig.left.Backproject(Eigen::Vector2d(700, 200), depth);
    ray_z1.push_back(rig.Project(p));
    ray_z2.push_back(rig.Project(T_1_2.Inverse() * p));
    ray_p1.push_back(p);
  }
  Matrix6d cov = Matrix6d::Constant(7);
  EXPECT_FALSE(RefineStereoTwoView(ray_z1, ray_z2, ray_p1, {0, 1, 2, 3}, rig, S, 1.0,
                                   StereoTwoViewOptions(), &T, &cov)
                   .success);
  EXPECT_EQ(T.Matrix(), start.Matrix());
  EXPECT_EQ(cov, Matrix6d::Constant(7));
}

}  // namespace
}  // namespace rsslam
