// Optical-flow frame gating (Munoz et al., seed paper): Shi-Tomasi corners of
// the last processed frame are tracked into the new frame with pyramidal
// Lucas-Kanade (Bouguet 2000, cv::calcOpticalFlowPyrLK); a frame whose median
// corner motion is below the threshold adds nothing and is skipped.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace rsslam {

struct OpticalFlowGateOptions {
  // Off by default: the gate is the RGB-D pipeline's (MunozRgbdOptions turns
  // it on); FastSLAM wants every frame, and the gate's LK costs ~30 ms.
  bool enabled = false;
  double min_median_motion_px = 1.0;  // skip when the median motion is below this
  int max_corners = 300;
  double corner_quality = 0.01;
  double corner_min_distance_px = 10;
  int window_px = 21;      // LK window side
  int pyramid_levels = 3;  // maximal pyramid level (0 = no pyramid)
  // Fewer tracked corners than this and the motion is unknown: the frame is
  // processed (a blank or new view must not be skipped as "static").
  int min_tracked = 20;
  // Forward-backward check (Kalal et al. 2010): a corner whose back-tracked
  // position misses its start by more than this is not counted.
  double max_forward_backward_px = 1.0;

  bool IsValid(std::string* error) const;
};

struct GateDecision {
  bool skip = false;
  bool motion_known = false;       // enough corners were tracked
  double median_motion_px = 0;     // when motion_known
  int corners = 0;                 // corners of the reference frame
  int tracked = 0;                 // of them, tracked consistently
  double ms = 0;
};

class OpticalFlowGate {
 public:
  // Throws std::invalid_argument when the options are not valid.
  explicit OpticalFlowGate(const OpticalFlowGateOptions& options);

  // Decides on `gray` (8-bit) against the last frame that was not skipped;
  // a frame that is not skipped becomes the new reference. The first frame
  // and every frame while the gate is disabled are processed.
  // detect_corners false: the reference's corners come from the caller
  // (SetReferenceCorners), so a processed frame is searched for Shi-Tomasi
  // corners once, for the gate and the features alike (Munoz et al.).
  GateDecision Check(const cv::Mat& gray, bool detect_corners = true);
  // The corners of the frame Check just accepted, best first (the first
  // max_corners are kept); no effect after a skip or while disabled.
  void SetReferenceCorners(std::vector<cv::Point2f> corners);

  int frames_checked() const { return checked_; }
  int frames_skipped() const { return skipped_; }
  void Reset();

 private:
  void SetReference(const cv::Mat& gray, std::vector<cv::Mat> pyramid, bool detect_corners);
  void BuildReferencePyramid();

  OpticalFlowGateOptions options_;
  std::vector<cv::Mat> reference_pyramid_;
  cv::Mat reference_;
  std::vector<cv::Point2f> reference_corners_;
  int checked_ = 0, skipped_ = 0;
  bool accepted_last_ = false;  // the last Check made its frame the reference
};

}  // namespace rsslam
