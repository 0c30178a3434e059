// First-order hypothesis covariance sigma^2 (J^T J)^-1 against Monte-Carlo:
// over noise draws on a fixed synthetic scene, the empirical covariance of the
// refined pose matches the predicted one (trace within 25%).
#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/least_squares.h"
#include "synthetic_pair.h"

namespace rsslam {
namespace {

TEST(HypothesisCovariance, MonocularFivePointMatchesMonteCarlo) {
  const SE3 T_1_2 = testing::TestMotion();
  const double sigma = 1.0;
  const int draws = 300;
  Eigen::MatrixXd empirical = Eigen::MatrixXd::Zero(5, 5), predicted = Eigen::MatrixXd::Zero(5, 5);
  const Eigen::Vector3d t_true = T_1_2.translation().normalized();
  const Eigen::Matrix<double, 3, 2> B = TangentBasisS2(t_true);
  double nees = 0;
  for (int d = 0; d < draws; ++d) {
    // The same scene (seed 9) under a new noise draw.
    const auto pair = testing::MakeSyntheticPair(T_1_2, 100, 0.0, sigma, 9, 1000 + d);
    const FivePointEstimator est(&pair.f_1, &pair.f_2, 500.0);
    RelativePose m;
    m.R_1_2 = T_1_2.rotation();
    m.t_1_2 = t_true;
    std::vector<int> all(pair.f_1.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    Eigen::MatrixXd cov;
    ASSERT_TRUE(est.Refine(all, sigma, 30, &m, &cov));
    // Error in the tangent space at the truth: [B^T dt; Log(R_true^T R)].
    Eigen::Matrix<double, 5, 1> e;
    e.head<2>() = B.transpose() * (m.t_1_2 - t_true);
    e.tail<3>() = LogSO3(T_1_2.rotation().transpose() * m.R_1_2);
    empirical += e * e.transpose();
    // The estimate's covariance in its own basis, moved to the truth's basis.
    const Eigen::Matrix<double, 3, 2> Bm = TangentBasisS2(m.t_1_2);
    Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Identity();
    A.topLeftCorner<2, 2>() = B.transpose() * Bm;
    const Eigen::MatrixXd cov_t = A * cov * A.transpose();
    predicted += cov_t;
    nees += e.dot(cov_t.ldlt().solve(e));
  }
  empirical /= draws;
  predicted /= draws;
  nees /= draws;
  EXPECT_NEAR(empirical.trace() / predicted.trace(), 1.0, 0.25)
      << "empirical\n" << empirical << "\npredicted\n" << predicted;
  EXPECT_NEAR(nees / 5.0, 1.0, 0.25);  // consistency: E[e^T P^-1 e] = dof
}

// The 5-point refinement's analytic normal equations against forward
// differences of the public Sampson residual, away from the optimum (where
// every term of the derivative matters): the covariances sigma^2 (J^T J)^-1
// agree to what the differences resolve.
TEST(HypothesisCovariance, FivePointAnalyticJacobianMatchesForwardDifferences) {
  const SE3 T_1_2 = testing::TestMotion();
  const auto pair = testing::MakeSyntheticPair(T_1_2, 100, 0.0, 1.0, 9, 77);
  const FivePointEstimator est(&pair.f_1, &pair.f_2, 500.0);
  std::vector<int> all(pair.f_1.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  RelativePose m;
  m.R_1_2 = T_1_2.rotation() * ExpSO3(Eigen::Vector3d(0.01, -0.02, 0.015));
  m.t_1_2 = (T_1_2.translation().normalized() + Eigen::Vector3d(0.05, -0.03, 0.02)).normalized();
  Eigen::MatrixXd analytic;
  RelativePose at = m;
  ASSERT_TRUE(est.Refine(all, 1.0, 0, &at, &analytic));  // no step: the covariance at m

  const Eigen::Matrix<double, 3, 2> B = TangentBasisS2(m.t_1_2);
  LeastSquaresProblem numeric;
  numeric.dim = 5;
  numeric.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    const Eigen::Matrix3d R = m.R_1_2 * ExpSO3(d.tail<3>());
    const Eigen::Vector3d t = (m.t_1_2 + B * d.head<2>()).normalized();
    r->resize(all.size());
    for (size_t k = 0; k < all.size(); ++k) (*r)[k] = est.SampsonResidual(Hat(t) * R, all[k]);
  };
  numeric.apply = [](const Eigen::VectorXd&) {};
  Eigen::MatrixXd differences;
  ASSERT_TRUE(SolveLeastSquares(numeric, 0, 1.0, &differences).success);
  EXPECT_LT((analytic - differences).norm(), 1e-4 * differences.norm())
      << "analytic\n" << analytic << "\nforward differences\n" << differences;
}

TEST(HypothesisCovariance, P3PMatchesMonteCarlo) {
  const PinholeCamera cam = testing::TestCamera();
  const SE3 T_w_c(ExpSO3(Eigen::Vector3d(0.1, -0.2, 0.05)), Eigen::Vector3d(0.5, -0.3, 1.0));
  const auto scene = testing::MakeSyntheticPair(SE3(), 60, 0.0, 0.0, 5);
  std::vector<Eigen::Vector3d> p_w;
  for (const auto& p : scene.p_1) p_w.push_back(T_w_c * p);
  const double sigma = 1.0;
  const int draws = 300;
  std::mt19937_64 rng(77);
  std::normal_distribution<double> noise(0, sigma);
  Eigen::MatrixXd empirical = Eigen::MatrixXd::Zero(6, 6), predicted = Eigen::MatrixXd::Zero(6, 6);
  for (int d = 0; d < draws; ++d) {
    std::vector<Eigen::Vector2d> uv;
    for (const auto& p : scene.p_1) uv.push_back(cam.Project(p) + Eigen::Vector2d(noise(rng), noise(rng)));
    const P3PEstimator est(&p_w, &uv, cam);
    std::vector<int> all(uv.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    SE3 T = T_w_c;
    Eigen::MatrixXd cov;
    ASSERT_TRUE(est.Refine(all, sigma, 30, &T, &cov));
    const Vector6d e = (T_w_c.Inverse() * T).Log();  // right-perturbation error
    empirical += e * e.transpose();
    predicted += cov;
  }
  empirical /= draws;
  predicted /= draws;
  EXPECT_NEAR(empirical.trace() / predicted.trace(), 1.0, 0.25)
      << "empirical\n" << empirical << "\npredicted\n" << predicted;
  // Also per block (translation, rotation): the shape, not only the size.
  const double trans_ratio =
      empirical.topLeftCorner(3, 3).trace() / predicted.topLeftCorner(3, 3).trace();
  const double rot_ratio =
      empirical.bottomRightCorner(3, 3).trace() / predicted.bottomRightCorner(3, 3).trace();
  EXPECT_NEAR(trans_ratio, 1.0, 0.25);
  EXPECT_NEAR(rot_ratio, 1.0, 0.25);
}

// sigma^2 (J^T J)^-1 of forward differences of `residuals` over SE(3) right
// perturbations of T: what the 6-dof refinements computed before their
// analytic Jacobians.
Eigen::MatrixXd ForwardDifferenceCovariance(
    const std::function<void(const SE3& T, Eigen::VectorXd* r)>& residuals, const SE3& T) {
  LeastSquaresProblem numeric;
  numeric.dim = 6;
  numeric.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    residuals(T * SE3::Exp(Vector6d(d)), r);
  };
  numeric.apply = [](const Eigen::VectorXd&) {};
  Eigen::MatrixXd cov;
  EXPECT_TRUE(SolveLeastSquares(numeric, 0, 1.0, &cov).success);
  return cov;
}

// The stereo 3-point and P3P refinements' analytic normal equations against
// forward differences of their reprojection errors, at a pose off the optimum.
TEST(HypothesisCovariance, StereoAndP3PAnalyticJacobiansMatchForwardDifferences) {
  StereoRig rig;
  rig.left = testing::TestCamera();
  rig.baseline = 0.3;
  const SE3 T_1_2 = testing::TestMotion();
  const SE3 off = T_1_2 * SE3::Exp((Vector6d() << 0.02, -0.01, 0.03, 0.01, 0.02, -0.015).finished());
  std::vector<Eigen::Vector3d> p1, p2, z2;
  for (const Eigen::Vector3d& p : testing::MakeSyntheticPair(T_1_2, 80, 0, 0, 9).p_1) {
    const Eigen::Vector3d z = rig.Project(T_1_2.Inverse() * p);
    if (z.x() - z.y() < 1) continue;
    p1.push_back(p);
    p2.push_back(rig.Triangulate(z));
    z2.push_back(z + Eigen::Vector3d(0.3, -0.2, 0.1));
  }
  std::vector<int> all(p1.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const StereoThreePointEstimator stereo(&p1, &p2, &z2, rig);
  SE3 at = off;
  Eigen::MatrixXd analytic;
  ASSERT_TRUE(stereo.Refine(all, 1.0, 0, &at, &analytic));
  const Eigen::MatrixXd stereo_numeric = ForwardDifferenceCovariance(
      [&](const SE3& T, Eigen::VectorXd* r) {
        r->resize(3 * p1.size());
        for (size_t k = 0; k < p1.size(); ++k)
          r->segment<3>(3 * k) = rig.Project(T.Inverse() * p1[k]) - z2[k];
      },
      off);
  EXPECT_LT((analytic - stereo_numeric).norm(), 1e-4 * stereo_numeric.norm())
      << "analytic\n" << analytic << "\nforward differences\n" << stereo_numeric;

  std::vector<Eigen::Vector2d> uv;
  for (const auto& z : z2) uv.emplace_back(z.x(), z.z());
  const P3PEstimator p3p(&p1, &uv, rig.left);  // p1 as world points, T as T_w_c
  at = off;
  ASSERT_TRUE(p3p.Refine(all, 1.0, 0, &at, &analytic));
  const Eigen::MatrixXd p3p_numeric = ForwardDifferenceCovariance(
      [&](const SE3& T, Eigen::VectorXd* r) {
        r->resize(2 * p1.size());
        for (size_t k = 0; k < p1.size(); ++k)
          r->segment<2>(2 * k) = rig.left.Project(T.Inverse() * p1[k]) - uv[k];
      },
      off);
  EXPECT_LT((analytic - p3p_numeric).norm(), 1e-4 * p3p_numeric.norm())
      << "analytic\n" << analytic << "\nforward differences\n" << p3p_numeric;
}

}  // namespace
}  // namespace rsslam
