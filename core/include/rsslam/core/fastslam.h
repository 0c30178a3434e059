// FastSLAM 1.0 (Montemerlo, Thrun, Koller, Wegbreit, AAAI 2002) over a
// pluggable proposal (proposal.h): per-particle landmark EKFs on a persistent
// copy-on-write map, log-domain weights with a robust (gated and capped)
// likelihood, adaptive resampling, data association by frontend track id.
//
// Step(frame):
//  1. Proposal::Prepare(context), once.
//  2. For every particle, in parallel, with its own counter-based RNG
//     stream: sample a pose; for every feature, update the landmark with the
//     feature's track (EKF, Joseph form) or create it (stereo / RGB-D: from
//     the 3D point, in XYZ or, with far_points_inverse_depth, far points in
//     anchored inverse depth; mono: anchored inverse depth); accumulate the log
//     likelihood; count the recently seen landmarks predicted in view but not
//     observed, and delete those with a poor observation ratio.
//     A track no particle has seen is created once for all of them, as a
//     first sighting (particle.h), and enters a particle's map only when the
//     track is seen again or leaves the unobserved window: the results are
//     the same bits as creating it in every map at once.
//     What reads only a particle's state before the step (the proposal's
//     PrepareParticle, the map lookups) is done once for all resampled
//     copies of one state.
//  3. Normalise the weights (log-sum-exp), estimate (weighted mean, best
//     particle, NEES), resample when ESS / N is below the threshold.
//     With defer_map_writes, after a resampling step, step 2 only weighs
//     and counts, and the maps are written here, for the particles the
//     resampling keeps (all of them if it does not resample): the same bits.
// The output is bit-identical for any num_threads (the work of a particle
// depends only on that particle and its stream).
#pragma once

#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/landmark_map.h"
#include "rsslam/core/measurement_models.h"
#include "rsslam/core/particle.h"
#include "rsslam/core/proposal.h"
#include "rsslam/core/resampling.h"
#include "rsslam/core/step_summary.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

// How a particle's weight is updated each frame.
//  kLikelihood: w *= p(z | x, map)  (the RS-SLAM paper's choice: the
//               RANSAC proposal is treated as the motion model).
//  kImportance: w *= p(z | x, map) p(x | x_prev) / q(x)  (the correct
//               importance weight, with the proposal's log_q).
enum class Weighting { kLikelihood, kImportance };
const char* ToString(Weighting weighting);
Weighting WeightingFromString(const std::string& name);  // throws, listing the names

struct FastSlamOptions {
  int num_particles = 100;
  int num_threads = 1;  // particle updates run on this many threads (>= 1)
  uint64_t seed = 1;    // filter seed: all sampling and resampling draw from it
  Weighting weighting = Weighting::kLikelihood;
  ResamplingOptions resampling;  // systematic, when ESS / N < 0.5

  // Robust likelihood: a measurement's squared Mahalanobis distance counts at
  // most this much (chi-square 99.9% quantiles), and beyond it the landmark
  // is not updated: one outlier costs a particle a bounded factor. The 1-dof
  // cap bounds the epipolar weight only (epipolar_second_view).
  double gate_chi2_1dof = 10.83;  // mono second views (epipolar_second_view)
  double gate_chi2_2dof = 13.82;  // mono (u, v)
  double gate_chi2_3dof = 16.27;  // stereo (uL, uR, v), RGB-D (u, v, d)

  // Deletion by observation ratio: a landmark predicted in view at least
  // deletion_min_predicted times but observed in fewer than
  // deletion_min_ratio of them is removed from that particle.
  int deletion_min_predicted = 6;
  double deletion_min_ratio = 0.3;
  // Landmarks whose track was seen in the last active_window frames are the
  // ones checked for "predicted in view but not observed" (checking all M
  // would cost O(M) per particle and frame).
  int active_window = 10;
  // After a resampling step, the next step first only weighs every particle
  // and counts its landmarks, and writes the maps after resampling, for the
  // particles it keeps (their copies share them): RS-SLAM's peaked weights
  // keep 2 to 7 of 100. The same results (tested); on KITTI 01 (100
  // particles, rs_stereo_3pt) the CPU a frame fell from 54 to 40 ms. false:
  // every particle writes its map as it is weighed.
  bool defer_map_writes = true;
  // Resampled copies of one particle that no step has moved since (the same
  // path, map, lists and pose) share the work that reads only that state:
  // the proposal's PrepareParticle and the map lookups. The same results
  // (tested); false: every particle does its own.
  bool share_state_work = true;

  // Monocular initialisation (Civera et al. 2008, sec. III-C): inverse depth
  // rho0 +- sigma_rho (1/m), converted to XYZ when the linearity index falls
  // below linearity_threshold (their 10%).
  double inverse_depth_rho0 = 0.1;
  double inverse_depth_sigma = 0.5;
  double linearity_threshold = 0.1;
  // A monocular landmark's first update (its second view) is an iterated
  // EKF started at the depth triangulated from its two rays
  // (measurement_models.h UpdateInverseDepthAtSecondView); false: one EKF
  // step linearised at the prior depth. rs_mono_5pt, KITTI 06, ATE Sim3,
  // median of 5 seeds: 0.21 m against 0.86 m.
  bool iterated_first_update = true;
  // A monocular landmark's second view weighs its particle by the distance
  // to the epipolar line alone (1 dof, measurement_models.h
  // EpipolarDistanceOf): its prior depth (rho0 +- sigma_rho) is a setting,
  // not a measurement, and through the full 2-dof likelihood it favoured
  // the particles whose steps fit it. Whether the landmark is updated is
  // still the iterated update's test (gate_chi2_2dof, the prior in it);
  // only with iterated_first_update. false: the update's own statistics
  // (2 dof). rs_mono_5pt, ATE Sim(3): see the README.
  bool epipolar_second_view = true;
  // Stereo and RGB-D points whose first measurement has a linearity index of
  // at least linearity_threshold start in inverse depth instead of XYZ (far
  // points: Paz, Pinies, Tardos, Neira, T-RO 2008). Off by default: on the
  // feature-level simulation (Gaussian pixel noise) it lowers FastSLAM 2.0's
  // ATE from 0.086 to 0.028 m, but on rendered stereo (the demo street, 5
  // seeds) the median ATE rises from 0.144 to 0.179 m (both measured with
  // the independent stereo noise; under shared_keypoint, whose depths are
  // far more certain, a KITTI point reaches the threshold only beyond about
  // 60 m instead of 7 m).
  bool far_points_inverse_depth = false;

  // Constant-velocity motion prior for the `importance` weighting (used when
  // the proposal does not return its own log_prior): the deviation from the
  // constant-velocity prediction, e = Log((T_prev Exp(v dt))^-1 T_w_c), is
  // N(0, diag(s_t^2 I, s_r^2 I) dt^2), s the std of the velocity change
  // between frames (m/s, rad/s); dt is floored at 1 ms.
  double motion_sigma_translation = 1.0;
  double motion_sigma_rotation = 0.5;

  bool IsValid(std::string* error) const;
};

class FastSlam {
 public:
  // Throws std::invalid_argument when the options or the sensor are invalid
  // or the proposal is null.
  FastSlam(const FastSlamOptions& options, const SensorModel& sensor,
           std::shared_ptr<Proposal> proposal);
  ~FastSlam();
  FastSlam(const FastSlam&) = delete;
  FastSlam& operator=(const FastSlam&) = delete;

  // Starting pose of every particle (default: identity), and optionally a
  // prior map all particles share (copied in O(1)). Call before the first
  // Step(); calling it later restarts the filter.
  void Initialize(const SE3& T_w_c0, const LandmarkMap& prior_map = LandmarkMap());

  // One frame. T_w_c_true, when given, is used only for the NEES and
  // position error in the summary. The first frame defines the world:
  // particles stay at the initial pose and only create landmarks.
  StepSummary Step(const FrameMeasurements& frame,
                   const std::optional<SE3>& T_w_c_true = std::nullopt);

  // Loop closure hands in the old landmark a new track re-observes: from now
  // on features of track_id map to landmark_id, and the landmark the new
  // track created (id == track_id) is dropped from every particle.
  void Reassociate(int64_t track_id, int64_t landmark_id);
  // The landmark id a track's features update.
  int64_t LandmarkIdOf(int64_t track_id) const;

  const std::vector<Particle>& particles() const { return particles_; }
  const FastSlamOptions& options() const { return options_; }
  int best_particle() const { return best_; }
  SE3 MeanPose() const;
  SE3 BestPose() const { return particles_[best_].T_w_c; }
  // The best particle's whole path, oldest first.
  Trajectory BestTrajectory() const;
  // The best particle's landmarks, its first sightings included (made and
  // inserted into a copy of its map: O(first sightings)). A copy: keep it
  // while using pointers from its Find.
  LandmarkMap BestMap() const { return MapOf(best_); }
  LandmarkMap MapOf(int particle) const;
  // Unique nodes and values over all particles' maps, and their bytes (first
  // sightings, in no map, not counted).
  LandmarkMap::MemoryUsage MapMemory() const;

 private:
  struct FrameAssociation;
  struct ParticleResult;
  struct StateLookups;
  class ThreadPool;
  // The first sighting a feature gives (the inputs of its landmark), or false
  // when it gives no landmark (no valid 3D point).
  bool SightingOf(const Feature& feature, const Eigen::Vector3d& z, const FrameMeasurements& frame,
                  FirstSighting* sighting) const;
  // The summary's estimates from the particles and their weights w (sum 1):
  // ESS, landmark counts, errors against the truth; with new_mean the best
  // particle and the mean pose are chosen anew (otherwise kept).
  // `landmarks`: each particle's count after the step (ParticleLandmarks).
  void Summarise(const std::vector<double>& w, const std::vector<int64_t>& landmarks, bool new_mean,
                 const std::optional<SE3>& T_w_c_true, StepSummary* summary);
  // A frame the proposal holds (Proposal::HoldsFrame): the last poses again.
  StepSummary HoldFrame(const FrameMeasurements& frame, const std::optional<SE3>& T_w_c_true,
                        std::chrono::steady_clock::time_point t0, StepSummary summary);
  // This step's first-sighting table and the association's view of it.
  void UpdateFirstSightings(const FrameMeasurements& frame, FrameAssociation* association);
  // Every particle that holds the first sighting of `id` gets its landmark in
  // its map, and the table drops it (loop closure).
  void MaterialiseFirstSighting(int64_t id);
  // Particle i's new pose from the proposal (its prior and proposal
  // densities into *result) and its path's new node. `density`: the
  // proposal's PrepareParticle() for the particle's state, or nullptr.
  void SamplePose(int i, const ProposalContext& context, const FrameMeasurements& frame, bool first,
                  const ParticleDensity* density, ParticleResult* result);
  // The frame's landmark updates at particle i's new pose: the likelihood and
  // the counts into *result, and with `write` the particle's new map and
  // lists. Without it (batch updates only) the particle keeps the last step's,
  // and result->landmarks is counted from what would be written.
  // `state`: LookUpState() of the particle's state before this step.
  void UpdateLandmarks(int i, const FrameMeasurements& frame, const FrameAssociation& association,
                       const StateLookups& state, bool write, ParticleResult* result);
  // What particle i's landmark update reads from its state (before
  // SamplePose extends its path): once for all copies of that state.
  void LookUpState(int i, const FrameAssociation& association, StateLookups* out) const;
  // Per particle, the first particle with the same state (resampled copies
  // of one particle that no step has moved since): PrepareParticle's unit.
  std::vector<int> FirstOfSameState() const;

  FastSlamOptions options_;
  SensorModel sensor_;
  std::shared_ptr<Proposal> proposal_;
  std::unique_ptr<ThreadPool> pool_;
  std::vector<Particle> particles_;
  std::unordered_map<int64_t, int64_t> track_to_landmark_;  // loop-closure aliases
  std::unordered_map<int64_t, int> last_seen_frame_;        // landmark id -> step last observed
  // The first sightings every particle holds (or deleted) after the last step.
  std::shared_ptr<const FirstSightings> first_sightings_;
  // The largest landmark id measured so far or in the prior map: a feature
  // with a larger id is new to every particle, so it becomes a first
  // sighting. Only a speed-up: a new smaller id is created in each map.
  int64_t max_landmark_id_ = std::numeric_limits<int64_t>::min();
  std::optional<FrameMeasurements> previous_frame_;
  SE3 T_w_c_initial_;
  SE3 T_w_c_mean_;
  int best_ = 0;
  int step_ = 0;
  int lost_frames_ = 0;  // consecutive frames whose proposal found no motion
  bool resampled_last_step_ = false;
};

// Writes the landmarks' world points (inverse-depth ones with rho > 0
// included) as an ASCII PLY with x, y, z and the observation count. Throws
// InputError when the file cannot be written.
void WriteLandmarksPly(const LandmarkMap& map, const std::string& path);

}  // namespace rsslam
