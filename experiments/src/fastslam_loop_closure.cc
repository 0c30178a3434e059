#include "rsslam/experiments/fastslam_loop_closure.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "rsslam/core/landmark.h"
#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/motion_proposals.h"

namespace rsslam {

const char* ToString(LoopClosureMode mode) {
  switch (mode) {
    case LoopClosureMode::kOff: return "off";
    case LoopClosureMode::kReassociate: return "reassociate";
    case LoopClosureMode::kRelocalise: return "relocalise";
  }
  return "unknown";
}

LoopClosureMode LoopClosureModeFromString(const std::string& name) {
  for (LoopClosureMode m :
       {LoopClosureMode::kOff, LoopClosureMode::kReassociate, LoopClosureMode::kRelocalise})
    if (name == ToString(m)) return m;
  throw std::invalid_argument("unknown loop closure mode '" + name +
                              "' (known: off, reassociate, relocalise)");
}

bool FastSlamLoopClosureOptions::IsValid(std::string* error) const {
  if (!detector.IsValid(error)) return false;
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (min_reassociated < 1) return fail("loop_closure.min_reassociated must be >= 1");
  if (!alignment.IsValid(error)) return false;
  if (min_aligned < 3) return fail("loop_closure.min_aligned must be >= 3");
  if (!(min_std_m > 0) || !(min_std_rad > 0))
    return fail("loop_closure.min_std_m and min_std_rad must be > 0");
  if (!(max_std_m >= min_std_m)) return fail("loop_closure.max_std_m must be >= min_std_m");
  return true;
}

ParticleDiversity MeasureDiversity(const FastSlam& slam) {
  const auto& particles = slam.particles();
  ParticleDiversity d;
  if (particles.empty()) return d;
  double max_log = -std::numeric_limits<double>::infinity();
  for (const Particle& p : particles) max_log = std::max(max_log, p.log_weight);
  std::vector<double> w(particles.size());
  double sum = 0;
  for (size_t i = 0; i < particles.size(); ++i)
    sum += w[i] = std::exp(particles[i].log_weight - max_log);
  double sum2 = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < particles.size(); ++i) {
    w[i] /= sum;
    sum2 += w[i] * w[i];
    mean += w[i] * particles[i].T_w_c.translation();
  }
  d.ess_ratio = 1.0 / sum2 / static_cast<double>(particles.size());
  double var = 0;
  for (size_t i = 0; i < particles.size(); ++i)
    var += w[i] * (particles[i].T_w_c.translation() - mean).squaredNorm();
  d.position_std_m = std::sqrt(var);
  std::set<std::tuple<double, double, double, double>> poses;
  for (const Particle& p : particles) {
    const Eigen::Vector3d t = p.T_w_c.translation();
    poses.emplace(t.x(), t.y(), t.z(), p.T_w_c.quaternion().w());
  }
  d.distinct_poses = static_cast<int>(poses.size());
  return d;
}

LoopClosureProposal::LoopClosureProposal(std::shared_ptr<Proposal> inner, const StereoRig& rig,
                                         const FastSlamLoopClosureOptions& options)
    : inner_(std::move(inner)), rig_(rig), options_(options) {
  if (!inner_) throw std::invalid_argument("LoopClosureProposal: no inner proposal");
}

void LoopClosureProposal::SetAnchors(std::vector<std::pair<int64_t, int64_t>> track_landmark) {
  pending_ = std::move(track_landmark);
}

void LoopClosureProposal::Prepare(const ProposalContext& context) {
  inner_->Prepare(context);
  anchors_.clear();
  if (pending_.empty()) return;
  std::unordered_map<int64_t, const Feature*> by_track;
  if (rig_.baseline > 0)
    for (const Feature& f : context.frame->features)
      if (f.p_c && f.HasStereo()) by_track[f.track_id] = &f;
  for (const auto& [track, landmark] : pending_) {
    const auto it = by_track.find(track);
    if (it == by_track.end()) continue;
    const Feature& f = *it->second;
    anchors_.push_back({*f.p_c, Eigen::Vector3d(f.uv.x(), f.u_right, f.uv.y()), landmark});
  }
  pending_.clear();
}

std::shared_ptr<const ParticleDensity> LoopClosureProposal::PrepareParticle(const ParticleView& view) const {
  if (static_cast<int>(anchors_.size()) >= options_.min_aligned) return nullptr;
  return inner_->PrepareParticle(view);
}

PoseSample LoopClosureProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  if (static_cast<int>(anchors_.size()) >= options_.min_aligned) {
    std::vector<Eigen::Vector3d> p_w, p_c, z;
    ParticleLandmarks landmarks(*view.particle);
    for (const Anchor& a : anchors_) {
      const Landmark* l = landmarks.Find(a.landmark);
      if (!l || (l->kind == LandmarkKind::kInverseDepth && !(l->x.z() > 0))) continue;
      p_w.push_back(l->PointWorld());
      p_c.push_back(a.p_c);
      z.push_back(a.z);
    }
    if (static_cast<int>(p_w.size()) >= options_.min_aligned) {
      // Rig 1 = the world (the particle's landmarks), rig 2 = this frame:
      // the model T_1_2 is T_w_c.
      const StereoThreePointEstimator estimator(&p_w, &p_c, &z, rig_);
      RansacOptions ro = options_.alignment;
      ro.seed = rng.NextU64();  // the particle's own stream: repeatable, any thread count
      const auto result = RunRansac(estimator, ro);
      if (result.report.success &&
          static_cast<int>(result.best().inliers.size()) >= options_.min_aligned &&
          result.best().covariance.rows() == 6 &&
          result.best().covariance.topLeftCorner<3, 3>().trace() <=
              3 * options_.max_std_m * options_.max_std_m) {
        Vector6d floor;
        floor << Eigen::Vector3d::Constant(options_.min_std_m),
            Eigen::Vector3d::Constant(options_.min_std_rad);
        SE3GaussianMixture q;
        q.Add(result.best().model, RegularizeCovariance(result.best().covariance, floor), 1.0);
        PoseSample out;
        out.T_w_c = q.Sample(rng);
        out.log_q = q.LogDensity(out.T_w_c);
        out.velocity = view.particle->velocity;  // the correction is no motion
        return out;
      }
    }
  }
  return inner_->Sample(view, rng);
}

FastSlamLoopClosure::FastSlamLoopClosure(std::shared_ptr<const Vocabulary> vocabulary,
                                         const StereoRig& rig,
                                         const FastSlamLoopClosureOptions& options)
    : options_(options), detector_(std::move(vocabulary), rig, options.detector) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
}

LoopClosureStep FastSlamLoopClosure::Process(const FrameMeasurements& frame,
                                             const cv::Mat& descriptors, FastSlam* slam,
                                             LoopClosureProposal* proposal) {
  LoopClosureStep out;
  const bool binary = descriptors.type() == CV_8U;
  if (!descriptors.empty() && !(binary ? descriptors.cols == 32 : descriptors.type() == CV_32F &&
                                                                     descriptors.cols == 128))
    throw std::invalid_argument("loop closure needs 32-byte binary or 128-float descriptors");
  LoopFrame lf;
  lf.frame_id = frame.frame_index;
  lf.descriptors = DescriptorSet(binary ? DescriptorType::kBinary256 : DescriptorType::kFloat128);
  std::vector<int64_t> tracks;
  const Eigen::Vector3d nan3 = Eigen::Vector3d::Constant(Feature::kNone);
  for (const Feature& f : frame.features) {
    if (f.descriptor_row < 0 || f.descriptor_row >= descriptors.rows) continue;
    lf.descriptors.AppendRow(descriptors.ptr(f.descriptor_row));
    lf.bearings.push_back(f.bearing);
    const bool stereo = f.p_c && f.HasStereo();
    lf.points_c.push_back(stereo ? *f.p_c : nan3);
    lf.stereo_z.push_back(stereo ? Eigen::Vector3d(f.uv.x(), f.u_right, f.uv.y()) : nan3);
    tracks.push_back(f.track_id);
  }
  out.detection = detector_.Process(lf);
  frame_tracks_[lf.frame_id] = std::move(tracks);
  if (!out.detection.detected()) return out;

  const auto old = frame_tracks_.find(out.detection.match_frame);
  if (old == frame_tracks_.end()) return out;
  const std::vector<int64_t>& now = frame_tracks_[lf.frame_id];
  const LandmarkMap& map = slam->BestMap();
  // One old landmark per current track, and none a current track already
  // updates (two features of a frame on one landmark).
  std::vector<std::pair<int64_t, int64_t>> pairs;  // (current track, old landmark)
  std::unordered_set<int64_t> used;
  for (int64_t track : now) used.insert(slam->LandmarkIdOf(track));
  for (const auto& [q, m] : out.detection.inlier_pairs) {
    if (q < 0 || m < 0 || static_cast<size_t>(q) >= now.size() ||
        static_cast<size_t>(m) >= old->second.size())
      continue;
    const int64_t landmark = slam->LandmarkIdOf(old->second[m]);
    // Skips tracks that never broke (their landmark is in `used`) and old
    // landmarks deleted since.
    if (!map.Contains(landmark) || !used.insert(landmark).second) continue;
    pairs.emplace_back(now[q], landmark);
  }
  if (static_cast<int>(pairs.size()) < options_.min_reassociated) return out;
  out.before = MeasureDiversity(*slam);
  for (const auto& [track, landmark] : pairs) slam->Reassociate(track, landmark);
  if (proposal && options_.mode == LoopClosureMode::kRelocalise) proposal->SetAnchors(pairs);
  out.closed = true;
  out.reassociated = static_cast<int>(pairs.size());
  out.match_frame = out.detection.match_frame;
  ++closures_;
  return out;
}

}  // namespace rsslam
