// Rigid-body transforms.
//
// Frame convention (README, "Frames"): T_a_b maps coordinates in frame b into
// frame a, p_a = T_a_b * p_b. T_w_c is the camera-to-world pose.
//
// Tangent vectors are ordered xi = [rho; phi] (translation part first), and
// T = Exp(xi) = [ExpSO3(phi), J_l(phi) rho; 0 1] (Barfoot, "State Estimation
// for Robotics", eq. 7.86). Perturbations are on the right (in the body
// frame): T (+) delta = T * Exp(delta); every Jacobian in core/ uses this.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace rsslam {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Skew-symmetric matrix: Hat(a) * b == a.cross(b).
Eigen::Matrix3d Hat(const Eigen::Vector3d& a);
// Rodrigues' formula; exact for small angles through Taylor terms.
Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& phi);
// Inverse of ExpSO3 with |phi| in [0, pi]; stable near 0 and near pi.
Eigen::Vector3d LogSO3(const Eigen::Matrix3d& R);
// Left Jacobian of SO(3) (Barfoot eq. 7.77) and its inverse.
Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& phi);
Eigen::Matrix3d InverseLeftJacobianSO3(const Eigen::Vector3d& phi);
// Right Jacobian: J_r(phi) = J_l(-phi). ExpSO3(phi + d) ~= ExpSO3(phi) ExpSO3(J_r d).
Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi);
// The rotation nearest to M in the Frobenius norm (SVD, det fixed to +1).
Eigen::Matrix3d ProjectToSO3(const Eigen::Matrix3d& M);
// True when R^T R = I and det R = 1 within tol (max absolute entry error).
bool IsRotation(const Eigen::Matrix3d& R, double tol = 1e-6);

class SE3 {
 public:
  SE3() : R_(Eigen::Matrix3d::Identity()), t_(Eigen::Vector3d::Zero()) {}
  SE3(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : R_(R), t_(t) {}
  SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
      : R_(q.normalized().toRotationMatrix()), t_(t) {}
  // From a 3x4 [R | t] or 4x4 homogeneous matrix; R must be a rotation.
  static SE3 FromMatrix(const Eigen::Matrix<double, 3, 4>& M);
  static SE3 FromMatrix(const Eigen::Matrix4d& M);

  static SE3 Identity() { return SE3(); }
  static SE3 Exp(const Vector6d& xi);
  Vector6d Log() const;

  const Eigen::Matrix3d& rotation() const { return R_; }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Quaterniond quaternion() const { return Eigen::Quaterniond(R_); }
  Eigen::Matrix4d Matrix() const;
  Eigen::Matrix<double, 3, 4> Matrix3x4() const;

  SE3 Inverse() const { return SE3(R_.transpose(), -(R_.transpose() * t_)); }
  SE3 operator*(const SE3& o) const { return SE3(R_ * o.R_, R_ * o.t_ + t_); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R_ * p + t_; }
  // Adjoint: Exp(Ad(T) xi) = T Exp(xi) T^-1.
  Matrix6d Adjoint() const;
  // Re-orthonormalises the rotation after long chains of products.
  void Normalize() { R_ = ProjectToSO3(R_); }

 private:
  Eigen::Matrix3d R_;
  Eigen::Vector3d t_;
};

// Geodesic interpolation: a * Exp(s * Log(a^-1 b)); s = 0 gives a, s = 1 b.
SE3 Interpolate(const SE3& a, const SE3& b, double s);

// Weighted mean of poses: translation by the weighted mean, rotation by the
// iterated Karcher (geodesic) mean started from the chordal mean. Weights
// need not be normalised but must be non-negative with a positive sum; an
// empty weights vector means equal weights.
SE3 AveragePoses(const std::vector<SE3>& poses, const std::vector<double>& weights = {});

// Rotation angle of R in radians, in [0, pi].
double RotationAngle(const Eigen::Matrix3d& R);

}  // namespace rsslam
