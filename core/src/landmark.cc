#include "rsslam/core/landmark.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

#include "rsslam/core/small_cholesky.h"

namespace rsslam {

const char* ToString(LandmarkKind kind) {
  switch (kind) {
    case LandmarkKind::kXyz: return "xyz";
    case LandmarkKind::kInverseDepth: return "inverse_depth";
  }
  return "?";
}

Eigen::Vector3d RayFromAngles(double theta, double phi) {
  return {std::cos(phi) * std::sin(theta), -std::sin(phi), std::cos(phi) * std::cos(theta)};
}

Eigen::Vector2d AnglesFromRay(const Eigen::Vector3d& m) {
  return {std::atan2(m.x(), m.z()), std::atan2(-m.y(), std::hypot(m.x(), m.z()))};
}

Eigen::Vector3d Landmark::PointWorld() const {
  if (kind == LandmarkKind::kXyz) return x;
  return anchor_w + RayFromAngles(x[0], x[1]) / x[2];
}

Eigen::Vector3d Landmark::HomogeneousInCamera(const SE3& T_w_c, double* w) const {
  const Eigen::Matrix3d R_c_w = T_w_c.rotation().transpose();
  if (kind == LandmarkKind::kXyz) {
    *w = 1.0;
    return R_c_w * (x - T_w_c.translation());
  }
  *w = x[2];
  return R_c_w * (x[2] * (anchor_w - T_w_c.translation()) + RayFromAngles(x[0], x[1]));
}

Eigen::Vector3d Landmark::HomogeneousInCamera(const SE3& T_w_c, double* w, Eigen::Matrix3d* dh_dx) const {
  const Eigen::Matrix3d R_c_w = T_w_c.rotation().transpose();
  if (kind == LandmarkKind::kXyz) {
    *w = 1.0;
    *dh_dx = R_c_w;
    return R_c_w * (x - T_w_c.translation());
  }
  const double st = std::sin(x[0]), ct = std::cos(x[0]), sp = std::sin(x[1]), cp = std::cos(x[1]);
  const Eigen::Vector3d m(cp * st, -sp, cp * ct);  // RayFromAngles
  const Eigen::Vector3d a = anchor_w - T_w_c.translation();
  dh_dx->col(0) = R_c_w * Eigen::Vector3d(cp * ct, 0, -cp * st);  // dm/dtheta
  dh_dx->col(1) = R_c_w * Eigen::Vector3d(-sp * st, -cp, -sp * ct);  // dm/dphi
  dh_dx->col(2) = R_c_w * a;
  *w = x[2];
  return R_c_w * (x[2] * a + m);
}

void Landmark::HomogeneousWorld(Eigen::Vector3d* q, double* w) const {
  if (kind == LandmarkKind::kXyz) {
    *q = x;
    *w = 1.0;
    return;
  }
  *q = x[2] * anchor_w + RayFromAngles(x[0], x[1]);
  *w = x[2];
}

Landmark MakeXyzLandmark(const SE3& T_w_c, const Eigen::Vector3d& p_c, const Eigen::Matrix3d& cov_p_c) {
  Landmark l;
  l.kind = LandmarkKind::kXyz;
  l.x = T_w_c * p_c;
  const Eigen::Matrix3d& R = T_w_c.rotation();
  l.P = R * cov_p_c * R.transpose();
  l.P = 0.5 * (l.P + l.P.transpose()).eval();
  return l;
}

Landmark MakeInverseDepthLandmark(const SE3& T_w_c, const Eigen::Vector2d& uv, double fx,
                                  double fy, double cx, double cy, double pixel_sigma,
                                  double rho0, double sigma_rho) {
  Landmark l;
  l.kind = LandmarkKind::kInverseDepth;
  l.anchor_w = T_w_c.translation();
  const Eigen::Vector3d m_c((uv.x() - cx) / fx, (uv.y() - cy) / fy, 1.0);
  const Eigen::Vector3d m = T_w_c.rotation() * m_c;
  const Eigen::Vector2d angles = AnglesFromRay(m);
  l.x << angles[0], angles[1], rho0;
  // d(theta, phi)/d(m_w) from theta = atan2(mx, mz), phi = atan2(-my, |(mx, mz)|).
  const double r2 = m.x() * m.x() + m.z() * m.z(), r = std::sqrt(r2), n2 = m.squaredNorm();
  Eigen::Matrix<double, 2, 3> J_ang;
  J_ang << m.z() / r2, 0, -m.x() / r2,
           m.y() * m.x() / (r * n2), -r / n2, m.y() * m.z() / (r * n2);
  // d(m_w)/d(uv) = R diag(1/fx, 1/fy, 0)[:, :2].
  Eigen::Matrix<double, 3, 2> J_m;
  J_m.col(0) = T_w_c.rotation().col(0) / fx;
  J_m.col(1) = T_w_c.rotation().col(1) / fy;
  const Eigen::Matrix2d J = J_ang * J_m;
  l.P.setZero();
  l.P.topLeftCorner<2, 2>() = pixel_sigma * pixel_sigma * J * J.transpose();
  l.P(2, 2) = sigma_rho * sigma_rho;
  return l;
}

Landmark MakeInverseDepthLandmarkFromPoint(const SE3& T_w_c, const Eigen::Vector3d& p_c,
                                           const Eigen::Matrix3d& cov_p_c) {
  Landmark l;
  l.kind = LandmarkKind::kInverseDepth;
  l.anchor_w = T_w_c.translation();
  const Eigen::Vector3d q = T_w_c.rotation() * p_c;  // the ray from the anchor, unnormalised
  const Eigen::Vector2d angles = AnglesFromRay(q);
  const double n2 = q.squaredNorm(), n = std::sqrt(n2);
  l.x << angles[0], angles[1], 1.0 / n;
  // d(theta, phi, rho)/dq, theta = atan2(qx, qz), phi = atan2(-qy, |(qx, qz)|), rho = 1/|q|.
  const double r2 = q.x() * q.x() + q.z() * q.z(), r = std::sqrt(r2);
  Eigen::Matrix3d J_q;
  J_q << q.z() / r2, 0, -q.x() / r2,
         q.y() * q.x() / (r * n2), -r / n2, q.y() * q.z() / (r * n2),
         -q.transpose() / (n2 * n);
  const Eigen::Matrix3d J = J_q * T_w_c.rotation();
  l.P = J * cov_p_c * J.transpose();
  l.P = 0.5 * (l.P + l.P.transpose());
  return l;
}

double LinearityIndexOfPoint(const Eigen::Vector3d& p_c, const Eigen::Matrix3d& cov_p_c) {
  const double d = p_c.norm();
  if (!(d > 0)) return std::numeric_limits<double>::infinity();
  const Eigen::Vector3d m = p_c / d;
  return 4.0 * std::sqrt(std::max(m.dot(cov_p_c * m), 0.0)) / d;
}

double LinearityIndex(const Landmark& l, const Eigen::Vector3d& camera_centre_w) {
  if (l.kind == LandmarkKind::kXyz) return 0.0;
  const double rho = l.x[2];
  if (!(rho > 0)) return std::numeric_limits<double>::infinity();
  const Eigen::Vector3d m = RayFromAngles(l.x[0], l.x[1]);
  const Eigen::Vector3d p = l.anchor_w + m / rho;  // PointWorld
  const Eigen::Vector3d h = p - camera_centre_w;
  const double d1 = h.norm();
  if (!(d1 > 0)) return std::numeric_limits<double>::infinity();
  const double sigma_d = std::sqrt(l.P(2, 2)) / (rho * rho);
  const double cos_alpha = m.dot(h) / d1;
  return 4.0 * sigma_d / d1 * std::abs(cos_alpha);
}

bool ConvertToXyz(Landmark* l) {
  if (l->kind == LandmarkKind::kXyz) return true;
  const double theta = l->x[0], phi = l->x[1], rho = l->x[2];
  if (!(rho > 0)) return false;
  const Eigen::Vector3d m = RayFromAngles(theta, phi);
  Eigen::Matrix3d J;
  J.col(0) = Eigen::Vector3d(std::cos(phi) * std::cos(theta), 0, -std::cos(phi) * std::sin(theta)) / rho;
  J.col(1) = Eigen::Vector3d(-std::sin(phi) * std::sin(theta), -std::cos(phi),
                             -std::sin(phi) * std::cos(theta)) / rho;
  J.col(2) = -m / (rho * rho);
  const Eigen::Vector3d p = l->anchor_w + m / rho;
  Eigen::Matrix3d P = J * l->P * J.transpose();
  l->P = 0.5 * (P + P.transpose());
  l->x = p;
  l->kind = LandmarkKind::kXyz;
  l->anchor_w.setZero();
  return true;
}

namespace {

// Without kApply the landmark is only read: the statistics and the gate
// decision by the same operations, without the update.
template <int D, bool kApply>
EkfUpdateResult UpdateFixed(const Landmark& prior, Landmark* l, double gate, const Eigen::Vector3d& z,
                            const Eigen::Vector3d& z_hat, const Eigen::Matrix3d& H3,
                            const Eigen::Matrix3d& R3) {
  using MatD = Eigen::Matrix<double, D, D>;
  using VecD = Eigen::Matrix<double, D, 1>;
  const Eigen::Matrix<double, D, 3> H = H3.topRows<D>();
  const MatD R = R3.topLeftCorner<D, D>();
  const VecD nu = z.head<D>() - z_hat.head<D>();
  const Eigen::Matrix<double, 3, D> PHt = prior.P * H.transpose();
  MatD S = H * PHt + R;
  S = 0.5 * (S + S.transpose()).eval();
  EkfUpdateResult result;
  result.innovation.head<D>() = nu;
  result.S.topLeftCorner<D, D>() = S;
  MatD S_inv;
  double log_det = 0;
  if (!CholeskyInverse<D>(S, &S_inv, &log_det)) return result;
  result.valid = true;
  result.mahalanobis2 = nu.dot(S_inv * nu);
  result.log_det_2pi_S = log_det + D * std::log(2.0 * M_PI);
  if (!(result.mahalanobis2 <= gate)) return result;
  result.updated = true;
  if constexpr (kApply) {
    // From the prior's P (l is the prior here), before l changes.
    const Eigen::Matrix<double, 3, D> K = PHt * S_inv;
    // Joseph form: stays symmetric positive semi-definite under rounding.
    const Eigen::Matrix3d IKH = Eigen::Matrix3d::Identity() - K * H;
    const Eigen::Matrix3d P = IKH * prior.P * IKH.transpose() + K * R * K.transpose();
    l->x += K * nu;
    l->P = 0.5 * (P + P.transpose());
  }
  return result;
}

}  // namespace

EkfUpdateResult Innovation(const Landmark& landmark, int dim, const Eigen::Vector3d& z,
                           const Eigen::Vector3d& z_hat, const Eigen::Matrix3d& H,
                           const Eigen::Matrix3d& R, double gate) {
  if (dim == 2) return UpdateFixed<2, false>(landmark, nullptr, gate, z, z_hat, H, R);
  return UpdateFixed<3, false>(landmark, nullptr, gate, z, z_hat, H, R);
}

EkfUpdateResult UpdateLandmark(Landmark* landmark, int dim, const Eigen::Vector3d& z,
                               const Eigen::Vector3d& z_hat, const Eigen::Matrix3d& H,
                               const Eigen::Matrix3d& R, double gate) {
  if (dim == 2) return UpdateFixed<2, true>(*landmark, landmark, gate, z, z_hat, H, R);
  return UpdateFixed<3, true>(*landmark, landmark, gate, z, z_hat, H, R);
}

bool IsSymmetricPositiveDefinite(const Eigen::Matrix3d& P, double tol) {
  if (!P.allFinite()) return false;
  const double scale = std::max(P.cwiseAbs().maxCoeff(), 1e-300);
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > tol * scale) return false;
  Eigen::LLT<Eigen::Matrix3d> llt(P);
  return llt.info() == Eigen::Success;
}

}  // namespace rsslam
