#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace
}  // namespace rsslam
