// Where a run's measurements come from (the left half of DESIGN.md's data
// flow): a dataset reader or the rendering simulator, through the frontend;
// or the feature-level simulator, whose measurements go straight to the
// estimator. Every estimator of `rsslam run` reads frames through this one
// interface.
//
// Image sources run one frame ahead of their caller: while the estimator
// works on frame i, frame i + 1 goes through the frontend and frame i + 2 is
// loaded (or rendered), each on its own thread. The frontend never reads the
// estimator and takes its frames in order, so the measurements do not
// depend on the overlap.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/measurement_models.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"

namespace rsslam {

struct SourceInfo {
  std::string name;        // "kitti_06", "sim_street_erratic", ...
  size_t frames = 0;       // frames the run will process (max_frames applied)
  SensorModel sensor;      // the measurement model the estimator uses
  TrajectoryFormat native_format = TrajectoryFormat::kTum;  // the dataset's own format
  bool has_imu = false;
  SE3 T_b_c;               // camera in the IMU frame (identity without IMU)
  Eigen::Vector3d gravity_w = Eigen::Vector3d(0, 0, -9.81);  // in the ground truth's world
  bool has_ground_truth = false;
  // The sensor's calibration (dataset.camera applied); empty for the
  // feature-level simulator.
  DatasetCalibration calibration;
  // The calibration pass's answer, when self_calibration.frames > 0; its
  // offset is in the frontend's options when it succeeded.
  std::optional<DisparityOffsetEstimate> self_calibration;
  // With a cache directory: the entry's file, and whether the estimate came
  // from it (no pass ran) or from this run's pass.
  struct CalibrationCache {
    std::string file;
    bool hit = false;
  };
  std::optional<CalibrationCache> self_calibration_cache;
};

struct SourceFrame {
  size_t index = 0;
  double timestamp = 0;  // s
  std::optional<SE3> T_w_c_true;  // ground truth of the (left) camera, when known
  // measurements.skipped: the optical-flow gate found too little motion.
  // Empty when the source gives images (SourceOutput::kImages).
  FrameMeasurements measurements;
  // The frontend's descriptors of `measurements` (Feature::descriptor_row
  // indexes them); empty for feature-level sources.
  cv::Mat descriptors;
  std::optional<Frame> image;  // the frame itself, with SourceOutput::kImages
  double load_ms = 0;  // waiting for the frame's images (read or render)
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  const SourceInfo& info() const { return info_; }
  // The next frame, 0, 1, ... up to info().frames - 1 (the frontend tracks
  // from one call to the next). Throws InputError for a bad image.
  virtual SourceFrame Next() = 0;

 protected:
  SourceInfo info_;
};

// What a source gives: measurements from the config's frontend (FastSLAM,
// the EKF), or the images for an estimator with its own frontend (the RGB-D
// graph SLAM), which the feature-level simulator cannot give.
enum class SourceOutput { kMeasurements, kImages };

// Opens the dataset or builds the simulation the config names and checks
// it (files, calibration, sensor). Throws InputError naming the config key
// or the file for anything wrong, before any frame is processed.
// cache_dir (optional): the self-calibration pass's estimate is reused from
// there when the dataset, frontend and self_calibration sections, the
// simulator's seeds and the program are the same, and stored there otherwise
// (CACHE_DIR/self_calibration/*.json). The estimate is the same either way.
std::unique_ptr<FrameSource> OpenFrameSource(const ExperimentConfig& config,
                                             SourceOutput output = SourceOutput::kMeasurements,
                                             const std::string& cache_dir = "");

// The self-calibration estimate as metrics.json writes it, and back (throws
// std::runtime_error for a missing member).
Json SelfCalibrationJson(const DisparityOffsetEstimate& estimate);
DisparityOffsetEstimate SelfCalibrationFromJson(const Json& json);

}  // namespace rsslam
