// The monocular hypothesis engine of RS-SLAM: 5-point RANSAC with the second
// RANSAC (ransac.h) on one frame pair's bearing correspondences, with the
// degenerate cases detected and handled. Stereo (StereoThreePointEstimator)
// and map-based (P3PEstimator) hypotheses need no extra logic: RunRansac.
#pragma once

#include <string>
#include <vector>

#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/ransac.h"

namespace rsslam {

// The 90th percentile over the median of a Rayleigh distribution,
// sqrt(ln 10 / ln 2): the parallax that image noise alone gives.
inline constexpr double kParallaxP90OverMedian = 1.8226;

struct RelativePoseEngineOptions {
  RansacOptions ransac;
  FivePointSolver solver = FivePointSolver::kNisterSturm;
  bool check_cheirality = true;
  // Median rotation-compensated parallax of the inliers below this (deg):
  // standstill or pure rotation; the translation direction is then noise, so
  // rotation-only hypotheses (t_1_2 = 0) replace the essential-matrix ones.
  double min_parallax_deg = 0.1;
  // ... and its 90th percentile below this (deg). Forward motion among far
  // points has a low median (points near the focus of expansion) but a high
  // 90th percentile; under noise alone (Rayleigh) the 90th percentile is
  // kParallaxP90OverMedian times the median.
  double min_parallax_p90_deg = 0.18;
  // The two thresholds rise to these multiples of the image noise, taken as
  // the angle sigma / f (0: off). Noise alone gives a median parallax of
  // about 1.7 sigma and a 90th percentile of about 3. Forward motion has a
  // low median (far points, points near the focus of expansion) but a high
  // 90th percentile: KITTI 06 frames 20-25 at 1.2 m a frame have a median of
  // 2 sigma and a 90th percentile of 10 to 30.
  double min_parallax_sigmas = 0;
  double min_parallax_p90_sigmas = 0;
  // sigma measured on the pair: 1.4826 x the median |Sampson distance| (px)
  // of the essential matrix's inliers (at least kMinNoiseInliers of them),
  // instead of ransac.sigma_px. A configured sigma above the images' own
  // (1 px against about 0.4 on KITTI and the rendered street) raises the
  // thresholds until slow forward motion reads as a pure rotation. A
  // measured noise below sigma_px also scales the threshold at which
  // rotation_support_ratio counts both models' residuals (at 2 px a rotation
  // keeps 0.99 of a slow sideways motion's inliers with 0.3 px noise).
  // Counting each model at its own 95% quantile instead (the rotation's 2-D
  // transfer error at sqrt(5.99 / 3.84) x sqrt(2) of the essential matrix's
  // threshold) made the rule fire on a true rotation, but labelled more of
  // the simulator's frames at 50% outliers degenerate (`rsslam bench
  // proposals`, rs_mono_5pt 1.53% -> 1.69% of the path).
  bool measure_noise = false;
  // Model selection in the spirit of Torr's GRIC (a count, not the criterion;
  // EssentialAgainstRotationGric below is GRIC itself, which the mono
  // proposal's re-check uses): when a pure rotation keeps at least this
  // fraction of the essential matrix's inliers, the motion is treated as
  // rotation only (the extra translation explains nothing).
  double rotation_support_ratio = 0.95;
  bool IsValid(std::string* error) const;
};

// Hypotheses best first. With report.degeneracy == kLowParallax they are
// rotation-only (t_1_2 = 0, 3x3 covariance over dphi); otherwise 5x5 over
// [dt (TangentBasisS2(t_1_2)); dphi]. report.noise_px: the sigma the
// no-parallax thresholds used (measured or ransac.sigma_px).
RansacResult<RelativePose> EstimateRelativePose(const std::vector<Eigen::Vector3d>& bearings_1,
                                                const std::vector<Eigen::Vector3d>& bearings_2,
                                                double focal_px,
                                                const RelativePoseEngineOptions& options);

// The `quantile` (0.5: median) over `indices` of the angle (deg) between
// f_1 and R_1_2 f_2: the parallax left once the rotation is compensated.
double ParallaxQuantileDeg(const std::vector<Eigen::Vector3d>& bearings_1,
                           const std::vector<Eigen::Vector3d>& bearings_2,
                           const Eigen::Matrix3d& R_1_2, const std::vector<int>& indices,
                           double quantile = 0.5);

// The two quantiles the no-parallax rule reads, from one pass over the angles.
struct ParallaxQuantiles {
  double median_deg = 0;
  double p90_deg = 0;
};
ParallaxQuantiles MeasureParallax(const std::vector<Eigen::Vector3d>& bearings_1,
                                  const std::vector<Eigen::Vector3d>& bearings_2,
                                  const Eigen::Matrix3d& R_1_2, const std::vector<int>& indices);
// The thresholds of the no-parallax rule for image noise sigma_px: the
// options' degrees, raised to their multiples of sigma_px / focal_px.
ParallaxQuantiles NoParallaxThresholds(const RelativePoseEngineOptions& options, double sigma_px,
                                       double focal_px);
// Standstill or pure rotation: the median and the 90th percentile below
// their thresholds.
bool NoParallax(const ParallaxQuantiles& parallax, const ParallaxQuantiles& thresholds);

// Torr's geometric robust information criterion (GRIC: Torr, "Geometric
// motion segmentation and model selection", Phil. Trans. R. Soc. A 356,
// 1998) of the essential matrix and of a pure rotation over the same
// correspondences; the lower one explains them better for its size:
//   GRIC = sum_i min(e_i^2 / sigma^2, 2 (r - d)) + n d ln r + k ln(r n),
// r = 4 (two image points), d the model's dimension, k its parameters.
// Essential matrix: d = 3, k = 5, e_i the Sampson distance. Rotation: d = 2,
// k = 3, e_i^2 half the squared transfer error |x_1 - R x_2|^2 (the noise is
// in both images). The essential matrix pays ln 4 a point for its extra
// dimension, so its translation must explain more than noise to win. A
// rotation can absorb most of a small sideways translation's flow among
// points at similar depths; what it leaves is the parallax a rotation-only
// fit cannot explain, which GRIC weighs point by point. sigma_px is the
// noise the thresholds use (measured on the pair, else the configured one;
// a configured sigma above the images' own leans GRIC towards the rotation).
// No indices or sigma_px <= 0: both 0, no preference.
struct MotionModelGric {
  double essential = 0;
  double rotation = 0;
};
MotionModelGric EssentialAgainstRotationGric(const FivePointEstimator& five,
                                             const Eigen::Matrix3d& E,
                                             const RotationOnlyEstimator& rotation,
                                             const Eigen::Matrix3d& R_1_2,
                                             const std::vector<int>& indices, double sigma_px);

// The fewest essential-matrix inliers that measure the noise. A small
// consensus set fits its own noise: on the feature-level simulator (1 px,
// 25-49 inliers a pair at 50% outliers) the measure is 0.75 px. KITTI and
// the rendered street have 168-460.
inline constexpr int kMinNoiseInliers = 100;
// 1.4826 x the median |Sampson distance| (px) of `inliers` under E: the
// image noise sigma (the Sampson distance of a pair with noise sigma on
// each coordinate has std sigma); 0 with fewer than kMinNoiseInliers.
double MeasureNoisePx(const FivePointEstimator& estimator, const Eigen::Matrix3d& E,
                      const std::vector<int>& inliers);

}  // namespace rsslam
