#include "rsslam/experiments/runner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>
#include <utility>

#include "rsslam/core/errors.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/frame_source.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/experiments/version.h"
#include "rsslam/proposals/proposal_factory.h"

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

// What one estimator step gives the runner: the online pose, whether
// tracking failed, and the estimator's own columns: deterministic ones for
// steps.csv, wall times (ms) for timings.csv.
struct EstimatorStep {
  SE3 T_w_c;
  bool failed = false;
  double ms = 0;  // the estimator's wall time
  CsvRow columns;
  CsvRow timings;
};

// The estimators of `rsslam run` behind one small interface, so adding one
// is a class here and a case in CreateEstimator.
class RunEstimator {
 public:
  virtual ~RunEstimator() = default;
  virtual void Initialize(const SE3& T_w_c0) = 0;
  virtual EstimatorStep Step(const SourceFrame& frame) = 0;
  // The final estimate of every frame stepped, oldest first.
  virtual Trajectory FinalTrajectory() const = 0;
  virtual void WriteMap(const std::string& path) const = 0;
  virtual void AddManifest(RunOutputs* outputs) const = 0;
};

class FastSlamEstimator : public RunEstimator {
 public:
  FastSlamEstimator(const ExperimentConfig& config, const SourceInfo& info)
      : proposal_type_(config.estimator.proposal) {
    if (proposal_type_ == ProposalType::kImu && !info.has_imu)
      throw InputError("estimator.proposal", 0,
                       std::string("imu needs a dataset with an IMU; ") + info.name +
                           " has none (EuRoC, or a world file with an imu: section)");
    ProposalOptions po = config.estimator.proposals;
    po.imu.gravity_w = info.gravity_w;
    po.imu.T_b_c = info.T_b_c;
    FastSlamOptions so = config.estimator.fastslam;
    so.seed = config.seeds.filter;
    try {
      slam_ = std::make_unique<FastSlam>(
          so, info.sensor, std::shared_ptr<Proposal>(CreateProposal(proposal_type_, po)));
    } catch (const std::invalid_argument& e) {
      throw InputError("estimator", 0, e.what());
    }
  }

  void Initialize(const SE3& T_w_c0) override { slam_->Initialize(T_w_c0); }

  EstimatorStep Step(const SourceFrame& frame) override {
    const StepSummary s = slam_->Step(frame.measurements, frame.T_w_c_true);
    EstimatorStep out;
    out.T_w_c = s.T_w_c_mean;
    out.failed = s.degeneracy == "too_few_matches" || s.degeneracy == "low_inlier_ratio";
    out.ms = s.total_ms;
    last_ess_ratio_ = s.ess_ratio;
    CsvRow& r = out.columns;
    r.Add("step", s.step)
        .Add("first_frame", s.first_frame)
        .Add("ess", s.ess)
        .Add("ess_ratio", s.ess_ratio)
        .Add("resampled", s.resampled)
        .Add("hypotheses", s.num_hypotheses)
        .Add("inlier_ratio", s.inlier_ratio)
        .Add("degeneracy", s.degeneracy)
        .Add("best_particle", s.best_particle)
        .Add("landmarks", s.landmarks)
        .Add("associated", s.associated)
        .Add("gated", s.gated)
        .Add("new_landmarks", s.new_landmarks)
        .Add("deleted_landmarks", s.deleted_landmarks)
        .Add("mean_landmarks", s.mean_landmarks)
        .Add("nees", s.nees)
        .Add("position_error", s.position_error);
    out.timings.Add("prepare_ms", s.prepare_ms)
        .Add("particles_ms", s.particles_ms)
        .Add("resample_ms", s.resample_ms);
    return out;
  }

  Trajectory FinalTrajectory() const override { return slam_->BestTrajectory(); }
  void WriteMap(const std::string& path) const override {
    WriteLandmarksPly(slam_->BestMap(), path);
  }
  void AddManifest(RunOutputs* outputs) const override {
    outputs->SetManifestField("proposal", ToString(proposal_type_));
    outputs->SetManifestField("particles", slam_->options().num_particles);
  }
  double last_ess_ratio() const { return last_ess_ratio_; }

 private:
  ProposalType proposal_type_;
  std::unique_ptr<FastSlam> slam_;
  double last_ess_ratio_ = 1;
};

std::unique_ptr<RunEstimator> CreateEstimator(const ExperimentConfig& config,
                                              const SourceInfo& info) {
  switch (config.estimator.kind) {
    case EstimatorKind::kFastSlam: return std::make_unique<FastSlamEstimator>(config, info);
    case EstimatorKind::kEkf1Point:
    case EstimatorKind::kRgbdGraph: break;
  }
  throw InputError("estimator.kind", 0,
                   std::string(ToString(config.estimator.kind)) +
                       " cannot be run by `rsslam run` in this build; runnable: fastslam");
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
  void Update(size_t done, double ess_ratio, bool force = false) {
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
    std::snprintf(line, sizeof line, "[%-*s] %zu/%zu frames  %.1f fps  ESS/N %.2f  %.0f s",
                  width, std::string(filled, '#').c_str(), done, total_, fps, ess_ratio, t);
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
  std::unique_ptr<FrameSource> source = OpenFrameSource(config);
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
  estimator->AddManifest(&outputs);

  ProgressBar progress(config.output.progress ? options.progress : nullptr,
                       options.progress_is_terminal, info.frames);
  const auto* fastslam = dynamic_cast<const FastSlamEstimator*>(estimator.get());
  std::vector<double> frame_ms;
  Trajectory truth_by_step;  // ground truth of every stepped frame
  bool all_truth = info.has_ground_truth;
  size_t failed = 0, skipped = 0;
  bool initialised = false;
  const Stopwatch run_clock;

  for (size_t i = 0; i < info.frames; ++i) {
    if (RunOutputs::Interrupted()) break;
    const Stopwatch frame_clock;
    const SourceFrame f = source->Next();
    CsvRow row;
    row.Add("frame", static_cast<unsigned long>(f.index)).Add("timestamp", f.timestamp);
    row.Add("features", static_cast<unsigned long>(f.measurements.features.size()));
    // A gated frame is not given to the estimator (the next one is matched
    // against the last processed frame, frontend.h) and gets no row.
    if (f.measurements.skipped && initialised) {
      ++skipped;
      progress.Update(i + 1, fastslam ? fastslam->last_ess_ratio() : 1);
      continue;
    }
    if (!initialised) {
      estimator->Initialize(f.T_w_c_true.value_or(SE3()));
      initialised = true;
    }
    EstimatorStep step = estimator->Step(f);
    failed += step.failed ? 1 : 0;
    row.Add("failed", step.failed);
    row.Append(step.columns);
    AddPoseColumns(step.T_w_c, &row);
    CsvRow timings;
    timings.Add("frame", static_cast<unsigned long>(f.index));
    AddFrontendTimings(f, &timings);
    timings.Append(step.timings).Add("estimator_ms", step.ms);
    const double ms = frame_clock.Milliseconds();
    timings.Add("frame_ms", ms);
    frame_ms.push_back(ms);
    if (f.T_w_c_true)
      truth_by_step.push_back({f.timestamp, *f.T_w_c_true});
    else
      all_truth = false;
    if (config.output.steps)
      outputs.AppendStep(row, timings);
    else
      outputs.SetFramesDone(outputs.frames_done() + 1);
    progress.Update(i + 1, fastslam ? fastslam->last_ess_ratio() : 1);
  }
  progress.Update(outputs.frames_done(), fastslam ? fastslam->last_ess_ratio() : 1, true);
  progress.Done();
  const bool interrupted = RunOutputs::Interrupted();
  const double elapsed = run_clock.Seconds();

  // Final trajectory and metrics from what was processed.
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
  Json ms = Json::Object();
  ms.Set("median", Percentile(frame_ms, 0.5));
  ms.Set("p90", Percentile(frame_ms, 0.9));
  metrics.Set("ms_per_frame", std::move(ms));
  metrics.Set("peak_rss_mb", PeakRssMb());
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
