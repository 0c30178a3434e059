// The frontend (issue 6): turns a dataset Frame into FrameMeasurements for
// the estimators. One interface over mono, stereo and RGB-D; the pipeline is
//   gate (optical flow) -> detect -> describe -> match + filter (tracking)
//   -> stereo or depth (3D with covariance)
// and every stage's wall time goes into FrameMeasurements::timings
// ("gate", "detect", "describe", "match", "filter", "stereo" or "depth",
// "total", in ms).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/features.h"
#include "rsslam/frontends/match_filters.h"
#include "rsslam/frontends/optical_flow_gate.h"
#include "rsslam/frontends/rgbd_frontend.h"
#include "rsslam/frontends/stereo_matcher.h"
#include "rsslam/frontends/tracker.h"

namespace rsslam {

struct FrontendOptions {
  SensorKind sensor = SensorKind::kStereo;
  FeatureOptions features;
  TrackerOptions tracker;
  OpticalFlowGateOptions gate;
  StereoMatcherOptions stereo;
  DepthLookupOptions depth;
  double pixel_sigma = 1.0;  // px, noise of a keypoint at octave 0
  // Stereo: the right image's features are extracted on a second thread
  // while the left image's are extracted and tracked (the same features
  // either way; the "stereo" stage then times only what the frame waits for).
  bool parallel_right_image = true;

  bool IsValid(std::string* error) const;
};

// The options of the RGB-D seed paper (Munoz et al.): Shi-Tomasi corners
// with ORB descriptors in place of SURF, all five filters, the gate on.
FrontendOptions MunozRgbdOptions();

// What happened to one frame, by value (STYLE.md rule 5).
struct FrameReport {
  int frame_index = 0;
  bool skipped = false;
  GateDecision gate;
  int features = 0;
  TrackingResult tracking;  // track_ids / is_new per feature
  StereoReport stereo;      // stereo only
  DepthReport depth;        // RGB-D only
  int with_3d = 0;          // features with p_c
};

struct FrontendStats {
  int frames = 0, skipped = 0;
  int empty = 0;  // processed frames with no feature (black, blank)
  long long features = 0, matched = 0, with_3d = 0;
  TrackLengthStats tracks;
};

class Frontend {
 public:
  virtual ~Frontend() = default;

  // Throws std::invalid_argument when the options are not valid or do not
  // fit the calibration (stereo needs calibration.stereo, RGB-D
  // calibration.rgbd).
  static std::unique_ptr<Frontend> Create(const FrontendOptions& options,
                                          const DatasetCalibration& calibration);

  // Throws InputError("frame N", 0, ...) for an empty or non-8-bit left
  // image, a missing right / depth image or one of another size than the
  // left. A frame without any feature (all black) gives an empty
  // measurement; a gated frame gives skipped = true and no features.
  FrameMeasurements Process(const Frame& frame);

  // Re-associates lost landmarks with the last processed frame's new
  // features (Tracker::Reassociate) and relabels their track ids in
  // *measurements (the FrameMeasurements Process returned for that frame).
  std::vector<Reassociation> Reassociate(const std::vector<LostLandmark>& lost,
                                         FrameMeasurements* measurements);

  // Descriptors of the last processed frame; Feature::descriptor_row indexes it.
  const cv::Mat& descriptors() const { return last_features_.descriptors; }
  const FeatureSet& last_features() const { return last_features_; }
  FrameReport last_report() const { return last_report_; }
  FrontendStats Stats() const;
  const FrontendOptions& options() const { return options_; }
  const DatasetCalibration& calibration() const { return calibration_; }

 protected:
  Frontend(const FrontendOptions& options, const DatasetCalibration& calibration);

  // Checks the sensor's extra images (right, depth) against the left.
  virtual void CheckFrame(const Frame& frame) const = 0;
  // Called for a frame that passed the gate, before its left image is
  // processed: work on the extra images that can overlap with it.
  virtual void Start3d(const Frame&) {}
  // Adds 3D (stereo / depth) to the features of the frame; times itself.
  // `left` holds the keypoints and descriptors `features` were made from.
  virtual void Measure3d(const Frame& frame, const FeatureSet& left, std::vector<Feature>* features,
                         FrameReport* report, StageTimings* timings) = 0;

  FrontendOptions options_;
  DatasetCalibration calibration_;
  std::unique_ptr<FeatureExtractor> extractor_;

 private:
  OpticalFlowGate gate_;
  Tracker tracker_;
  FeatureSet last_features_;
  FrameReport last_report_;
  FrontendStats stats_;
};

}  // namespace rsslam
