// Minimal-solver estimators for the RANSAC loop (ransac.h), wrapping OpenGV's
// solvers; OpenGV types stay in the .cc. Every error is in image space, px.
//
// Frames: data of "camera 1" and "camera 2"; T_1_2 maps camera-2 coordinates
// into camera 1 (p_1 = R_1_2 p_2 + t_1_2), OpenGV's relative-pose convention.
// The data vectors are not owned and must outlive the estimator.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam {

// Relative pose up to scale: E = [t_1_2]x R_1_2, f_1^T E f_2 = 0, |t_1_2| = 1
// (t_1_2 = 0 only for a rotation-only hypothesis).
struct RelativePose {
  Eigen::Matrix3d R_1_2 = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_1_2 = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d Essential() const;
};

// kStewenius, kNister: OpenGV's. kNisterSturm: ours (five_point_solver.h),
// Nister's polynomial with Sturm root isolation: 9-10 us a call against 25-29
// for OpenGV's Stewenius, with the true solution among its roots on 99.9% of
// noise-free samples against 99.92-99.97% (rsslam bench five_point).
enum class FivePointSolver { kStewenius, kNister, kNisterSturm };
const char* ToString(FivePointSolver solver);
FivePointSolver FivePointSolverFromString(const std::string& name);

// 5-point relative pose (Stewenius et al. 2006 or Nister 2004). Samples
// exactly 5 correspondences; every real essential matrix returned is
// decomposed into (R, t) with the cheirality of the sample, and scored by the
// Sampson distance (Hartley & Zisserman eq. 11.9) of normalised image points
// scaled by the focal length (px). With check_cheirality, a correspondence
// whose triangulated point lies behind either camera is an outlier unless its
// parallax is below one pixel (far points are consistent with any direction).
// Refinement: Sampson residuals over R (right perturbation) and t on S^2; the
// tangent space is [dt (2, TangentBasisS2(t)); dphi (3)].
class FivePointEstimator {
 public:
  using Model = RelativePose;
  static constexpr int kMinNumSamples = 5;

  // bearings_1[i], bearings_2[i]: unit bearings of correspondence i; z > 0.
  FivePointEstimator(const std::vector<Eigen::Vector3d>* bearings_1,
                     const std::vector<Eigen::Vector3d>* bearings_2, double focal_px,
                     FivePointSolver solver = FivePointSolver::kNisterSturm,
                     bool check_cheirality = true);

  int NumData() const { return static_cast<int>(f1_->size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
  double SquaredError(const Model& m, int i) const;
  void SquaredErrors(const Model& m, double max_error, int begin, int end, double* e) const;
  // Signed Sampson distance in px (no cheirality).
  double SampsonResidual(const Eigen::Matrix3d& E, int i) const;
  bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations, Model* m,
              Eigen::MatrixXd* covariance) const;
  void Distance(const Model& a, const Model& b, double* rot_deg, double* trans_deg) const;
  // Cheirality of correspondence i, or parallax under one pixel.
  bool InFrontOrFar(const Model& m, int i) const;
  // Correspondences in front of both cameras under (R, t).
  int CountInFront(const Eigen::Matrix3d& R_1_2, const Eigen::Vector3d& t_1_2,
                   const std::vector<int>& indices) const;

 private:
  // Numerator x1^T E x2 and denominator |(E x2)_12|^2 + |(E^T x1)_12|^2 of
  // the Sampson distance of correspondence i.
  void SampsonTerms(const Eigen::Matrix3d& E, int i, double* num, double* den) const;
  const std::vector<Eigen::Vector3d>* f1_;
  const std::vector<Eigen::Vector3d>* f2_;
  std::vector<Eigen::Vector2d> x1_, x2_;  // normalised image points
  double focal_px_;
  double tan2_one_px_;  // tan^2 of one pixel's angle, the parallax test
  FivePointSolver solver_;
  bool check_cheirality_;
};

// Pure rotation from 2 bearing pairs (OpenGV twopt_rotationOnly): the model of
// degenerate motion. Error: the transfer error of R_1_2 f_2 into image 1, px.
// Refinement over dphi (3).
class RotationOnlyEstimator {
 public:
  using Model = Eigen::Matrix3d;  // R_1_2
  static constexpr int kMinNumSamples = 2;

  RotationOnlyEstimator(const std::vector<Eigen::Vector3d>* bearings_1,
                        const std::vector<Eigen::Vector3d>* bearings_2, double focal_px);
  int NumData() const { return static_cast<int>(f1_->size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
  double SquaredError(const Model& R_1_2, int i) const;
  void SquaredErrors(const Model& R_1_2, double max_error, int begin, int end, double* e) const;
  bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations, Model* m,
              Eigen::MatrixXd* covariance) const;
  void Distance(const Model& a, const Model& b, double* rot_deg, double* trans) const;

 private:
  Eigen::Vector2d Residual(const Eigen::Matrix3d& R_1_2, int i) const;
  const std::vector<Eigen::Vector3d>* f1_;
  const std::vector<Eigen::Vector3d>* f2_;
  double focal_px_;
};

// Stereo 3-point (Arun et al. 1987, OpenGV threept_arun) on stereo-
// triangulated points p_1[i] (rig 1 left frame) and p_2[i] (rig 2). The error
// is not the metric distance (which penalises far points, whose depth is
// poor) but the reprojection of T_1_2^-1 p_1 into both cameras of rig 2
// against the measured z_2 = (uL, uR, v): |StereoRig::Project - z_2|^2, px^2.
// Refinement over T_1_2 * Exp(xi), xi = [rho; phi] (se3.h). Each Arun model is
// polished by a few steps of that error on its own sample, as StereoScan
// estimates its minimal models in image space (Geiger et al., IV 2011): Arun
// aligns two noisy triangulations, and with half the matches wrong the raw
// models of all-inlier samples were too far off to collect their consensus
// (1-2 inliers where the true motion had 25-32, feature-level street).
class StereoThreePointEstimator {
 public:
  using Model = SE3;  // T_1_2
  static constexpr int kMinNumSamples = 3;
  static constexpr int kMinimalRefineIterations = 3;

  StereoThreePointEstimator(const std::vector<Eigen::Vector3d>* points_1,
                            const std::vector<Eigen::Vector3d>* points_2,
                            const std::vector<Eigen::Vector3d>* z_2, const StereoRig& rig);
  int NumData() const { return static_cast<int>(p1_->size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
  double SquaredError(const Model& T_1_2, int i) const;
  void SquaredErrors(const Model& T_1_2, double max_error, int begin, int end, double* e) const;
  bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations, Model* m,
              Eigen::MatrixXd* covariance) const;
  void Distance(const Model& a, const Model& b, double* rot_deg, double* trans_m) const;

 private:
  const std::vector<Eigen::Vector3d>* p1_;
  const std::vector<Eigen::Vector3d>* p2_;
  const std::vector<Eigen::Vector3d>* z2_;
  StereoRig rig_;
};

// P3P (Kneip et al. 2011, OpenGV p3p_kneip) of a camera against 3D map points
// p_w[i] observed at pixels uv[i]. Error: reprojection, px^2. Refinement over
// T_w_c * Exp(xi).
class P3PEstimator {
 public:
  using Model = SE3;  // T_w_c
  static constexpr int kMinNumSamples = 3;

  P3PEstimator(const std::vector<Eigen::Vector3d>* points_w,
               const std::vector<Eigen::Vector2d>* uv, const PinholeCamera& camera);
  int NumData() const { return static_cast<int>(p_w_->size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
  double SquaredError(const Model& T_w_c, int i) const;
  void SquaredErrors(const Model& T_w_c, double max_error, int begin, int end, double* e) const;
  bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations, Model* m,
              Eigen::MatrixXd* covariance) const;
  void Distance(const Model& a, const Model& b, double* rot_deg, double* trans_m) const;

 private:
  const std::vector<Eigen::Vector3d>* p_w_;
  const std::vector<Eigen::Vector2d>* uv_;
  std::vector<Eigen::Vector3d> bearings_;
  PinholeCamera camera_;
};

}  // namespace rsslam
