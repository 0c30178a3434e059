// The estimators of `rsslam run` behind one small interface (private to
// runner.cc): FastSLAM with any proposal (RS-SLAM and its baselines),
// Civera et al.'s EKF with 1-point or 5-point RANSAC, and Munoz et al.'s
// RGB-D graph SLAM. Adding an estimator is a class in run_estimators.cc and
// a case in CreateEstimator.
#pragma once

#include <memory>
#include <string>

#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/frame_source.h"
#include "rsslam/experiments/run_outputs.h"

namespace rsslam {

// What one estimator step gives the runner: the online pose, whether
// tracking failed or the estimator skipped the frame (an estimator with its
// own gate: no row), and its own columns: deterministic ones for steps.csv,
// wall times (ms) for timings.csv.
struct EstimatorStep {
  SE3 T_w_c;
  bool failed = false;
  bool skipped = false;
  // Features the estimator's own frontend found (rgbd_graph); -1: those of
  // the source's measurements.
  long features = -1;
  double ms = 0;  // the estimator's wall time
  CsvRow columns;
  CsvRow timings;
};

class RunEstimator {
 public:
  virtual ~RunEstimator() = default;
  // What the estimator reads from the frame source.
  virtual SourceOutput input() const { return SourceOutput::kMeasurements; }
  virtual void Initialize(const SE3& T_w_c0) = 0;
  virtual EstimatorStep Step(const SourceFrame& frame) = 0;
  // After the last step (a last optimisation, a background thread joined).
  virtual void Finish() {}
  // The final estimate of every frame stepped and not skipped, oldest first.
  virtual Trajectory FinalTrajectory() const = 0;
  virtual void WriteMap(const std::string& path) const = 0;
  virtual void AddManifest(RunOutputs* outputs) const = 0;
  // A few words for the progress bar ("ESS/N 0.52", "nodes 120 loops 3").
  virtual std::string ProgressStatus() const = 0;
};

// The input the config's estimator needs, so the source can be opened first.
SourceOutput EstimatorInput(const ExperimentConfig& config);

// Throws InputError naming the config key when the estimator cannot run on
// this source (an IMU model without IMU, a sensor it does not handle, a bad
// vocabulary file) or its options are invalid.
std::unique_ptr<RunEstimator> CreateEstimator(const ExperimentConfig& config,
                                              const SourceInfo& info);

}  // namespace rsslam
