// Loop closure inside FastSLAM (RS-SLAM, Lee et al. IROS 2011): no pose
// graph, no bundle adjustment. A vocabulary-tree loop detection, verified by
// RANSAC (vocab/loop_detector.h), re-associates the features of the current
// frame with the landmarks their inlier matches in the old frame observed.
// From then on those features update the old landmarks in every particle;
// particles whose pose agrees with their own old map gain weight, and
// resampling carries the correction (FastSLAM's loop closing, Montemerlo et
// al. 2002).
//
// Re-association alone barely moves the filter: after a lap every particle
// descends from the same few ancestors and shares their drift, so no
// particle sits where the old map says (fastslam_loop.sweep.yaml, 10 rooms:
// median ATE 9.2 against 10.8 cm, end error 38 against 44 cm). So, in
// RS-SLAM's spirit of sampling particles from RANSAC hypotheses, on a frame
// with a closure each particle is drawn from a 3-point RANSAC pose of the
// frame's stereo points against its own copies of the old landmarks
// (LoopClosureProposal; mode relocalise): the correction is sampled, and the
// likelihood still weighs it against the whole map (median ATE 6.6 cm, end
// error 2.4 cm, lower ATE in 10 of 10 rooms).
//
// Particle depletion at a closure: the re-observed old landmarks make one
// particle dominate (measured: 6-14 distinct poses of 50 before the first
// closure, 1-2 after; about 10 on average on the first lap, 4.5 on the
// closing one). The framework does not add particles: the next frame's
// proposal spreads them again, resampling is adaptive on ESS/N, and the
// robust likelihood caps each measurement so a few strong old-landmark
// residuals cannot zero the other particles. steps.csv reports the
// diversity (distinct poses, position spread) before and after each closure.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/proposal.h"
#include "rsslam/proposals/ransac.h"
#include "rsslam/vocab/loop_detector.h"

namespace rsslam {

// What a verified loop does: nothing (no detection at all), re-associate
// the old landmarks, or re-associate and sample the particles from their
// alignment with them (stereo / RGB-D; mono re-associates only).
enum class LoopClosureMode { kOff, kReassociate, kRelocalise };
const char* ToString(LoopClosureMode mode);  // "off", "reassociate", "relocalise"
// Throws std::invalid_argument listing the names.
LoopClosureMode LoopClosureModeFromString(const std::string& name);

struct FastSlamLoopClosureOptions {
  LoopClosureMode mode = LoopClosureMode::kOff;
  bool enabled() const { return mode != LoopClosureMode::kOff; }
  LoopDetectorOptions detector;
  // A verified loop re-associates only when this many of its inliers map to
  // old landmarks still in the best particle's map.
  int min_reassociated = 10;
  // Relocalisation: stereo 3-point RANSAC of the frame's points against the
  // particle's old landmarks, inliers by reprojection into both cameras (as
  // the stereo proposal), refined; it needs min_aligned inliers.
  RansacOptions alignment = DefaultAlignment();
  int min_aligned = 8;
  // Floor of the sampled pose's std per axis: m (translation), rad (rotation).
  double min_std_m = 0.002, min_std_rad = 0.0005;
  // An alignment whose position std (RMS over the axes) exceeds this is not
  // sampled from: the pose is left to the inner proposal (the loop still
  // re-associates). 11-19 anchors gave a std of 0.2-0.6 m in rendered
  // rooms, and every particle drawn from it jumps by about that much. The
  // std is the alignment's own: alignment.sigma_px on each of (uL, uR, v),
  // independent, and the landmarks taken as exact.
  double max_std_m = 0.05;

  // The loop detector's verification RANSAC, with fewer iterations: it runs
  // once per particle on inliers that verification already found.
  static RansacOptions DefaultAlignment() {
    RansacOptions r = LoopDetectorOptions::DefaultRansac();
    r.max_iterations = 200;
    return r;
  }

  bool IsValid(std::string* error) const;
};

// The particles' spread, for the diversity report.
struct ParticleDiversity {
  double ess_ratio = 1;        // ESS / N of the current weights
  double position_std_m = 0;   // weighted std of the particle positions (sqrt of the trace)
  int distinct_poses = 0;      // particles with distinct poses (resampled copies count once)
};
ParticleDiversity MeasureDiversity(const FastSlam& slam);

// One frame of loop closure.
struct LoopClosureStep {
  LoopResult detection;         // the detector's result for this frame
  bool closed = false;          // old landmarks were handed to the filter
  int reassociated = 0;         // features now mapped to old landmarks
  int64_t match_frame = -1;     // frame index of the old frame (when closed)
  ParticleDiversity before;     // when closed: before this frame's filter step
};

// Decorates the run's proposal. On a frame for which SetAnchors handed in
// (track, old landmark) pairs, each particle is drawn from N(T, S): T the
// stereo 3-point RANSAC pose (proposals/estimators.h) of the frame's stereo
// points of those tracks against the particle's own landmark means, refined
// on its inliers, S its first-order covariance from the pixel noise (right
// perturbation, as SE3GaussianMixture). A particle with too few inliers, and
// every other frame, uses the inner proposal. Stereo only (RGB-D and mono
// features have no (uL, uR, v) measurement): elsewhere it re-associates only.
class LoopClosureProposal : public Proposal {
 public:
  LoopClosureProposal(std::shared_ptr<Proposal> inner, const StereoRig& rig,
                      const FastSlamLoopClosureOptions& options);
  std::string name() const override { return inner_->name(); }
  void Prepare(const ProposalContext& context) override;
  // The inner proposal's, unless this frame aligns to loop anchors (a RANSAC
  // on each particle's own stream); a particle whose alignment then fails
  // falls back to the inner Sample, which does its own work.
  std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& particle) const override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override { return inner_->stats(); }
  bool HoldsFrame() const override { return inner_->HoldsFrame(); }

  // For the next Prepare() only.
  void SetAnchors(std::vector<std::pair<int64_t, int64_t>> track_landmark);

 private:
  struct Anchor {
    Eigen::Vector3d p_c;  // stereo point in the camera
    Eigen::Vector3d z;    // (u_left, u_right, v), px
    int64_t landmark;
  };
  std::shared_ptr<Proposal> inner_;
  StereoRig rig_;
  FastSlamLoopClosureOptions options_;
  std::vector<std::pair<int64_t, int64_t>> pending_;
  std::vector<Anchor> anchors_;  // this frame's
};

class FastSlamLoopClosure {
 public:
  // `vocabulary` not null; `rig` as for LoopDetector (baseline 0: mono).
  // std::invalid_argument for invalid options.
  FastSlamLoopClosure(std::shared_ptr<const Vocabulary> vocabulary, const StereoRig& rig,
                      const FastSlamLoopClosureOptions& options);

  // Before `slam` steps `frame`: queries the database with the frame's
  // features (`descriptors`: the frontend's rows, Feature::descriptor_row
  // indexes them; binary ORB or float SIFT) and adds the frame to it. On a
  // verified loop, re-associates each inlier's track with the landmark its
  // old feature's track updates and, with `proposal`, hands the pairs to it
  // for this frame's sampling.
  LoopClosureStep Process(const FrameMeasurements& frame, const cv::Mat& descriptors,
                          FastSlam* slam, LoopClosureProposal* proposal = nullptr);

  int closures() const { return closures_; }

 private:
  FastSlamLoopClosureOptions options_;
  LoopDetector detector_;
  // Per frame in the database: the track id of each of its loop-frame rows.
  std::unordered_map<int64_t, std::vector<int64_t>> frame_tracks_;
  int closures_ = 0;
};

}  // namespace rsslam
