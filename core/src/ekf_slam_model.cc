#include "rsslam/core/ekf_slam_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "rsslam/core/landmark.h"
#include "rsslam/core/se3.h"

namespace rsslam {

// ---------------------------------------------------------------------------
// Quaternions.

Eigen::Matrix3d QuatToRotation(const Eigen::Vector4d& q) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

Eigen::Vector4d RotationToQuat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond e(R);
  Eigen::Vector4d q(e.w(), e.x(), e.y(), e.z());
  if (q[0] < 0) q = -q;
  return q.normalized();
}

Eigen::Vector4d QuatMultiply(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return QuatLeftMatrix(a) * b;
}

Eigen::Vector4d QuatConjugate(const Eigen::Vector4d& q) { return {q[0], -q[1], -q[2], -q[3]}; }

Eigen::Matrix4d QuatLeftMatrix(const Eigen::Vector4d& a) {
  Eigen::Matrix4d L;
  L << a[0], -a[1], -a[2], -a[3],
       a[1],  a[0], -a[3],  a[2],
       a[2],  a[3],  a[0], -a[1],
       a[3], -a[2],  a[1],  a[0];
  return L;
}

Eigen::Matrix4d QuatRightMatrix(const Eigen::Vector4d& b) {
  Eigen::Matrix4d R;
  R << b[0], -b[1], -b[2], -b[3],
       b[1],  b[0],  b[3], -b[2],
       b[2], -b[3],  b[0],  b[1],
       b[3],  b[2], -b[1],  b[0];
  return R;
}

Eigen::Vector4d QuatFromRotationVector(const Eigen::Vector3d& theta, Eigen::Matrix<double, 4, 3>* J) {
  const double a2 = theta.squaredNorm(), a = std::sqrt(a2);
  // s = sin(a/2) / a and c1 = (ds/da) / a; Taylor series near 0, where the
  // closed forms cancel.
  double s, c1, cw;
  if (a < 1e-2) {
    s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0;
    c1 = -1.0 / 24.0 + a2 / 960.0;
    cw = 1.0 - a2 / 8.0 + a2 * a2 / 384.0;
  } else {
    s = std::sin(0.5 * a) / a;
    c1 = (0.5 * std::cos(0.5 * a) * a - std::sin(0.5 * a)) / (a2 * a);
    cw = std::cos(0.5 * a);
  }
  if (J) {
    J->row(0) = -0.5 * s * theta.transpose();
    J->bottomRows<3>() = s * Eigen::Matrix3d::Identity() + c1 * theta * theta.transpose();
  }
  return {cw, s * theta.x(), s * theta.y(), s * theta.z()};
}

Eigen::Matrix<double, 3, 4> DRotateDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v) {
  const double w = q[0];
  const Eigen::Vector3d u = q.tail<3>();
  Eigen::Matrix<double, 3, 4> J;
  J.col(0) = 2.0 * (w * v + u.cross(v));
  J.rightCols<3>() = 2.0 * (u.dot(v) * Eigen::Matrix3d::Identity() + u * v.transpose() -
                            v * u.transpose() - w * Hat(v));
  return J;
}

Eigen::Matrix<double, 3, 4> DRotateTransposeDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v) {
  // R(q)^T = R(q*), dq*/dq = diag(1, -1, -1, -1).
  Eigen::Matrix<double, 3, 4> J = DRotateDQuat(QuatConjugate(q), v);
  J.rightCols<3>() *= -1.0;
  return J;
}

Eigen::Matrix4d QuatNormalizationJacobian(const Eigen::Vector4d& q) {
  const double n2 = q.squaredNorm(), n = std::sqrt(n2);
  return (Eigen::Matrix4d::Identity() - q * q.transpose() / n2) / n;
}

Eigen::Matrix<double, 3, 4> DNormalizedRotateDQuat(const Eigen::Vector4d& q, const Eigen::Vector3d& v) {
  return DRotateDQuat(q.normalized(), v) * QuatNormalizationJacobian(q);
}

Eigen::Matrix<double, 3, 4> DNormalizedRotateTransposeDQuat(const Eigen::Vector4d& q,
                                                            const Eigen::Vector3d& v) {
  return DRotateTransposeDQuat(q.normalized(), v) * QuatNormalizationJacobian(q);
}

Eigen::Matrix<double, 3, 4> OrientationErrorJacobian(const Eigen::Vector4d& q) {
  // 2 vec(q_est* (x) q): rows 1-3 of 2 QuatLeftMatrix(q_est*).
  Eigen::Matrix<double, 3, 4> J;
  J.col(0) = -q.tail<3>();
  J.rightCols<3>() = q[0] * Eigen::Matrix3d::Identity() - Hat(q.tail<3>());
  return 2.0 * J;
}

// ---------------------------------------------------------------------------
// Motion models.

void PredictConstantVelocity(const Vector13d& x, double dt, double sigma_a, double sigma_alpha,
                             Vector13d* x_out, Matrix13d* F, Matrix13d* Q) {
  using I = CameraIndex;
  const Eigen::Vector4d q = x.segment<4>(I::kQ);
  const Eigen::Vector3d v = x.segment<3>(I::kV), w = x.segment<3>(I::kW);
  Eigen::Matrix<double, 4, 3> J_exp;
  const Eigen::Vector4d dq = QuatFromRotationVector(w * dt, &J_exp);
  *x_out = x;
  x_out->segment<3>(I::kR) += v * dt;
  x_out->segment<4>(I::kQ) = QuatMultiply(q, dq);
  const Eigen::Matrix<double, 4, 3> dq_dw = QuatLeftMatrix(q) * J_exp * dt;
  F->setIdentity();
  F->block<3, 3>(I::kR, I::kV) = dt * Eigen::Matrix3d::Identity();
  F->block<4, 4>(I::kQ, I::kQ) = QuatRightMatrix(dq);
  F->block<4, 3>(I::kQ, I::kW) = dq_dw;
  // G for the impulses (V, Omega): the same columns as v and omega.
  Eigen::Matrix<double, 13, 6> G = Eigen::Matrix<double, 13, 6>::Zero();
  G.block<3, 3>(I::kR, 0) = dt * Eigen::Matrix3d::Identity();
  G.block<3, 3>(I::kV, 0) = Eigen::Matrix3d::Identity();
  G.block<4, 3>(I::kQ, 3) = dq_dw;
  G.block<3, 3>(I::kW, 3) = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 6, 1> qn;
  qn << Eigen::Vector3d::Constant(sigma_a * sigma_a * dt * dt),
      Eigen::Vector3d::Constant(sigma_alpha * sigma_alpha * dt * dt);
  *Q = G * qn.asDiagonal() * G.transpose();
}

void PredictImuStep(const Vector13d& x, const Eigen::Vector3d& f_c, const Eigen::Vector3d& omega_c,
                    const Eigen::Vector3d& g_w, double dt, double sigma_a, double sigma_w,
                    Vector13d* x_out, Matrix13d* F, Matrix13d* Q) {
  using I = CameraIndex;
  const Eigen::Vector4d q = x.segment<4>(I::kQ);
  const Eigen::Matrix3d R = QuatToRotation(q);
  const Eigen::Vector3d v = x.segment<3>(I::kV);
  // The specific force is rotated with the attitude at mid-interval,
  // R(q) Exp(omega dt / 2): with the start attitude, a turn at 2.6 rad/s
  // would tilt gravity's 9.8 m/s^2 by 6 mrad each 5 ms step.
  const Eigen::Vector3d phi = 0.5 * dt * omega_c;
  const Eigen::Matrix3d R_half = ExpSO3(phi);
  const Eigen::Vector3d f_mid = R_half * f_c;
  const Eigen::Vector3d a = R * f_mid + g_w;
  Eigen::Matrix<double, 4, 3> J_exp;
  const Eigen::Vector4d dq = QuatFromRotationVector(omega_c * dt, &J_exp);
  *x_out = x;
  x_out->segment<3>(I::kR) += v * dt + 0.5 * dt * dt * a;
  x_out->segment<3>(I::kV) += a * dt;
  x_out->segment<4>(I::kQ) = QuatMultiply(q, dq);
  x_out->segment<3>(I::kW) = omega_c;
  const Eigen::Matrix<double, 3, 4> da_dq = DNormalizedRotateDQuat(q, f_mid);
  F->setIdentity();
  F->block<3, 3>(I::kR, I::kV) = dt * Eigen::Matrix3d::Identity();
  F->block<3, 4>(I::kR, I::kQ) = 0.5 * dt * dt * da_dq;
  F->block<3, 4>(I::kV, I::kQ) = dt * da_dq;
  F->block<4, 4>(I::kQ, I::kQ) = QuatRightMatrix(dq);
  F->block<3, 3>(I::kW, I::kW).setZero();  // omega' is the measured rate
  // Noise: n_a on f_c; n_w on omega_c, which also turns f_mid:
  // d(Exp(phi) f)/dphi = -Exp(phi) Hat(f) J_r(phi), phi = omega dt / 2.
  const Eigen::Matrix3d da_dna = R * R_half;
  const Eigen::Matrix3d da_dnw = -R * R_half * Hat(f_c) * RightJacobianSO3(phi) * (0.5 * dt);
  Eigen::Matrix<double, 13, 6> G = Eigen::Matrix<double, 13, 6>::Zero();
  G.block<3, 3>(I::kR, 0) = 0.5 * dt * dt * da_dna;
  G.block<3, 3>(I::kV, 0) = dt * da_dna;
  G.block<3, 3>(I::kR, 3) = 0.5 * dt * dt * da_dnw;
  G.block<3, 3>(I::kV, 3) = dt * da_dnw;
  G.block<4, 3>(I::kQ, 3) = QuatLeftMatrix(q) * J_exp * dt;
  G.block<3, 3>(I::kW, 3) = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 6, 1> qn;
  qn << Eigen::Vector3d::Constant(sigma_a * sigma_a), Eigen::Vector3d::Constant(sigma_w * sigma_w);
  *Q = G * qn.asDiagonal() * G.transpose();
}

// ---------------------------------------------------------------------------
// Measurement and initialisation.

namespace {

// dm/dtheta and dm/dphi of m = (cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)).
void RayDerivatives(double theta, double phi, Eigen::Vector3d* dm_dtheta, Eigen::Vector3d* dm_dphi) {
  const double ct = std::cos(theta), st = std::sin(theta), cp = std::cos(phi), sp = std::sin(phi);
  *dm_dtheta = Eigen::Vector3d(cp * ct, 0.0, -cp * st);
  *dm_dphi = Eigen::Vector3d(-sp * st, -cp, -sp * ct);
}

}  // namespace

FeatureProjection ProjectFeature(const PinholeCamera& cam, const Eigen::Vector3d& r_w,
                                 const Eigen::Vector4d& q_w_c, const double* y, bool inverse_depth,
                                 bool want_jacobians) {
  FeatureProjection out;
  const Eigen::Matrix3d R_c_w = QuatToRotation(q_w_c).transpose();
  Eigen::Vector3d w;  // R(q) h_c
  if (inverse_depth) {
    const Eigen::Map<const Eigen::Vector3d> anchor(y);
    w = y[5] * (anchor - r_w) + RayFromAngles(y[3], y[4]);
  } else {
    w = Eigen::Map<const Eigen::Vector3d>(y) - r_w;
  }
  out.h_c = R_c_w * w;
  const Eigen::Vector3d& h = out.h_c;
  if (!(h.z() > 0)) return out;
  out.valid = true;
  const double iz = 1.0 / h.z();
  out.uv = Eigen::Vector2d(cam.cx + cam.fx * h.x() * iz, cam.cy + cam.fy * h.y() * iz);
  if (!want_jacobians) return out;
  Eigen::Matrix<double, 2, 3> J_pi;
  J_pi << cam.fx * iz, 0, -cam.fx * h.x() * iz * iz,
          0, cam.fy * iz, -cam.fy * h.y() * iz * iz;
  out.J_w = J_pi * R_c_w;
  const Eigen::Matrix<double, 2, 3>& J_w = out.J_w;
  out.H_camera.rightCols<4>() = J_pi * DNormalizedRotateTransposeDQuat(q_w_c, w);
  if (inverse_depth) {
    const Eigen::Map<const Eigen::Vector3d> anchor(y);
    const double rho = y[5];
    Eigen::Vector3d dm_dtheta, dm_dphi;
    RayDerivatives(y[3], y[4], &dm_dtheta, &dm_dphi);
    out.H_camera.leftCols<3>() = -rho * J_w;
    out.H_feature.leftCols<3>() = rho * J_w;
    out.H_feature.col(3) = J_w * dm_dtheta;
    out.H_feature.col(4) = J_w * dm_dphi;
    out.H_feature.col(5) = J_w * (anchor - r_w);
  } else {
    out.H_camera.leftCols<3>() = -J_w;
    out.H_feature.leftCols<3>() = J_w;
  }
  return out;
}

Eigen::Matrix<double, 6, 1> InitInverseDepth(const PinholeCamera& cam, const Eigen::Vector3d& r_w,
                                             const Eigen::Vector4d& q_w_c, const Eigen::Vector2d& uv,
                                             double rho0, Eigen::Matrix<double, 6, 7>* J_camera,
                                             Eigen::Matrix<double, 6, 2>* J_uv) {
  const Eigen::Matrix3d R_w_c = QuatToRotation(q_w_c);
  const Eigen::Vector3d h_c((uv.x() - cam.cx) / cam.fx, (uv.y() - cam.cy) / cam.fy, 1.0);
  const Eigen::Vector3d m = R_w_c * h_c;
  const Eigen::Vector2d angles = AnglesFromRay(m);
  Eigen::Matrix<double, 6, 1> y;
  y << r_w, angles, rho0;
  // d(theta, phi)/dm, from theta = atan2(mx, mz), phi = atan2(-my, |(mx, mz)|).
  const double r2 = m.x() * m.x() + m.z() * m.z(), r = std::sqrt(r2), n2 = m.squaredNorm();
  Eigen::Matrix<double, 2, 3> J_ang;
  J_ang << m.z() / r2, 0, -m.x() / r2,
           m.y() * m.x() / (r * n2), -r / n2, m.y() * m.z() / (r * n2);
  if (J_camera) {
    J_camera->setZero();
    J_camera->topLeftCorner<3, 3>().setIdentity();
    J_camera->block<2, 4>(3, 3) = J_ang * DNormalizedRotateDQuat(q_w_c, h_c);
  }
  if (J_uv) {
    J_uv->setZero();
    Eigen::Matrix<double, 3, 2> dm_duv;
    dm_duv.col(0) = R_w_c.col(0) / cam.fx;
    dm_duv.col(1) = R_w_c.col(1) / cam.fy;
    J_uv->block<2, 2>(3, 0) = J_ang * dm_duv;
  }
  return y;
}

Eigen::Vector3d InverseDepthToPoint(const double* y, Eigen::Matrix<double, 3, 6>* J) {
  const double rho = y[5];
  const Eigen::Vector3d m = RayFromAngles(y[3], y[4]);
  if (J) {
    Eigen::Vector3d dm_dtheta, dm_dphi;
    RayDerivatives(y[3], y[4], &dm_dtheta, &dm_dphi);
    J->leftCols<3>().setIdentity();
    J->col(3) = dm_dtheta / rho;
    J->col(4) = dm_dphi / rho;
    J->col(5) = -m / (rho * rho);
  }
  return Eigen::Map<const Eigen::Vector3d>(y) + m / rho;
}

// ---------------------------------------------------------------------------
// Chi-square.

namespace {

// Regularised lower incomplete gamma P(a, x) (Numerical Recipes, 3rd ed.,
// sec. 6.2: the series for x < a + 1, the continued fraction otherwise).
double GammaP(double a, double x) {
  if (x <= 0) return 0.0;
  const double log_prefactor = a * std::log(x) - x - std::lgamma(a);
  if (x < a + 1.0) {
    double ap = a, term = 1.0 / a, sum = term;
    for (int n = 0; n < 10000; ++n) {
      ap += 1.0;
      term *= x / ap;
      sum += term;
      if (std::abs(term) < std::abs(sum) * 1e-16) break;
    }
    return std::min(1.0, sum * std::exp(log_prefactor));
  }
  // Modified Lentz for Q(a, x).
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < 1e-16) break;
  }
  return std::max(0.0, 1.0 - std::exp(log_prefactor) * h);
}

}  // namespace

double ChiSquareCdf(double x, int dof) {
  assert(dof >= 1);
  return GammaP(0.5 * dof, 0.5 * x);
}

double ChiSquareQuantile(double p, int dof) {
  assert(dof >= 1 && p > 0 && p < 1);
  double lo = 0.0, hi = std::max(1.0, 2.0 * dof);
  while (ChiSquareCdf(hi, dof) < p) {
    lo = hi;
    hi *= 2.0;
  }
  for (int it = 0; it < 200 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (ChiSquareCdf(mid, dof) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

int AdaptiveRansacIterations(double confidence, double outlier_ratio, int s, int min_iterations,
                             int max_iterations) {
  assert(confidence > 0 && confidence < 1 && s >= 1);
  const double clean = std::pow(1.0 - std::clamp(outlier_ratio, 0.0, 1.0), s);
  if (clean <= 0) return max_iterations;
  if (clean >= 1) return min_iterations;
  const double n = std::ceil(std::log(1.0 - confidence) / std::log1p(-clean));
  if (!(n < static_cast<double>(max_iterations))) return max_iterations;
  return std::max(min_iterations, static_cast<int>(n));
}

}  // namespace rsslam
