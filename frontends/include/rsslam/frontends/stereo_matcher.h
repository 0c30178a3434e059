// Stereo matching on a rectified pair (issue 6, item 5): each left feature
// is matched to a right feature of the same rows (+- max_row_offset_px, the
// detectors' localisation error) inside the disparity range by descriptor
// distance, refined to sub-pixel disparity by a zero-mean SAD patch search
// along the left feature's row (as in ORB-SLAM2's stereo matching) and an
// equiangular fit through the minimum (ORB-SLAM2 fits a parabola, which
// pixel-locks a SAD cost; see Refine), then triangulated with
// StereoRig::Triangulate and its Jacobian: cov(p_c) = J Sigma_z J^T, Sigma_z
// the covariance of (uL, uR, v) under noise_model (camera.h
// StereoMeasurementCovariance).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/frontends/features.h"

namespace rsslam {

// How the errors of a match's (uL, uR, v) relate (camera.h
// StereoMeasurementCovariance): with the sub-pixel search the right column
// is the left keypoint's minus the disparity, so it shares the keypoint's
// error (shared_keypoint); without it the right column is the right
// keypoint's own (independent), and the disparity's noise is that of two
// keypoints.
enum class StereoNoiseModel { kSharedKeypoint, kIndependent };
const char* ToString(StereoNoiseModel model);
StereoNoiseModel StereoNoiseModelFromString(const std::string& name);  // throws std::invalid_argument

struct StereoMatcherOptions {
  // Right candidates within +- this many rows (at octave 0; an ORB keypoint
  // of octave o gets scale_factor^o of it, and so does search_radius_px).
  double max_row_offset_px = 2.0;
  double min_disparity_px = 1.0;   // KITTI: 1 px is 387 m
  double max_disparity_px = 250;   // KITTI: 250 px is 1.6 m
  double max_binary_distance = 60; // Hamming bits (ORB of 256)
  double max_float_distance = 300; // L2 (SIFT)
  double ratio = 0.9;              // best < ratio * second best among the row's candidates
  bool subpixel = true;
  int patch_radius_px = 5;         // SAD window (2r+1)^2
  int search_radius_px = 3;        // integer shifts tried around the matched column
  // A keypoint's position noise at octave 0 (px), on uL and v and, under
  // either noise model, on uR too; an ORB keypoint of octave o has
  // scale_factor^o of it (SIFT: octave 0 assumed).
  double pixel_sigma_px = 1.0;
  double octave_scale_factor = 1.2;
  StereoNoiseModel noise_model = StereoNoiseModel::kSharedKeypoint;
  // shared_keypoint: the std of the sub-pixel disparity, px, at every octave
  // (the patch search runs at full resolution). Measured
  // (DisparityErrorIsAFractionOfTheKeypointError in
  // tests/stereo_frontend_test.cc): against the true depth on the rendered
  // street, 0.10 px (0.075 on the demo's street); on KITTI 01 / 06, from
  // tracked points' frame-to-frame residuals under the ground-truth motion,
  // 0.15 / 0.14 px a frame (the ground truth's error included), where the
  // keypoint's row is off by 0.48 / 0.55 px. The self-calibrated disparity
  // offset's own std (0.06-0.10 px on KITTI) is not in it: the offset is
  // shared by every point.
  double disparity_sigma_px = 0.15;
  // disparity_sigma_px under noise_model, NaN for independent: what
  // FrameMeasurements::disparity_sigma carries.
  double DisparitySigma() const;
  // Added to every disparity before triangulation: the right camera's
  // rectified principal point lies this many px right of the calibration's
  // (Middlebury's doffs). Feature::u_right is the corrected column, so every
  // stereo model downstream sees the corrected rig; the disparity range
  // above applies to the corrected disparity. rsslam run estimates it
  // with self_calibration.frames > 0 (proposals/stereo_self_calibration.h).
  double disparity_offset_px = 0.0;

  bool IsValid(std::string* error) const;
};

struct StereoMatch {
  int left = -1, right = -1;  // feature indices
  double u_right = 0;         // refined right column as measured (no disparity offset), px
  float distance = 0;         // descriptor distance
};

struct StereoReport {
  int left_features = 0, right_features = 0;
  int descriptor_matches = 0;  // after row, disparity, distance and ratio tests
  int unique_matches = 0;      // after one-to-one on the right features
  int refined = 0;             // passed the sub-pixel step (= unique when subpixel is off)
  int triangulated = 0;        // 3D points produced
};

class StereoMatcher {
 public:
  // Throws std::invalid_argument when the options or the rig are not valid.
  StereoMatcher(const StereoMatcherOptions& options, const StereoRig& rig);

  // Matches features of the rectified pair. Throws std::invalid_argument when
  // the images differ in size or the descriptor types differ.
  std::vector<StereoMatch> Match(const cv::Mat& left_image, const FeatureSet& left,
                                 const cv::Mat& right_image, const FeatureSet& right,
                                 StereoReport* report = nullptr) const;

  // Fills u_right (minus disparity_offset_px), p_c and cov_p_c of
  // (*features)[m.left] for each match (features index like
  // `left.keypoints`); returns how many.
  int Triangulate(const std::vector<StereoMatch>& matches, const FeatureSet& left,
                  std::vector<Feature>* features) const;

  const StereoRig& rig() const { return rig_; }

 private:
  // Sub-pixel right column for left pixel (uL, v) near column u_right;
  // false when the SAD minimum lies on the edge of the search range or the
  // patches leave the images.
  bool Refine(const cv::Mat& left_image, const cv::Mat& right_image, const cv::Point2f& left_pt,
              double u_right, int search_radius, double* refined) const;
  // scale_factor^octave of an ORB keypoint (1 for SIFT and octave 0).
  double OctaveScale(const cv::KeyPoint& kp, bool binary) const;

  StereoMatcherOptions options_;
  StereoRig rig_;
};

}  // namespace rsslam
