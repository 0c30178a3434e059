// The EKF SLAM models (core/ekf_slam_model.h) and state operations
// (core/ekf_slam_state.h): every analytic Jacobian against central
// differences, the quaternion helpers against se3.h, the chi-square
// quantiles against tabulated values, and the sparse batch update, the
// feature insertion, the conversion to XYZ and the quaternion
// normalisation against their dense textbook forms.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>

#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/core/ekf_slam_state.h"
#include "rsslam/core/landmark.h"
#include "rsslam/core/rng.h"
#include "rsslam/core/se3.h"

namespace rsslam {
namespace {

using Fn = std::function<Eigen::VectorXd(const Eigen::VectorXd&)>;

Eigen::MatrixXd NumericJacobian(const Fn& f, const Eigen::VectorXd& x, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (int k = 0; k < x.size(); ++k) {
    Eigen::VectorXd a = x, b = x;
    a[k] += h;
    b[k] -= h;
    J.col(k) = (f(a) - f(b)) / (2 * h);
  }
  return J;
}

// Directions tangent to the unit quaternion q: q (x) (0, e_i).
Eigen::Matrix<double, 4, 3> QuatTangent(const Eigen::Vector4d& q) {
  Eigen::Matrix<double, 4, 3> E = Eigen::Matrix<double, 4, 3>::Zero();
  E.bottomRows<3>().setIdentity();
  return QuatLeftMatrix(q) * E;
}

Eigen::Vector4d RandomQuat(CounterRng& rng) {
  return RotationToQuat(ExpSO3(rng.NormalVector<3>()));
}

TEST(EkfQuaternion, AgreesWithRotationMatrices) {
  CounterRng rng(1, 0, 0, RngStream::kTest);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector4d a = RandomQuat(rng), b = RandomQuat(rng);
    EXPECT_TRUE(QuatToRotation(a).isApprox(ExpSO3(LogSO3(QuatToRotation(a)))));
    EXPECT_TRUE(QuatToRotation(RotationToQuat(QuatToRotation(a))).isApprox(QuatToRotation(a), 1e-12));
    EXPECT_TRUE(QuatToRotation(QuatMultiply(a, b)).isApprox(QuatToRotation(a) * QuatToRotation(b), 1e-12));
    EXPECT_TRUE((QuatLeftMatrix(a) * b).isApprox(QuatRightMatrix(b) * a, 1e-14));
    EXPECT_NEAR(QuatMultiply(a, QuatConjugate(a))[0], 1.0, 1e-14);
    const Eigen::Vector3d theta = rng.NormalVector<3>();
    EXPECT_TRUE(QuatToRotation(QuatFromRotationVector(theta)).isApprox(ExpSO3(theta), 1e-12));
  }
}

TEST(EkfQuaternion, RotationVectorJacobianMatchesNumeric) {
  CounterRng rng(2, 0, 0, RngStream::kTest);
  for (double scale : {1e-7, 1e-4, 5e-3, 2e-2, 0.3, 2.0}) {
    const Eigen::Vector3d theta = scale * rng.NormalVector<3>();
    Eigen::Matrix<double, 4, 3> J;
    QuatFromRotationVector(theta, &J);
    const Eigen::MatrixXd Jn = NumericJacobian(
        [](const Eigen::VectorXd& t) -> Eigen::VectorXd { return QuatFromRotationVector(t); }, theta);
    EXPECT_LT((J - Jn).cwiseAbs().maxCoeff(), 1e-8) << "scale " << scale;
  }
}

TEST(EkfQuaternion, RotateJacobiansMatchNumeric) {
  CounterRng rng(3, 0, 0, RngStream::kTest);
  // The quadratic form of R(q) that the EKF linearises, valid for any q.
  auto quadratic = [](const Eigen::Vector4d& q, const Eigen::Vector3d& v) -> Eigen::Vector3d {
    const double w = q[0];
    const Eigen::Vector3d u = q.tail<3>();
    return (w * w - u.dot(u)) * v + 2 * u * u.dot(v) + 2 * w * u.cross(v);
  };
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector4d q = RandomQuat(rng);
    const Eigen::Vector3d v = rng.NormalVector<3>();
    EXPECT_TRUE(quadratic(q, v).isApprox(QuatToRotation(q) * v, 1e-12));
    const Eigen::MatrixXd Jn = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return quadratic(x, v); }, q);
    EXPECT_LT((DRotateDQuat(q, v) - Jn).cwiseAbs().maxCoeff(), 1e-8);
    const Eigen::MatrixXd Jt = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return quadratic(QuatConjugate(x), v); }, q);
    EXPECT_LT((DRotateTransposeDQuat(q, v) - Jt).cwiseAbs().maxCoeff(), 1e-8);
    // On tangent directions the quadratic form and the normalised rotation agree.
    const Eigen::MatrixXd Jr = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return QuatToRotation(x) * v; }, q);
    EXPECT_LT(((DRotateDQuat(q, v) - Jr) * QuatTangent(q)).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(EkfQuaternion, NormalizedRotateJacobiansMatchNumericAtAnyScale) {
  CounterRng rng(33, 0, 0, RngStream::kTest);
  for (double scale : {1.0, 0.7, 1.5}) {
    const Eigen::Vector4d q = scale * RandomQuat(rng);
    const Eigen::Vector3d v = rng.NormalVector<3>();
    const Eigen::MatrixXd Jn = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return QuatToRotation(x) * v; }, q);
    EXPECT_LT((DNormalizedRotateDQuat(q, v) - Jn).cwiseAbs().maxCoeff(), 1e-8);
    const Eigen::MatrixXd Jt = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return QuatToRotation(x).transpose() * v; }, q);
    EXPECT_LT((DNormalizedRotateTransposeDQuat(q, v) - Jt).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(EkfQuaternion, NormalizationAndOrientationErrorJacobians) {
  CounterRng rng(4, 0, 0, RngStream::kTest);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector4d q = 1.3 * RandomQuat(rng);
    const Eigen::MatrixXd Jn = NumericJacobian(
        [](const Eigen::VectorXd& x) -> Eigen::VectorXd { return x.normalized(); }, q);
    EXPECT_LT((QuatNormalizationJacobian(q) - Jn).cwiseAbs().maxCoeff(), 1e-8);
    const Eigen::Vector4d qe = q.normalized();
    const Eigen::Matrix3d R_est = QuatToRotation(qe);
    const Eigen::MatrixXd Je = NumericJacobian(
        [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
          return LogSO3(R_est.transpose() * QuatToRotation(x));
        },
        qe);
    EXPECT_LT(((OrientationErrorJacobian(qe) - Je) * QuatTangent(qe)).cwiseAbs().maxCoeff(), 1e-7);
  }
}

Vector13d RandomCamera(CounterRng& rng) {
  Vector13d x;
  x << 3 * rng.NormalVector<3>(), RandomQuat(rng), rng.NormalVector<3>(), 0.5 * rng.NormalVector<3>();
  return x;
}

TEST(EkfMotion, ConstantVelocityJacobianAndNoise) {
  CounterRng rng(5, 0, 0, RngStream::kTest);
  for (int trial = 0; trial < 10; ++trial) {
    const Vector13d x = RandomCamera(rng);
    const double dt = 0.05;
    Vector13d out;
    Matrix13d F, Q;
    PredictConstantVelocity(x, dt, 2.0, 3.0, &out, &F, &Q);
    const Eigen::MatrixXd Fn = NumericJacobian(
        [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
          Vector13d o;
          Matrix13d a, b;
          PredictConstantVelocity(s, dt, 2.0, 3.0, &o, &a, &b);
          return o;
        },
        x);
    EXPECT_LT((F - Fn).cwiseAbs().maxCoeff(), 1e-7);
    // The impulses V, Omega enter exactly as v and omega do.
    Eigen::Matrix<double, 13, 6> G;
    G << F.middleCols<3>(CameraIndex::kV), F.middleCols<3>(CameraIndex::kW);
    Eigen::Matrix<double, 6, 1> qn;
    qn << Eigen::Vector3d::Constant(4.0 * dt * dt), Eigen::Vector3d::Constant(9.0 * dt * dt);
    EXPECT_LT((Q - G * qn.asDiagonal() * G.transpose()).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_TRUE(out.segment<3>(0).isApprox(x.segment<3>(0) + dt * x.segment<3>(7)));
  }
}

TEST(EkfMotion, ImuStepJacobianAndNoise) {
  CounterRng rng(6, 0, 0, RngStream::kTest);
  const Eigen::Vector3d g(0, 0, -9.81);
  for (int trial = 0; trial < 10; ++trial) {
    const Vector13d x = RandomCamera(rng);
    const Eigen::Vector3d f = rng.NormalVector<3>() - QuatToRotation(x.segment<4>(3)).transpose() * g;
    const Eigen::Vector3d w = 0.5 * rng.NormalVector<3>();
    const double dt = 0.005, sa = 0.3, sw = 0.02;
    Vector13d out;
    Matrix13d F, Q;
    PredictImuStep(x, f, w, g, dt, sa, sw, &out, &F, &Q);
    auto step = [&](const Eigen::VectorXd& s, const Eigen::Vector3d& ff, const Eigen::Vector3d& ww) {
      Vector13d o;
      Matrix13d a, b;
      PredictImuStep(s, ff, ww, g, dt, sa, sw, &o, &a, &b);
      return Eigen::VectorXd(o);
    };
    const Eigen::MatrixXd Fn = NumericJacobian([&](const Eigen::VectorXd& s) { return step(s, f, w); }, x);
    EXPECT_LT((F - Fn).cwiseAbs().maxCoeff(), 1e-7);
    // Also at a non-unit quaternion (R(q) is evaluated normalised).
    Vector13d x2 = x;
    x2.segment<4>(3) *= 1.2;
    PredictImuStep(x2, f, w, g, dt, sa, sw, &out, &F, &Q);
    const Eigen::MatrixXd Fn2 = NumericJacobian([&](const Eigen::VectorXd& s) { return step(s, f, w); }, x2);
    EXPECT_LT((F - Fn2).cwiseAbs().maxCoeff(), 1e-7);
    PredictImuStep(x, f, w, g, dt, sa, sw, &out, &F, &Q);
    // Noise: G from the measurement inputs (n_a adds to f, n_w to omega).
    const Eigen::MatrixXd Ga = NumericJacobian([&](const Eigen::VectorXd& ff) { return step(x, ff, w); }, f);
    const Eigen::MatrixXd Gw = NumericJacobian([&](const Eigen::VectorXd& ww) { return step(x, f, ww); }, w);
    const Eigen::MatrixXd Qn = sa * sa * Ga * Ga.transpose() + sw * sw * Gw * Gw.transpose();
    EXPECT_LT((Q - Qn).cwiseAbs().maxCoeff(), 1e-10);
    // The mean: the seed paper's eq. 4, the force turned to mid-interval.
    const Eigen::Vector3d a = QuatToRotation(x.segment<4>(3)) * ExpSO3(0.5 * dt * w) * f + g;
    EXPECT_TRUE(out.segment<3>(0).isApprox(x.segment<3>(0) + x.segment<3>(7) * dt + 0.5 * a * dt * dt));
    EXPECT_TRUE(out.segment<3>(7).isApprox(x.segment<3>(7) + a * dt));
    EXPECT_TRUE(out.segment<3>(10).isApprox(w));
  }
}

// A feature in front of a random camera.
Eigen::VectorXd RandomFeature(CounterRng& rng, const Vector13d& cam, bool inverse_depth) {
  const Eigen::Matrix3d R = QuatToRotation(cam.segment<4>(3));
  const Eigen::Vector3d p_c(rng.Normal(), rng.Normal(), 4 + 2 * rng.Uniform());
  const Eigen::Vector3d p_w = R * p_c + cam.head<3>();
  if (!inverse_depth) return p_w;
  // Anchored somewhere else, so the Jacobians see parallax.
  const Eigen::Vector3d anchor = cam.head<3>() + rng.NormalVector<3>();
  const Eigen::Vector3d d = p_w - anchor;
  const Eigen::Vector2d ang = AnglesFromRay(d.normalized());
  Eigen::VectorXd y(6);
  y << anchor, ang, 1.0 / d.norm();
  return y;
}

TEST(EkfMeasurement, ProjectionJacobiansMatchNumeric) {
  CounterRng rng(7, 0, 0, RngStream::kTest);
  const PinholeCamera cam{450, 460, 320, 240, 640, 480};
  for (bool inverse_depth : {true, false}) {
    for (int trial = 0; trial < 10; ++trial) {
      const Vector13d c = RandomCamera(rng);
      const Eigen::VectorXd y = RandomFeature(rng, c, inverse_depth);
      const int d = static_cast<int>(y.size());
      const FeatureProjection p = ProjectFeature(cam, c.head<3>(), c.segment<4>(3), y.data(), inverse_depth);
      ASSERT_TRUE(p.valid);
      // Against the plain pinhole projection of the world point.
      const Eigen::Vector3d p_w = inverse_depth ? InverseDepthToPoint(y.data()) : Eigen::Vector3d(y);
      const SE3 T_w_c(QuatToRotation(c.segment<4>(3)), c.head<3>());
      EXPECT_TRUE(p.uv.isApprox(cam.Project(T_w_c.Inverse() * p_w), 1e-9));
      Eigen::VectorXd z(7 + d);
      z << c.head<7>(), y;
      const Eigen::MatrixXd Jn = NumericJacobian(
          [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
            return ProjectFeature(cam, s.head<3>(), s.segment<4>(3), s.data() + 7, inverse_depth).uv;
          },
          z);
      EXPECT_LT((p.H_feature.leftCols(d) - Jn.rightCols(d)).cwiseAbs().maxCoeff(), 1e-5);
      EXPECT_LT((p.H_camera.leftCols<3>() - Jn.leftCols<3>()).cwiseAbs().maxCoeff(), 1e-5);
      EXPECT_LT((p.H_camera.rightCols<4>() - Jn.middleCols<4>(3)).cwiseAbs().maxCoeff(), 1e-5);
      // At a non-unit quaternion too: H is the derivative of what is evaluated.
      Eigen::VectorXd z2 = z;
      z2.segment<4>(3) *= 0.8;
      const FeatureProjection p2 = ProjectFeature(cam, z2.head<3>(), z2.segment<4>(3), y.data(), inverse_depth);
      const Eigen::MatrixXd Jn2 = NumericJacobian(
          [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
            return ProjectFeature(cam, s.head<3>(), s.segment<4>(3), s.data() + 7, inverse_depth).uv;
          },
          z2);
      EXPECT_LT((p2.H_camera.rightCols<4>() - Jn2.middleCols<4>(3)).cwiseAbs().maxCoeff(), 1e-5);
    }
  }
}

TEST(EkfMeasurement, InverseDepthInitialisationJacobiansAndRoundTrip) {
  CounterRng rng(8, 0, 0, RngStream::kTest);
  const PinholeCamera cam{450, 460, 320, 240, 640, 480};
  for (int trial = 0; trial < 10; ++trial) {
    const Vector13d c = RandomCamera(rng);
    const Eigen::Vector2d uv(600 * rng.Uniform() + 20, 440 * rng.Uniform() + 20);
    Eigen::Matrix<double, 6, 7> Jc;
    Eigen::Matrix<double, 6, 2> Juv;
    const Eigen::Matrix<double, 6, 1> y = InitInverseDepth(cam, c.head<3>(), c.segment<4>(3), uv, 0.1, &Jc, &Juv);
    // Any depth along the ray projects back onto uv.
    for (double rho : {0.0, 0.1, 2.0}) {
      Eigen::Matrix<double, 6, 1> yr = y;
      yr[5] = rho;
      EXPECT_LT((ProjectFeature(cam, c.head<3>(), c.segment<4>(3), yr.data(), true).uv - uv).norm(), 1e-8);
    }
    const Eigen::MatrixXd Jcn = NumericJacobian(
        [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
          return InitInverseDepth(cam, s.head<3>(), s.tail<4>(), uv, 0.1, nullptr, nullptr);
        },
        c.head<7>());
    EXPECT_LT((Jc.leftCols<3>() - Jcn.leftCols<3>()).cwiseAbs().maxCoeff(), 1e-7);
    EXPECT_LT((Jc.rightCols<4>() - Jcn.rightCols<4>()).cwiseAbs().maxCoeff(), 1e-7);
    const Eigen::MatrixXd Juvn = NumericJacobian(
        [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
          return InitInverseDepth(cam, c.head<3>(), c.segment<4>(3), s, 0.1, nullptr, nullptr);
        },
        uv, 1e-4);
    EXPECT_LT((Juv - Juvn).cwiseAbs().maxCoeff(), 1e-9);
    const Eigen::Matrix<double, 6, 1> yf = RandomFeature(rng, c, true);
    Eigen::Matrix<double, 3, 6> Jp;
    InverseDepthToPoint(yf.data(), &Jp);
    const Eigen::MatrixXd Jpn = NumericJacobian(
        [](const Eigen::VectorXd& s) -> Eigen::VectorXd { return InverseDepthToPoint(s.data()); }, yf);
    EXPECT_LT((Jp - Jpn).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(EkfChiSquare, QuantilesMatchTables) {
  // scipy.stats.chi2.ppf(p, dof).
  EXPECT_NEAR(ChiSquareQuantile(0.95, 2), 5.991464547107979, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.99, 2), 9.210340371976182, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.95, 6), 12.591587243743977, 1e-9);
  EXPECT_NEAR(ChiSquareQuantile(0.025, 60), 40.48174804284183, 1e-8);
  EXPECT_NEAR(ChiSquareQuantile(0.975, 60), 83.2976748771732, 1e-8);
  EXPECT_NEAR(ChiSquareQuantile(0.5, 1), 0.454936423119572, 1e-10);
  for (double x : {0.1, 1.0, 5.0, 30.0}) EXPECT_NEAR(ChiSquareCdf(x, 2), 1 - std::exp(-x / 2), 1e-13);
}

// ---------------------------------------------------------------------------
// State operations against dense forms.

// A state with a random camera (exact) and four features initialised from
// it, two of them converted to XYZ.
EkfSlamState MakeState(CounterRng& rng, const PinholeCamera& cam) {
  EkfSlamState s;
  Vector13d c = RandomCamera(rng);
  Matrix13d Pc = Matrix13d::Zero();
  s.Reset(c, Pc);
  std::vector<EkfNewFeature> added;
  for (int k = 0; k < 4; ++k) {
    EkfNewFeature f;
    f.id = k;
    f.uv = Eigen::Vector2d(100 + 100 * k, 120 + 60 * k);
    added.push_back(f);
  }
  s.AddInverseDepthFeatures(cam, added, 1.0, 0.1, 0.5, 0);
  // Convert two of them after moving the depth to a finite value.
  std::vector<bool> none(4, false), conv = {false, true, false, true};
  s.Restructure(none, conv);
  return s;
}

// The dense measurement Jacobian of a set of measurements.
Eigen::MatrixXd DenseH(const EkfSlamState& s, const PinholeCamera& cam, const std::vector<EkfMeasurement>& ms) {
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(2 * ms.size(), s.size());
  for (size_t j = 0; j < ms.size(); ++j) {
    const FeatureProjection p = s.Project(cam, ms[j].feature, true);
    const EkfFeature& f = s.features()[ms[j].feature];
    H.block<2, 7>(2 * j, 0) = p.H_camera;
    H.block(2 * j, f.offset, 2, f.Size()) = p.H_feature.leftCols(f.Size());
  }
  return H;
}

TEST(EkfState, PredictionUpdateAndRelayoutMatchDenseAlgebra) {
  CounterRng rng(9, 0, 0, RngStream::kTest);
  const PinholeCamera cam{450, 460, 320, 240, 640, 480};
  EkfSlamState s = MakeState(rng, cam);
  ASSERT_EQ(s.size(), 13 + 6 + 3 + 6 + 3);
  // Prediction: a constant-velocity step over the whole state.
  {
    Vector13d out;
    Matrix13d F, Q;
    PredictConstantVelocity(s.camera(), 0.05, 2.0, 2.0, &out, &F, &Q);
    Eigen::MatrixXd Ff = Eigen::MatrixXd::Identity(s.size(), s.size());
    Ff.topLeftCorner<13, 13>() = F;
    Eigen::MatrixXd Qf = Eigen::MatrixXd::Zero(s.size(), s.size());
    Qf.topLeftCorner<13, 13>() = Q;
    const Eigen::MatrixXd expected = Ff * s.P() * Ff.transpose() + Qf;
    s.PredictCamera(out, F, Q);
    EXPECT_LT((s.P() - expected).cwiseAbs().maxCoeff(), 1e-12);
  }
  // Batch update against K = P H^T (H P H^T + R)^-1.
  std::vector<EkfMeasurement> ms;
  for (int i = 0; i < s.num_features(); ++i) {
    const FeatureProjection p = s.Project(cam, i, false);
    ASSERT_TRUE(p.valid);
    ms.push_back({i, p.uv + Eigen::Vector2d(rng.Normal(), rng.Normal()), 0.25 * Eigen::Matrix2d::Identity()});
  }
  const Eigen::MatrixXd H = DenseH(s, cam, ms);
  Eigen::MatrixXd R = 0.25 * Eigen::MatrixXd::Identity(H.rows(), H.rows());
  Eigen::VectorXd nu(H.rows());
  for (size_t j = 0; j < ms.size(); ++j) nu.segment<2>(2 * j) = ms[j].z - s.Project(cam, ms[j].feature, false).uv;
  const Eigen::MatrixXd S = H * s.P() * H.transpose() + R;
  const Eigen::MatrixXd K = s.P() * H.transpose() * S.inverse();
  const Eigen::VectorXd x_expected = s.x() + K * nu;
  const Eigen::MatrixXd P_expected = s.P() - K * S * K.transpose();
  // The single-measurement hypothesis state.
  Eigen::VectorXd x1;
  ASSERT_TRUE(s.StateAfterSingleUpdate(cam, ms[0], &x1));
  {
    const Eigen::MatrixXd H1 = H.topRows<2>();
    const Eigen::MatrixXd K1 = s.P() * H1.transpose() * (H1 * s.P() * H1.transpose() + R.topLeftCorner<2, 2>()).inverse();
    EXPECT_LT((x1 - (s.x() + K1 * nu.head<2>())).cwiseAbs().maxCoeff(), 1e-10);
    const FeatureProjection p0 = s.Project(cam, 0, true);
    EXPECT_LT((s.InnovationCovariance(p0, 0, ms[0].R) - (H1 * s.P() * H1.transpose() + R.topLeftCorner<2, 2>()))
                  .cwiseAbs().maxCoeff(), 1e-9);
  }
  ASSERT_TRUE(s.Update(cam, ms));
  EXPECT_LT((s.x() - x_expected).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((s.P() - P_expected).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ((s.P() - s.P().transpose()).cwiseAbs().maxCoeff(), 0.0);

  // Normalisation: unit q, P through the Jacobian.
  {
    const Eigen::Matrix4d J = QuatNormalizationJacobian(s.quaternion());
    Eigen::MatrixXd T = Eigen::MatrixXd::Identity(s.size(), s.size());
    T.block<4, 4>(3, 3) = J;
    const Eigen::MatrixXd expected = T * s.P() * T.transpose();
    s.NormalizeQuaternion();
    EXPECT_NEAR(s.quaternion().norm(), 1.0, 1e-15);
    EXPECT_LT((s.P() - expected).cwiseAbs().maxCoeff(), 1e-12);
    // The radial direction of q has no variance left.
    EXPECT_NEAR(s.quaternion().dot(s.P().block<4, 4>(3, 3) * s.quaternion()), 0.0, 1e-15);
  }

  // Insertion against the dense augmentation y = g(x_c, uv, rho0).
  {
    const Eigen::MatrixXd P0 = s.P();
    const Eigen::VectorXd x0 = s.x();
    const Eigen::Vector2d uv(300, 200);
    Eigen::Matrix<double, 6, 7> Jc;
    Eigen::Matrix<double, 6, 2> Juv;
    InitInverseDepth(cam, s.position(), s.quaternion(), uv, 0.1, &Jc, &Juv);
    const int n = s.size();
    Eigen::MatrixXd Ja = Eigen::MatrixXd::Zero(n + 6, n + 3);
    Ja.topLeftCorner(n, n).setIdentity();
    Ja.bottomLeftCorner<6, 7>() = Jc;
    Ja.block<6, 2>(n, n) = Juv;
    Ja(n + 5, n + 2) = 1.0;
    Eigen::MatrixXd Pa = Eigen::MatrixXd::Zero(n + 3, n + 3);
    Pa.topLeftCorner(n, n) = P0;
    Pa(n, n) = Pa(n + 1, n + 1) = 2.0 * 2.0;
    Pa(n + 2, n + 2) = 0.5 * 0.5;
    s.AddInverseDepthFeatures(cam, {{99, uv}}, 2.0, 0.1, 0.5, 1);
    EXPECT_LT((s.P() - Ja * Pa * Ja.transpose()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(s.x().head(n), x0);
    EXPECT_EQ(s.features().back().id, 99);
  }

  // Conversion of feature 0 and deletion of feature 1 against T P T^T.
  {
    const Eigen::MatrixXd P0 = s.P();
    const int o0 = s.features()[0].offset, o1 = s.features()[1].offset, d1 = s.features()[1].Size();
    ASSERT_TRUE(s.features()[0].inverse_depth());
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Vector3d p = InverseDepthToPoint(s.x().data() + o0, &J);
    const int n = s.size();
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n - 3 - d1, n);
    int row = 0;
    for (int k = 0; k < n; ++k) {
      if (k >= o0 && k < o0 + 6) {
        if (k == o0) {
          T.block<3, 6>(row, o0) = J;
          row += 3;
        }
        continue;
      }
      if (k >= o1 && k < o1 + d1) continue;
      T(row++, k) = 1.0;
    }
    ASSERT_EQ(row, n - 3 - d1);
    const int num = s.num_features();
    std::vector<bool> remove(num, false), conv(num, false);
    remove[1] = true;
    conv[0] = true;
    s.Restructure(remove, conv);
    EXPECT_EQ(s.size(), n - 3 - d1);
    EXPECT_EQ(s.num_features(), num - 1);
    EXPECT_FALSE(s.features()[0].inverse_depth());
    EXPECT_TRUE(s.x().segment<3>(s.features()[0].offset).isApprox(p));
    EXPECT_LT((s.P() - T * P0 * T.transpose()).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ((s.P() - s.P().transpose()).cwiseAbs().maxCoeff(), 0.0);
  }
  // The covariance stays positive semi-definite, and the camera's minimal
  // (error-state) covariance positive definite.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s.P());
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-12 * eig.eigenvalues().maxCoeff());
  EXPECT_EQ(Eigen::LLT<Matrix6d>(s.PoseErrorCovariance()).info(), Eigen::Success);
}

TEST(EkfState, ConsiderUpdateIsTheJosephFormOfTheRestrictedGain) {
  CounterRng rng(10, 0, 0, RngStream::kTest);
  const PinholeCamera cam{450, 460, 320, 240, 640, 480};
  EkfSlamState s = MakeState(rng, cam);
  Vector13d out;
  Matrix13d F, Q;
  PredictConstantVelocity(s.camera(), 0.05, 2.0, 2.0, &out, &F, &Q);
  s.PredictCamera(out, F, Q);
  std::vector<EkfMeasurement> ms;
  for (int i : {0, 2}) {
    const FeatureProjection p = s.Project(cam, i, false);
    ms.push_back({i, p.uv + Eigen::Vector2d(rng.Normal(), rng.Normal()), 0.25 * Eigen::Matrix2d::Identity()});
  }
  const Eigen::MatrixXd H = DenseH(s, cam, ms);
  const Eigen::MatrixXd R = 0.25 * Eigen::MatrixXd::Identity(H.rows(), H.rows());
  Eigen::VectorXd nu(H.rows());
  for (size_t j = 0; j < ms.size(); ++j) nu.segment<2>(2 * j) = ms[j].z - s.Project(cam, ms[j].feature, false).uv;
  const Eigen::MatrixXd P = s.P();
  const Eigen::MatrixXd S = H * P * H.transpose() + R;
  Eigen::MatrixXd K = P * H.transpose() * S.inverse();
  // Only q, omega and the two measured features are updated.
  Eigen::VectorXd keep = Eigen::VectorXd::Zero(s.size());
  keep.segment<4>(3).setOnes();
  keep.segment<3>(10).setOnes();
  for (const EkfMeasurement& m : ms)
    keep.segment(s.features()[m.feature].offset, s.features()[m.feature].Size()).setOnes();
  K = keep.asDiagonal() * K;
  const Eigen::MatrixXd IKH = Eigen::MatrixXd::Identity(s.size(), s.size()) - K * H;
  const Eigen::MatrixXd P_expected = IKH * P * IKH.transpose() + K * R * K.transpose();
  const Eigen::VectorXd x_expected = s.x() + K * nu;
  ASSERT_TRUE(s.ConsiderUpdate(cam, ms));
  EXPECT_LT((s.x() - x_expected).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((s.P() - P_expected).cwiseAbs().maxCoeff(), 1e-10);
  // The considered states (position, velocity, the other features) kept their values.
  EXPECT_EQ(s.x().head<3>(), x_expected.head<3>());
  // A consider update never reduces the uncertainty below the optimal one.
  const Eigen::MatrixXd K_opt = P * H.transpose() * S.inverse();
  const Eigen::MatrixXd P_opt = P - K_opt * S * K_opt.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s.P() - P_opt);
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-10);
}

TEST(EkfState, SecondOrderNoiseMatchesMonteCarloOfTheBilinearTerm) {
  CounterRng rng(11, 0, 0, RngStream::kTest);
  const PinholeCamera cam{450, 460, 320, 240, 640, 480};
  EkfSlamState s = MakeState(rng, cam);
  // Move the camera with some uncertainty so that anchor - r is uncertain.
  Vector13d x = s.camera();
  x.segment<3>(7) = Eigen::Vector3d(1.0, 0.2, 0.1);
  Matrix13d F, Q;
  Vector13d out;
  PredictConstantVelocity(x, 0.1, 3.0, 0.5, &out, &F, &Q);
  s.PredictCamera(out, F, Q);
  const int i = 0;  // inverse depth
  ASSERT_TRUE(s.features()[i].inverse_depth());
  const FeatureProjection p = s.Project(cam, i, true);
  ASSERT_TRUE(p.valid);
  const Eigen::Matrix2d S2 = s.SecondOrderNoise(p, i);
  // Sample (d_anchor, d_r, d_rho) from their joint covariance.
  const int o = s.features()[i].offset;
  std::vector<int> idx = {0, 1, 2, o, o + 1, o + 2, o + 5};
  const Eigen::MatrixXd C = s.P()(idx, idx);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(C);
  const Eigen::MatrixXd L = ldlt.transpositionsP().transpose() * Eigen::MatrixXd(ldlt.matrixL()) *
                            ldlt.vectorD().cwiseMax(0).cwiseSqrt().asDiagonal();
  const int n = 200000;
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd e(7);
    for (int a = 0; a < 7; ++a) e[a] = rng.Normal();
    const Eigen::VectorXd d = L * e;
    const Eigen::Vector2d b = p.J_w * (d[6] * (d.segment<3>(3) - d.head<3>()));
    mean += b;
    M += b * b.transpose();
  }
  mean /= n;
  M = M / n - mean * mean.transpose();
  EXPECT_GT(S2.trace(), 0.0);
  EXPECT_LT((M - S2).norm(), 0.03 * S2.norm()) << "MC\n" << M << "\nformula\n" << S2;
  // XYZ features have none.
  EXPECT_EQ(s.SecondOrderNoise(s.Project(cam, 1, true), 1), Eigen::Matrix2d::Zero());
}

}  // namespace
}  // namespace rsslam
