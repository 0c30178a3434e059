// Per-particle landmark EKFs of FastSLAM (Montemerlo et al. 2002): each
// landmark is a small Gaussian conditioned on the particle's path, so its
// state is only the landmark (3 numbers), never the pose.
//
// Two parameterisations:
//  - kXyz: x = p_w, the point in the world frame (stereo and RGB-D points,
//    and converted inverse-depth points).
//  - kInverseDepth: anchored inverse depth (Civera, Davison, Montiel,
//    "Inverse Depth Parametrization for Monocular SLAM", IEEE T-RO 2008,
//    eq. 3-4; Eade & Drummond, "Scalable Monocular SLAM", CVPR 2006):
//    x = (theta, phi, rho): azimuth, elevation and inverse depth of the ray
//    from the anchor, the particle's camera centre when the landmark was
//    first seen (monocular points; optionally far stereo / RGB-D points,
//    whose depth is not Gaussian in XYZ). The anchor is part of the particle's
//    path, hence exact given the particle, so it is stored but not estimated.
//    p_w = anchor + m(theta, phi) / rho,
//    m = (cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <string>

#include "rsslam/core/se3.h"

namespace rsslam {

enum class LandmarkKind : uint8_t { kXyz, kInverseDepth };
const char* ToString(LandmarkKind kind);

struct Landmark {
  LandmarkKind kind = LandmarkKind::kXyz;
  Eigen::Vector3d x = Eigen::Vector3d::Zero();       // p_w, or (theta, phi, rho)
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();   // covariance of x
  Eigen::Vector3d anchor_w = Eigen::Vector3d::Zero();  // inverse depth only
  int32_t num_observed = 0;   // frames it was matched and accepted
  int32_t num_predicted = 0;  // frames it was predicted inside the image
  int32_t first_frame = 0;
  int32_t last_observed_frame = 0;

  // The point in the world frame (for inverse depth: anchor + m / rho,
  // meaningless when rho <= 0).
  Eigen::Vector3d PointWorld() const;
  // Homogeneous point in the camera frame, h_c = R_c_w (rho (anchor - t) + m)
  // for inverse depth (Civera eq. 9, finite even at rho = 0) and p_c for XYZ;
  // *w is the homogeneous weight (rho, or 1), so p_c = h_c / w.
  Eigen::Vector3d HomogeneousInCamera(const SE3& T_w_c, double* w) const;
  // The same and dh_c/dx, from one evaluation of the angles' sines and
  // cosines (the measurement models' prediction).
  Eigen::Vector3d HomogeneousInCamera(const SE3& T_w_c, double* w, Eigen::Matrix3d* dh_dx) const;
  // The point in homogeneous world coordinates (q, w): p_w = q / w, with
  // q = rho anchor + m for inverse depth and (x, 1) for XYZ. Seen from any
  // camera, h_c = HomogeneousInCamera(q, w, T_w_c): no angles to turn into
  // a ray again (FastSLAM keeps it for each landmark it tests unobserved).
  void HomogeneousWorld(Eigen::Vector3d* q, double* w) const;
};

// h_c = R_c_w (q - w t_w_c) of a point in homogeneous world coordinates;
// for XYZ (w = 1) the same bits as Landmark::HomogeneousInCamera, for
// inverse depth the same point to rounding.
inline Eigen::Vector3d HomogeneousInCamera(const Eigen::Vector3d& q, double w, const SE3& T_w_c) {
  // R_c_w evaluated first, as in the member: a product with the unevaluated
  // transpose rounds differently.
  const Eigen::Matrix3d R_c_w = T_w_c.rotation().transpose();
  return R_c_w * (q - w * T_w_c.translation());
}

// Unit ray m(theta, phi) of Civera eq. 4 and its inverse.
Eigen::Vector3d RayFromAngles(double theta, double phi);
Eigen::Vector2d AnglesFromRay(const Eigen::Vector3d& m_w);

// A landmark from a 3D point measured in the camera (stereo triangulation or
// RGB-D back-projection): p_w = T_w_c p_c, P = R cov_p_c R^T (the particle's
// pose is exact given the particle).
Landmark MakeXyzLandmark(const SE3& T_w_c, const Eigen::Vector3d& p_c, const Eigen::Matrix3d& cov_p_c);

// A monocular landmark from the undistorted pixel uv seen at T_w_c: the ray
// angles with the covariance of the pixel noise propagated through the
// back-projection, and an inverse-depth prior rho0 +- sigma_rho chosen so the
// 95% region reaches infinity (Civera sec. III-C: rho0 = 0.1, sigma 0.5).
Landmark MakeInverseDepthLandmark(const SE3& T_w_c, const Eigen::Vector2d& uv, double fx,
                                  double fy, double cx, double cy, double pixel_sigma,
                                  double rho0, double sigma_rho);

// An anchored inverse-depth landmark from a 3D point measured in the camera
// (stereo, RGB-D) with its covariance, P = J cov J^T, J = d(theta, phi,
// rho)/d(p_c) at p_c; rho = 1 / |p_c|. For a stereo point rho is nearly
// linear in the disparity, so a far point's Gaussian holds where an XYZ one
// would be banana-shaped (Paz, Pinies, Tardos, Neira, "Large-Scale 6-DOF SLAM
// with Stereo-in-Hand", IEEE T-RO 2008, sec. III: near points XYZ, far points
// inverse depth). p_c.norm() must be positive.
Landmark MakeInverseDepthLandmarkFromPoint(const SE3& T_w_c, const Eigen::Vector3d& p_c,
                                           const Eigen::Matrix3d& cov_p_c);
// The linearity index a landmark made at its first view would have: alpha =
// 0, d_1 = |p_c|, sigma_d the std of cov_p_c along the ray. Chooses between
// MakeXyzLandmark (below the threshold) and MakeInverseDepthLandmarkFromPoint.
double LinearityIndexOfPoint(const Eigen::Vector3d& p_c, const Eigen::Matrix3d& cov_p_c);
// Linearity index of the depth (Civera et al. 2008, sec. IV, eq. 21):
// L_d = (4 sigma_d / d_1) |cos(alpha)|, with sigma_d = sigma_rho / rho^2, d_1
// the distance from the current camera centre to the point, alpha the angle
// between the anchor ray and the current ray. Small L_d: the XYZ
// parameterisation is linear enough. +infinity for non-positive rho.
double LinearityIndex(const Landmark& landmark, const Eigen::Vector3d& camera_centre_w);

// Converts an inverse-depth landmark to XYZ (Civera sec. IV-B): p_w and
// P_xyz = J P J^T with J = d(p_w)/d(theta, phi, rho). Returns false (and
// leaves it unchanged) when rho <= 0.
bool ConvertToXyz(Landmark* landmark);

// The result of one EKF update.
struct EkfUpdateResult {
  bool valid = false;    // S was positive definite: the statistics below are set
  bool updated = false;  // the state was changed (Innovation: would be) (valid and inside the gate)
  Eigen::Vector3d innovation = Eigen::Vector3d::Zero();  // first dim entries used
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();           // innovation covariance
  double mahalanobis2 = 0;                               // nu^T S^-1 nu
  double log_det_2pi_S = 0;                              // log det(2 pi S)
};

// UpdateLandmark's statistics without the update: nu = z - z_hat,
// S = H P H^T + R, and in `updated` whether UpdateLandmark with this gate
// would change the landmark. The same bits as UpdateLandmark's result (one
// code path). dim is 2 or 3; the unused rows and columns of H, R, z are ignored.
EkfUpdateResult Innovation(const Landmark& landmark, int dim, const Eigen::Vector3d& z,
                           const Eigen::Vector3d& z_hat, const Eigen::Matrix3d& H,
                           const Eigen::Matrix3d& R,
                           double gate = std::numeric_limits<double>::infinity());

// EKF update in Joseph form, P <- (I - K H) P (I - K H)^T + K R K^T (Bucy &
// Joseph; Bar-Shalom, Li, Kirubarajan, eq. 5.2.3-18), which keeps P
// symmetric positive definite under round-off, then symmetrised. The state
// and P are left unchanged when S is not positive definite or when the
// squared Mahalanobis distance exceeds `gate` (an outlier: only its
// statistics are returned).
EkfUpdateResult UpdateLandmark(Landmark* landmark, int dim, const Eigen::Vector3d& z,
                               const Eigen::Vector3d& z_hat, const Eigen::Matrix3d& H,
                               const Eigen::Matrix3d& R,
                               double gate = std::numeric_limits<double>::infinity());

// True when P is symmetric (relative tol) and its Cholesky factor exists.
bool IsSymmetricPositiveDefinite(const Eigen::Matrix3d& P, double tol = 1e-9);

}  // namespace rsslam
