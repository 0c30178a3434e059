#include "rsslam/experiments/runner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/frame_source.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/experiments/version.h"
#include "run_estimators.h"

namespace rsslam {

namespace {

Json StatisticsJson(const Statistics& s) {
  Json j = Json::Object();
  j.Set("rmse", s.rmse);
  j.Set("mean", s.mean);
  j.Set("median", s.median);
  j.Set("std", s.std);
  j.Set("min", s.min);
  j.Set("max", s.max);
  j.Set("count", static_cast<unsigned long>(s.count));
  return j;
}

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const double pos = q * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (pos - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

// The frontend's stage timings as fixed columns (every row has the same).
void AddFrontendTimings(const SourceFrame& f, CsvRow* row) {
  const StageTimings& t = f.measurements.timings;
  row->Add("load_ms", f.load_ms);
  for (const char* stage : {"gate", "detect", "describe", "match", "filter", "stereo", "depth"})
    row->Add(std::string(stage) + "_ms", t.Get(stage));
  row->Add("frontend_ms", t.Get("total"));
}

void AddPoseColumns(const SE3& T, CsvRow* row) {
  const Eigen::Vector3d p = T.translation();
  const Eigen::Quaterniond q = T.quaternion();
  row->Add("tx", p.x()).Add("ty", p.y()).Add("tz", p.z());
  row->Add("qx", q.x()).Add("qy", q.y()).Add("qz", q.z()).Add("qw", q.w());
}

class ProgressBar {
 public:
  ProgressBar(std::ostream* out, bool terminal, size_t total)
      : out_(out), terminal_(terminal), total_(total) {}
  void Update(size_t done, const std::string& status, bool force = false) {
    if (!out_) return;
    const double t = clock_.Seconds();
    const bool decile = total_ > 0 && done * 10 / total_ != last_decile_;
    if (terminal_ ? !(force || t - last_draw_ > 0.2) : !(force || decile)) return;
    last_draw_ = t;
    last_decile_ = total_ > 0 ? done * 10 / total_ : 0;
    const double fps = t > 0 ? static_cast<double>(done) / t : 0;
    const int width = 30;
    const int filled = total_ ? static_cast<int>(width * done / total_) : width;
    char line[200];
    std::snprintf(line, sizeof line, "[%-*s] %zu/%zu frames  %.1f fps  %s  %.0f s", width,
                  std::string(filled, '#').c_str(), done, total_, fps, status.c_str(), t);
    if (terminal_)
      *out_ << '\r' << line << std::flush;
    else
      *out_ << line << '\n' << std::flush;
  }
  void Done() {
    if (out_ && terminal_) *out_ << '\n' << std::flush;
  }

 private:
  std::ostream* out_;
  bool terminal_;
  size_t total_;
  Stopwatch clock_;
  double last_draw_ = -1;
  size_t last_decile_ = 0;
};

}  // namespace

Json TrajectoryMetrics(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                       const RpeOptions& rpe) {
  Json m = Json::Object();
  if (reference.size() < 3 || reference.size() != estimate.size()) return m;
  const AteResult se3 = ComputeAte(reference, estimate, Alignment::kSE3);
  if (se3.success) m.Set("ate_se3", StatisticsJson(se3.stats));
  const AteResult sim3 = ComputeAte(reference, estimate, Alignment::kSim3);
  if (sim3.success) {
    Json j = StatisticsJson(sim3.stats);
    j.Set("scale", sim3.T_ref_est.scale);
    m.Set("ate_sim3", std::move(j));
  }
  const RpeResult r = ComputeRpe(reference, estimate, rpe);
  if (r.success) m.Set("rpe_frame", StatisticsJson(r.stats));
  const DriftResult drift = ComputeEndPointDrift(reference, estimate);
  if (drift.success) {
    m.Set("drift_percent", drift.drift_percent);
    m.Set("end_point_error", drift.end_point_error);
  }
  m.Set("path_length", PathLength(reference));
  const KittiOdometryResult kitti = ComputeKittiOdometryError(reference, estimate);
  if (kitti.success) {
    Json k = Json::Object();
    k.Set("translation_percent", kitti.translation_percent);
    k.Set("rotation_deg_per_m", kitti.rotation_deg_per_m);
    k.Set("segments", static_cast<unsigned long>(kitti.segments));
    m.Set("kitti", std::move(k));
  }
  return m;
}

RunResult RunExperiment(const ExperimentConfig& config, const RunOptions& options) {
  // Everything that can fail on bad input happens before the folder exists.
  std::unique_ptr<FrameSource> source =
      OpenFrameSource(config, EstimatorInput(config), options.cache_dir);
  const SourceInfo& info = source->info();
  std::unique_ptr<RunEstimator> estimator = CreateEstimator(config, info);

  RunOutputsOptions oo;
  oo.config_yaml = ExperimentConfigToYaml(config);
  oo.command_line = options.command_line;
  oo.handle_signals = options.handle_signals;
  RunOutputs outputs(options.out_dir, oo);
  outputs.SetManifestField("dataset", info.name);
  outputs.SetManifestField("frames_total", static_cast<unsigned long>(info.frames));
  outputs.SetManifestField("estimator", ToString(config.estimator.kind));
  if (info.self_calibration) {
    const DisparityOffsetEstimate& e = *info.self_calibration;
    Json manifest_entry = SelfCalibrationJson(e);
    if (info.self_calibration_cache) {
      manifest_entry.Set("cache_file", info.self_calibration_cache->file);
      manifest_entry.Set("from_cache", info.self_calibration_cache->hit);
    }
    outputs.SetManifestField("self_calibration", manifest_entry);
    if (options.progress && config.output.progress) {
      std::ostringstream line;
      line.precision(3);
      if (e.success)
        line << "self-calibration: disparity offset " << e.offset_px << " +- " << e.std_px
             << " px (" << e.pairs_used << " frame pairs, " << e.points_used << " points)\n";
      else
        line << "self-calibration failed (" << e.reason << "); the calibration is used as given\n";
      *options.progress << line.str();
    }
  }
  estimator->AddManifest(&outputs);

  ProgressBar progress(config.output.progress ? options.progress : nullptr,
                       options.progress_is_terminal, info.frames);
  std::vector<double> frame_ms;
  Trajectory truth_by_step;  // ground truth of every stepped frame
  bool all_truth = info.has_ground_truth;
  size_t failed = 0, skipped = 0;
  bool initialised = false;
  const Stopwatch run_clock;
  const double cpu_ms_start = ProcessCpuMs();

  for (size_t i = 0; i < info.frames; ++i) {
    if (RunOutputs::Interrupted()) break;
    const Stopwatch frame_clock;
    const SourceFrame f = source->Next();
    CsvRow row;
    row.Add("frame", static_cast<unsigned long>(f.index)).Add("timestamp", f.timestamp);
    // A gated frame is not given to the estimator (the next one is matched
    // against the last processed frame, frontend.h) and gets no row.
    if (f.measurements.skipped && initialised) {
      ++skipped;
      progress.Update(i + 1, estimator->ProgressStatus());
      continue;
    }
    if (!initialised) {
      estimator->Initialize(f.T_w_c_true.value_or(SE3()));
      initialised = true;
    }
    EstimatorStep step = estimator->Step(f);
    if (step.skipped) {  // the estimator's own gate (rgbd_graph)
      ++skipped;
      progress.Update(i + 1, estimator->ProgressStatus());
      continue;
    }
    failed += step.failed ? 1 : 0;
    row.Add("features", static_cast<unsigned long>(step.features >= 0
                                                       ? step.features
                                                       : f.measurements.features.size()));
    row.Add("failed", step.failed);
    row.Append(step.columns);
    AddPoseColumns(step.T_w_c, &row);
    CsvRow timings;
    timings.Add("frame", static_cast<unsigned long>(f.index));
    AddFrontendTimings(f, &timings);
    timings.Append(step.timings).Add("estimator_ms", step.ms);
    const double ms = frame_clock.Milliseconds();
    timings.Add("frame_ms", ms).Add("rss_mb", CurrentRssMb());
    frame_ms.push_back(ms);
    if (f.T_w_c_true)
      truth_by_step.push_back({f.timestamp, *f.T_w_c_true});
    else
      all_truth = false;
    if (config.output.steps)
      outputs.AppendStep(row, timings);
    else
      outputs.SetFramesDone(outputs.frames_done() + 1);
    progress.Update(i + 1, estimator->ProgressStatus());
  }
  progress.Update(outputs.frames_done(), estimator->ProgressStatus(), true);
  progress.Done();
  const bool interrupted = RunOutputs::Interrupted();
  const double elapsed = run_clock.Seconds();
  const double loop_cpu_ms = ProcessCpuMs() - cpu_ms_start;

  // Final trajectory and metrics from what was processed.
  if (initialised) estimator->Finish();
  const Trajectory estimate = initialised ? estimator->FinalTrajectory() : Trajectory();
  outputs.WriteTrajectory("trajectory.tum", estimate, TrajectoryFormat::kTum);
  if (config.output.trajectory_native && info.native_format != TrajectoryFormat::kTum) {
    const char* name = info.native_format == TrajectoryFormat::kKitti ? "trajectory.kitti"
                                                                      : "trajectory.euroc";
    outputs.WriteTrajectory(name, estimate, info.native_format);
  }
  Json metrics = Json::Object();
  if (all_truth && estimate.size() == truth_by_step.size()) {
    // The ground truth of the same frames, for plots and `rsslam eval`.
    outputs.WriteTrajectory("ground_truth.tum", truth_by_step, TrajectoryFormat::kTum);
    std::vector<SE3> est, ref;
    for (size_t k = 0; k < estimate.size(); ++k) {
      est.push_back(estimate[k].T_w_c);
      ref.push_back(truth_by_step[k].T_w_c);
    }
    const Json accuracy = TrajectoryMetrics(ref, est, config.evaluation.rpe);
    for (const auto& member : accuracy.members()) metrics.Set(member.first, member.second);
  }
  metrics.Set("frames", static_cast<unsigned long>(frame_ms.size()));
  metrics.Set("frames_skipped", static_cast<unsigned long>(skipped));
  metrics.Set("frames_failed", static_cast<unsigned long>(failed));
  metrics.Set("fps", elapsed > 0 ? static_cast<double>(frame_ms.size() + skipped) / elapsed : 0.0);
  // Every thread's CPU over the frames (the source's start-up, such as a
  // simulated world's textures, before them): what a frame costs the machine.
  const size_t frames_read = frame_ms.size() + skipped;
  metrics.Set("cpu_ms_per_frame", frames_read > 0 ? loop_cpu_ms / static_cast<double>(frames_read) : 0.0);
  Json ms = Json::Object();
  ms.Set("median", Percentile(frame_ms, 0.5));
  ms.Set("p90", Percentile(frame_ms, 0.9));
  metrics.Set("ms_per_frame", std::move(ms));
  metrics.Set("peak_rss_mb", PeakRssMb());
  if (info.self_calibration)
    metrics.Set("self_calibration", SelfCalibrationJson(*info.self_calibration));
  outputs.WriteMetrics(metrics);
  if (config.output.map_ply && initialised) estimator->WriteMap(outputs.Path("map.ply"));

  RunResult result;
  result.status = interrupted ? RunStatus::kInterrupted : RunStatus::kFinished;
  result.frames = frame_ms.size();
  result.metrics = metrics;
  outputs.Finish(result.status);
  return result;
}

}  // namespace rsslam
