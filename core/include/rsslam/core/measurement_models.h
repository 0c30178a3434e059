// Measurement models of the landmark EKFs: the predicted measurement of a
// landmark seen from a camera pose, with analytic Jacobians with respect to
// the landmark state (3 numbers, landmark.h) and the camera pose.
//
//   monocular  z = (u, v)          pixel
//   stereo     z = (uL, uR, v)     rectified pair (camera.h StereoRig)
//   RGB-D      z = (u, v, d)       d the depth along the optical axis
//
// Pose Jacobians are with respect to the right perturbation of se3.h,
// T_w_c * Exp(xi), xi = [rho; phi]. The camera-frame point is computed in
// homogeneous form h_c = R_c_w (w p_w - w t_w_c), w = 1 for XYZ and w = rho for
// inverse depth (Civera 2008, eq. 9), so a monocular inverse-depth landmark at
// infinity (rho = 0) still projects.
#pragma once

#include <Eigen/Core>
#include <string>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/landmark.h"
#include "rsslam/core/se3.h"

namespace rsslam {

using Matrix36d = Eigen::Matrix<double, 3, 6>;

struct SensorModel {
  SensorKind kind = SensorKind::kStereo;
  PinholeCamera camera;        // the (left) camera
  double baseline = 0;         // m, stereo only
  DepthNoiseModel depth_noise;  // RGB-D only
  double min_depth = 0.1;      // m: nearer predictions are not "visible"
  double max_depth = 1e3;      // m: farther ones neither (RGB-D: the sensor range)
  double border_px = 0;        // px: a prediction this close to the edge is not visible

  bool IsValid(std::string* error) const;
  // Measurement dimension: 2 (mono) or 3.
  int Dim() const { return kind == SensorKind::kMono ? 2 : 3; }
  // z of a feature; false when the feature lacks this sensor's measurement
  // (a stereo feature without u_right, an RGB-D feature without depth).
  bool MeasurementOf(const Feature& feature, Eigen::Vector3d* z) const;
  // Measurement noise covariance R for measurement z (RGB-D depth noise grows
  // with the depth, camera.h DepthNoiseModel; stereo: camera.h
  // StereoMeasurementCovariance, disparity_sigma as FrameMeasurements has it;
  // no default, so that no caller drops the frame's model by omission).
  Eigen::Matrix3d Noise(const Eigen::Vector3d& z, double pixel_sigma,
                        double disparity_sigma) const;
  // z of a point p_c in the camera frame (z > 0) and J = dz/dp_c (rows beyond
  // Dim() are zero).
  Eigen::Vector3d ProjectPoint(const Eigen::Vector3d& p_c, Eigen::Matrix3d* J = nullptr) const;
};

struct Prediction {
  // The landmark is in front of the camera (and at positive depth, for the
  // models that need the metric point).
  bool valid = false;
  // Also inside the image, within [min_depth, max_depth]: counted as
  // "predicted visible" for the observation ratio.
  bool visible = false;
  Eigen::Vector3d z = Eigen::Vector3d::Zero();           // first Dim() entries used
  Eigen::Matrix3d H_landmark = Eigen::Matrix3d::Zero();  // dz / d(landmark state)
  Matrix36d H_pose = Matrix36d::Zero();                  // dz / d(xi), right perturbation
  double depth = 0;                                      // m along the optical axis (0: unknown)
};

// Predicted measurement of `landmark` from T_w_c. H_pose is filled only when
// want_pose_jacobian (the FastSLAM 1.0 update does not need it).
Prediction Predict(const SensorModel& sensor, const Landmark& landmark, const SE3& T_w_c,
                   bool want_pose_jacobian = false);
// Predict(...).visible without the Jacobians.
bool PredictedVisible(const SensorModel& sensor, const Landmark& landmark, const SE3& T_w_c);
// The same for a point given by its homogeneous coordinates in the camera,
// h_c with weight w (Landmark::HomogeneousInCamera): FastSLAM's count of
// landmarks in view but not observed (UnobservedLandmark::q_w).
bool PredictedVisible(const SensorModel& sensor, const Eigen::Vector3d& h_c, double w);

// The inverse depth along an inverse-depth landmark's anchor ray at which it
// passes closest to the ray of pixel z seen from T_w_c (midpoint
// triangulation). False, *rho unchanged, when the rays are parallel or meet
// behind either camera.
bool TriangulateInverseDepth(const Landmark& landmark, const PinholeCamera& camera, const SE3& T_w_c,
                             const Eigen::Vector2d& z, double* rho);

// The distance of pixel z to the epipolar line of a monocular inverse-depth
// landmark seen from T_w_c: the innovation's component along n, the image
// normal to dz/drho, with variance n^T (H_l P' H_l^T + R) n, P' = P with its
// depth left out. Predicted at the depth triangulated from the anchor ray
// and z (the prior's when none). This is all a second view says about the
// pose: the depth is what it measures. valid false behind the camera. Where
// the baseline is near zero, n is set by noise (UnitX at exactly zero).
// Throws unless the landmark is inverse depth and the sensor monocular.
struct EpipolarDistance {
  bool valid = false;
  Eigen::Vector2d n = Eigen::Vector2d::UnitX();  // unit, normal to the epipolar line
  double residual = 0;                           // px, n^T (z - h)
  double variance = 0;                           // px^2
  Eigen::Matrix<double, 2, 6> H_pose = Eigen::Matrix<double, 2, 6>::Zero();  // of h, if asked
};
EpipolarDistance EpipolarDistanceOf(const SensorModel& sensor, const Landmark& landmark, const SE3& T_w_c,
                                    const Eigen::Vector2d& z, const Eigen::Matrix2d& R,
                                    bool want_pose_jacobian = false);

// The first update of a monocular inverse-depth landmark, at its second view
// from T_w_c: an iterated EKF (Gauss-Newton on the MAP of the state given its
// prior and z; Bell and Cathey, "The iterated Kalman filter update as a
// Gauss-Newton method", IEEE T-AC 1993) started at the depth triangulated
// from the anchor ray and the ray of z. Why: one EKF step linearised at the
// prior depth (rho0, far) cannot reach a near point. On KITTI 06 the points
// of a parked car started 8 or more sigmas from the prior and were gated,
// and more of them passed in the particles with a shorter step, so the
// monocular scale shrank.
// The statistics are those of the last linearisation (2 dof, the prior in
// them as in any update); the landmark is updated when the distance is
// within `gate` and the depth found is positive (a z only a point behind the
// anchor explains, or an iterate behind the camera, counts as an infinite
// distance). `valid` is false when the prediction or S fails at the start
// (behind the camera, singular).
EkfUpdateResult UpdateInverseDepthAtSecondView(Landmark* landmark, const SensorModel& sensor,
                                               const SE3& T_w_c, const Eigen::Vector2d& z,
                                               const Eigen::Matrix2d& R, double gate,
                                               int max_iterations = 10);

}  // namespace rsslam
