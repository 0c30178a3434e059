#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <stdexcept>
#include <vector>

#include "rsslam/core/landmark.h"
#include "rsslam/core/measurement_models.h"
#include "rsslam/core/rng.h"

namespace rsslam {
namespace {

PinholeCamera TestCamera() { return PinholeCamera{450.0, 460.0, 320.0, 240.0, 640, 480}; }

SensorModel MakeSensor(SensorKind kind) {
  SensorModel s;
  s.kind = kind;
  s.camera = TestCamera();
  s.baseline = 0.12;
  s.depth_noise.sigma_0 = 0.002;
  return s;
}

SE3 TestPose() {
  Vector6d xi;
  xi << 0.3, -0.2, 0.5, 0.1, -0.25, 0.15;
  return SE3::Exp(xi);
}

// A landmark of `kind` at a point ~4 m in front of TestPose().
Landmark TestLandmark(LandmarkKind kind) {
  const SE3 T = TestPose();
  const Eigen::Vector3d p_w = T * Eigen::Vector3d(0.4, -0.3, 4.0);
  Landmark l;
  if (kind == LandmarkKind::kXyz) {
    l.kind = LandmarkKind::kXyz;
    l.x = p_w;
  } else {
    l.kind = LandmarkKind::kInverseDepth;
    l.anchor_w = T.translation() + Eigen::Vector3d(-0.5, 0.2, -0.3);
    const Eigen::Vector3d d = p_w - l.anchor_w;
    const Eigen::Vector2d a = AnglesFromRay(d);
    l.x << a[0], a[1], 1.0 / d.norm();
  }
  return l;
}

struct Case {
  SensorKind sensor;
  LandmarkKind landmark;
};

class MeasurementJacobians : public ::testing::TestWithParam<Case> {};

TEST_P(MeasurementJacobians, MatchCentralDifferences) {
  const SensorModel sensor = MakeSensor(GetParam().sensor);
  const Landmark l = TestLandmark(GetParam().landmark);
  const SE3 T = TestPose();
  const Prediction pred = Predict(sensor, l, T, true);
  ASSERT_TRUE(pred.valid);
  ASSERT_TRUE(pred.visible);
  const int dim = sensor.Dim();
  const double h = 1e-6;
  // Landmark state.
  for (int k = 0; k < 3; ++k) {
    Landmark lp = l, lm = l;
    lp.x[k] += h;
    lm.x[k] -= h;
    const Eigen::Vector3d num =
        (Predict(sensor, lp, T).z - Predict(sensor, lm, T).z) / (2 * h);
    for (int r = 0; r < dim; ++r)
      EXPECT_NEAR(pred.H_landmark(r, k), num[r], 1e-4 * (1 + std::abs(num[r]))) << "row " << r << " col " << k;
  }
  // Pose, right perturbation T * Exp(xi).
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d[k] = h;
    const Eigen::Vector3d num =
        (Predict(sensor, l, T * SE3::Exp(d)).z - Predict(sensor, l, T * SE3::Exp(-d)).z) / (2 * h);
    for (int r = 0; r < dim; ++r)
      EXPECT_NEAR(pred.H_pose(r, k), num[r], 1e-4 * (1 + std::abs(num[r]))) << "row " << r << " col " << k;
  }
  for (int r = dim; r < 3; ++r) EXPECT_EQ(pred.H_landmark.row(r).norm(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(
    AllModels, MeasurementJacobians,
    ::testing::Values(Case{SensorKind::kMono, LandmarkKind::kXyz},
                      Case{SensorKind::kMono, LandmarkKind::kInverseDepth},
                      Case{SensorKind::kStereo, LandmarkKind::kXyz},
                      Case{SensorKind::kStereo, LandmarkKind::kInverseDepth},
                      Case{SensorKind::kRgbd, LandmarkKind::kXyz},
                      Case{SensorKind::kRgbd, LandmarkKind::kInverseDepth}),
    [](const ::testing::TestParamInfo<Case>& info) {
      return std::string(ToString(info.param.sensor)) + "_" + ToString(info.param.landmark);
    });

TEST(MeasurementModels, PredictionMatchesTheCameraModels) {
  const SE3 T = TestPose();
  const Landmark l = TestLandmark(LandmarkKind::kXyz);
  const Eigen::Vector3d p_c = T.Inverse() * l.x;
  const StereoRig rig{TestCamera(), 0.12};
  EXPECT_LT((Predict(MakeSensor(SensorKind::kStereo), l, T).z - rig.Project(p_c)).norm(), 1e-9);
  const Eigen::Vector2d uv = TestCamera().Project(p_c);
  EXPECT_LT((Predict(MakeSensor(SensorKind::kMono), l, T).z.head<2>() - uv).norm(), 1e-9);
  EXPECT_NEAR(Predict(MakeSensor(SensorKind::kRgbd), l, T).z.z(), p_c.z(), 1e-12);
}

// A stereo frame's disparity sigma selects the shared-keypoint covariance;
// without one (NaN, the feature-level simulator) the three are independent.
// Mono and RGB-D ignore it.
TEST(MeasurementModels, StereoNoiseFollowsTheFramesDisparitySigma) {
  const Eigen::Vector3d z(300, 290, 200);
  const SensorModel stereo = MakeSensor(SensorKind::kStereo);
  EXPECT_EQ(stereo.Noise(z, 1.5, 0.1), StereoMeasurementCovariance(1.5, 0.1));
  EXPECT_EQ(stereo.Noise(z, 1.5, Feature::kNone), (2.25 * Eigen::Matrix3d::Identity()).eval());
  for (SensorKind kind : {SensorKind::kMono, SensorKind::kRgbd})
    EXPECT_EQ(MakeSensor(kind).Noise(z, 1.5, 0.1), MakeSensor(kind).Noise(z, 1.5, Feature::kNone));
}

TEST(MeasurementModels, PredictedVisibleEqualsThePredictionsFlag) {
  // Points all around the camera, near and far, and inverse-depth points at
  // infinity, through every sensor's depth range and image border.
  const SE3 T = TestPose();
  CounterRng rng(3, 0, 0, RngStream::kTest);
  int visible = 0, total = 0;
  for (SensorKind kind : {SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd}) {
    SensorModel sensor = MakeSensor(kind);
    sensor.min_depth = 0.5;
    sensor.max_depth = 20.0;
    sensor.border_px = 8;
    for (int i = 0; i < 2000; ++i) {
      auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * rng.Uniform(); };
      const Eigen::Vector3d p_c(uniform(-15, 15), uniform(-12, 12), uniform(-5, 30));
      Landmark l = TestLandmark(i % 2 ? LandmarkKind::kXyz : LandmarkKind::kInverseDepth);
      if (l.kind == LandmarkKind::kXyz) {
        l.x = T * p_c;
      } else {
        const Eigen::Vector3d d = T * p_c - l.anchor_w;
        const Eigen::Vector2d a = AnglesFromRay(d);
        l.x << a[0], a[1], i % 10 == 0 ? 0.0 : 1.0 / d.norm();
      }
      const bool expected = Predict(sensor, l, T).visible;
      ASSERT_EQ(PredictedVisible(sensor, l, T), expected) << ToString(kind) << " point " << i;
      visible += expected;
      ++total;
    }
  }
  // Both answers occur often enough for the comparison to mean something.
  EXPECT_GT(visible, total / 10);
  EXPECT_LT(visible, total * 9 / 10);
}

TEST(MeasurementModels, BehindTheCameraIsInvalid) {
  const SE3 T = TestPose();
  Landmark l;
  l.x = T * Eigen::Vector3d(0, 0, -2);
  EXPECT_FALSE(Predict(MakeSensor(SensorKind::kStereo), l, T).valid);
  EXPECT_FALSE(Predict(MakeSensor(SensorKind::kMono), l, T).valid);
}

TEST(MeasurementModels, InverseDepthAtInfinityStillProjectsInMono) {
  const SE3 T = TestPose();
  Landmark l = TestLandmark(LandmarkKind::kInverseDepth);
  l.x[2] = 0;  // a point at infinity: pure direction
  const Prediction pred = Predict(MakeSensor(SensorKind::kMono), l, T);
  ASSERT_TRUE(pred.valid);
  const Eigen::Vector3d dir_c = T.rotation().transpose() * RayFromAngles(l.x[0], l.x[1]);
  EXPECT_LT((pred.z.head<2>() - TestCamera().Project(dir_c)).norm(), 1e-9);
  EXPECT_FALSE(Predict(MakeSensor(SensorKind::kStereo), l, T).valid);  // needs a metric point
}

TEST(InverseDepth, NewLandmarkReprojectsToItsPixelAndHasProperCovariance) {
  const SE3 T = TestPose();
  const PinholeCamera c = TestCamera();
  const Eigen::Vector2d uv(100.0, 400.0);
  const Landmark l = MakeInverseDepthLandmark(T, uv, c.fx, c.fy, c.cx, c.cy, 1.0, 0.1, 0.5);
  EXPECT_EQ(l.kind, LandmarkKind::kInverseDepth);
  EXPECT_LT((l.anchor_w - T.translation()).norm(), 1e-12);
  const Prediction pred = Predict(MakeSensor(SensorKind::kMono), l, T);
  ASSERT_TRUE(pred.valid);
  EXPECT_LT((pred.z.head<2>() - uv).norm(), 1e-9);
  EXPECT_TRUE(IsSymmetricPositiveDefinite(l.P));
  // The propagated angle covariance maps back to ~1 px^2 in the image:
  // H_angles P_angles H_angles^T = sigma^2 I, since the angles depend only on uv.
  const Eigen::Matrix2d back = pred.H_landmark.topLeftCorner<2, 2>() * l.P.topLeftCorner<2, 2>() *
                               pred.H_landmark.topLeftCorner<2, 2>().transpose();
  EXPECT_LT((back - Eigen::Matrix2d::Identity()).norm(), 1e-6);
}

TEST(InverseDepth, ConversionKeepsThePointAndPropagatesCovariance) {
  Landmark l = TestLandmark(LandmarkKind::kInverseDepth);
  l.P << 1e-4, 2e-6, 1e-6, 2e-6, 2e-4, -3e-6, 1e-6, -3e-6, 1e-3;
  const Landmark id = l;
  const Eigen::Vector3d p = l.PointWorld();
  ASSERT_TRUE(ConvertToXyz(&l));
  EXPECT_EQ(l.kind, LandmarkKind::kXyz);
  EXPECT_LT((l.x - p).norm(), 1e-12);
  // Numerical d(p_w)/d(theta, phi, rho).
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) {
    Landmark a = id, b = id;
    a.x[k] += 1e-7;
    b.x[k] -= 1e-7;
    J.col(k) = (a.PointWorld() - b.PointWorld()) / 2e-7;
  }
  const Eigen::Matrix3d expected = J * id.P * J.transpose();
  EXPECT_LT((l.P - expected).norm(), 1e-6 * expected.norm());
  EXPECT_TRUE(IsSymmetricPositiveDefinite(l.P));
  // Predictions agree before and after (same point).
  const SE3 T = TestPose();
  for (SensorKind s : {SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd})
    EXPECT_LT((Predict(MakeSensor(s), l, T).z - Predict(MakeSensor(s), id, T).z).norm(), 1e-8);
  Landmark bad = id;
  bad.x[2] = -0.1;
  EXPECT_FALSE(ConvertToXyz(&bad));
  EXPECT_EQ(bad.kind, LandmarkKind::kInverseDepth);
}

TEST(InverseDepth, LinearityIndexFallsWithParallaxAndDepthCertainty) {
  Landmark l;
  l.kind = LandmarkKind::kInverseDepth;
  l.anchor_w.setZero();
  l.x << 0.0, 0.0, 0.2;  // 5 m along +z
  l.P = Eigen::Vector3d(1e-6, 1e-6, 0.01).asDiagonal();
  // Seen from the anchor (no parallax): cos(alpha) = 1.
  const double at_anchor = LinearityIndex(l, Eigen::Vector3d::Zero());
  const double sideways = LinearityIndex(l, Eigen::Vector3d(3.0, 0, 0));
  EXPECT_GT(at_anchor, sideways);
  // Civera eq. 21 by hand at the anchor: 4 (sigma_rho / rho^2) / d.
  EXPECT_NEAR(at_anchor, 4 * (0.1 / 0.04) / 5.0, 1e-12);
  Landmark certain = l;
  certain.P(2, 2) = 1e-6;
  EXPECT_LT(LinearityIndex(certain, Eigen::Vector3d::Zero()), at_anchor);
}

// Two views of a near point, for UpdateInverseDepthAtSecondView: camera 1 at
// the origin, camera 2 moved forward and right, the point 1.3 m away (inverse
// depth 0.77, against the prior's 0.1 +- 0.5).
struct SecondView {
  SensorModel sensor = MakeSensor(SensorKind::kMono);
  SE3 T1;  // identity
  SE3 T2 = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.1, 0.0, 0.6));
  Eigen::Vector3d p_w = Eigen::Vector3d(0.5, 0.1, 1.2);
  Eigen::Vector2d Pixel(const SE3& T, const Eigen::Vector3d& p) const {
    return sensor.camera.Project(T.Inverse() * p);
  }
  Landmark Make(const Eigen::Vector2d& uv1, double rho0 = 0.1) const {
    const PinholeCamera& c = sensor.camera;
    return MakeInverseDepthLandmark(T1, uv1, c.fx, c.fy, c.cx, c.cy, 1.0, rho0, 0.5);
  }
};

TEST(SecondView, IteratedUpdateReachesANearDepthThatOneEkfStepDoesNot) {
  const SecondView v;
  const Eigen::Vector2d z = v.Pixel(v.T2, v.p_w);
  const double rho_true = 1.0 / v.p_w.norm();
  Landmark iterated = v.Make(v.Pixel(v.T1, v.p_w));
  const EkfUpdateResult r =
      UpdateInverseDepthAtSecondView(&iterated, v.sensor, v.T2, z, Eigen::Matrix2d::Identity(), 13.82);
  ASSERT_TRUE(r.valid);
  ASSERT_TRUE(r.updated);
  // The prior (0.1 +- 0.5) pulls the depth slightly; the two views dominate.
  EXPECT_NEAR(iterated.x[2], rho_true, 0.01 * rho_true);
  EXPECT_LT(std::sqrt(iterated.P(2, 2)), 0.05 * rho_true);
  EXPECT_TRUE(IsSymmetricPositiveDefinite(iterated.P));
  // Noise-free pixels: the distance is the prior's term, ((rho - rho0) / sigma)^2.
  const double prior_term = std::pow((iterated.x[2] - 0.1) / 0.5, 2);
  EXPECT_NEAR(r.mahalanobis2, prior_term, 0.02 * prior_term);
  // One EKF step linearised at the prior depth (10 m) lands far off.
  Landmark one_step = v.Make(v.Pixel(v.T1, v.p_w));
  const Prediction pred = Predict(v.sensor, one_step, v.T2);
  ASSERT_TRUE(pred.valid);
  Eigen::Vector3d z3 = Eigen::Vector3d::Zero();
  z3.head<2>() = z;
  UpdateLandmark(&one_step, 2, z3, pred.z, pred.H_landmark, Eigen::Matrix3d::Identity());
  std::cout << "[measurement numbers] second view, inverse depth: true " << rho_true << ", iterated "
            << iterated.x[2] << ", one EKF step " << one_step.x[2] << "\n";
  EXPECT_GT(std::abs(one_step.x[2] - rho_true), 0.2 * rho_true);
}

TEST(SecondView, APixelOffTheEpipolarLineIsGatedAndOneOnItSetsAnotherDepth) {
  const SecondView v;
  const Eigen::Vector2d z = v.Pixel(v.T2, v.p_w);
  // The epipolar direction at z: the pixels of the anchor ray at other depths.
  const Eigen::Vector2d along = (v.Pixel(v.T2, 1.1 * v.p_w) - v.Pixel(v.T2, 0.9 * v.p_w)).normalized();
  const Eigen::Vector2d normal(-along.y(), along.x());
  Landmark l_along = v.Make(v.Pixel(v.T1, v.p_w));
  const EkfUpdateResult r_along = UpdateInverseDepthAtSecondView(
      &l_along, v.sensor, v.T2, z + 4.0 * along, Eigen::Matrix2d::Identity(), 13.82);
  ASSERT_TRUE(r_along.updated);
  EXPECT_GT(std::abs(l_along.x[2] - 1.0 / v.p_w.norm()), 0.01);
  // 9 px across the line: beyond the gate, statistics only, the landmark unchanged.
  Landmark l_out = v.Make(v.Pixel(v.T1, v.p_w));
  const Landmark before = l_out;
  const EkfUpdateResult r_out = UpdateInverseDepthAtSecondView(
      &l_out, v.sensor, v.T2, z + 9.0 * normal, Eigen::Matrix2d::Identity(), 13.82);
  EXPECT_TRUE(r_out.valid);
  EXPECT_FALSE(r_out.updated);
  EXPECT_GT(r_out.mahalanobis2, 13.82);
  EXPECT_EQ(l_out.x, before.x);
  EXPECT_EQ(l_out.P, before.P);
}

// With the prior a draw around the true depth (as the angles' is, from the
// noisy first pixel), the distance at the solution is chi-square with 2 dof
// (5 observations, 3 unknowns).
TEST(SecondView, StatisticIsChiSquareTwoUnderPixelNoise) {
  const SecondView v;
  CounterRng rng(7, 0, 0, 0u);
  const int n = 4000;
  double sum = 0;
  int beyond_95 = 0;
  double rho_error = 0;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2d uv1 = v.Pixel(v.T1, v.p_w) + Eigen::Vector2d(rng.Normal(), rng.Normal());
    const Eigen::Vector2d z = v.Pixel(v.T2, v.p_w) + Eigen::Vector2d(rng.Normal(), rng.Normal());
    Landmark l = v.Make(uv1, 1.0 / v.p_w.norm() + 0.5 * rng.Normal());
    const EkfUpdateResult r =
        UpdateInverseDepthAtSecondView(&l, v.sensor, v.T2, z, Eigen::Matrix2d::Identity(), 1e9);
    ASSERT_TRUE(r.updated);
    sum += r.mahalanobis2;
    beyond_95 += r.mahalanobis2 > 5.991;
    rho_error += (l.x[2] - 1.0 / v.p_w.norm()) / n;
  }
  EXPECT_NEAR(sum / n, 2.0, 0.12);
  EXPECT_NEAR(double(beyond_95) / n, 0.05, 0.012);
  EXPECT_LT(std::abs(rho_error), 0.02 / v.p_w.norm());  // mean depth error under 2%
}

TEST(SecondView, APixelOnlyAPointBehindTheAnchorExplainsIsNotUsed) {
  SecondView v;
  // Camera 2 backs away 3 m; the point seen is 1 m behind camera 1 on the anchor ray.
  v.T2 = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, -3.0));
  const Eigen::Vector3d m = Eigen::Vector3d(0.3, 0.1, 1.0).normalized();
  Landmark l = v.Make(v.Pixel(v.T1, m));
  const Landmark before = l;
  const EkfUpdateResult r = UpdateInverseDepthAtSecondView(&l, v.sensor, v.T2, v.Pixel(v.T2, -1.0 * m),
                                                          Eigen::Matrix2d::Identity(), 13.82);
  EXPECT_FALSE(r.updated);
  ASSERT_TRUE(r.valid);  // the particle pays the gate
  EXPECT_GT(r.mahalanobis2, 1e3);
  EXPECT_EQ(l.x, before.x);
  Landmark xyz;
  EXPECT_THROW(UpdateInverseDepthAtSecondView(&xyz, v.sensor, v.T2, Eigen::Vector2d::Zero(),
                                              Eigen::Matrix2d::Identity(), 13.82),
               std::invalid_argument);
}

}  // namespace
// The epipolar distance of a second view does not depend on the prior depth
// (a setting) and measures only what is off the epipolar line; the iterated
// update's 2-dof distance carries the prior's term.
TEST(SecondView, EpipolarDistanceIsTheOffLinePartAndIgnoresThePriorDepth) {
  const SecondView v;
  const Eigen::Vector2d z = v.Pixel(v.T2, v.p_w);
  const Eigen::Vector2d along = (v.Pixel(v.T2, 1.1 * v.p_w) - v.Pixel(v.T2, 0.9 * v.p_w)).normalized();
  const Eigen::Vector2d normal(-along.y(), along.x());
  const Eigen::Matrix2d R = Eigen::Matrix2d::Identity();
  std::vector<double> variances;
  for (const double rho0 : {0.1, 2.0}) {
    const Landmark l = v.Make(v.Pixel(v.T1, v.p_w), rho0);
    const EpipolarDistance on = EpipolarDistanceOf(v.sensor, l, v.T2, z, R);
    ASSERT_TRUE(on.valid);
    EXPECT_NEAR(on.residual, 0.0, 1e-6) << "rho0 " << rho0;
    EXPECT_NEAR(std::abs(on.n.dot(along)), 0.0, 1e-6);
    // R's 1 px^2 and the anchor ray's angular variance (1 px at the anchor,
    // larger here: camera 2 is nearer the point).
    EXPECT_GT(on.variance, 1.0);
    variances.push_back(on.variance);
    EXPECT_NEAR(EpipolarDistanceOf(v.sensor, l, v.T2, z + 4.0 * along, R).residual, 0.0, 1e-6);
    EXPECT_NEAR(std::abs(EpipolarDistanceOf(v.sensor, l, v.T2, z + 3.0 * normal, R).residual), 3.0, 1e-3);
  }
  EXPECT_NEAR(variances[0], variances[1], 1e-9 * variances[0]);
  Landmark near_prior = v.Make(v.Pixel(v.T1, v.p_w), 2.0), far_prior = v.Make(v.Pixel(v.T1, v.p_w), 0.1);
  const double d2_near = UpdateInverseDepthAtSecondView(&near_prior, v.sensor, v.T2, z, R, 13.82).mahalanobis2;
  const double d2_far = UpdateInverseDepthAtSecondView(&far_prior, v.sensor, v.T2, z, R, 13.82).mahalanobis2;
  EXPECT_GT(std::abs(d2_near - d2_far), 1.0) << "the 2-dof statistics hold the prior";
  Landmark xyz = v.Make(v.Pixel(v.T1, v.p_w));
  xyz.kind = LandmarkKind::kXyz;
  EXPECT_THROW(EpipolarDistanceOf(v.sensor, xyz, v.T2, z, R), std::invalid_argument);
}

}  // namespace rsslam
