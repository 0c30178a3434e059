// RANSAC proposals (issue 5, item 5): the RS-SLAM contribution (Lee,
// Fraundorfer, Pollefeys, IROS 2011, sec. III): the particle's pose is drawn
// from the mixture of RANSAC hypotheses (first and second RANSAC,
// hypothesis_engine.h / ransac.h), each a Gaussian with the covariance the
// image noise gives it, composed with the particle's previous pose.
//
//  rs_mono_5pt(_single)    5-point on the bearings tracked from the previous
//                          frame; |t| per particle (monocular_scale.h).
//  rs_stereo_3pt(_single)  3-point on stereo-triangulated points: metric.
//  p3p_map                 P3P RANSAC of the frame's pixels against the
//                          particle's own map, per particle in Sample().
// `_single` keeps the best hypothesis only (the paper's ablation).
//
// Degenerate frames (item 6) never sample a garbage model: too few matches
// or no supported model -> the constant-velocity prediction with the
// covariance widened by degenerate_inflation; no parallax (the engine's
// kLowParallax: standstill when the rotation is below standstill_rotation_deg,
// else pure rotation) -> the rotation-only hypotheses. A pure rotation takes
// the translation the particle's velocity predicts, sampled with a std of
// max(standstill_sigma_translation, half that translation); a standstill
// does not move (std standstill_sigma_translation) and its samples set the
// particle's velocity to zero; before the map has depths, the next moving
// frame then takes the first-step scale (monocular_scale.h), not the last
// speed. At 1 px noise
// a slow forward motion (a few cm a frame, points metres away) can have no
// more parallax than noise and be labelled pure_rotation too: then the
// translation comes from the motion model, the rotation from the images.
// Before the first translation sets a monocular map's unit, a frame whose
// parallax cannot triangulate is held ("initialising",
// init_min_parallax_sigmas).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rsslam/proposals/hypothesis_engine.h"
#include "rsslam/proposals/monocular_scale.h"
#include "rsslam/proposals/motion_proposals.h"
#include "rsslam/proposals/stereo_two_view.h"

namespace rsslam {

struct RansacProposalOptions {
  RelativePoseEngineOptions mono;  // 5-point engine
  RansacOptions stereo;            // 3-point
  // rs_stereo_3pt*: each hypothesis the mixture uses is refined on its
  // inliers by the two-view maximum likelihood (stereo_two_view.h: the
  // points as parameters, both frames' pixels with the frame's noise
  // model), which replaces its pose and covariance; false: the 3-point
  // estimator's own refinement (the forward reprojection of the previous
  // frame's points), short by about the disparity noise squared.
  bool stereo_two_view = true;
  StereoTwoViewOptions two_view;
  RansacOptions p3p;               // per particle, against its map
  MonocularScaleOptions scale;
  bool multi_hypothesis = true;    // false: the best hypothesis only (`_single`)
  // Hypothesis covariances are multiplied by this (variance), and floored
  // per axis: the first-order covariance ignores the map's own error.
  double covariance_scale = 1.0;
  double min_sigma_translation = 0.002;  // m (mono: relative to the scale, times 1 m)
  double min_sigma_rotation = 0.0005;    // rad
  // Degenerate frames.
  int min_correspondences = 8;
  ConstantVelocityOptions fallback;  // too few matches / no model
  double degenerate_inflation = 4.0;  // std multiplier of the fallback
  // No parallax: mono's thresholds (2.5 and 4.5 noise sigmas, the noise
  // measured on each pair by default); the proposal's own check, with a
  // rotation-only model, uses the same thresholds.
  // ... and that re-check (not the engine's own rule) calls a frame
  // rotation-only only if Torr's GRIC over the essential matrix's inliers
  // prefers the rotation too (EssentialAgainstRotationGric). Without this
  // the rotation-only fit labelled a 7.5 cm a frame sideways start (points
  // 2-15 m away, 1 px) standstill on most frames: `rsslam bench proposals`,
  // rs_mono_5pt at 10% mismatches, 1.11% of the path (seed 7 3.17%), 0.30%
  // with it (0.32% with the standstill that stops, 5567270).
  bool pure_rotation_gric = true;
  double standstill_rotation_deg = 0.15;  // no-parallax rotation below this: standstill
  double standstill_sigma_translation = 0.005;  // m per frame, zero-motion hypotheses
  // Monocular initialisation, as PTAM's and ORB-SLAM's initialisers wait for
  // parallax. The first translation takes the first baseline
  // (scale.initial_baseline) and so sets the map's unit. It is committed only
  // on a frame pair whose best hypothesis's inliers have a median
  // rotation-compensated parallax of at least this many image-noise sigmas
  // (the configured pixel_sigma); 4 = 1 / scale.max_relative_depth_sigma, so
  // half the points triangulated from the pair have depths the next frame's
  // scale can use. Before, each frame of a hovering camera whose flow was
  // above the noise but too small to triangulate took the first baseline
  // again: EuRoC V1_01's first 95 frames (within 2 mm), rs_mono_5pt moved
  // 3.3-10.4 cm (5 seeds).
  // - A frame with less is held (degeneracy "initialising",
  //   Proposal::HoldsFrame): the filter keeps its previous frame, so a slow
  //   start gathers parallax against it. The first step then takes one
  //   baseline per frame interval it spans, with the spread
  //   scale.min_relative_sigma when it spans held frames.
  // - A standstill is stepped (rotation kept, no translation). Held too, the
  //   hovering camera's tracks gathered 0.67 degrees of false parallax against
  //   frame 0 by frame 78 (1.3 mm by the ground truth) and took 78 baselines.
  // - Standstills and pure rotations before the unit is set do not
  //   translate beyond the floor (min_sigma_translation in the unit the
  //   first baseline will set); they and lost frames leave no translation
  //   velocity.
  // 0: the first pair with parallax initialises, as before.
  double init_min_parallax_sigmas = 4.0;
  // p3p_map: a landmark counts with a relative depth std below this.
  double p3p_max_relative_depth_sigma = 0.2;
  // rs_mono_5pt* and rs_stereo_3pt*: the hypotheses' mixture is the prior
  // of FastSLAM 2.0's update by the particle's own landmarks
  // (motion_proposals.h, UpdatePoseWithLandmarks), and the pose is drawn
  // from the posterior mixture. The hypotheses come from two frames; the
  // update brings in the map the particle has built over many. It updates
  // whatever Density would sample: the degenerate frames' fallback and
  // rotation-only mixtures too (there the map gives the translation).
  bool map_update = false;
  PoseUpdateOptions pose_update;

  RansacProposalOptions();  // sets per-engine defaults (e.g. threshold, max iterations)
  bool IsValid(std::string* error) const;
};

// The per-frame figures of a RANSAC proposal, beyond ProposalStats.
struct RansacProposalReport {
  RansacReport ransac;  // the engine's own report
  ProposalDegeneracy degeneracy = ProposalDegeneracy::kNone;
  int correspondences = 0;
  int hypotheses_used = 0;  // in the mixture sampled
};

// Monocular 5-point proposal.
class RsMono5ptProposal : public Proposal {
 public:
  explicit RsMono5ptProposal(const RansacProposalOptions& options);
  std::string name() const override;
  void Prepare(const ProposalContext& context) override;
  std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& particle) const override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override;
  const RansacProposalReport& report() const { return report_; }
  // The hypotheses of the last Prepare (camera 1 = previous frame).
  const RansacResult<RelativePose>& hypotheses() const { return result_; }
  // The mixture Sample draws from for `particle` (with map_update, the
  // hypotheses' mixture updated by its landmarks), and the best hypothesis's scale.
  SE3GaussianMixture Density(const Particle& particle, ScaleEstimate* scale = nullptr) const;
  // The hypotheses' mixture alone, composed with the particle's pose.
  SE3GaussianMixture HypothesisDensity(const Particle& particle, ScaleEstimate* scale = nullptr) const;
  bool HoldsFrame() const override { return hold_; }
  // The map's unit has been set (init_min_parallax_sigmas).
  bool initialised() const { return initialised_; }

 private:
  // Before the unit is set: initialise on this pair, or hold the frame.
  void InitialiseOrHold(const std::vector<Eigen::Vector3d>& f1, const std::vector<Eigen::Vector3d>& f2);

  RansacProposalOptions options_;
  ProposalContext context_;
  RansacResult<RelativePose> result_;
  ScaleRays scale_rays_;  // of the hypotheses used
  MonocularScaleOptions scale_options_;  // sigma_angle of this frame
  RansacProposalReport report_;
  bool initialised_ = false;
  bool hold_ = false;    // this frame (HoldsFrame)
  int held_frames_ = 0;  // held since the filter last stepped a frame
  int last_step_ = -1;
};

// Stereo 3-point proposal.
class RsStereo3ptProposal : public Proposal {
 public:
  explicit RsStereo3ptProposal(const RansacProposalOptions& options);
  std::string name() const override;
  void Prepare(const ProposalContext& context) override;
  std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& particle) const override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override;
  const RansacProposalReport& report() const { return report_; }
  const RansacResult<SE3>& hypotheses() const { return result_; }
  // As RsMono5ptProposal's.
  SE3GaussianMixture Density(const Particle& particle) const;
  SE3GaussianMixture HypothesisDensity(const Particle& particle) const;

 private:
  RansacProposalOptions options_;
  ProposalContext context_;
  RansacResult<SE3> result_;
  RansacProposalReport report_;
};

// P3P against each particle's own map.
class P3PMapProposal : public Proposal {
 public:
  explicit P3PMapProposal(const RansacProposalOptions& options);
  std::string name() const override { return "p3p_map"; }
  void Prepare(const ProposalContext& context) override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override;
  // The mixture for `particle`: RANSAC seeded by `seed`, run on its map.
  // *degeneracy, if given, says whether the fallback was used.
  SE3GaussianMixture Density(const Particle& particle, uint64_t seed,
                             ProposalDegeneracy* degeneracy = nullptr) const;

 private:
  RansacProposalOptions options_;
  ProposalContext context_;
  ProposalStats stats_;
};

}  // namespace rsslam
