// The proposal distribution interface of FastSLAM (DESIGN.md "Main types";
// STYLE.md rule 3: a strategy behind a small interface, so adding one never
// edits the filter). Implementations live in proposals/ (issue 5) and in
// tests/.
//
// Per frame, the filter calls Prepare() once (serially), then
// PrepareParticle() once per distinct particle state and Sample() once per
// particle, possibly from several threads at once: both are const and must
// not modify shared state. All randomness must come from the rng handed
// in (counter-based, one stream per particle and step), so results do not
// depend on thread scheduling.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/measurement_models.h"
#include "rsslam/core/particle.h"
#include "rsslam/core/rng.h"
#include "rsslam/core/se3.h"

namespace rsslam {

struct ProposalContext {
  const FrameMeasurements* frame = nullptr;           // this frame (non-owning, never null)
  const FrameMeasurements* previous_frame = nullptr;  // the last frame stepped, never null
  double dt = 0;                                      // s, frame->timestamp - previous
  int step = 0;                                       // index of this Step() call
  uint64_t seed = 0;  // the filter seed: CounterRng(seed, step, 0, RngStream::kProposalPrepare)
  const SensorModel* sensor = nullptr;
  // The particle with the highest weight after the previous step (before its
  // resampling) and the weighted-mean pose then; non-owning.
  const Particle* best_particle = nullptr;
  SE3 T_w_c_mean_previous;
  // Per feature of *frame, the landmark id the filter updates with it: the
  // track id, or the old landmark loop closure re-associated it with
  // (FastSlam::Reassociate). Null: the track ids.
  const std::vector<int64_t>* landmark_ids = nullptr;
};

// The landmark id of feature k of context.frame (see landmark_ids).
inline int64_t LandmarkIdOf(const ProposalContext& context, size_t k) {
  return context.landmark_ids ? (*context.landmark_ids)[k] : context.frame->features[k].track_id;
}

// What a proposal computes from a particle's state alone before it draws
// (RS-SLAM: the hypotheses composed with the particle's pose, each scaled by
// its own map). Resampled copies of one particle share their state until the
// next step moves them, and with RS-SLAM's sharp weights a hundred particles
// are copies of five to seven after each resampling (steps.csv
// distinct_poses): FastSlam asks for it once per distinct state.
class ParticleDensity {
 public:
  virtual ~ParticleDensity() = default;
};

struct ParticleView {
  int index = 0;
  const Particle* particle = nullptr;  // the particle's state at the previous frame, non-owning
  // In Sample(): what PrepareParticle() returned for this state, or nullptr
  // (then Sample does that work itself). Non-owning.
  const ParticleDensity* density = nullptr;
};

struct PoseSample {
  SE3 T_w_c;
  // log density of T_w_c under the proposal (w.r.t. the right-perturbation
  // tangent measure at T_w_c); used by the `importance` weighting.
  double log_q = 0;
  // log of the motion prior p(T_w_c | previous pose, velocity) when the
  // proposal knows it (e.g. it samples from the motion model); otherwise the
  // filter evaluates its own constant-velocity prior.
  std::optional<double> log_prior;
  // The particle's new velocity; default: Log(T_prev^-1 T_w_c) / dt.
  std::optional<Vector6d> velocity;
};

// Per-frame figures a proposal reports for the StepSummary.
struct ProposalStats {
  int num_hypotheses = 0;
  double inlier_ratio = 0;  // of the best hypothesis; 0 when not applicable
  // The image noise (px) measured on the frame pair (rs_mono_5pt with
  // ransac.mono.measure_noise, from at least kMinNoiseInliers inliers); NaN
  // when nothing was measured (the configured sigma was used, or no model).
  double noise_px = std::numeric_limits<double>::quiet_NaN();
  // Why the frame was degenerate for this proposal ("" when it was not):
  // the proposal's own name, e.g. "standstill", "too_few_matches".
  std::string degeneracy;
};

class Proposal {
 public:
  virtual ~Proposal() = default;
  virtual std::string name() const = 0;
  // Once per frame, before any Sample(): expensive shared work (RANSAC).
  virtual void Prepare(const ProposalContext& context) = 0;
  // Optional, after Prepare: the state-only part of Sample() for this
  // particle, handed to the Sample() of every particle with the same state
  // (ParticleView::density). It must depend on the particle's state only,
  // not on its index, and hold values, not pointers into the particle (the
  // filter updates that particle while its copies sample). nullptr (the
  // default): Sample() does all the work.
  virtual std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& particle) const {
    (void)particle;
    return nullptr;
  }
  // One pose for one particle.
  virtual PoseSample Sample(const ParticleView& particle, CounterRng& rng) const = 0;
  virtual ProposalStats stats() const { return {}; }
  // After Prepare: this frame is not measured yet (a monocular start waiting
  // for parallax). The filter then keeps the particles, their maps and the
  // previous frame as they are and gives the last pose again, so the next
  // frame is paired with the same earlier one.
  virtual bool HoldsFrame() const { return false; }
};

}  // namespace rsslam
