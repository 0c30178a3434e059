// The models of the 1-point RANSAC EKF monocular SLAM (ekf_slam.h): camera
// motion, feature measurement and feature initialisation, each with its
// analytic Jacobians (tests/ekf_model_test.cc checks every one against
// central differences), after Civera, Grasa, Davison, Montiel, "1-Point
// RANSAC for EKF Filtering. Application to Real-Time Structure from Motion
// and Visual Odometry", JFR 2010 (sec. 2), and Civera, Davison, Montiel,
// "Inverse Depth Parametrization for Monocular SLAM", IEEE T-RO 2008.
//
// Camera state (13): x_c = (r_w (3), q_w_c (4), v_w (3), omega_c (3)):
// position of the camera centre in the world, orientation quaternion
// (w, x, y, z) with R_w_c = R(q), world velocity, and angular velocity in the
// camera frame (d/dt R_w_c = R_w_c Hat(omega_c)).
//
// Features: anchored inverse depth y = (x0, y0, z0, theta, phi, rho) (6,
// Civera 2008 eq. 3-4: p_w = anchor + m(theta, phi) / rho, m as landmark.h
// RayFromAngles) or a Euclidean point p_w (3).
#pragma once

#include <Eigen/Core>

#include "rsslam/core/camera.h"

namespace rsslam {

using Vector13d = Eigen::Matrix<double, 13, 1>;
using Matrix13d = Eigen::Matrix<double, 13, 13>;
using Matrix27d = Eigen::Matrix<double, 2, 7>;
using Matrix26d = Eigen::Matrix<double, 2, 6>;

// Offsets into the camera state.
struct CameraIndex {
  static constexpr int kR = 0, kQ = 3, kV = 7, kW = 10, kSize = 13;
};

// ---------------------------------------------------------------------------
// Quaternions q = (w, x, y, z), Hamilton product, R(q) the rotation of a unit q.

Eigen::Matrix3d QuatToRotation(const Eigen::Vector4d& q);
Eigen::Vector4d RotationToQuat(const Eigen::Matrix3d& R);  // w >= 0
Eigen::Vector4d QuatMultiply(const Eigen::Vector4d& a, const Eigen::Vector4d& b);
Eigen::Vector4d QuatConjugate(const Eigen::Vector4d& q);
// a (x) b = QuatLeftMatrix(a) b = QuatRightMatrix(b) a.
Eigen::Matrix4d QuatLeftMatrix(const Eigen::Vector4d& a);
Eigen::Matrix4d QuatRightMatrix(const Eigen::Vector4d& b);
// q(theta) = (cos(|theta| / 2), sin(|theta| / 2) theta / |theta|), and J = dq/dtheta (4x3).
Eigen::Vector4d QuatFromRotationVector(const Eigen::Vector3d& theta,
                                       Eigen::Matrix<double, 4, 3>* J = nullptr);
// d(R(q) v)/dq and d(R(q)^T v)/dq (3x4), from R(q) v = (w^2 - u.u) v + 2 u (u.v)
// + 2 w (u x v) with q = (w, u), i.e. for the quadratic form of R(q) that the
// EKF linearises (exact on unit q).
Eigen::Matrix<double, 3, 4> DRotateDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v);
Eigen::Matrix<double, 3, 4> DRotateTransposeDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v);
// Jacobian of q / |q| (4x4).
Eigen::Matrix4d QuatNormalizationJacobian(const Eigen::Vector4d& q);
// d(R(q / |q|) v)/dq and d(R(q / |q|)^T v)/dq: the derivatives of what
// QuatToRotation evaluates, for any q (zero along q itself). Every model
// below uses these, so its Jacobians are those of the function it computes
// even at a non-unit iterate (the iterated update).
Eigen::Matrix<double, 3, 4> DNormalizedRotateDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v);
Eigen::Matrix<double, 3, 4> DNormalizedRotateTransposeDQuat(const Eigen::Vector4d& q,
                                                            const Eigen::Vector3d& v);
// The small-angle orientation error of q_true against q_est, in the camera
// (body) frame: R(q_true) = R(q_est) Exp(dtheta) with dtheta ~= 2 vec(q_est^-1
// (x) q_true), and J = d(dtheta)/d(q_true) at q_true = q_est (3x4): maps the
// quaternion covariance onto the 3-dof orientation error covariance.
Eigen::Matrix<double, 3, 4> OrientationErrorJacobian(const Eigen::Vector4d& q_est);

// ---------------------------------------------------------------------------
// Motion models: x_c' = f(x_c, n), with F = df/dx_c and the process noise
// Q = G Q_n G^T (13 x 13).

// Constant velocity (Civera 2010 eq. 1-2; Davison et al., MonoSLAM, PAMI
// 2007): an unknown acceleration a ~ N(0, sigma_a^2 I) and angular
// acceleration alpha ~ N(0, sigma_alpha^2 I) give the impulses V = a dt and
// Omega = alpha dt over the interval:
//   r' = r + (v + V) dt,  q' = q (x) q((omega + Omega) dt),  v' = v + V,  omega' = omega + Omega.
void PredictConstantVelocity(const Vector13d& x, double dt, double sigma_a, double sigma_alpha,
                             Vector13d* x_out, Matrix13d* F, Matrix13d* Q);

// One IMU interval of length dt (the UAV seed paper's eq. 4) with the specific
// force f_c and the angular rate omega_c measured in the camera frame:
//   a = R(q) Exp((omega_c + n_w) dt / 2) (f_c + n_a) + g_w   (mid-interval attitude),
//   r' = r + v dt + a dt^2 / 2,  v' = v + a dt,
//   q' = q (x) q((omega_c + n_w) dt),  omega' = omega_c + n_w,
// with n_a ~ N(0, sigma_a^2 I), n_w ~ N(0, sigma_w^2 I) the errors of the
// measurements held over the interval (discrete-time stds).
void PredictImuStep(const Vector13d& x, const Eigen::Vector3d& f_c, const Eigen::Vector3d& omega_c,
                    const Eigen::Vector3d& g_w, double dt, double sigma_a, double sigma_w,
                    Vector13d* x_out, Matrix13d* F, Matrix13d* Q);

// ---------------------------------------------------------------------------
// Measurement model: the pixel of a feature seen from the camera (ideal
// pinhole; the frontend undistorts). The camera-frame direction is
// h_c = R(q)^T (rho (anchor - r) + m(theta, phi)) for inverse depth (Civera
// 2008 eq. 9, finite at rho = 0) and h_c = R(q)^T (p_w - r) for XYZ.

struct FeatureProjection {
  bool valid = false;     // h_c.z > 0: in front of the camera
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  Eigen::Vector3d h_c = Eigen::Vector3d::Zero();
  Matrix27d H_camera = Matrix27d::Zero();  // d(uv)/d(r, q)
  Matrix26d H_feature = Matrix26d::Zero();  // d(uv)/dy, first 3 columns for XYZ
  // d(uv)/dw with w = R(q) h_c (rho (anchor - r) + m, or p_w - r).
  Eigen::Matrix<double, 2, 3> J_w = Eigen::Matrix<double, 2, 3>::Zero();
};

// `y` points at the 6 (inverse depth) or 3 (XYZ) feature numbers. Jacobians
// are computed when want_jacobians.
FeatureProjection ProjectFeature(const PinholeCamera& camera, const Eigen::Vector3d& r_w,
                                 const Eigen::Vector4d& q_w_c, const double* y, bool inverse_depth,
                                 bool want_jacobians = true);

// A new inverse-depth feature from the pixel uv seen by the camera at (r, q)
// (Civera 2008 eq. 5-7): y = (r, theta, phi, rho0), with J_camera = dy/d(r, q)
// (6x7) and J_uv = dy/d(uv) (6x2); dy/d(rho0) is the unit vector e_6.
Eigen::Matrix<double, 6, 1> InitInverseDepth(const PinholeCamera& camera, const Eigen::Vector3d& r_w,
                                             const Eigen::Vector4d& q_w_c, const Eigen::Vector2d& uv,
                                             double rho0, Eigen::Matrix<double, 6, 7>* J_camera,
                                             Eigen::Matrix<double, 6, 2>* J_uv);

// p_w = anchor + m(theta, phi) / rho and J = dp_w/dy (3x6) (Civera 2008 sec. IV-B).
Eigen::Vector3d InverseDepthToPoint(const double* y, Eigen::Matrix<double, 3, 6>* J = nullptr);

// ---------------------------------------------------------------------------
// Chi-square distribution: the CDF P(k/2, x/2) (regularised lower incomplete
// gamma, by its series or continued fraction, Numerical Recipes sec. 6.2),
// and its inverse by bisection, accurate to 1e-10 relative.
double ChiSquareCdf(double x, int dof);
double ChiSquareQuantile(double probability, int dof);

// N = log(1 - p) / log(1 - (1 - eps)^s) rounded up (Fischler & Bolles 1981),
// clamped to [min_iterations, max_iterations]: the adaptive hypothesis count
// of RANSAC with sample size s (1 for 1-point RANSAC). The same formula as
// proposals/ransac_iterations.h, which core may not include.
int AdaptiveRansacIterations(double confidence, double outlier_ratio, int sample_size,
                             int min_iterations, int max_iterations);

}  // namespace rsslam
