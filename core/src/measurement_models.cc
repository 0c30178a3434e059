#include "rsslam/core/measurement_models.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace rsslam {

bool SensorModel::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!camera.IsValid(error)) return false;
  if (kind == SensorKind::kStereo && !(baseline > 0 && std::isfinite(baseline)))
    return fail("stereo sensor needs a positive baseline");
  if (kind == SensorKind::kRgbd && (depth_noise.sigma_0 < 0 || depth_noise.k_quadratic < 0))
    return fail("RGB-D depth noise coefficients must be non-negative");
  if (kind == SensorKind::kRgbd && !(depth_noise.sigma_0 > 0 || depth_noise.k_quadratic > 0))
    return fail("RGB-D depth noise must not be zero");
  if (!(min_depth >= 0 && max_depth > min_depth))
    return fail("sensor depth range must satisfy 0 <= min_depth < max_depth");
  if (!(border_px >= 0)) return fail("border_px must be non-negative");
  return true;
}

bool SensorModel::MeasurementOf(const Feature& f, Eigen::Vector3d* z) const {
  switch (kind) {
    case SensorKind::kMono:
      *z << f.uv.x(), f.uv.y(), 0.0;
      return true;
    case SensorKind::kStereo:
      if (!f.HasStereo()) return false;
      *z << f.uv.x(), f.u_right, f.uv.y();
      return true;
    case SensorKind::kRgbd:
      if (!f.HasDepth()) return false;
      *z << f.uv.x(), f.uv.y(), f.depth;
      return true;
  }
  return false;
}

Eigen::Matrix3d SensorModel::Noise(const Eigen::Vector3d& z, double pixel_sigma,
                                   double disparity_sigma) const {
  const double s2 = pixel_sigma * pixel_sigma;
  Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
  switch (kind) {
    case SensorKind::kMono:
      R(0, 0) = R(1, 1) = s2;
      break;
    case SensorKind::kStereo:
      R = StereoMeasurementCovariance(pixel_sigma, disparity_sigma);
      break;
    case SensorKind::kRgbd: {
      const double sd = depth_noise.Sigma(z.z());
      R.diagonal() << s2, s2, sd * sd;
      break;
    }
  }
  return R;
}

Eigen::Vector3d SensorModel::ProjectPoint(const Eigen::Vector3d& p_c, Eigen::Matrix3d* J) const {
  switch (kind) {
    case SensorKind::kMono: {
      Eigen::Matrix<double, 2, 3> J2;
      const Eigen::Vector2d uv = camera.Project(p_c, J ? &J2 : nullptr);
      if (J) {
        J->topRows<2>() = J2;
        J->row(2).setZero();
      }
      return {uv.x(), uv.y(), 0.0};
    }
    case SensorKind::kStereo: {
      StereoRig rig;
      rig.left = camera;
      rig.baseline = baseline;
      return rig.Project(p_c, J);
    }
    case SensorKind::kRgbd: {
      RgbdCamera rgbd;
      rgbd.intrinsics = camera;
      return rgbd.Project(p_c, J);
    }
  }
  return Eigen::Vector3d::Zero();
}

namespace {

// Prediction::visible of a predicted measurement z at this depth (0: unknown).
bool InView(const SensorModel& sensor, const Eigen::Vector3d& z, double depth) {
  const bool depth_ok = depth == 0 ? sensor.kind == SensorKind::kMono
                                   : (depth >= sensor.min_depth && depth <= sensor.max_depth);
  return depth_ok &&
         sensor.camera.InImage(
             Eigen::Vector2d(z.x(), sensor.kind == SensorKind::kStereo ? z.z() : z.y()),
             sensor.border_px);
}

}  // namespace

bool PredictedVisible(const SensorModel& sensor, const Landmark& l, const SE3& T_w_c) {
  double w = 1.0;
  const Eigen::Vector3d h = l.HomogeneousInCamera(T_w_c, &w);
  return PredictedVisible(sensor, h, w);
}

bool PredictedVisible(const SensorModel& sensor, const Eigen::Vector3d& h, double w) {
  if (!(h.z() > 0)) return false;
  if (sensor.kind == SensorKind::kMono)
    return InView(sensor, sensor.ProjectPoint(h), w > 0 ? h.z() / w : 0.0);
  if (!(w > 0)) return false;
  const Eigen::Vector3d p_c = h / w;
  return InView(sensor, sensor.ProjectPoint(p_c), p_c.z());
}

Prediction Predict(const SensorModel& sensor, const Landmark& l, const SE3& T_w_c,
                   bool want_pose_jacobian) {
  Prediction pred;
  double w = 1.0;
  Eigen::Matrix3d dh_dx;  // dh / d(landmark state)
  const Eigen::Vector3d h = l.HomogeneousInCamera(T_w_c, &w, &dh_dx);
  if (!(h.z() > 0)) return pred;
  // dh / dxi for T_w_c Exp(xi): h' = Exp(-phi)(h - w rho) to first order.
  Matrix36d dh_dxi;
  if (want_pose_jacobian) {
    dh_dxi.leftCols<3>() = -w * Eigen::Matrix3d::Identity();
    dh_dxi.rightCols<3>() = Hat(h);
  }
  Eigen::Matrix3d J;
  if (sensor.kind == SensorKind::kMono) {
    // The pixel is invariant to the scale of h: project it directly.
    pred.z = sensor.ProjectPoint(h, &J);
    pred.H_landmark = J * dh_dx;
    if (want_pose_jacobian) pred.H_pose = J * dh_dxi;
    pred.depth = w > 0 ? h.z() / w : 0.0;
  } else {
    if (!(w > 0)) return pred;
    const Eigen::Vector3d p_c = h / w;
    pred.z = sensor.ProjectPoint(p_c, &J);
    Eigen::Matrix3d dp_dx = dh_dx / w;
    if (l.kind == LandmarkKind::kInverseDepth) dp_dx.col(2) -= h / (w * w);
    pred.H_landmark = J * dp_dx;
    if (want_pose_jacobian) pred.H_pose = J * (dh_dxi / w);
    pred.depth = p_c.z();
  }
  pred.valid = true;
  pred.visible = InView(sensor, pred.z, pred.depth);
  return pred;
}

}  // namespace rsslam

namespace rsslam {

bool TriangulateInverseDepth(const Landmark& landmark, const PinholeCamera& camera, const SE3& T_w_c,
                             const Eigen::Vector2d& z, double* rho) {
  // min |a + lambda m - (c + mu d)| over the depth lambda along the anchor ray m.
  const Eigen::Vector3d m = RayFromAngles(landmark.x[0], landmark.x[1]);
  const Eigen::Vector3d d =
      T_w_c.rotation() * Eigen::Vector3d((z.x() - camera.cx) / camera.fx, (z.y() - camera.cy) / camera.fy, 1.0);
  const Eigen::Vector3d b = T_w_c.translation() - landmark.anchor_w;
  const double mm = m.dot(m), md = m.dot(d), dd = d.dot(d);
  const double det = mm * dd - md * md;
  if (!(det > 1e-12 * mm * dd)) return false;
  const double lambda = (m.dot(b) * dd - d.dot(b) * md) / det;
  const double mu = (m.dot(b) * md - d.dot(b) * mm) / det;  // in front of the second camera too
  if (!(lambda > 0) || !(mu > 0) || !std::isfinite(lambda)) return false;
  *rho = 1.0 / lambda;
  return true;
}

EpipolarDistance EpipolarDistanceOf(const SensorModel& sensor, const Landmark& landmark, const SE3& T_w_c,
                                    const Eigen::Vector2d& z, const Eigen::Matrix2d& R, bool want_pose_jacobian) {
  if (landmark.kind != LandmarkKind::kInverseDepth || sensor.kind != SensorKind::kMono)
    throw std::invalid_argument("EpipolarDistanceOf: needs an inverse-depth landmark and a monocular sensor");
  EpipolarDistance e;
  Landmark at = landmark;
  TriangulateInverseDepth(landmark, sensor.camera, T_w_c, z, &at.x[2]);
  const Prediction pred = Predict(sensor, at, T_w_c, want_pose_jacobian);
  if (!pred.valid) return e;
  const Eigen::Matrix<double, 2, 3> Hl = pred.H_landmark.topRows<2>();
  Eigen::Matrix3d P = at.P;
  P.row(2).setZero();
  P.col(2).setZero();
  const Eigen::Vector2d h_rho = Hl.col(2);
  if (h_rho.norm() > 0) e.n = Eigen::Vector2d(-h_rho.y(), h_rho.x()).normalized();
  e.residual = e.n.dot(z - pred.z.head<2>());
  e.variance = e.n.dot((Hl * P * Hl.transpose() + R) * e.n);
  if (want_pose_jacobian) e.H_pose = pred.H_pose.topRows<2>();
  e.valid = e.variance > 0 && std::isfinite(e.residual);
  return e;
}

EkfUpdateResult UpdateInverseDepthAtSecondView(Landmark* landmark, const SensorModel& sensor,
                                               const SE3& T_w_c, const Eigen::Vector2d& z,
                                               const Eigen::Matrix2d& R, double gate,
                                               int max_iterations) {
  EkfUpdateResult result;
  if (landmark->kind != LandmarkKind::kInverseDepth || sensor.kind != SensorKind::kMono)
    throw std::invalid_argument("UpdateInverseDepthAtSecondView: needs an inverse-depth landmark and a monocular sensor");
  if (max_iterations < 1) throw std::invalid_argument("UpdateInverseDepthAtSecondView: max_iterations must be at least 1");
  const Eigen::Vector3d x0 = landmark->x;
  const Eigen::Matrix3d& P0 = landmark->P;
  // Start: the triangulated depth (the prior's when there is none).
  Eigen::Vector3d x = x0;
  TriangulateInverseDepth(*landmark, sensor.camera, T_w_c, z, &x[2]);
  // Iterated EKF: x_{i+1} = x0 + K_i (z - h(x_i) - H_i (x0 - x_i)).
  Landmark at = *landmark;
  Eigen::Matrix<double, 2, 3> H = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Vector2d nu = Eigen::Vector2d::Zero();
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  Eigen::Matrix<double, 3, 2> K = Eigen::Matrix<double, 3, 2>::Zero();
  // An iterate that fails (behind the camera, singular S) after a first
  // good one ends the iteration as an infinite distance, so that the
  // particle pays the gate as for any outlier; failing at the start, there
  // are no statistics (valid false).
  bool diverged = false;
  for (int it = 0; it < max_iterations; ++it) {
    at.x = x;
    const Prediction pred = Predict(sensor, at, T_w_c);
    const Eigen::Matrix<double, 2, 3> H_it = pred.H_landmark.topRows<2>();
    const Eigen::Matrix2d S_it = H_it * P0 * H_it.transpose() + R;
    const double det_S = S_it.determinant();
    if (!pred.valid || !(det_S > 0) || !(S_it(0, 0) > 0) || !std::isfinite(det_S)) {
      if (it == 0) return result;
      diverged = true;
      break;
    }
    H = H_it;
    S = S_it;
    K = P0 * H.transpose() * S.inverse();
    nu = z - pred.z.head<2>() - H * (x0 - x);
    const Eigen::Vector3d next = x0 + K * nu;
    if (!next.allFinite()) {
      if (it == 0) return result;
      diverged = true;
      break;
    }
    // Without convergence within max_iterations, the covariance below is
    // that of the last linearisation (one step before x).
    const bool converged = (next - x).cwiseAbs().maxCoeff() <= 1e-9 * (1.0 + x.cwiseAbs().maxCoeff());
    x = next;
    if (converged) break;
  }
  // The statistics of the iterated update (Bell and Cathey eq. 12): the
  // innovation at the last linearisation point, in 2 dof like any update.
  result.valid = true;
  result.innovation.head<2>() = nu;
  result.S.topLeftCorner<2, 2>() = S;
  result.log_det_2pi_S = std::log((2 * M_PI) * (2 * M_PI) * S.determinant());
  result.mahalanobis2 = x[2] > 0 && !diverged ? nu.dot(S.inverse() * nu) : std::numeric_limits<double>::infinity();
  if (!(result.mahalanobis2 <= gate)) return result;
  // Joseph form at the last linearisation point.
  const Eigen::Matrix3d I_KH = Eigen::Matrix3d::Identity() - K * H;
  Eigen::Matrix3d P = I_KH * P0 * I_KH.transpose() + K * R * K.transpose();
  landmark->x = x;
  landmark->P = 0.5 * (P + P.transpose());
  result.updated = true;
  return result;
}

}  // namespace rsslam
