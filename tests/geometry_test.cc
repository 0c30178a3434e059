// SE(3) helpers and camera models: identities of the Lie group and every
// analytic Jacobian against central differences.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Central-difference Jacobian of f: R^n -> R^m at x.
template <int M, int N, typename F>
Eigen::Matrix<double, M, N> NumericJacobian(F f, const Eigen::Matrix<double, N, 1>& x,
                                            double h = 1e-6) {
  Eigen::Matrix<double, M, N> J;
  for (int i = 0; i < N; ++i) {
    Eigen::Matrix<double, N, 1> a = x, b = x;
    a(i) += h;
    b(i) -= h;
    J.col(i) = (f(a) - f(b)) / (2 * h);
  }
  return J;
}

SE3 RandomPose(std::mt19937_64& rng, double angle = 1.0, double dist = 2.0) {
  std::uniform_real_distribution<double> u(-1, 1);
  Vector6d xi;
  for (int i = 0; i < 3; ++i) xi(i) = dist * u(rng);
  for (int i = 3; i < 6; ++i) xi(i) = angle * u(rng);
  return SE3::Exp(xi);
}

TEST(SO3, ExpLogRoundTripIncludingSmallAndNearPi) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  for (double theta : {0.0, 1e-12, 1e-7, 1e-3, 0.5, 2.0, 3.0, kPi - 1e-6}) {
    const Eigen::Vector3d phi = theta * axis;
    const Eigen::Matrix3d R = ExpSO3(phi);
    EXPECT_TRUE(IsRotation(R, 1e-12)) << theta;
    EXPECT_LT((LogSO3(R) - phi).norm(), 1e-9) << theta;
    // Against Eigen's independent angle-axis implementation.
    EXPECT_LT((R - Eigen::AngleAxisd(theta, axis).toRotationMatrix()).norm(), 1e-12) << theta;
  }
}

TEST(SO3, JacobiansMatchNumericalDerivatives) {
  const Eigen::Vector3d phi(0.3, -0.7, 1.1);
  // ExpSO3(phi + d) = ExpSO3(J_l d) ExpSO3(phi): d/dd Log(ExpSO3(phi+d) ExpSO3(phi)^T) = J_l.
  auto left = [&](const Eigen::Vector3d& d) {
    return LogSO3(ExpSO3(phi + d) * ExpSO3(phi).transpose());
  };
  EXPECT_LT((NumericJacobian<3, 3>(left, Eigen::Vector3d::Zero()) - LeftJacobianSO3(phi)).norm(),
            1e-8);
  auto right = [&](const Eigen::Vector3d& d) {
    return LogSO3(ExpSO3(phi).transpose() * ExpSO3(phi + d));
  };
  EXPECT_LT((NumericJacobian<3, 3>(right, Eigen::Vector3d::Zero()) - RightJacobianSO3(phi)).norm(),
            1e-8);
  EXPECT_LT((LeftJacobianSO3(phi) * InverseLeftJacobianSO3(phi) - Eigen::Matrix3d::Identity()).norm(),
            1e-12);
  const Eigen::Vector3d tiny(1e-9, 2e-9, -1e-9);
  EXPECT_LT((LeftJacobianSO3(tiny) * InverseLeftJacobianSO3(tiny) - Eigen::Matrix3d::Identity()).norm(),
            1e-12);
}

TEST(SO3, ProjectToSO3FindsNearestRotation) {
  std::mt19937_64 rng(3);
  const Eigen::Matrix3d R = RandomPose(rng).rotation();
  Eigen::Matrix3d noisy = R;
  noisy(0, 1) += 1e-3;
  noisy(2, 2) -= 2e-3;
  EXPECT_FALSE(IsRotation(noisy, 1e-6));
  const Eigen::Matrix3d P = ProjectToSO3(noisy);
  EXPECT_TRUE(IsRotation(P, 1e-12));
  EXPECT_LT((P - R).norm(), 3e-3);
  // A reflection is not a rotation.
  EXPECT_FALSE(IsRotation(-Eigen::Matrix3d::Identity()));
}

TEST(SE3, GroupAxioms) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const SE3 A = RandomPose(rng), B = RandomPose(rng), C = RandomPose(rng);
    const Eigen::Vector3d p(0.3, -1.2, 4.0);
    EXPECT_LT((((A * B) * C).Matrix() - (A * (B * C)).Matrix()).norm(), 1e-12);
    EXPECT_LT(((A * A.Inverse()).Matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-12);
    EXPECT_LT(((A * B) * p - A * (B * p)).norm(), 1e-12);
    EXPECT_LT(((A.Matrix() * p.homogeneous()).head<3>() - A * p).norm(), 1e-12);
  }
}

TEST(SE3, ExpLogRoundTripAndAdjoint) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 50; ++trial) {
    const SE3 T = RandomPose(rng, 2.5, 5.0);
    const SE3 back = SE3::Exp(T.Log());
    EXPECT_LT((back.Matrix() - T.Matrix()).norm(), 1e-10);
    Vector6d xi;
    xi << 0.1, -0.2, 0.3, 0.05, 0.2, -0.1;
    const SE3 lhs = SE3::Exp(T.Adjoint() * xi);
    const SE3 rhs = T * SE3::Exp(xi) * T.Inverse();
    EXPECT_LT((lhs.Matrix() - rhs.Matrix()).norm(), 1e-10);
  }
  // Translation-only and rotation-only tangents map as expected.
  Vector6d xi = Vector6d::Zero();
  xi.head<3>() << 1, 2, 3;
  EXPECT_LT((SE3::Exp(xi).translation() - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
}

TEST(SE3, InterpolationEndpointsAndMidpoint) {
  std::mt19937_64 rng(5);
  const SE3 a = RandomPose(rng), b = RandomPose(rng);
  EXPECT_LT((Interpolate(a, b, 0).Matrix() - a.Matrix()).norm(), 1e-12);
  EXPECT_LT((Interpolate(a, b, 1).Matrix() - b.Matrix()).norm(), 1e-10);
  // The midpoint is equidistant on the group.
  const SE3 m = Interpolate(a, b, 0.5);
  EXPECT_NEAR((a.Inverse() * m).Log().norm(), (m.Inverse() * b).Log().norm(), 1e-10);
}

TEST(SE3, AveragePosesRecoversCentreOfSymmetricSpread) {
  std::mt19937_64 rng(9);
  const SE3 centre = RandomPose(rng);
  std::vector<SE3> poses;
  for (int i = 0; i < 6; ++i) {
    Vector6d d = Vector6d::Zero();
    d(i) = 0.2;
    poses.push_back(centre * SE3::Exp(d));
    poses.push_back(centre * SE3::Exp(-d));
  }
  const SE3 mean = AveragePoses(poses);
  EXPECT_LT(RotationAngle(mean.rotation().transpose() * centre.rotation()), 1e-9);
  // Weighted: all weight on one pose returns that pose.
  std::vector<double> w(poses.size(), 0.0);
  w[3] = 2.0;
  EXPECT_LT((AveragePoses(poses, w).Matrix() - poses[3].Matrix()).norm(), 1e-9);
}

PinholeCamera TestCamera() {
  PinholeCamera c;
  c.fx = 718.856;
  c.fy = 718.856;
  c.cx = 607.19;
  c.cy = 185.22;
  c.width = 1241;
  c.height = 376;
  return c;
}

TEST(PinholeCamera, ProjectBackprojectAndJacobians) {
  const PinholeCamera cam = TestCamera();
  std::string error;
  EXPECT_TRUE(cam.IsValid(&error)) << error;
  const Eigen::Vector3d p(1.5, -0.4, 12.0);
  Eigen::Matrix<double, 2, 3> J;
  const Eigen::Vector2d uv = cam.Project(p, &J);
  auto f = [&](const Eigen::Vector3d& x) { return cam.Project(x); };
  EXPECT_LT((NumericJacobian<2, 3>(f, p) - J).norm(), 1e-6);
  EXPECT_LT((cam.Backproject(uv, p.z()) - p).norm(), 1e-12);
  EXPECT_LT((cam.Bearing(uv) - p.normalized()).norm(), 1e-12);
  Eigen::Matrix3d Jb;
  const Eigen::Vector3d z(uv.x(), uv.y(), p.z());
  cam.Backproject(uv, p.z(), &Jb);
  auto g = [&](const Eigen::Vector3d& x) { return cam.Backproject(x.head<2>(), x.z()); };
  EXPECT_LT((NumericJacobian<3, 3>(g, z) - Jb).norm(), 1e-6);
  EXPECT_TRUE(cam.InImage(uv));
  EXPECT_FALSE(cam.InImage(Eigen::Vector2d(-1, 10)));
  PinholeCamera bad = cam;
  bad.fx = -1;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("focal"), std::string::npos);
}

TEST(StereoRig, ProjectTriangulateAndJacobians) {
  StereoRig rig{TestCamera(), 0.537};
  const Eigen::Vector3d p(-2.0, 0.7, 25.0);
  Eigen::Matrix3d J;
  const Eigen::Vector3d z = rig.Project(p, &J);
  EXPECT_NEAR(z.x() - z.y(), rig.left.fx * rig.baseline / p.z(), 1e-9);  // disparity = f b / Z
  auto f = [&](const Eigen::Vector3d& x) { return rig.Project(x); };
  EXPECT_LT((NumericJacobian<3, 3>(f, p) - J).norm(), 1e-5);
  Eigen::Matrix3d Jt;
  EXPECT_LT((rig.Triangulate(z, &Jt) - p).norm(), 1e-9);
  auto g = [&](const Eigen::Vector3d& x) { return rig.Triangulate(x); };
  EXPECT_LT((NumericJacobian<3, 3>(g, z) - Jt).norm() / Jt.norm(), 1e-6);
  // The two Jacobians are inverses of each other.
  EXPECT_LT((J * Jt - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  StereoRig bad = rig;
  bad.baseline = -0.5;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
}

// The shared-keypoint noise model against samples drawn the way it
// describes, uR = uL - (d + n_d) with uL, v the keypoint's noisy position:
// the sample covariance matches, and the triangulated depth's std is the
// disparity's alone, times Z / d. NaN gives the independent model.
TEST(StereoRig, MeasurementCovarianceMatchesTheNoiseItDescribes) {
  const StereoRig rig{TestCamera(), 0.537};
  const Eigen::Vector3d p(-2.0, 0.7, 25.0);
  const Eigen::Vector3d z0 = rig.Project(p);
  const double sk = 0.8, sd = 0.12;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0, 1);
  const int n = 200000;
  Eigen::Matrix3d shared = Eigen::Matrix3d::Zero();
  std::vector<double> depth;
  for (int i = 0; i < n; ++i) {
    const double du = sk * n01(rng), dv = sk * n01(rng), dd = sd * n01(rng);
    const Eigen::Vector3d e(du, du - dd, dv);  // uR = (uL + du) - (d + dd)
    shared += e * e.transpose() / n;
    depth.push_back(rig.Triangulate(z0 + e).z());
  }
  const Eigen::Matrix3d R = StereoMeasurementCovariance(sk, sd);
  EXPECT_LT((shared - R).norm(), 0.01 * R.norm());
  EXPECT_NEAR(R(0, 0) + R(1, 1) - 2 * R(0, 1), sd * sd, 1e-15);  // var(uL - uR)
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(R).eigenvalues().minCoeff(), 0);
  const Eigen::Matrix3d I = StereoMeasurementCovariance(sk, std::nan(""));
  EXPECT_LT((I - sk * sk * Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_THROW(StereoMeasurementCovariance(sk, 0.0), std::invalid_argument);
  EXPECT_THROW(StereoMeasurementCovariance(0.0, sd), std::invalid_argument);
  Eigen::Matrix3d Jt;
  rig.Triangulate(z0, &Jt);
  const double var_z = (Jt * R * Jt.transpose())(2, 2);
  const double d = z0.x() - z0.y();
  EXPECT_NEAR(std::sqrt(var_z), p.z() / d * sd, 1e-9);
  double mean = 0, m2 = 0;
  for (double x : depth) mean += x / n;
  for (double x : depth) m2 += (x - mean) * (x - mean) / n;
  EXPECT_NEAR(std::sqrt(m2), std::sqrt(var_z), 0.02 * std::sqrt(var_z));
}

TEST(RgbdCamera, ProjectBackprojectAndNoiseGrowsWithDepthSquared) {
  RgbdCamera cam;
  cam.intrinsics = PinholeCamera{517.3, 516.5, 318.6, 255.3, 640, 480};
  const Eigen::Vector3d p(0.3, -0.2, 1.7);
  Eigen::Matrix3d J;
  const Eigen::Vector3d z = cam.Project(p, &J);
  auto f = [&](const Eigen::Vector3d& x) { return cam.Project(x); };
  EXPECT_LT((NumericJacobian<3, 3>(f, p) - J).norm(), 1e-6);
  Eigen::Matrix3d Jb;
  EXPECT_LT((cam.Backproject(z, &Jb) - p).norm(), 1e-12);
  EXPECT_LT((J * Jb - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(cam.depth_noise.Sigma(4.0) / cam.depth_noise.Sigma(2.0), 4.0, 1e-12);
}

}  // namespace
}  // namespace rsslam
