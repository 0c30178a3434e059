// The experiment config of `rsslam run`: plain structs, bound to YAML once
// by the Bind* functions below (config_schema.h). A config file may start
// with `include: base.yaml` and override any field of it.
//
//   dataset:    {kind: kitti, path: ../shared/data/kitti_odometry, sequence: "06",
//                sensor: stereo, max_frames: 0, camera: ~, ...}
//               {kind: sim, path: experiments/worlds/street_erratic.yaml,
//                sim: {render: true, features: {...}}}
//   frontend:   {features: {...}, tracker: {...}, gate: {...}, ...}  (config_options.h)
//   estimator:  {kind: fastslam, proposal: rs_stereo_3pt, fastslam: {...}, proposals: {...}}
//   seeds:      {simulation: 0, noise: 0, filter: 0}
//   evaluation: {rpe: {delta: 1, delta_unit: frames, ...}}
//   output:     {trajectory_native: true, steps: true, map_ply: true, progress: true}
//
// Adding a section (the frontend's or an estimator's options) is one Bind
// function plus one `b.Section(...)` line in the parent's Bind function.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "rsslam/core/camera.h"
#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/config_schema.h"
#include "rsslam/experiments/fastslam_loop_closure.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/experiments/rgbd_graph_slam.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/proposals/ekf_five_point.h"
#include "rsslam/proposals/proposal_factory.h"
#include "rsslam/proposals/stereo_self_calibration.h"

namespace rsslam {

// Where the frames come from: one of the dataset readers or the simulator.
enum class DatasetSource { kKitti, kEuroc, kTumRgbd, kSim };
const char* ToString(DatasetSource source);  // "kitti", "euroc", "tum_rgbd", "sim"
// Throws std::invalid_argument listing the known names.
DatasetSource DatasetSourceFromString(const std::string& name);

// The simulator as a frame source (`kind: sim`, `path:` the world file).
// The world file fixes the scene, the trajectory and the camera;
// dataset.sensor picks what is rendered from it (a stereo world can run mono).
struct SimDatasetConfig {
  // true: render images and run them through the frontend (the whole
  // pipeline); false: the feature-level simulator's measurements, with known
  // associations, straight to the estimator (no frontend).
  bool render = true;
  // > 0: the world file's trajectory runs this long instead (s), e.g. a
  // loop flown for 20,000 frames.
  double duration = 0;
  FeatureSimOptions features;  // render: false only; sensor, camera, seed are set by the run
};

struct DatasetConfig {
  DatasetSource kind = DatasetSource::kKitti;
  // The reader's options; `reader.kind` is not bound (it follows `kind`,
  // see ReaderOptions). Bound at this level: path (sim: the world file),
  // sequence, sensor, ground_truth_max_gap, euroc.*, tum.*.
  DatasetOptions reader;
  SimDatasetConfig sim;
  size_t max_frames = 0;  // frames to process from the start; 0 = all
  // Replaces the calibration the dataset gives (the images must already be
  // undistorted / rectified for it).
  std::optional<PinholeCamera> camera;

  // The reader options with `kind` filled in. Throws std::logic_error for
  // the simulator, which has no reader.
  DatasetOptions ReaderOptions() const;
  bool IsValid(std::string* error) const;
};

enum class EstimatorKind { kFastSlam, kEkf1Point, kRgbdGraph };
const char* ToString(EstimatorKind kind);  // "fastslam", "ekf_1point", "rgbd_graph"
EstimatorKind EstimatorKindFromString(const std::string& name);

// kind: ekf_1point, Civera et al.'s EKF: the filter's options (the seed
// comes from seeds.filter, the IMU's gravity and mounting from the dataset)
// and its outlier rejection, 1-point RANSAC or, for the comparison, 5-point.
struct EkfEstimatorConfig {
  EkfSlamOptions filter;
  EkfOutlierRejectionType rejection = EkfOutlierRejectionType::kOnePoint;
  EkfRejectionOptions rejection_options;
};

// kind: rgbd_graph, Munoz et al.'s RGB-D graph SLAM with its own frontend.
struct RgbdGraphEstimatorConfig {
  RgbdGraphSlamOptions slam;
  std::string vocabulary;  // vocabulary file (`rsslam vocab train`) for its loops; "": none
};

// FastSLAM's loop closure (fastslam_loop_closure.h): needs images (a
// frontend's descriptors) and a vocabulary file.
struct FastSlamLoopClosureConfig {
  FastSlamLoopClosureOptions options;
  std::string vocabulary;  // vocabulary file (`rsslam vocab train`)
};

struct EstimatorConfig {
  EstimatorKind kind = EstimatorKind::kFastSlam;
  // FastSLAM: its options (the seed comes from seeds.filter) and proposal.
  FastSlamOptions fastslam;
  ProposalType proposal = ProposalType::kRsStereo3pt;
  ProposalOptions proposals;  // every proposal's options; `proposal` picks the one used
  FastSlamLoopClosureConfig loop_closure;
  EkfEstimatorConfig ekf;
  RgbdGraphEstimatorConfig rgbd_graph;
  bool IsValid(std::string* error) const;
};

// Separate, logged seeds (OpenVINS' sim_seed_* in VioManagerOptions.h), so
// the filter's randomness can change while the simulated world stays.
struct SeedsConfig {
  uint64_t simulation = 0;  // the simulator's world and trajectory
  uint64_t noise = 0;       // measurement noise the simulator adds
  uint64_t filter = 0;      // the estimator's draws: RANSAC samples, proposals, resampling
};

struct EvaluationConfig {
  // RPE as metrics.json's rpe_frame reports it (evo's defaults: consecutive
  // frames, pairs chosen on the estimate).
  RpeOptions rpe;
  bool IsValid(std::string* error) const { return rpe.IsValid(error); }
};

// What a run writes besides the always-written trajectory.tum, config.yaml,
// manifest.json and metrics.json.
struct OutputConfig {
  bool trajectory_native = true;  // also the dataset's own format (trajectory.kitti / .euroc)
  bool steps = true;              // steps.csv and timings.csv, one row a frame
  bool map_ply = true;            // map.ply of the best particle's landmarks
  bool progress = true;           // progress bar on stderr (frames, fps, ESS)
};

struct ExperimentConfig {
  DatasetConfig dataset;
  FrontendOptions frontend;  // `sensor` follows dataset.sensor
  // Stereo disparity offset estimated from the first `frames` frames before
  // the run (stereo_self_calibration.h); it then replaces
  // frontend.stereo.disparity_offset_px.
  DisparityOffsetOptions self_calibration;
  EstimatorConfig estimator;
  SeedsConfig seeds;
  EvaluationConfig evaluation;
  OutputConfig output;
};

// Bind functions, one a struct (config_schema.h).
void BindPinholeCamera(Binder& b, PinholeCamera* camera);
void BindDistortion(Binder& b, Distortion* distortion);
void BindEurocOptions(Binder& b, EurocOptions* options);
void BindTumOptions(Binder& b, TumOptions* options);
void BindSimDatasetConfig(Binder& b, SimDatasetConfig* sim);
void BindDatasetConfig(Binder& b, DatasetConfig* dataset);
void BindEkfEstimatorConfig(Binder& b, EkfEstimatorConfig* ekf);
void BindRgbdGraphEstimatorConfig(Binder& b, RgbdGraphEstimatorConfig* rgbd);
void BindFastSlamLoopClosureConfig(Binder& b, FastSlamLoopClosureConfig* loop);
void BindEstimatorConfig(Binder& b, EstimatorConfig* estimator);
void BindSeedsConfig(Binder& b, SeedsConfig* seeds);
void BindRpeOptions(Binder& b, RpeOptions* rpe);
void BindEvaluationConfig(Binder& b, EvaluationConfig* evaluation);
void BindOutputConfig(Binder& b, OutputConfig* output);
void BindDisparityOffsetOptions(Binder& b, DisparityOffsetOptions* options);
void BindExperimentConfig(Binder& b, ExperimentConfig* config);

// Loads a config file (with its includes) over the defaults and validates
// it. Throws InputError naming the file, line and key.
ExperimentConfig LoadExperimentConfig(const std::string& path);
// The same from YAML text; `name` stands for the file in messages.
ExperimentConfig ParseExperimentConfig(const std::string& text, const std::string& name,
                                       const std::string& base_dir = ".");
// The effective config as YAML: every key, defaults filled in, seeds included.
std::string ExperimentConfigToYaml(const ExperimentConfig& config);
// Field-by-field equality through the schema (doubles compared exactly, as
// their round-trip text).
bool SameConfig(const ExperimentConfig& a, const ExperimentConfig& b);

}  // namespace rsslam
