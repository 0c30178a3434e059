#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>

#include "rsslam/core/landmark.h"
#include "rsslam/core/measurement_models.h"
#include "rsslam/core/particle.h"
#include "rsslam/core/rng.h"
#include "rsslam/core/small_cholesky.h"

namespace rsslam {
namespace {

SensorModel Stereo() {
  SensorModel s;
  s.kind = SensorKind::kStereo;
  s.camera = PinholeCamera{450.0, 450.0, 320.0, 240.0, 640, 480};
  s.baseline = 0.12;
  return s;
}

TEST(LandmarkEkf, UpdateReducesCovarianceAndMovesTowardsTheMeasurement) {
  const SensorModel sensor = Stereo();
  const SE3 T;
  const Eigen::Vector3d p_true(0.3, -0.2, 5.0);
  Landmark l;
  l.x = p_true + Eigen::Vector3d(0.05, 0.02, -0.3);
  l.P = Eigen::Vector3d(0.01, 0.01, 0.25).asDiagonal();
  const Eigen::Matrix3d P0 = l.P;
  const Eigen::Vector3d z = sensor.ProjectPoint(p_true);
  const Prediction pred = Predict(sensor, l, T);
  const EkfUpdateResult r = UpdateLandmark(&l, 3, z, pred.z, pred.H_landmark, sensor.Noise(z, 1.0, Feature::kNone));
  ASSERT_TRUE(r.updated);
  EXPECT_LT((l.x - p_true).norm(), (P0.diagonal().cwiseSqrt()).norm());
  EXPECT_LT((l.x - p_true).norm(), Eigen::Vector3d(0.05, 0.02, -0.3).norm());
  // P0 - P is positive semi-definite and the trace falls.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(P0 - l.P);
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-12);
  EXPECT_LT(l.P.trace(), P0.trace());
  EXPECT_TRUE(IsSymmetricPositiveDefinite(l.P));
}

TEST(LandmarkEkf, JosephFormEqualsTheStandardFormInExactArithmetic) {
  Landmark l;
  l.x << 0.1, 0.2, 3.0;
  l.P << 0.04, 0.001, 0.002, 0.001, 0.05, -0.003, 0.002, -0.003, 0.3;
  const SensorModel sensor = Stereo();
  const Prediction pred = Predict(sensor, l, SE3());
  const Eigen::Matrix3d R = sensor.Noise(pred.z, 1.5, Feature::kNone);
  const Eigen::Matrix3d H = pred.H_landmark;
  const Eigen::Matrix3d S = H * l.P * H.transpose() + R;
  const Eigen::Matrix3d K = l.P * H.transpose() * S.inverse();
  const Eigen::Matrix3d P_standard = (Eigen::Matrix3d::Identity() - K * H) * l.P;
  const Eigen::Vector3d z = pred.z + Eigen::Vector3d(1.0, -0.5, 0.7);
  const Eigen::Vector3d x_expected = l.x + K * (z - pred.z);
  const EkfUpdateResult r = UpdateLandmark(&l, 3, z, pred.z, H, R);
  ASSERT_TRUE(r.updated);
  EXPECT_LT((l.P - P_standard).norm(), 1e-10 * P_standard.norm());
  EXPECT_LT((l.x - x_expected).norm(), 1e-10);
  EXPECT_NEAR(r.mahalanobis2, (z - pred.z).dot(S.inverse() * (z - pred.z)), 1e-9);
  EXPECT_NEAR(r.log_det_2pi_S, std::log(S.determinant()) + 3 * std::log(2 * M_PI), 1e-9);
}

// The written-out Cholesky of UpdateLandmark against the textbook update
// with Eigen's general inverse, in 2 (mono) and 3 (stereo) dimensions, over
// random landmarks; and no update when S is not positive definite.
TEST(LandmarkEkf, UpdateMatchesTheTextbookFormulasInTwoAndThreeDimensions) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  for (int dim : {2, 3}) {
    for (int trial = 0; trial < 200; ++trial) {
      Landmark l;
      l.x = Eigen::Vector3d(g(rng), g(rng), 5 + g(rng));
      Eigen::Matrix3d A;
      for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = 0.2 * g(rng);
      l.P = A * A.transpose() + 1e-3 * Eigen::Matrix3d::Identity();
      Eigen::Matrix3d H, B;
      for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = 100 * g(rng);
      for (int i = 0; i < 9; ++i) B(i / 3, i % 3) = g(rng);
      const Eigen::Matrix3d R = B * B.transpose() + 0.5 * Eigen::Matrix3d::Identity();
      const Eigen::Vector3d z_hat(g(rng), g(rng), g(rng));
      const Eigen::Vector3d z = z_hat + 3 * Eigen::Vector3d(g(rng), g(rng), g(rng));
      const Eigen::MatrixXd Hd = H.topRows(dim), Rd = R.topLeftCorner(dim, dim);
      const Eigen::VectorXd nu = (z - z_hat).head(dim);
      const Eigen::MatrixXd S = Hd * l.P * Hd.transpose() + Rd;
      const Eigen::MatrixXd S_inv = S.inverse();
      const Eigen::MatrixXd K = l.P * Hd.transpose() * S_inv;
      const Eigen::Vector3d x_expected = l.x + K * nu;
      const Eigen::Matrix3d P_expected = (Eigen::Matrix3d::Identity() - K * Hd) * l.P;
      const double m2 = nu.dot(S_inv * nu);
      const EkfUpdateResult r = UpdateLandmark(&l, dim, z, z_hat, H, R);
      ASSERT_TRUE(r.valid && r.updated) << "dim " << dim << " trial " << trial;
      EXPECT_NEAR(r.mahalanobis2, m2, 1e-9 * std::max(1.0, m2));
      EXPECT_NEAR(r.log_det_2pi_S, std::log(S.determinant()) + dim * std::log(2 * M_PI), 1e-9);
      EXPECT_LT((l.x - x_expected).norm(), 1e-9 * std::max(1.0, x_expected.norm()));
      EXPECT_LT((l.P - P_expected).norm(), 1e-8 * P_expected.norm());
    }
  }
  // S = H P H^T + R with R negative definite enough: no information.
  Landmark l;
  l.P = 0.01 * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d x0 = l.x;
  for (int dim : {2, 3}) {
    const EkfUpdateResult r =
        UpdateLandmark(&l, dim, Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::Zero(), H,
                       -Eigen::Matrix3d::Identity());
    EXPECT_FALSE(r.valid);
    EXPECT_FALSE(r.updated);
    EXPECT_EQ(l.x, x0);
  }
  // A NaN in S (here from P) is no information either, not a NaN likelihood.
  Landmark bad;
  bad.P(1, 1) = std::numeric_limits<double>::quiet_NaN();
  for (int dim : {2, 3}) {
    const EkfUpdateResult r = UpdateLandmark(&bad, dim, Eigen::Vector3d(1, 2, 3),
                                             Eigen::Vector3d::Zero(), H, Eigen::Matrix3d::Identity());
    EXPECT_FALSE(r.valid);
    EXPECT_FALSE(r.updated);
  }
}

// The written-out factorisations against Eigen's general inverse, and their
// refusals (indefinite, NaN).
template <int D>
void CheckSmallCholesky(std::mt19937* gen) {
  using Mat = Eigen::Matrix<double, D, D>;
  using Vec = Eigen::Matrix<double, D, 1>;
  std::normal_distribution<double> n01;
  for (int t = 0; t < 200; ++t) {
    Mat A;
    Vec r;
    for (int i = 0; i < D; ++i) {
      r(i) = n01(*gen);
      for (int j = 0; j < D; ++j) A(i, j) = n01(*gen);
    }
    const Mat S = A * A.transpose() + 0.1 * Mat::Identity();
    Mat S_inv;
    double log_det = 0, m2 = 0;
    ASSERT_TRUE(CholeskyInverse<D>(S, &S_inv, &log_det));
    ASSERT_TRUE(CholeskyMahalanobis<D>(S, r, &m2));
    EXPECT_LT((S_inv - S.inverse()).norm(), 1e-9 * S.inverse().norm());
    EXPECT_NEAR(log_det, std::log(S.determinant()), 1e-9);
    EXPECT_NEAR(m2, r.dot(S.inverse() * r), 1e-9 * (1 + m2));
  }
  Mat indefinite = Mat::Identity();
  indefinite(D - 1, D - 1) = -1;
  Mat nan = Mat::Identity();
  nan(D - 1, D - 1) = std::numeric_limits<double>::quiet_NaN();
  Mat S_inv;
  double log_det, m2;
  const Vec r = Vec::Ones();
  EXPECT_FALSE(CholeskyInverse<D>(indefinite, &S_inv, &log_det));
  EXPECT_FALSE(CholeskyMahalanobis<D>(indefinite, r, &m2));
  EXPECT_FALSE(CholeskyInverse<D>(nan, &S_inv, &log_det));
  EXPECT_FALSE(CholeskyMahalanobis<D>(nan, r, &m2));
}

TEST(SmallCholesky, InverseLogDetAndMahalanobisMatchEigenAndRefuseBadMatrices) {
  std::mt19937 gen(4);
  CheckSmallCholesky<1>(&gen);
  CheckSmallCholesky<2>(&gen);
  CheckSmallCholesky<3>(&gen);
}

TEST(LandmarkEkf, GateRejectsOutliersWithoutChangingTheState) {
  Landmark l;
  l.x << 0.0, 0.0, 4.0;
  l.P = 0.01 * Eigen::Matrix3d::Identity();
  const Landmark before = l;
  const SensorModel sensor = Stereo();
  const Prediction pred = Predict(sensor, l, SE3());
  const Eigen::Vector3d z = pred.z + Eigen::Vector3d(80, 80, -60);
  const EkfUpdateResult r = UpdateLandmark(&l, 3, z, pred.z, pred.H_landmark, sensor.Noise(z, 1.0, Feature::kNone), 16.27);
  EXPECT_TRUE(r.valid);
  EXPECT_FALSE(r.updated);
  EXPECT_GT(r.mahalanobis2, 16.27);
  EXPECT_EQ(l.x, before.x);
  EXPECT_EQ(l.P, before.P);
}

// Innovation gives UpdateLandmark's statistics and gate decision, bit for bit,
// and leaves the landmark as it was: FastSLAM's count-only pass weighs the
// particles with it (fastslam.h, defer_map_writes).
TEST(LandmarkEkf, InnovationIsTheUpdatesStatisticsWithoutTheUpdate) {
  std::mt19937 gen(21);
  std::normal_distribution<double> n(0, 1);
  int updated = 0, gated = 0;
  for (int trial = 0; trial < 200; ++trial) {
    for (int dim : {2, 3}) {
      Landmark l;
      l.x << n(gen), n(gen), 4 + std::abs(n(gen));
      const Eigen::Matrix3d A = Eigen::Matrix3d::NullaryExpr([&] { return 0.1 * n(gen); });
      l.P = A * A.transpose() + 1e-3 * Eigen::Matrix3d::Identity();
      const SensorModel sensor = Stereo();
      const Prediction pred = Predict(sensor, l, SE3());
      // Innovations from well inside the gate to far outside it.
      const Eigen::Vector3d z = pred.z + Eigen::Vector3d(n(gen), n(gen), n(gen)) * (trial % 10);
      const Eigen::Matrix3d R = sensor.Noise(z, 1.0, Feature::kNone);
      const Landmark before = l;
      const EkfUpdateResult statistics = Innovation(l, dim, z, pred.z, pred.H_landmark, R, 16.27);
      const EkfUpdateResult update = UpdateLandmark(&l, dim, z, pred.z, pred.H_landmark, R, 16.27);
      EXPECT_EQ(statistics.valid, update.valid);
      EXPECT_EQ(statistics.updated, update.updated);
      EXPECT_EQ(std::memcmp(&statistics.mahalanobis2, &update.mahalanobis2, sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&statistics.log_det_2pi_S, &update.log_det_2pi_S, sizeof(double)), 0);
      EXPECT_EQ(statistics.innovation, update.innovation);
      EXPECT_EQ(statistics.S, update.S);
      EXPECT_EQ(update.updated, !(l.x == before.x && l.P == before.P));
      updated += update.updated;
      gated += !update.updated;
    }
  }
  EXPECT_GT(updated, 50);  // both decisions occur
  EXPECT_GT(gated, 50);
}

// 10^4 updates of one landmark from a moving camera, for every sensor and
// both parameterisations: P stays symmetric positive definite, and the
// estimate converges to the true point.
class LongRun : public ::testing::TestWithParam<SensorKind> {};

TEST_P(LongRun, CovarianceStaysSymmetricPositiveDefinite) {
  SensorModel sensor = Stereo();
  sensor.kind = GetParam();
  sensor.depth_noise.sigma_0 = 0.005;
  const Eigen::Vector3d p_true(0.5, -0.4, 6.0);
  CounterRng rng(3, 0, 0, RngStream::kTest);
  const double sigma = 0.7;
  Landmark l;
  if (sensor.kind == SensorKind::kMono) {
    const PinholeCamera& c = sensor.camera;
    const Eigen::Vector2d uv = c.Project(p_true);
    l = MakeInverseDepthLandmark(SE3(), uv, c.fx, c.fy, c.cx, c.cy, sigma, 0.1, 0.5);
  } else {
    l = MakeXyzLandmark(SE3(), p_true + Eigen::Vector3d(0.1, 0.1, 0.5), Eigen::Matrix3d::Identity() * 0.3);
  }
  int updates = 0;
  bool converted = false;
  for (int k = 0; k < 10000; ++k) {
    // Camera sweeping sideways, so a monocular landmark gains parallax.
    const double s = 2.0 * std::sin(0.01 * k);
    const SE3 T(ExpSO3(Eigen::Vector3d(0, 0.05 * std::sin(0.013 * k), 0)), Eigen::Vector3d(s, 0.1 * std::cos(0.02 * k), 0));
    const Prediction pred = Predict(sensor, l, T);
    ASSERT_TRUE(pred.valid) << "update " << k;
    Eigen::Vector3d z = sensor.ProjectPoint(T.Inverse() * p_true);
    z.x() += sigma * rng.Normal();
    z.y() += sigma * rng.Normal();
    if (sensor.kind != SensorKind::kMono) z.z() += (sensor.kind == SensorKind::kRgbd ? 0.005 : sigma) * rng.Normal();
    const EkfUpdateResult r = UpdateLandmark(&l, sensor.Dim(), z, pred.z, pred.H_landmark, sensor.Noise(z, sigma, Feature::kNone));
    updates += r.updated;
    ASSERT_TRUE(IsSymmetricPositiveDefinite(l.P)) << "update " << k << "\n" << l.P;
    // Exactly symmetric: the update symmetrises.
    ASSERT_EQ((l.P - l.P.transpose()).cwiseAbs().maxCoeff(), 0.0);
    if (l.kind == LandmarkKind::kInverseDepth && LinearityIndex(l, T.translation()) < 0.1) {
      ASSERT_TRUE(ConvertToXyz(&l));
      converted = true;
    }
  }
  EXPECT_EQ(updates, 10000);
  if (sensor.kind == SensorKind::kMono) {
    EXPECT_TRUE(converted);
  }
  EXPECT_EQ(l.kind, LandmarkKind::kXyz);
  // Converged: within 5 sigma of the truth, and the covariance is small.
  const Eigen::Vector3d e = l.x - p_true;
  EXPECT_LT(e.dot(l.P.inverse() * e), 25.0);
  EXPECT_LT(std::sqrt(l.P.trace()), 0.05);
}

INSTANTIATE_TEST_SUITE_P(AllSensors, LongRun,
                         ::testing::Values(SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd),
                         [](const ::testing::TestParamInfo<SensorKind>& info) { return ToString(info.param); });

TEST(LandmarkEkf, XyzFromCameraPointRotatesCovarianceIntoTheWorld) {
  Vector6d xi;
  xi << 1, 2, 3, 0.3, -0.5, 0.8;
  const SE3 T = SE3::Exp(xi);
  Eigen::Matrix3d cov;
  cov << 0.01, 0.002, 0, 0.002, 0.02, 0.001, 0, 0.001, 0.5;
  const Landmark l = MakeXyzLandmark(T, Eigen::Vector3d(0.1, 0.2, 4.0), cov);
  EXPECT_LT((l.x - T * Eigen::Vector3d(0.1, 0.2, 4.0)).norm(), 1e-12);
  // The covariance in camera coordinates is the one handed in.
  EXPECT_LT((T.rotation().transpose() * l.P * T.rotation() - cov).norm(), 1e-12);
}

TEST(InverseDepthFromPoint, IsTheSamePointAndConvertsBackToTheSameCovariance) {
  Vector6d xi;
  xi << 1, 2, 3, 0.3, -0.5, 0.8;
  const SE3 T = SE3::Exp(xi);
  const Eigen::Vector3d p_c(1.5, -0.7, 9.0);
  Eigen::Matrix3d cov;
  cov << 0.01, 0.002, 0.003, 0.002, 0.02, 0.001, 0.003, 0.001, 0.9;
  Landmark l = MakeInverseDepthLandmarkFromPoint(T, p_c, cov);
  EXPECT_EQ(l.kind, LandmarkKind::kInverseDepth);
  EXPECT_LT((l.anchor_w - T.translation()).norm(), 1e-12);
  EXPECT_NEAR(l.x[2], 1.0 / p_c.norm(), 1e-12);
  EXPECT_LT((l.PointWorld() - T * p_c).norm(), 1e-9);
  EXPECT_TRUE(IsSymmetricPositiveDefinite(l.P));
  // P = J cov J^T with J the numerical derivative of (theta, phi, rho) in p_c.
  auto params = [&](const Eigen::Vector3d& p) {
    const Landmark m = MakeInverseDepthLandmarkFromPoint(T, p, cov);
    return Eigen::Vector3d(m.x);
  };
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d h = 1e-6 * Eigen::Vector3d::Unit(k);
    J.col(k) = (params(p_c + h) - params(p_c - h)) / 2e-6;
  }
  EXPECT_LT((l.P - J * cov * J.transpose()).norm(), 1e-7 * l.P.norm());
  // Converting back to XYZ inverts the Jacobian: the covariance handed in.
  ASSERT_TRUE(ConvertToXyz(&l));
  EXPECT_LT((l.x - T * p_c).norm(), 1e-9);
  EXPECT_LT((T.rotation().transpose() * l.P * T.rotation() - cov).norm(), 1e-9 * cov.norm());
}

// The homogeneous world point (q, w) seen from a camera is the point the
// landmark gives: the same bits for XYZ, the same to rounding for inverse
// depth; and a first sighting's point without making the landmark is the
// made landmark's. FastSLAM's visibility test of unobserved landmarks reads it.
TEST(HomogeneousWorld, IsTheLandmarksPointFromAnyCamera) {
  CounterRng rng(21, 0, 0, RngStream::kTest);
  auto pose = [&] {
    Vector6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = (k < 3 ? 5.0 : 1.0) * (2 * rng.Uniform() - 1);
    return SE3::Exp(xi);
  };
  FirstSightings table;
  table.fx = 450;
  table.fy = 440;
  table.cx = 320;
  table.cy = 240;
  table.rho0 = 0.1;
  table.sigma_rho = 0.5;
  Eigen::Matrix3d cov = 0.01 * Eigen::Matrix3d::Identity();
  for (int trial = 0; trial < 2000; ++trial) {
    const SE3 T_w_s = pose(), T_w_c = pose();
    const Eigen::Vector3d p_c(4 * rng.Uniform() - 2, 4 * rng.Uniform() - 2, 1 + 20 * rng.Uniform());
    FirstSighting s;
    s.p_c = p_c;
    s.cov_p_c = cov;
    s.uv = Eigen::Vector2d(640 * rng.Uniform(), 480 * rng.Uniform());
    s.pixel_sigma = 1;
    for (auto kind : {FirstSighting::Parameterisation::kXyz, FirstSighting::Parameterisation::kInverseDepthFromPoint,
                      FirstSighting::Parameterisation::kInverseDepthFromPixel}) {
      s.parameterisation = kind;
      const Landmark l = table.MakeLandmark(s, T_w_s);
      double w_l = 0;
      const Eigen::Vector3d h_l = l.HomogeneousInCamera(T_w_c, &w_l);
      Eigen::Vector3d q;
      double w = 0;
      l.HomogeneousWorld(&q, &w);
      const Eigen::Vector3d h = HomogeneousInCamera(q, w, T_w_c);
      Eigen::Vector3d q_s;
      double w_s = 0;
      table.HomogeneousWorld(s, T_w_s, &q_s, &w_s);
      const Eigen::Vector3d h_s = HomogeneousInCamera(q_s, w_s, T_w_c);
      if (kind == FirstSighting::Parameterisation::kXyz) {
        ASSERT_EQ(w, 1.0);
        ASSERT_EQ(w_s, 1.0);
        ASSERT_EQ(std::memcmp(h.data(), h_l.data(), sizeof(double) * 3), 0) << trial;
        ASSERT_EQ(std::memcmp(h_s.data(), h_l.data(), sizeof(double) * 3), 0) << trial;
      } else {
        ASSERT_NEAR(w, w_l, 1e-15 * std::abs(w_l)) << trial;
        ASSERT_NEAR(w_s, w_l, 1e-12 * std::abs(w_l)) << trial;
        ASSERT_LT((h - h_l).norm(), 1e-12 * (1 + h_l.norm())) << trial;
        ASSERT_LT((h_s - h_l).norm(), 1e-12 * (1 + h_l.norm())) << trial;
      }
    }
  }
}

// Why far stereo points start in inverse depth: at 4 px of disparity the
// triangulated depth is far from Gaussian. Over noisy stereo measurements of
// one point: the XYZ estimate is biased in depth by a large fraction of its
// own predicted std, the inverse-depth one is not, and the NEES of the true
// point is close to its 3 dof in inverse depth.
TEST(InverseDepthFromPoint, FarStereoPointIsConsistentInInverseDepthNotInXyz) {
  const SensorModel sensor = Stereo();
  const StereoRig rig{sensor.camera, sensor.baseline};
  const SE3 T;
  const Eigen::Vector3d p_true(1.0, 0.5, 14.0);  // disparity 3.9 px
  const Eigen::Vector3d z_true = rig.Project(p_true);
  const double sigma = 1.0;
  CounterRng rng(5, 0, 0, RngStream::kProposal);
  double nees_id = 0, bias_xyz = 0, bias_id = 0;
  int n = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Eigen::Vector3d z = z_true + sigma * rng.NormalVector<3>();
    if (!(z.x() - z.y() > 0.5)) continue;
    Eigen::Matrix3d J;
    const Eigen::Vector3d p = rig.Triangulate(z, &J);
    const Eigen::Matrix3d cov = J * sensor.Noise(z, sigma, Feature::kNone) * J.transpose();
    const Landmark xyz = MakeXyzLandmark(T, p, cov);
    const Landmark id = MakeInverseDepthLandmarkFromPoint(T, p, cov);
    const Landmark truth = MakeInverseDepthLandmarkFromPoint(T, p_true, cov);
    const Eigen::Vector3d e_id = id.x - truth.x;
    nees_id += e_id.dot(id.P.ldlt().solve(e_id));
    // Depth error in units of the estimate's own std (z in XYZ, rho in inverse depth).
    bias_xyz += (xyz.x.z() - p_true.z()) / std::sqrt(xyz.P(2, 2));
    bias_id += e_id[2] / std::sqrt(id.P(2, 2));
    ++n;
  }
  nees_id /= n;
  bias_xyz /= n;
  bias_id /= n;
  std::cout << "[landmark numbers] far stereo point, " << n << " draws: mean NEES in inverse depth "
            << nees_id << " (3 when consistent); mean depth error / predicted std: XYZ " << bias_xyz
            << ", inverse depth " << bias_id << "\n";
  EXPECT_NEAR(nees_id, 3.0, 0.3);
  EXPECT_LT(std::abs(bias_id), 0.1);
  EXPECT_GT(std::abs(bias_xyz), 3 * std::abs(bias_id));
  // The linearity index picks inverse depth here and XYZ for a point at 0.8 m
  // (disparity 68 px: 2% relative depth std).
  Eigen::Matrix3d J;
  rig.Triangulate(z_true, &J);
  EXPECT_GT(LinearityIndexOfPoint(p_true, J * sensor.Noise(z_true, sigma, Feature::kNone) * J.transpose()), 0.1);
  const Eigen::Vector3d near(0.1, 0.05, 0.8), z_near = rig.Project(near);
  rig.Triangulate(z_near, &J);
  EXPECT_LT(LinearityIndexOfPoint(near, J * sensor.Noise(z_near, sigma, Feature::kNone) * J.transpose()), 0.1);
}

}  // namespace
}  // namespace rsslam
