// `rsslam run CONFIG --out DIR`: one experiment, from the config to the
// outputs DESIGN.md lists (run_outputs.h for the folder's layout):
//
//   frame source (frame_source.h) -> estimator -> steps.csv row a frame
//   -> at the end (or on Ctrl-C): trajectory.tum (+ the dataset's format),
//      metrics.json against the ground truth, map.ply, manifest "finished"
//
// steps.csv carries the online estimate of every frame (tx..qw), so a
// killed run leaves a usable prefix; trajectory.tum is the estimator's final
// trajectory (FastSLAM: the best particle's path, which later frames have
// refined).
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "rsslam/core/trajectory.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/run_outputs.h"

namespace rsslam {

struct RunOptions {
  std::string out_dir;
  std::vector<std::string> command_line;  // for the manifest
  bool handle_signals = true;             // Ctrl-C / SIGTERM end the run cleanly
  // The progress bar (when config.output.progress); nullptr: none. A
  // terminal gets a line redrawn in place, anything else a line every 10%.
  std::ostream* progress = nullptr;
  bool progress_is_terminal = false;
  // Reuse of deterministic preparation across runs (OpenFrameSource's
  // cache_dir); empty: none.
  std::string cache_dir;
};

struct RunResult {
  RunStatus status = RunStatus::kRunning;
  size_t frames = 0;  // processed
  Json metrics;       // as written to metrics.json
};

// Opens the frame source and builds the estimator first, so a bad dataset,
// world file or option combination is an InputError before DIR is touched;
// then runs to the end or to an interrupt. Exceptions after that leave a
// manifest saying "failed" with the message.
RunResult RunExperiment(const ExperimentConfig& config, const RunOptions& options);

// metrics.json of an estimate against the ground truth at the same frames
// (DESIGN.md): ate_se3, ate_sim3, rpe_frame, drift_percent, kitti (when the
// path reaches 100 m), plus the caller's timing members. Empty object
// members are left out when there are fewer than 3 poses.
Json TrajectoryMetrics(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                       const RpeOptions& rpe);

}  // namespace rsslam
