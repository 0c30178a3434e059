#include "rsslam/experiments/config.h"

#include <cmath>
#include <stdexcept>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/experiments/config_options.h"

namespace rsslam {

namespace {

template <typename E, size_t N>
E FromName(const std::string& name, const char* what, const E (&values)[N]) {
  std::string known;
  for (const E v : values) {
    if (name == ToString(v)) return v;
    known += (known.empty() ? "" : ", ") + std::string(ToString(v));
  }
  throw std::invalid_argument(std::string("unknown ") + what + " '" + name + "'; known: " + known);
}

constexpr DatasetSource kDatasetSources[] = {DatasetSource::kKitti, DatasetSource::kEuroc,
                                             DatasetSource::kTumRgbd, DatasetSource::kSim};
constexpr EstimatorKind kEstimatorKinds[] = {EstimatorKind::kFastSlam, EstimatorKind::kEkf1Point,
                                             EstimatorKind::kRgbdGraph};

}  // namespace

const char* ToString(DatasetSource source) {
  switch (source) {
    case DatasetSource::kKitti: return "kitti";
    case DatasetSource::kEuroc: return "euroc";
    case DatasetSource::kTumRgbd: return "tum_rgbd";
    case DatasetSource::kSim: return "sim";
  }
  return "?";
}

DatasetSource DatasetSourceFromString(const std::string& name) {
  return FromName(name, "dataset kind", kDatasetSources);
}

const char* ToString(EstimatorKind kind) {
  switch (kind) {
    case EstimatorKind::kFastSlam: return "fastslam";
    case EstimatorKind::kEkf1Point: return "ekf_1point";
    case EstimatorKind::kRgbdGraph: return "rgbd_graph";
  }
  return "?";
}

EstimatorKind EstimatorKindFromString(const std::string& name) {
  return FromName(name, "estimator", kEstimatorKinds);
}

DatasetOptions DatasetConfig::ReaderOptions() const {
  DatasetOptions options = reader;
  switch (kind) {
    case DatasetSource::kKitti: options.kind = DatasetKind::kKitti; break;
    case DatasetSource::kEuroc: options.kind = DatasetKind::kEuroc; break;
    case DatasetSource::kTumRgbd: options.kind = DatasetKind::kTumRgbd; break;
    case DatasetSource::kSim:
      throw std::logic_error("DatasetConfig::ReaderOptions: the simulator has no reader");
  }
  return options;
}

bool DatasetConfig::IsValid(std::string* error) const {
  // The simulator's world file (path) is checked when the run opens it:
  // a base config for sweeps may leave it to the grid.
  if (kind != DatasetSource::kSim && !ReaderOptions().IsValid(error)) return false;
  if (camera.has_value()) {
    std::string why;
    if (!camera->IsValid(&why)) {
      if (error) *error = "camera: " + why;
      return false;
    }
  }
  return true;
}

void BindPinholeCamera(Binder& b, PinholeCamera* c) {
  b.Field("fx", &c->fx, "focal length, px")
      .Field("fy", &c->fy, "focal length, px")
      .Field("cx", &c->cx, "principal point, px")
      .Field("cy", &c->cy, "principal point, px")
      .Field("width", &c->width, "image width, px")
      .Field("height", &c->height, "image height, px");
}

void BindDistortion(Binder& b, Distortion* d) {
  b.Field("k1", &d->k1).Field("k2", &d->k2).Field("p1", &d->p1).Field("p2", &d->p2).Field(
      "k3", &d->k3);
}

void BindEurocOptions(Binder& b, EurocOptions* o) {
  b.Field("rectify_alpha", &o->rectify_alpha,
          "stereoRectify free scaling: 0 valid pixels only, 1 every source pixel");
  b.Field("stereo_max_dt", &o->stereo_max_dt, "s, largest cam0/cam1 timestamp difference");
}

void BindTumOptions(Binder& b, TumOptions* o) {
  b.Enum("camera", &o->camera, ToString, TumCameraFromString,
         {TumCamera::kAuto, TumCamera::kFr1, TumCamera::kFr2, TumCamera::kFr3,
          TumCamera::kRosDefault, TumCamera::kCustom},
         "calibration; auto picks fr1/fr2/fr3 from the folder name");
  b.Section("custom_camera", &o->custom_camera, BindPinholeCamera, "used when camera: custom");
  b.Section("custom_distortion", &o->custom_distortion, BindDistortion,
            "used when camera: custom");
  b.Field("max_association_dt", &o->max_association_dt, "s, RGB-depth pairing tolerance");
  b.Field("depth_scale", &o->depth_scale, "depth PNG value per metre");
  b.Field("undistort", &o->undistort, "undistort colour and depth with the camera's distortion");
}

bool EstimatorConfig::IsValid(std::string* error) const {
  std::string why;
  if (!fastslam.IsValid(&why)) {
    if (error) *error = "fastslam: " + why;
    return false;
  }
  if (!proposals.IsValid(&why)) {
    if (error) *error = "proposals: " + why;
    return false;
  }
  if (!ekf.filter.IsValid(&why) || !ekf.rejection_options.IsValid(&why)) {
    if (error) *error = "ekf: " + why;
    return false;
  }
  if (!rgbd_graph.slam.IsValid(&why)) {
    if (error) *error = "rgbd_graph: " + why;
    return false;
  }
  return true;
}

void BindSimDatasetConfig(Binder& b, SimDatasetConfig* s) {
  b.Field("render", &s->render,
          "true: images through the frontend; false: feature-level measurements");
  b.Field("duration", &s->duration, "s; > 0 replaces the world's trajectory duration");
  b.Check([s](std::string* error) {
    if (s->duration >= 0 && std::isfinite(s->duration)) return true;
    *error = "duration must be >= 0 (s)";
    return false;
  });
  b.Section("features", &s->features, BindFeatureSimOptions, "render: false only");
}

void BindDatasetConfig(Binder& b, DatasetConfig* d) {
  b.Enum("kind", &d->kind, ToString, DatasetSourceFromString,
         {DatasetSource::kKitti, DatasetSource::kEuroc, DatasetSource::kTumRgbd,
          DatasetSource::kSim},
         "frame source");
  b.Field("path", &d->reader.path, "dataset folder; sim: the world file");
  b.Field("sequence", &d->reader.sequence, "KITTI: \"00\"..\"21\"; EuRoC/TUM: optional sub-folder");
  b.Enum("sensor", &d->reader.sensor, ToString, SensorKindFromString,
         {SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd});
  b.Field("max_frames", &d->max_frames, "frames to process; 0 = all");
  b.Field("ground_truth_max_gap", &d->reader.ground_truth_max_gap,
          "s, largest ground-truth gap to interpolate over");
  b.Optional("camera", &d->camera, BindPinholeCamera,
             "replaces the dataset's calibration; ~ = use the dataset's");
  b.Section("euroc", &d->reader.euroc, BindEurocOptions);
  b.Section("tum", &d->reader.tum, BindTumOptions);
  b.Section("sim", &d->sim, BindSimDatasetConfig, "kind: sim only");
  b.CheckValid(d);
}

void BindEstimatorConfig(Binder& b, EstimatorConfig* e) {
  b.Enum("kind", &e->kind, ToString, EstimatorKindFromString,
         {EstimatorKind::kFastSlam, EstimatorKind::kEkf1Point, EstimatorKind::kRgbdGraph});
  b.Enum("proposal", &e->proposal, ToString, ProposalTypeFromString, AllProposalTypes(),
         "FastSLAM's proposal distribution");
  b.Section("fastslam", &e->fastslam, BindFastSlamOptions, "kind: fastslam");
  b.Section("proposals", &e->proposals, BindProposalOptions, "options of every proposal");
  b.Section("loop_closure", &e->loop_closure, BindFastSlamLoopClosureConfig,
            "kind: fastslam, on images");
  b.Section("ekf", &e->ekf, BindEkfEstimatorConfig, "kind: ekf_1point");
  b.Section("rgbd_graph", &e->rgbd_graph, BindRgbdGraphEstimatorConfig, "kind: rgbd_graph");
}

// The filter's fields at the section's top level, beside the rejection.
void BindEkfEstimatorConfig(Binder& b, EkfEstimatorConfig* e) {
  BindEkfSlamOptions(b, &e->filter);
  b.Enum("rejection", &e->rejection, ToString, EkfOutlierRejectionTypeFromString,
         {EkfOutlierRejectionType::kOnePoint, EkfOutlierRejectionType::kFivePoint,
          EkfOutlierRejectionType::kNone},
         "outlier rejection: Civera's 1-point RANSAC, 5-point RANSAC, or none");
  b.Section("one_point", &e->rejection_options.one_point, BindOnePointRansacOptions);
  b.Section("five_point", &e->rejection_options.five_point, BindFivePointRejectionOptions);
}

void BindRgbdGraphEstimatorConfig(Binder& b, RgbdGraphEstimatorConfig* e) {
  BindRgbdGraphSlamOptions(b, &e->slam);
  b.Field("vocabulary", &e->vocabulary,
          "vocabulary file for loop detection (rsslam vocab train); empty: none");
}

void BindFastSlamLoopClosureConfig(Binder& b, FastSlamLoopClosureConfig* l) {
  b.Enum("mode", &l->options.mode, ToString, LoopClosureModeFromString,
         {LoopClosureMode::kOff, LoopClosureMode::kReassociate, LoopClosureMode::kRelocalise},
         "vocabulary-tree loops: off, re-associate old landmarks, or also sample the particles "
         "from their alignment with them");
  b.Field("vocabulary", &l->vocabulary, "vocabulary file (rsslam vocab train)");
  b.Field("min_reassociated", &l->options.min_reassociated,
          "inliers on old landmarks a loop needs to close");
  b.Section("alignment", &l->options.alignment, BindRansacOptions,
            "relocalise: stereo 3-point RANSAC against each particle's old landmarks");
  b.Field("min_aligned", &l->options.min_aligned, "relocalise: inliers it needs");
  b.Field("min_std_m", &l->options.min_std_m, "relocalise: floor of the sampled position std");
  b.Field("min_std_rad", &l->options.min_std_rad, "relocalise: floor of the rotation std");
  b.Field("max_std_m", &l->options.max_std_m,
          "relocalise: a less precise alignment (position std, m) leaves the pose to the proposal");
  b.Section("detector", &l->options.detector, BindLoopDetectorOptions);
  b.Check([l](std::string* error) {
    if (!l->options.IsValid(error)) return false;
    if (l->options.enabled() && l->vocabulary.empty()) {
      *error = "loop_closure.mode " + std::string(ToString(l->options.mode)) +
               " needs loop_closure.vocabulary (rsslam vocab train)";
      return false;
    }
    return true;
  });
}

void BindSeedsConfig(Binder& b, SeedsConfig* s) {
  b.Field("simulation", &s->simulation, "simulated world and trajectory");
  b.Field("noise", &s->noise, "simulated measurement noise");
  b.Field("filter", &s->filter, "estimator: RANSAC, proposals, resampling");
}

void BindRpeOptions(Binder& b, RpeOptions* o) {
  b.Field("delta", &o->delta, "pair spacing, in delta_unit");
  b.Enum("delta_unit", &o->delta_unit, ToString, DeltaUnitFromString,
         {DeltaUnit::kFrames, DeltaUnit::kMeters});
  b.Field("pairs_from_reference", &o->pairs_from_reference,
          "choose pairs on the ground truth's path instead of the estimate's");
  b.Enum("alignment", &o->alignment, ToString, AlignmentFromString,
         {Alignment::kNone, Alignment::kSE3, Alignment::kSim3});
  b.CheckValid(o);
}

void BindEvaluationConfig(Binder& b, EvaluationConfig* e) {
  b.Section("rpe", &e->rpe, BindRpeOptions, "relative pose error (metrics.json rpe_frame)");
}

void BindOutputConfig(Binder& b, OutputConfig* o) {
  b.Field("trajectory_native", &o->trajectory_native,
          "also write the trajectory in the dataset's own format");
  b.Field("steps", &o->steps, "steps.csv, one row a frame");
  b.Field("map_ply", &o->map_ply, "map.ply of the best particle's landmarks");
  b.Field("progress", &o->progress, "progress bar on stderr");
}

void BindDisparityOffsetOptions(Binder& b, DisparityOffsetOptions* o) {
  b.Field("frames", &o->frames, "frames of the calibration pass before the run; 0: off");
  b.Field("max_frame_gap", &o->max_frame_gap,
          "each frame paired with the processed frames up to this many before it");
  b.Field("min_offset_px", &o->min_offset_px, "search range of the offset");
  b.Field("max_offset_px", &o->max_offset_px);
  b.Field("grid_step_px", &o->grid_step_px, "coarse grid before the golden section");
  b.Field("tolerance_px", &o->tolerance_px);
  b.Field("min_disparity_px", &o->min_disparity_px, "points with less disparity are left out");
  b.Field("threshold_px", &o->threshold_px, "inlier threshold and cost truncation");
  b.Field("ransac_iterations", &o->ransac_iterations);
  b.Field("refine_iterations", &o->refine_iterations);
  b.Field("min_points", &o->min_points, "inliers a frame pair needs to count");
  b.Field("max_rounds", &o->max_rounds, "rounds of inlier selection at the last estimate");
  b.Field("max_std_px", &o->max_std_px, "a less precise estimate is reported, not used");
  b.Field("seed", &o->seed);
  b.CheckValid(o);
}

void BindExperimentConfig(Binder& b, ExperimentConfig* c) {
  b.Section("dataset", &c->dataset, BindDatasetConfig);
  b.Section("frontend", &c->frontend, BindFrontendOptions, "images to measurements");
  b.Section("self_calibration", &c->self_calibration, BindDisparityOffsetOptions,
            "stereo disparity offset estimated from the images before the run");
  b.Section("estimator", &c->estimator, BindEstimatorConfig);
  b.Section("seeds", &c->seeds, BindSeedsConfig, "separate, logged seeds");
  b.Section("evaluation", &c->evaluation, BindEvaluationConfig);
  b.Section("output", &c->output, BindOutputConfig, "what to write besides the fixed outputs");
  // Combinations no single section can check.
  b.Check([c](std::string* error) {
    const SensorKind sensor = c->dataset.reader.sensor;
    if (c->estimator.kind == EstimatorKind::kFastSlam && sensor == SensorKind::kMono &&
        ProposalNeeds3d(c->estimator.proposal)) {
      std::string mono;
      for (const ProposalType p : AllProposalTypes())
        if (!ProposalNeeds3d(p)) mono += (mono.empty() ? "" : ", ") + std::string(ToString(p));
      *error = std::string("estimator.proposal: ") + ToString(c->estimator.proposal) +
               " needs 3D points (dataset.sensor stereo or rgbd), but dataset.sensor is mono; "
               "monocular proposals: " + mono;
      return false;
    }
    if (c->estimator.kind == EstimatorKind::kRgbdGraph) {
      if (sensor != SensorKind::kRgbd) {
        *error = std::string("estimator.kind: rgbd_graph needs dataset.sensor: rgbd, not ") +
                 ToString(sensor);
        return false;
      }
      // It runs estimator.rgbd_graph.frontend; a top-level frontend section
      // would be silently ignored.
      ExperimentConfig with_default_frontend = *c;
      with_default_frontend.frontend = FrontendOptions();
      if (!SameConfig(*c, with_default_frontend)) {
        *error = "frontend: rgbd_graph runs its own frontend; set estimator.rgbd_graph.frontend "
                 "instead of the top-level frontend section";
        return false;
      }
    }
    if (c->estimator.loop_closure.options.enabled()) {
      // The detector needs descriptors: a frontend on images.
      if (c->estimator.kind != EstimatorKind::kFastSlam) {
        *error = "estimator.loop_closure is FastSLAM's; rgbd_graph has its own loop detection "
                 "(estimator.rgbd_graph.vocabulary)";
        return false;
      }
      if (c->dataset.kind == DatasetSource::kSim && !c->dataset.sim.render) {
        *error = "estimator.loop_closure needs images: dataset.sim.render: true";
        return false;
      }
    }
    if (c->self_calibration.frames > 0) {
      if (sensor != SensorKind::kStereo) {
        *error = std::string("self_calibration.frames: the disparity offset is a stereo rig's; "
                             "dataset.sensor is ") + ToString(sensor) +
                 " (set self_calibration.frames: 0)";
        return false;
      }
      if (c->dataset.kind == DatasetSource::kSim && !c->dataset.sim.render) {
        *error = "self_calibration.frames needs images: dataset.sim.render: true";
        return false;
      }
      if (c->estimator.kind == EstimatorKind::kRgbdGraph) {
        *error = "self_calibration.frames: rgbd_graph has no stereo frontend";
        return false;
      }
      if (c->frontend.stereo.disparity_offset_px != 0) {
        *error = "self_calibration.frames > 0 estimates frontend.stereo.disparity_offset_px; "
                 "set one of them, not both";
        return false;
      }
    }
    FrontendOptions frontend = c->frontend;
    frontend.sensor = sensor;
    std::string why;
    if (!frontend.IsValid(&why)) {
      *error = "frontend: " + why;
      return false;
    }
    return true;
  });
}

ExperimentConfig LoadExperimentConfig(const std::string& path) {
  ExperimentConfig config;
  ConfigSchema schema(&config, BindExperimentConfig);
  schema.ApplyFile(path);
  schema.Validate();
  return config;
}

ExperimentConfig ParseExperimentConfig(const std::string& text, const std::string& name,
                                       const std::string& base_dir) {
  ExperimentConfig config;
  ConfigSchema schema(&config, BindExperimentConfig);
  schema.ApplyString(text, name, base_dir);
  schema.Validate();
  return config;
}

std::string ExperimentConfigToYaml(const ExperimentConfig& config) {
  // The schema only reads through the pointer when writing.
  ExperimentConfig copy = config;
  ConfigSchema schema(&copy, BindExperimentConfig);
  return schema.ToYaml();
}

bool SameConfig(const ExperimentConfig& a, const ExperimentConfig& b) {
  return ExperimentConfigToYaml(a) == ExperimentConfigToYaml(b);
}

}  // namespace rsslam
