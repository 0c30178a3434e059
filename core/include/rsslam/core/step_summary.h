// What one FastSlam::Step() did (STYLE.md rule 5: returned by value; one row
// of steps.csv).
#pragma once

#include <string>

#include <limits>

#include "rsslam/core/se3.h"

namespace rsslam {

struct StepSummary {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  int step = 0;           // index of the Step() call
  int frame_index = 0;
  double timestamp = 0;   // s
  bool first_frame = false;  // the frame that defined the world: no sampling, no weighting
  int num_particles = 0;
  int num_features = 0;

  // Weights: ESS of the normalised weights of this step, before resampling.
  double ess = 0;
  double ess_ratio = 0;  // ess / num_particles
  bool resampled = false;

  // Proposal.
  int num_hypotheses = 0;
  double inlier_ratio = 0;
  double noise_px = kNaN;  // ProposalStats::noise_px
  // Why the proposal found this frame degenerate (standstill, pure rotation,
  // too few matches, ...); empty when it was not (ProposalStats::degeneracy).
  std::string degeneracy;
  // Tracking: "ok"; "lost" when the proposal found no motion (too few
  // matches or too low an inlier ratio: the particles move by its fallback
  // motion model); "reinitialised" on the first good frame after lost ones:
  // tracking resumes from the pose the motion model reached, new tracks
  // making new landmarks beside the old ones. There is no relocalisation
  // against the old map yet (that needs the vocabulary tree, issue 7).
  std::string tracking = "ok";

  // Landmarks of the best particle this step.
  int best_particle = 0;
  int landmarks = 0;     // in its map
  int associated = 0;    // features matched to an existing landmark and accepted
  int gated = 0;         // features matched but rejected by the gate (outliers)
  int new_landmarks = 0;
  int deleted_landmarks = 0;
  double mean_landmarks = 0;  // over all particles

  // Estimates, before resampling.
  SE3 T_w_c_mean;  // weighted mean (AveragePoses)
  SE3 T_w_c_best;  // the highest-weight particle

  // Consistency, when the ground truth pose was given: NEES of the mean pose
  // against the weighted particle covariance, e^T Sigma^-1 e with
  // e = Log(T_mean^-1 T_true) (6 dof), and the position error.
  bool has_ground_truth = false;
  double nees = kNaN;
  double position_error = kNaN;  // m

  // Wall time, ms.
  double prepare_ms = 0;    // Proposal::Prepare, the association
  double particles_ms = 0;  // per-state work, sampling, landmark updates (parallel)
  double resample_ms = 0;   // weights, estimates, resampling, the deferred map writes
  double total_ms = 0;
  // Particles whose map and lists this step wrote: all of them, or, when the
  // writes were deferred (FastSlamOptions::defer_map_writes), those the
  // resampling kept; 1 on the first step (one map for all), 0 on a held frame.
  int map_writes = 0;
};

}  // namespace rsslam
