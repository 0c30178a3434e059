// Camera models of the estimators. Images reaching core/ are undistorted
// (the frontend undistorts, through OpenCV), so the models here are ideal
// pinhole projections. Every projection offers its analytic Jacobian with
// respect to the point in the camera frame; tests/camera_test.cc checks each
// against central differences.
#pragma once

#include <Eigen/Core>
#include <string>

namespace rsslam {

// Radial-tangential (OpenCV "plumb bob") coefficients as the datasets give
// them; used by the frontend to undistort, never by the estimators.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  bool IsZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

struct PinholeCamera {
  double fx = 0, fy = 0;  // focal lengths, px
  double cx = 0, cy = 0;  // principal point, px
  int width = 0, height = 0;  // image size, px

  bool IsValid(std::string* error) const;
  Eigen::Matrix3d K() const;

  // Pixel of p_c (camera frame, z > 0). J, if given, is d(uv)/d(p_c).
  Eigen::Vector2d Project(const Eigen::Vector3d& p_c,
                          Eigen::Matrix<double, 2, 3>* J = nullptr) const;
  // Unit bearing vector through pixel uv.
  Eigen::Vector3d Bearing(const Eigen::Vector2d& uv) const;
  // Point at depth z (along the optical axis) through uv. J = d(p_c)/d(u, v, z).
  Eigen::Vector3d Backproject(const Eigen::Vector2d& uv, double z,
                              Eigen::Matrix3d* J = nullptr) const;
  bool InImage(const Eigen::Vector2d& uv, double border_px = 0) const;
};

// Rectified stereo rig: the right camera has the left's intrinsics and sits
// at +baseline along the left camera's x axis (T_l_r = [I | (b, 0, 0)]).
// The measurement is z = (u_left, u_right, v), as in the RS-SLAM stereo model.
struct StereoRig {
  PinholeCamera left;
  double baseline = 0;  // m, > 0

  bool IsValid(std::string* error) const;
  // z = (uL, uR, v) of p_l (left camera frame). J = dz/d(p_l).
  Eigen::Vector3d Project(const Eigen::Vector3d& p_l, Eigen::Matrix3d* J = nullptr) const;
  // Inverse of Project: the point from (uL, uR, v), disparity uL - uR > 0.
  // J = d(p_l)/dz, so the point covariance is J Sigma_z J^T.
  Eigen::Vector3d Triangulate(const Eigen::Vector3d& z, Eigen::Matrix3d* J = nullptr) const;
};

// Covariance of a stereo measurement z = (uL, uR, v), px^2.
//  - disparity_sigma NaN: uL, uR and v independent, pixel_sigma each (two
//    keypoints detected on their own; the feature-level simulator's model).
//  - finite: the right column is the left keypoint's column minus a
//    disparity found by a patch search (stereo_matcher.h, sub-pixel): uL and
//    v carry the keypoint's error, uR the same column error plus the
//    disparity's own, so cov(uL, uR) = pixel_sigma^2 and var(uL - uR) =
//    disparity_sigma^2. The search measures the disparity 4-8 times more
//    precisely than a keypoint is placed (stereo_matcher.h,
//    disparity_sigma_px, for the measurements).
// Throws std::invalid_argument unless pixel_sigma > 0 and disparity_sigma is
// NaN or positive and finite.
Eigen::Matrix3d StereoMeasurementCovariance(double pixel_sigma, double disparity_sigma);

// Depth noise growing with z squared (Khoshelham & Elberink 2012 for the
// Kinect): sigma_z = sigma_0 + k_quadratic z^2, in metres.
struct DepthNoiseModel {
  double sigma_0 = 0.0;          // m
  double k_quadratic = 0.0012;   // 1/m: 1.2 mm at 1 m, 1.9 cm at 4 m
  double Sigma(double z) const { return sigma_0 + k_quadratic * z * z; }
};

// RGB-D camera: depth registered to the colour image. Measurement z = (u, v, d)
// with d the depth along the optical axis.
struct RgbdCamera {
  PinholeCamera intrinsics;
  DepthNoiseModel depth_noise;
  double min_depth = 0.1, max_depth = 10.0;  // m, valid range of the sensor

  bool IsValid(std::string* error) const;
  Eigen::Vector3d Project(const Eigen::Vector3d& p_c, Eigen::Matrix3d* J = nullptr) const;
  Eigen::Vector3d Backproject(const Eigen::Vector3d& z, Eigen::Matrix3d* J = nullptr) const;
};

}  // namespace rsslam
