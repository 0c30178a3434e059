#include "run_estimators.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>
#include <utility>
#include <vector>

#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/core/ply_io.h"
#include "rsslam/experiments/fastslam_loop_closure.h"
#include "rsslam/experiments/rgbd_graph_slam.h"
#include "rsslam/proposals/ekf_five_point.h"
#include "rsslam/proposals/proposal_factory.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam {

namespace {

std::string Format(const char* format, double a, double b = 0) {
  char text[64];
  std::snprintf(text, sizeof text, format, a, b);
  return text;
}

// ------------------------------------------------------------ FastSLAM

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
    const FastSlamLoopClosureConfig& loop = config.estimator.loop_closure;
    loop_options_ = loop.options;
    try {
      std::shared_ptr<Proposal> proposal(CreateProposal(proposal_type_, po));
      if (loop.options.mode == LoopClosureMode::kRelocalise) {
        loop_proposal_ =
            std::make_shared<LoopClosureProposal>(proposal, LoopRig(info), loop.options);
        proposal = loop_proposal_;
      }
      slam_ = std::make_unique<FastSlam>(so, info.sensor, proposal);
    } catch (const std::invalid_argument& e) {
      throw InputError("estimator", 0, e.what());
    }
    if (loop.options.enabled()) {
      // Vocabulary::Load names the file in its InputError.
      auto vocabulary = std::make_shared<const Vocabulary>(Vocabulary::Load(loop.vocabulary));
      try {
        loop_closure_ =
            std::make_unique<FastSlamLoopClosure>(vocabulary, LoopRig(info), loop.options);
      } catch (const std::invalid_argument& e) {
        throw InputError("estimator.loop_closure", 0, e.what());
      }
    }
  }

  void Initialize(const SE3& T_w_c0) override { slam_->Initialize(T_w_c0); }

  // The rig loop verification and relocalisation use: stereo, or the left
  // camera alone (baseline 0).
  static StereoRig LoopRig(const SourceInfo& info) {
    if (info.calibration.stereo && info.sensor.kind == SensorKind::kStereo)
      return *info.calibration.stereo;
    StereoRig rig;
    rig.left = info.calibration.camera;
    return rig;
  }

  EstimatorStep Step(const SourceFrame& frame) override {
    LoopClosureStep loop;
    if (loop_closure_ && !frame.measurements.skipped)
      loop = loop_closure_->Process(frame.measurements, frame.descriptors, slam_.get(),
                                    loop_proposal_.get());
    if (loop_closure_ && frame.T_w_c_true)
      true_poses_[frame.measurements.frame_index] = *frame.T_w_c_true;
    const StepSummary s = slam_->Step(frame.measurements, frame.T_w_c_true);
    EstimatorStep out;
    out.T_w_c = s.T_w_c_mean;
    out.failed = s.tracking == "lost";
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
        .Add("noise_px", s.noise_px)
        .Add("degeneracy", s.degeneracy)
        .Add("tracking", s.tracking)
        .Add("best_particle", s.best_particle)
        .Add("landmarks", s.landmarks)
        .Add("associated", s.associated)
        .Add("gated", s.gated)
        .Add("new_landmarks", s.new_landmarks)
        .Add("deleted_landmarks", s.deleted_landmarks)
        .Add("mean_landmarks", s.mean_landmarks)
        .Add("nees", s.nees)
        .Add("position_error", s.position_error);
    const ParticleDiversity diversity = MeasureDiversity(*slam_);
    r.Add("position_spread_m", diversity.position_std_m)
        .Add("distinct_poses", diversity.distinct_poses);
    if (loop_closure_) AddLoopColumns(loop, frame, &out);
    out.timings.Add("prepare_ms", s.prepare_ms)
        .Add("particles_ms", s.particles_ms)
        .Add("resample_ms", s.resample_ms)
        .Add("map_writes", s.map_writes);
    if (loop_closure_)
      out.timings.Add("loop_query_ms", loop.detection.query_ms)
          .Add("loop_verify_ms", loop.detection.verify_ms);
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
  std::string ProgressStatus() const override {
    if (loop_closure_)
      return Format("ESS/N %.2f loops %.0f", last_ess_ratio_, loop_closure_->closures());
    return Format("ESS/N %.2f", last_ess_ratio_);
  }

 private:
  // steps.csv: the detector's verdict; with ground truth, how far apart the
  // two true camera poses of a detection are, and whether the frame truly
  // revisits a place seen before the excluded recent window (for recall), so
  // precision and recall can be judged afterwards at any threshold. For a
  // closure, the particle diversity before the step.
  void AddLoopColumns(const LoopClosureStep& loop, const SourceFrame& frame,
                      EstimatorStep* out) const {
    const LoopResult& d = loop.detection;
    const int index = frame.measurements.frame_index;
    double distance = Feature::kNone, angle = Feature::kNone, revisit = Feature::kNone;
    double pose_error_m = Feature::kNone, pose_error_deg = Feature::kNone;
    const auto now = true_poses_.find(index);
    if (now != true_poses_.end()) {
      const auto then = true_poses_.find(static_cast<int>(d.match_frame));
      if (d.detected() && then != true_poses_.end()) {
        const SE3 rel = then->second.Inverse() * now->second;  // true T_match_query
        distance = rel.translation().norm();
        angle = RotationAngle(rel.rotation()) * 180 / M_PI;
        // How accurate the verified geometry is (stereo: metric; mono:
        // rotation only).
        const Eigen::Matrix3d R = d.stereo ? d.T_match_query.rotation() : d.R_match_query;
        pose_error_deg = RotationAngle(rel.rotation().transpose() * R) * 180 / M_PI;
        if (d.stereo) pose_error_m = (d.T_match_query.translation() - rel.translation()).norm();
      }
      // The nearest true pose among the frames the detector may match
      // (none: NaN).
      double nearest = std::numeric_limits<double>::infinity();
      const int exclude = loop_options_.detector.exclude_recent;
      for (const auto& [i, T] : true_poses_) {
        if (i > index - exclude) continue;
        const SE3 rel = T.Inverse() * now->second;
        if (RotationAngle(rel.rotation()) * 180 / M_PI <= kRevisitAngleDeg)
          nearest = std::min(nearest, rel.translation().norm());
      }
      if (std::isfinite(nearest)) revisit = nearest;
    }
    out->columns.Add("loop_status", frame.measurements.skipped ? "" : ToString(d.status))
        .Add("loop_match_frame", d.detected() ? d.match_frame : -1)
        .Add("loop_inliers", d.inliers)
        .Add("loop_true_distance_m", distance)
        .Add("loop_true_angle_deg", angle)
        .Add("loop_pose_error_m", pose_error_m)
        .Add("loop_pose_error_deg", pose_error_deg)
        .Add("revisit_distance_m", revisit)
        .Add("loop_closed", loop.closed)
        .Add("loop_reassociated", loop.reassociated)
        .Add("loop_spread_before_m", loop.closed ? loop.before.position_std_m : Feature::kNone)
        .Add("loop_distinct_before", loop.closed ? loop.before.distinct_poses : -1);
  }
  // revisit_distance_m: to the nearest older frame that looks the same way
  // (within this angle), so a place passed in the opposite direction does
  // not count as a revisit the detector should have found.
  static constexpr double kRevisitAngleDeg = 20;

  ProposalType proposal_type_;
  std::unique_ptr<FastSlam> slam_;
  std::shared_ptr<LoopClosureProposal> loop_proposal_;  // wraps the proposal when closing loops
  std::unique_ptr<FastSlamLoopClosure> loop_closure_;
  FastSlamLoopClosureOptions loop_options_;
  std::map<int, SE3> true_poses_;  // frame index -> true camera pose (loop columns)
  double last_ess_ratio_ = 1;
};

// ------------------------------------------------------------ EKF

// Civera et al.'s monocular EKF on the (left) camera's pixels, so it runs on
// mono, stereo and RGB-D sources alike (RGB-D depths only with
// feature_depth_sigma_ratio > 0). Its trajectory is the online one: a
// filter does not revise the past.
class EkfEstimator : public RunEstimator {
 public:
  EkfEstimator(const ExperimentConfig& config, const SourceInfo& info)
      : rejection_type_(config.estimator.ekf.rejection) {
    EkfSlamOptions o = config.estimator.ekf.filter;
    if (o.motion_model == EkfMotionModel::kImu) {
      if (!info.has_imu)
        throw InputError("estimator.ekf.motion_model", 0,
                         std::string("imu needs a dataset with an IMU; ") + info.name +
                             " has none (EuRoC, or a world file with an imu: section)");
      // f_c = R_c_b f_b; the filter takes the IMU at the camera (no lever arm).
      o.R_c_b = info.T_b_c.rotation().transpose();
      o.gravity_w = info.gravity_w;
    }
    o.seed = config.seeds.filter;
    try {
      slam_ = std::make_unique<EkfSlam>(
          o, info.sensor.camera,
          std::shared_ptr<const EkfOutlierRejection>(
              CreateEkfOutlierRejection(rejection_type_, config.estimator.ekf.rejection_options)));
    } catch (const std::invalid_argument& e) {
      throw InputError("estimator.ekf", 0, e.what());
    }
  }

  void Initialize(const SE3& T_w_c0) override { slam_->Initialize(T_w_c0); }

  EstimatorStep Step(const SourceFrame& frame) override {
    const EkfStepSummary s = slam_->Step(frame.measurements, frame.T_w_c_true);
    EstimatorStep out;
    out.T_w_c = s.T_w_c;
    // Tracking is lost when nothing measured the camera on a frame after the first.
    out.failed = !s.first_frame && (s.update_failed || s.low_innovation_inliers + s.rescued == 0);
    out.ms = s.total_ms;
    features_ = s.features_in_state;
    CsvRow& r = out.columns;
    r.Add("step", s.step)
        .Add("first_frame", s.first_frame)
        .Add("prediction", s.prediction)
        .Add("rejection", s.rejection)
        .Add("predicted_visible", s.predicted_visible)
        .Add("matched", s.matched)
        .Add("compatible", s.compatible)
        .Add("hypotheses", s.hypotheses)
        .Add("models", s.models)
        .Add("inliers", s.low_innovation_inliers)
        .Add("rescued", s.rescued)
        .Add("rejected", s.rejected)
        .Add("inlier_ratio", s.inlier_ratio)
        .Add("rejection_success", s.rejection_success)
        .Add("degeneracy", s.degeneracy)
        .Add("update_failed", s.update_failed)
        .Add("features_in_state", s.features_in_state)
        .Add("inverse_depth_features", s.inverse_depth_features)
        .Add("xyz_features", s.xyz_features)
        .Add("state_size", s.state_size)
        .Add("new_features", s.new_features)
        .Add("deleted_features", s.deleted_features)
        .Add("converted_features", s.converted_features)
        .Add("nees", s.nees)
        .Add("position_error", s.position_error)
        .Add("orientation_error", s.orientation_error);
    out.timings.Add("predict_ms", s.predict_ms)
        .Add("search_ms", s.search_ms)
        .Add("ransac_ms", s.ransac_ms)
        .Add("update_ms", s.update_ms)
        .Add("rescue_ms", s.rescue_ms)
        .Add("map_ms", s.map_ms);
    return out;
  }

  Trajectory FinalTrajectory() const override { return slam_->trajectory(); }

  // The features in the state at the end (with delete_out_of_view, those in
  // view), inverse-depth ones of positive depth as their point.
  void WriteMap(const std::string& path) const override {
    const EkfSlamState& state = slam_->state();
    std::vector<std::pair<Eigen::Vector3d, int>> points;
    for (const EkfFeature& f : state.features()) {
      const double* y = state.x().data() + f.offset;
      if (f.inverse_depth() && !(y[5] > 0)) continue;
      points.emplace_back(f.inverse_depth() ? InverseDepthToPoint(y)
                                            : Eigen::Vector3d(y[0], y[1], y[2]),
                          f.num_measured);
    }
    WritePointsPly(points, "num_measured", path);
  }
  void AddManifest(RunOutputs* outputs) const override {
    outputs->SetManifestField("rejection", ToString(rejection_type_));
    outputs->SetManifestField("motion_model", ToString(slam_->options().motion_model));
  }
  std::string ProgressStatus() const override { return Format("features %.0f", features_); }

 private:
  EkfOutlierRejectionType rejection_type_;
  std::unique_ptr<EkfSlam> slam_;
  int features_ = 0;
};

// ------------------------------------------------------------ RGB-D graph SLAM

class RgbdGraphEstimator : public RunEstimator {
 public:
  RgbdGraphEstimator(const ExperimentConfig& config, const SourceInfo& info) {
    // The config checked the sensor (config.cc); the source gives its camera.
    if (!info.calibration.rgbd)
      throw InputError("dataset", 0, "rgbd_graph needs an RGB-D camera; " + info.name + " has none");
    std::shared_ptr<const Vocabulary> vocabulary;
    const std::string& path = config.estimator.rgbd_graph.vocabulary;
    if (!path.empty()) vocabulary = std::make_shared<const Vocabulary>(Vocabulary::Load(path));
    RgbdGraphSlamOptions o = config.estimator.rgbd_graph.slam;
    o.frontend.sensor = SensorKind::kRgbd;
    try {
      slam_ = std::make_unique<RgbdGraphSlam>(o, info.calibration, vocabulary);
    } catch (const std::invalid_argument& e) {
      throw InputError("estimator.rgbd_graph", 0, e.what());
    }
    has_vocabulary_ = vocabulary != nullptr;
  }

  SourceOutput input() const override { return SourceOutput::kImages; }
  void Initialize(const SE3& T_w_c0) override { slam_->SetInitialPose(T_w_c0); }

  EstimatorStep Step(const SourceFrame& frame) override {
    if (!frame.image) throw std::logic_error("RgbdGraphEstimator: the source gave no image");
    const RgbdSlamStep s = slam_->Process(*frame.image);
    kept_.push_back(!s.skipped);
    EstimatorStep out;
    out.T_w_c = s.T_w_c;
    out.failed = s.failed;
    out.skipped = s.skipped;
    out.features = s.features;
    out.ms = s.ms.total;
    CsvRow& r = out.columns;
    r.Add("node", s.node)
        .Add("failure", s.failure_reason)
        .Add("reanchored", s.reanchored)
        .Add("fallback_matching", s.fallback_matching)
        .Add("dense_refined", s.dense_refined)
        .Add("with_depth", s.with_depth)
        .Add("matches", s.matches)
        .Add("inliers", s.inliers)
        .Add("inlier_ratio", s.inlier_ratio)
        .Add("loop_candidates", s.loop_candidates)
        .Add("local_edges", s.local_edges)
        .Add("loop_closures", s.loop_closures)
        .Add("neighbourhood_loops", s.neighbourhood_loops)
        .Add("vocabulary_loops", s.vocabulary_loops)
        .Add("optimized", s.optimized)
        .Add("optimization_iterations", s.optimization.iterations)
        .Add("optimization_final_cost", s.optimization.final_cost);
    const RgbdSlamTimings& t = s.ms;
    out.timings.Add("shi_tomasi_ms", t.shi_tomasi)
        .Add("optical_flow_ms", t.optical_flow)
        .Add("descriptor_ms", t.descriptor)
        .Add("matching_ms", t.matching)
        .Add("depth_ms", t.depth)
        .Add("ransac_ms", t.ransac)
        .Add("dense_ms", t.dense)
        .Add("loop_ms", t.loop)
        .Add("pose_graph_ms", t.pose_graph)
        .Add("map_ms", t.map);
    return out;
  }

  void Finish() override { slam_->Finish(); }

  // The graph's estimate of the frames that were not skipped.
  Trajectory FinalTrajectory() const override {
    const Trajectory all = slam_->EstimatedTrajectory();
    Trajectory kept;
    for (size_t i = 0; i < all.size() && i < kept_.size(); ++i)
      if (kept_[i]) kept.push_back(all[i]);
    return kept;
  }
  void WriteMap(const std::string& path) const override { slam_->BuildMap().WritePly(path); }
  void AddManifest(RunOutputs* outputs) const override {
    outputs->SetManifestField("vocabulary_loops", has_vocabulary_);
  }
  std::string ProgressStatus() const override {
    const RgbdSlamStats s = slam_->Stats();
    return Format("nodes %.0f  loops %.0f", s.nodes, s.loop_closures);
  }

 private:
  std::unique_ptr<RgbdGraphSlam> slam_;
  std::vector<bool> kept_;  // per Process call: not skipped
  bool has_vocabulary_ = false;
};

}  // namespace

SourceOutput EstimatorInput(const ExperimentConfig& config) {
  return config.estimator.kind == EstimatorKind::kRgbdGraph ? SourceOutput::kImages
                                                            : SourceOutput::kMeasurements;
}

std::unique_ptr<RunEstimator> CreateEstimator(const ExperimentConfig& config,
                                              const SourceInfo& info) {
  switch (config.estimator.kind) {
    case EstimatorKind::kFastSlam: return std::make_unique<FastSlamEstimator>(config, info);
    case EstimatorKind::kEkf1Point: return std::make_unique<EkfEstimator>(config, info);
    case EstimatorKind::kRgbdGraph: return std::make_unique<RgbdGraphEstimator>(config, info);
  }
  throw std::logic_error("CreateEstimator: unknown estimator kind");
}

}  // namespace rsslam
