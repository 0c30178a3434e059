#include "rsslam/core/se3.h"

#include <Eigen/SVD>
#include <cassert>
#include <cmath>

namespace rsslam {
namespace {
constexpr double kSmallAngle = 1e-8;
}

Eigen::Matrix3d Hat(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta2 < kSmallAngle * kSmallAngle) {
    return Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
  }
  const double theta = std::sqrt(theta2);
  return Eigen::Matrix3d::Identity() + (std::sin(theta) / theta) * W +
         ((1.0 - std::cos(theta)) / theta2) * W * W;
}

Eigen::Vector3d LogSO3(const Eigen::Matrix3d& R) {
  // Quaternion route: stable near 0 and near pi, unlike acos((tr-1)/2).
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < kSmallAngle) return 2.0 * v;  // theta ~ 2 s
  const double theta = 2.0 * std::atan2(s, q.w());
  return (theta / s) * v;
}

Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 6.0;
  const double theta = std::sqrt(theta2);
  return Eigen::Matrix3d::Identity() + ((1.0 - std::cos(theta)) / theta2) * W +
         ((theta - std::sin(theta)) / (theta2 * theta)) * W * W;
}

Eigen::Matrix3d InverseLeftJacobianSO3(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d W = Hat(phi);
  if (theta2 < 1e-10) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 12.0;
  const double theta = std::sqrt(theta2);
  const double half = 0.5 * theta;
  const double c = (1.0 - half * std::cos(half) / std::sin(half)) / theta2;
  return Eigen::Matrix3d::Identity() - 0.5 * W + c * W * W;
}

Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi) { return LeftJacobianSO3(-phi); }

Eigen::Matrix3d ProjectToSO3(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

bool IsRotation(const Eigen::Matrix3d& R, double tol) {
  if (!R.allFinite()) return false;
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  return orth <= tol && std::abs(R.determinant() - 1.0) <= 3 * tol;
}

SE3 SE3::FromMatrix(const Eigen::Matrix<double, 3, 4>& M) {
  return SE3(M.leftCols<3>(), M.col(3));
}

SE3 SE3::FromMatrix(const Eigen::Matrix4d& M) { return SE3(M.topLeftCorner<3, 3>(), M.topRightCorner<3, 1>()); }

SE3 SE3::Exp(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d phi = xi.tail<3>();
  return SE3(ExpSO3(phi), LeftJacobianSO3(phi) * rho);
}

Vector6d SE3::Log() const {
  const Eigen::Vector3d phi = LogSO3(R_);
  Vector6d xi;
  xi.head<3>() = InverseLeftJacobianSO3(phi) * t_;
  xi.tail<3>() = phi;
  return xi;
}

Eigen::Matrix4d SE3::Matrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R_;
  M.topRightCorner<3, 1>() = t_;
  return M;
}

Eigen::Matrix<double, 3, 4> SE3::Matrix3x4() const {
  Eigen::Matrix<double, 3, 4> M;
  M.leftCols<3>() = R_;
  M.col(3) = t_;
  return M;
}

Matrix6d SE3::Adjoint() const {
  // With xi = [rho; phi]: Ad = [R, t^ R; 0, R] (Barfoot eq. 7.45).
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R_;
  A.topRightCorner<3, 3>() = Hat(t_) * R_;
  A.bottomRightCorner<3, 3>() = R_;
  return A;
}

SE3 Interpolate(const SE3& a, const SE3& b, double s) {
  return a * SE3::Exp(s * (a.Inverse() * b).Log());
}

SE3 AveragePoses(const std::vector<SE3>& poses, const std::vector<double>& weights) {
  assert(!poses.empty());
  assert(weights.empty() || weights.size() == poses.size());
  const size_t n = poses.size();
  std::vector<double> w(n, 1.0 / static_cast<double>(n));
  if (!weights.empty()) {
    double sum = 0;
    for (double x : weights) sum += x;
    assert(sum > 0);
    for (size_t i = 0; i < n; ++i) w[i] = weights[i] / sum;
  }
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Matrix3d chordal = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    t += w[i] * poses[i].translation();
    chordal += w[i] * poses[i].rotation();
  }
  Eigen::Matrix3d R = ProjectToSO3(chordal);
  // Karcher mean: a few Gauss-Newton steps on the sum of squared geodesic
  // distances; the chordal start is already close for clustered particles.
  for (int iter = 0; iter < 10; ++iter) {
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) step += w[i] * LogSO3(R.transpose() * poses[i].rotation());
    R = R * ExpSO3(step);
    if (step.norm() < 1e-12) break;
  }
  return SE3(R, t);
}

double RotationAngle(const Eigen::Matrix3d& R) { return LogSO3(R).norm(); }

}  // namespace rsslam
