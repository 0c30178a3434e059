#include "rsslam/core/fastslam.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <exception>
#include <functional>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "rsslam/core/errors.h"
#include "rsslam/core/ply_io.h"

namespace rsslam {

// ---------------------------------------------------------------------------
// Names and options.

const char* ToString(Weighting weighting) {
  switch (weighting) {
    case Weighting::kLikelihood: return "likelihood";
    case Weighting::kImportance: return "importance";
  }
  return "?";
}

Weighting WeightingFromString(const std::string& name) {
  for (Weighting w : {Weighting::kLikelihood, Weighting::kImportance})
    if (name == ToString(w)) return w;
  throw std::invalid_argument("unknown weighting '" + name + "' (known: likelihood, importance)");
}

bool FastSlamOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (num_particles < 1) return fail("num_particles must be at least 1");
  if (num_threads < 1) return fail("num_threads must be at least 1");
  if (!resampling.IsValid(error)) return false;
  if (!(gate_chi2_1dof > 0) || !(gate_chi2_2dof > 0) || !(gate_chi2_3dof > 0)) return fail("gates must be positive");
  if (deletion_min_predicted < 1) return fail("deletion_min_predicted must be at least 1");
  if (!(deletion_min_ratio >= 0 && deletion_min_ratio <= 1))
    return fail("deletion_min_ratio must be in [0, 1]");
  if (active_window < 0) return fail("active_window must be non-negative");
  if (!(inverse_depth_rho0 > 0) || !(inverse_depth_sigma > 0))
    return fail("inverse-depth prior rho0 and sigma must be positive");
  if (!(linearity_threshold >= 0)) return fail("linearity_threshold must be non-negative");
  if (!(motion_sigma_translation > 0) || !(motion_sigma_rotation > 0))
    return fail("motion prior sigmas must be positive");
  return true;
}

// ---------------------------------------------------------------------------
// A fixed pool of std::threads running index ranges; the caller takes part.

class FastSlam::ThreadPool {
 public:
  explicit ThreadPool(int num_threads) : blocks_(std::max(num_threads, 1)) {
    for (int t = 1; t < num_threads; ++t) workers_.emplace_back([this, t] { WorkerLoop(t); });
  }
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }

  // fn(i) for i in [0, count). Each thread works through its own contiguous
  // block of indices from the front, then helps with the others' from their
  // back. Resampled copies of one particle sit next to each other
  // (Resample's ancestors ascend) and update the same shared tree nodes'
  // counts: handed out one index at a time, the two threads took alternate
  // copies and every count's cache line moved between the cores at each
  // update.
  void ParallelFor(int count, const std::function<void(int)>& fn) {
    if (workers_.empty() || count <= 1) {
      for (int i = 0; i < count; ++i) fn(i);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      fn_ = &fn;
      const int64_t t = static_cast<int64_t>(blocks_.size());
      for (int64_t b = 0; b < t; ++b)
        blocks_[b].Reset(static_cast<uint32_t>(count * b / t), static_cast<uint32_t>(count * (b + 1) / t));
      active_ = static_cast<int>(workers_.size());
      error_ = nullptr;
      ++generation_;
    }
    wake_.notify_all();
    RunItems(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return active_ == 0; });
    fn_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  // Its own block first, then the others' in turn.
  void RunItems(int self) {
    const size_t t = blocks_.size();
    for (size_t k = 0; k < t; ++k) {
      Block& b = blocks_[(static_cast<size_t>(self) + k) % t];
      for (int i; (i = b.Take(/*front=*/k == 0)) >= 0;) {
        try {
          (*fn_)(i);
        } catch (...) {
          std::lock_guard<std::mutex> lock(mutex_);
          if (!error_) error_ = std::current_exception();
        }
      }
    }
  }
  void WorkerLoop(int self) {
    uint64_t seen = 0;
    while (true) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      RunItems(self);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        --active_;
      }
      done_.notify_one();
    }
  }

  // A thread's share of the indices, [begin, end) in one word so that the
  // owner (from the front) and a helper (from the back) take each index
  // once; a cache line each.
  struct alignas(64) Block {
    std::atomic<uint64_t> range{0};
    void Reset(uint32_t begin, uint32_t end) { range.store(uint64_t{end} << 32 | begin); }
    // The next index from that end, or -1 when the block is done.
    int Take(bool front) {
      uint64_t r = range.load();
      while (true) {
        const uint32_t begin = static_cast<uint32_t>(r), end = static_cast<uint32_t>(r >> 32);
        if (begin >= end) return -1;
        const uint64_t next = front ? (uint64_t{end} << 32 | (begin + 1)) : (uint64_t{end - 1} << 32 | begin);
        if (range.compare_exchange_weak(r, next)) return static_cast<int>(front ? begin : end - 1);
      }
    }
  };
  std::vector<Block> blocks_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* fn_ = nullptr;
  int active_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

// ---------------------------------------------------------------------------

// The frame's data association, the same for every particle.
struct FastSlam::FrameAssociation {
  std::vector<int64_t> landmark_ids;  // per feature
  // The features in ascending landmark id (ties by index), and their ids:
  // for the particles' batch lookups (one merge, not a search a feature).
  std::vector<int> by_id;
  std::vector<int64_t> sorted_ids;
  // Every landmark id occurs at most once: updates are written back in one
  // batch (otherwise a later feature must see an earlier one's update).
  bool batch_updates = true;
  // Recently seen landmarks without a feature this frame, ascending.
  std::vector<int64_t> unobserved_active;
  // First sightings (particle.h), the same for every particle:
  //  - per feature, whether it is a new one (in `sightings`);
  //  - per unobserved_active id, its sighting in this step's table or nullptr;
  //  - this step's table.
  std::vector<char> new_sighting;
  int num_new_sightings = 0;
  std::vector<const FirstSighting*> unobserved_sightings;
  std::shared_ptr<const FirstSightings> sightings;
  // The last step's table (what the particles hold) and, per feature, its
  // entry there or nullptr.
  const FirstSightings* previous_sightings = nullptr;
  std::vector<const FirstSighting*> previous_sighting;
};

// What a particle's landmark update reads from its state before the step:
// the same for every copy of that state (FirstOfSameState: one map, path,
// list and table), so looked up once a state, not once a particle.
struct FastSlam::StateLookups {
  // Per feature: its entry in the last unobserved list or -1, its map
  // landmark (batch updates only) and the first sighting the state holds.
  std::vector<int32_t> before_at;
  std::vector<const Landmark*> in_map;
  std::vector<const FirstSighting*> held;
  // This step's unobserved list before its visibility tests: for every
  // association.unobserved_active id, the last list's entry, a first
  // sighting made last step, or the map's landmark (or neither).
  std::vector<UnobservedLandmark> carried;
  // The last list's entries not carried (seen this frame, or out of the
  // window), ascending.
  std::vector<int32_t> leaving;
};

struct FastSlam::ParticleResult {
  double log_likelihood = 0;
  double log_prior = 0;
  double log_q = 0;
  int associated = 0;
  int gated = 0;
  int created = 0;
  int deleted = 0;
  int64_t landmarks = 0;  // ParticleLandmarks(particle).size() after the update

  // The same landmark update (UpdateLandmarks' two passes): the likelihood
  // by its bits (a NaN equals itself), the counts; not SamplePose's densities.
  bool SameUpdate(const ParticleResult& o) const {
    return std::memcmp(&log_likelihood, &o.log_likelihood, sizeof(double)) == 0 &&
           associated == o.associated && gated == o.gated && created == o.created &&
           deleted == o.deleted && landmarks == o.landmarks;
  }
};

namespace {

double Ms(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// log N(e; 0, diag(s^2)) for a 6-vector with per-axis std s.
double LogGaussianDiag(const Vector6d& e, const Vector6d& s) {
  double l = 0;
  for (int k = 0; k < 6; ++k) l += -0.5 * (e[k] * e[k]) / (s[k] * s[k]) - std::log(s[k]);
  return l - 3.0 * std::log(2.0 * M_PI);
}

}  // namespace

FastSlam::FastSlam(const FastSlamOptions& options, const SensorModel& sensor,
                   std::shared_ptr<Proposal> proposal)
    : options_(options), sensor_(sensor), proposal_(std::move(proposal)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("FastSlamOptions: " + error);
  if (!sensor_.IsValid(&error)) throw std::invalid_argument("SensorModel: " + error);
  if (!proposal_) throw std::invalid_argument("FastSlam needs a proposal");
  pool_ = std::make_unique<ThreadPool>(options_.num_threads);
  Initialize(SE3());
}

FastSlam::~FastSlam() = default;

void FastSlam::Initialize(const SE3& T_w_c0, const LandmarkMap& prior_map) {
  T_w_c_initial_ = T_w_c0;
  T_w_c_mean_ = T_w_c0;
  particles_.assign(options_.num_particles, Particle());
  const double uniform = -std::log(static_cast<double>(options_.num_particles));
  for (Particle& p : particles_) {
    p.T_w_c = T_w_c0;
    p.log_weight = uniform;
    p.map = prior_map;
  }
  track_to_landmark_.clear();
  last_seen_frame_.clear();
  first_sightings_.reset();
  max_landmark_id_ = std::numeric_limits<int64_t>::min();
  prior_map.ForEach([&](int64_t id, const Landmark&) { max_landmark_id_ = std::max(max_landmark_id_, id); });
  previous_frame_.reset();
  best_ = 0;
  step_ = 0;
  lost_frames_ = 0;
  resampled_last_step_ = false;
}

int64_t FastSlam::LandmarkIdOf(int64_t track_id) const {
  const auto it = track_to_landmark_.find(track_id);
  return it == track_to_landmark_.end() ? track_id : it->second;
}

void FastSlam::Reassociate(int64_t track_id, int64_t landmark_id) {
  const int64_t previous = LandmarkIdOf(track_id);
  track_to_landmark_[track_id] = landmark_id;
  // Two features of a frame may now update one landmark, and the second must
  // see what the first did, deletion included: a first sighting deleted by
  // the first would otherwise be made again for the second, where the map
  // entry it stands for is gone. So aliases point at map entries only.
  MaterialiseFirstSighting(landmark_id);
  if (previous != landmark_id) {
    MaterialiseFirstSighting(previous);
    for (Particle& p : particles_) {
      p.map.Erase(previous);
      if (!p.unobserved) continue;
      // Its list entry would point at the erased value.
      auto kept = std::make_shared<std::vector<UnobservedLandmark>>();
      for (const UnobservedLandmark& e : *p.unobserved)
        if (e.id != previous) kept->push_back(e);
      p.unobserved = std::move(kept);
    }
    last_seen_frame_.erase(previous);
  }
}

void FastSlam::MaterialiseFirstSighting(int64_t id) {
  if (!first_sightings_ || !first_sightings_->Find(id)) return;
  for (Particle& p : particles_) {
    ParticleLandmarks landmarks(p);
    const Landmark* made = p.map.Contains(id) ? nullptr : landmarks.Find(id);
    if (!made) continue;
    p.map.Set(id, *made);
    --p.num_first_sightings;
    if (!p.unobserved) continue;
    // Its list entry (if any) now refers to the map value; the count of
    // frames predicted since stays in the list, as for any map landmark.
    auto list = std::make_shared<std::vector<UnobservedLandmark>>(*p.unobserved);
    for (UnobservedLandmark& e : *list)
      if (e.id == id) {
        e.first_sighting = nullptr;
        e.landmark = p.map.Find(id);
        e.landmark->HomogeneousWorld(&e.q_w, &e.w);
      }
    p.unobserved = std::move(list);
  }
  auto table = std::make_shared<FirstSightings>(*first_sightings_);
  table->sorted.erase(std::remove_if(table->sorted.begin(), table->sorted.end(),
                                     [&](const auto& s) { return s->id == id; }),
                      table->sorted.end());
  first_sightings_ = table;
  for (Particle& p : particles_) p.first_sightings = table;
}

bool FastSlam::SightingOf(const Feature& f, const Eigen::Vector3d& z, const FrameMeasurements& frame,
                          FirstSighting* s) const {
  s->step = step_;
  s->frame_index = frame.frame_index;
  if (sensor_.kind == SensorKind::kMono) {
    s->parameterisation = FirstSighting::Parameterisation::kInverseDepthFromPixel;
    s->uv = f.uv;
    s->pixel_sigma = frame.pixel_sigma;
    return true;
  }
  Eigen::Vector3d p_c;
  Eigen::Matrix3d cov = f.cov_p_c;
  if (f.p_c && cov.allFinite() && cov.trace() > 0) {
    p_c = *f.p_c;
  } else {
    // Triangulate / back-project the measurement and propagate its noise.
    Eigen::Matrix3d J;
    if (sensor_.kind == SensorKind::kStereo) {
      if (!(z.x() - z.y() > 0)) return false;
      StereoRig rig{sensor_.camera, sensor_.baseline};
      p_c = rig.Triangulate(z, &J);
    } else {
      if (!(z.z() > 0)) return false;
      p_c = sensor_.camera.Backproject(z.head<2>(), z.z(), &J);
    }
    cov = J * sensor_.Noise(z, frame.pixel_sigma, frame.disparity_sigma) * J.transpose();
  }
  if (!(p_c.z() > 0)) return false;
  // The parameterisation by Civera's linearity index, as for converting
  // monocular points: far points start in inverse depth.
  s->parameterisation = options_.far_points_inverse_depth &&
                                LinearityIndexOfPoint(p_c, cov) >= options_.linearity_threshold
                            ? FirstSighting::Parameterisation::kInverseDepthFromPoint
                            : FirstSighting::Parameterisation::kXyz;
  s->p_c = p_c;
  s->cov_p_c = cov;
  return true;
}

void FastSlam::UpdateFirstSightings(const FrameMeasurements& frame, FrameAssociation* a) {
  const size_t n = frame.features.size();
  a->new_sighting.assign(n, 0);
  auto table = std::make_shared<FirstSightings>();
  table->step = step_;
  const PinholeCamera& c = sensor_.camera;
  table->fx = c.fx;
  table->fy = c.fy;
  table->cx = c.cx;
  table->cy = c.cy;
  table->rho0 = options_.inverse_depth_rho0;
  table->sigma_rho = options_.inverse_depth_sigma;
  // Kept: the last table's sightings still unobserved inside the window. The
  // others were seen this frame or leave the window, and every particle
  // holding one puts its landmark into its map this step.
  if (first_sightings_) {
    const std::vector<int64_t>& active = a->unobserved_active;
    for (const auto& sp : first_sightings_->sorted)
      if (std::binary_search(active.begin(), active.end(), sp->id)) table->sorted.push_back(sp);
  }
  // New: ids above every id measured before, unless two features share one
  // (then the first must create what the second updates). Not with
  // active_window 0: a sighting enters the map when it leaves the unobserved
  // list, and with no window it never joins one.
  const bool make_new = a->batch_updates && options_.active_window > 0;
  int64_t max_id = max_landmark_id_;
  std::vector<std::shared_ptr<const FirstSighting>> created;
  for (size_t k = 0; k < n; ++k) {
    const int64_t id = a->landmark_ids[k];
    Eigen::Vector3d z;
    if (!sensor_.MeasurementOf(frame.features[k], &z)) continue;
    max_id = std::max(max_id, id);
    if (!make_new || id <= max_landmark_id_) continue;
    auto s = std::make_shared<FirstSighting>();
    s->id = id;
    if (!SightingOf(frame.features[k], z, frame, s.get())) continue;
    a->new_sighting[k] = 1;
    created.push_back(std::move(s));
  }
  max_landmark_id_ = max_id;
  // Every new id is above every kept one: appending keeps the table sorted.
  std::sort(created.begin(), created.end(), [](const auto& x, const auto& y) { return x->id < y->id; });
  a->num_new_sightings = static_cast<int>(created.size());
  table->sorted.insert(table->sorted.end(), created.begin(), created.end());
  a->unobserved_sightings.assign(a->unobserved_active.size(), nullptr);
  for (size_t j = 0; j < a->unobserved_active.size(); ++j)
    a->unobserved_sightings[j] = table->Find(a->unobserved_active[j]);
  a->sightings = std::move(table);
}

void FastSlam::SamplePose(int i, const ProposalContext& context, const FrameMeasurements& frame,
                          bool first, const ParticleDensity* density, ParticleResult* result) {
  Particle& particle = particles_[i];
  const SE3 T_prev = particle.T_w_c;
  SE3 T_w_c = T_prev;
  if (!first) {
    CounterRng rng(options_.seed, static_cast<uint64_t>(step_), static_cast<uint64_t>(i),
                   RngStream::kProposal);
    const PoseSample sample = proposal_->Sample(ParticleView{i, &particle, density}, rng);
    T_w_c = sample.T_w_c;
    T_w_c.Normalize();
    const double dt = context.dt;
    // Constant-velocity prior: e = Log((T_prev Exp(v dt))^-1 T), e ~ N(0, (s dt)^2).
    if (sample.log_prior) {
      result->log_prior = *sample.log_prior;
    } else {
      const double scale = std::max(dt, 1e-3);
      Vector6d s;
      s << Eigen::Vector3d::Constant(options_.motion_sigma_translation * scale),
          Eigen::Vector3d::Constant(options_.motion_sigma_rotation * scale);
      const Vector6d e = ((T_prev * SE3::Exp(particle.velocity * dt)).Inverse() * T_w_c).Log();
      result->log_prior = LogGaussianDiag(e, s);
    }
    result->log_q = sample.log_q;
    if (sample.velocity) particle.velocity = *sample.velocity;
    else if (dt > 0) particle.velocity = (T_prev.Inverse() * T_w_c).Log() / dt;
    particle.T_w_c = T_w_c;
  }
  particle.history = ExtendHistory(particle.history, step_, frame.frame_index, frame.timestamp, T_w_c);
}

void FastSlam::LookUpState(int i, const FrameAssociation& association, StateLookups* out) const {
  const Particle& particle = particles_[i];
  const size_t num_features = association.landmark_ids.size();
  static const std::vector<UnobservedLandmark> kNone;
  const std::vector<UnobservedLandmark>& before = particle.unobserved ? *particle.unobserved : kNone;
  // The features in id order merged with the sorted list.
  out->before_at.assign(num_features, -1);
  for (size_t r = 0, b = 0; r < num_features; ++r) {
    const int64_t id = association.sorted_ids[r];
    while (b < before.size() && before[b].id < id) ++b;
    if (b < before.size() && before[b].id == id)
      out->before_at[association.by_id[r]] = static_cast<int32_t>(b);
  }
  out->in_map.clear();
  if (association.batch_updates) {
    std::vector<const Landmark*> found;
    particle.map.FindSorted(association.sorted_ids, &found);
    out->in_map.resize(num_features);
    for (size_t r = 0; r < num_features; ++r) out->in_map[association.by_id[r]] = found[r];
  }
  const FirstSightings* table = particle.first_sightings.get();
  out->held.assign(num_features, nullptr);
  if (table)
    for (size_t k = 0; k < num_features; ++k) {
      const FirstSighting* s = table == association.previous_sightings
                                   ? association.previous_sighting[k]
                                   : table->Find(association.landmark_ids[k]);
      const int32_t b = out->before_at[k];
      out->held[k] = HeldFirstSighting(*table, s, b >= 0 ? &before[b] : nullptr);
    }

  // Recently seen landmarks not observed this frame: the list carries over
  // the ones unobserved last frame; those seen last frame are looked up.
  const std::vector<int64_t>& active = association.unobserved_active;
  std::vector<UnobservedLandmark>& carried = out->carried;
  carried.clear();
  carried.reserve(active.size());
  out->leaving.clear();
  std::vector<int64_t> lookup_ids;
  std::vector<size_t> lookup_at;
  size_t b = 0;
  for (size_t j = 0; j < active.size(); ++j) {
    const int64_t id = active[j];
    for (; b < before.size() && before[b].id < id; ++b) out->leaving.push_back(static_cast<int32_t>(b));
    if (b < before.size() && before[b].id == id) {
      carried.push_back(before[b++]);
    } else if (const FirstSighting* s = association.unobserved_sightings[j]) {
      // Made at the last update step (seen then, not in the last list),
      // unobserved now: no particle has deleted it yet.
      UnobservedLandmark e{id, nullptr, s, 0};
      association.sightings->HomogeneousWorld(*s, PoseAtSighting(particle.history.get(), *s), &e.q_w,
                                              &e.w);
      carried.push_back(e);
    } else {
      lookup_at.push_back(carried.size());
      lookup_ids.push_back(id);
      carried.push_back(UnobservedLandmark{id, nullptr, nullptr, 0});
    }
  }
  for (; b < before.size(); ++b) out->leaving.push_back(static_cast<int32_t>(b));
  std::vector<const Landmark*> found;
  particle.map.FindSorted(lookup_ids, &found);
  for (size_t j = 0; j < found.size(); ++j) {
    UnobservedLandmark& e = carried[lookup_at[j]];
    e.landmark = found[j];
    if (e.landmark) e.landmark->HomogeneousWorld(&e.q_w, &e.w);
  }
}

void FastSlam::UpdateLandmarks(int i, const FrameMeasurements& frame,
                               const FrameAssociation& association, const StateLookups& state,
                               bool write, ParticleResult* result) {
  Particle& particle = particles_[i];
  const SE3& T_w_c = particle.T_w_c;
  // The landmark of a first sighting for this particle: made from its pose
  // at the sighting's step (at most active_window + 1 steps back).
  const FirstSightings& sightings = *association.sightings;
  std::vector<const SE3*> recent_poses;
  for (const PoseHistory* h = particle.history.get();
       h && static_cast<int>(recent_poses.size()) < options_.active_window + 2; h = h->parent.get())
    recent_poses.push_back(&h->T_w_c);
  auto pose_at_sighting = [&](const FirstSighting& sighting) -> const SE3& {
    const size_t back = static_cast<size_t>(step_ - sighting.step);
    return back < recent_poses.size() ? *recent_poses[back]
                                      : PoseAtSighting(particle.history.get(), sighting);
  };
  auto make_landmark = [&](const FirstSighting& sighting) {
    return sightings.MakeLandmark(sighting, pose_at_sighting(sighting));
  };

  const int dim = sensor_.Dim();
  const double gate = dim == 2 ? options_.gate_chi2_2dof : options_.gate_chi2_3dof;
  LandmarkMap& map = particle.map;
  const bool batch_updates = association.batch_updates;
  // New, updated and deleted landmarks are written back in one SetSorted at
  // the end (one pass over the union of their tree paths) unless a landmark
  // id occurs twice this frame, when a later feature must see the earlier
  // update. Each id gets at most one entry: the features' ids are distinct,
  // and the unobserved ones are not among them.
  // Without `write` (batch updates only) nothing is written: the map's size
  // change is counted instead, from whether each id is in the map now.
  if (!write && !batch_updates)
    throw std::logic_error("FastSlam: a count-only update needs batch updates");
  std::vector<LandmarkMap::Replacement> pending;
  if (write && batch_updates)
    pending.reserve(frame.features.size() + association.unobserved_active.size());
  int64_t size_change = 0;
  auto store = [&](int64_t id, bool mapped, Landmark&& l) {
    if (!write) size_change += mapped ? 0 : 1;
    else if (batch_updates) pending.emplace_back(id, LandmarkMap::MakeValue(std::move(l)));
    else map.Set(id, std::move(l));
  };
  auto erase = [&](int64_t id, bool mapped) {
    if (!write) size_change -= mapped ? 1 : 0;
    else if (batch_updates) pending.emplace_back(id, nullptr);
    else map.Erase(id);
    ++result->deleted;
  };
  auto poorly_observed = [&](int observed, int predicted) {
    return predicted >= options_.deletion_min_predicted &&
           observed < options_.deletion_min_ratio * predicted;
  };
  auto maybe_delete = [&](int64_t id, bool mapped, const Landmark& l) {
    if (!poorly_observed(l.num_observed, l.num_predicted)) return false;
    erase(id, mapped);
    return true;
  };
  // The frames a landmark went unobserved but predicted in view, up to the
  // last frame (Particle::unobserved).
  static const std::vector<UnobservedLandmark> kNone;
  const std::vector<UnobservedLandmark>& before = particle.unobserved ? *particle.unobserved : kNone;
  // Per feature (StateLookups): its entry in `before`, and (batch updates)
  // its landmark in the map; otherwise the loop looks the map up as it writes.
  const std::vector<int32_t>& before_at = state.before_at;
  std::vector<char> count_taken(before.size(), 0);  // by an update below
  auto take_unobserved_count = [&](size_t k) {
    if (before_at[k] < 0) return 0;
    // Once: two features of one landmark (a loop-closure alias) update it in turn.
    char& taken = count_taken[before_at[k]];
    if (taken) return 0;
    taken = 1;
    return static_cast<int>(before[before_at[k]].predicted_since_seen);
  };

  for (size_t k = 0; k < frame.features.size(); ++k) {
    const Feature& f = frame.features[k];
    if (association.new_sighting[k]) {
      ++result->created;  // once for all particles (UpdateFirstSightings)
      continue;
    }
    Eigen::Vector3d z;
    const bool measured = sensor_.MeasurementOf(f, &z);
    const int64_t id = association.landmark_ids[k];
    const Landmark* existing = batch_updates ? state.in_map[k] : map.Find(id);
    Landmark held;  // the landmark of a first sighting this particle holds
    // (the particle's list and table are still the last step's here)
    const bool mapped = existing != nullptr;  // in the map (not a held sighting)
    if (!existing)
      if (const FirstSighting* s = state.held[k]) {
        held = make_landmark(*s);
        existing = &held;
      }
    if (!measured) {
      // No measurement, but seen: a held first sighting enters the map now,
      // like every sighting seen again (its unobserved count with it).
      if (existing == &held) {
        held.num_predicted += take_unobserved_count(k);
        store(id, false, std::move(held));
      }
      continue;
    }
    if (!existing) {
      FirstSighting sighting;
      if (!SightingOf(f, z, frame, &sighting)) continue;
      store(id, false, sightings.MakeLandmark(sighting, T_w_c));
      ++result->created;
      continue;
    }
    const Prediction pred = Predict(sensor_, *existing, T_w_c);
    Landmark l = *existing;
    l.num_predicted += take_unobserved_count(k) + 1;  // + 1: in view, the frontend saw it
    if (!pred.valid) {
      ++result->gated;
      if (!maybe_delete(id, mapped, l)) store(id, mapped, std::move(l));
      continue;
    }
    const Eigen::Matrix3d noise = sensor_.Noise(z, frame.pixel_sigma, frame.disparity_sigma);
    // A monocular landmark seen for the second time: its depth from the two views.
    const bool second_view = options_.iterated_first_update && sensor_.kind == SensorKind::kMono &&
                             l.kind == LandmarkKind::kInverseDepth && l.num_observed <= 1;
    // Its weight, from the prior landmark (epipolar_second_view); whether
    // the landmark is updated stays the iterated update's own test. Every
    // second view weighs so, in every particle: keeping the 2-dof statistics
    // where the prior depth hardly spreads along the line (a standstill, a
    // far point) made the dimension depend on the particle's step, and the
    // particles that moved gained (a static camera drifted 13 cm in
    // DegenerateRun.StaticCameraIsReportedAsStandstillAndStaysPut). Not only
    // rays that meet in front of both cameras either: under noise a far
    // point's rays meet behind them about half the time.
    const EpipolarDistance epipolar =
        second_view && options_.epipolar_second_view
            ? EpipolarDistanceOf(sensor_, l, T_w_c, z.head<2>(), noise.topLeftCorner<2, 2>())
            : EpipolarDistance();
    // Counting only, the state update itself is not needed (nothing counted
    // reads the landmark's estimate): its statistics and gate decision.
    const EkfUpdateResult upd =
        second_view ? UpdateInverseDepthAtSecondView(&l, sensor_, T_w_c, z.head<2>(),
                                                     noise.topLeftCorner<2, 2>(), gate)
        : write     ? UpdateLandmark(&l, dim, z, pred.z, pred.H_landmark, noise, gate)
                    : Innovation(l, dim, z, pred.z, pred.H_landmark, noise, gate);
    if (!upd.valid) {
      // S not positive definite: no information from this measurement.
      ++result->gated;
      store(id, mapped, std::move(l));
      continue;
    }
    // Robust likelihood: the distance counts at most `gate`.
    // A second view gated in one particle stays one there and weighs with 1
    // dof next frame, where the others pay 2 for that landmark. Charging the
    // 1-dof term the expected cost of the missing dimension (1 + log 2 pi
    // R_uu) was measured and not kept (the README, FastSLAM core).
    if (epipolar.valid)
      result->log_likelihood +=
          -0.5 * (std::min(epipolar.residual * epipolar.residual / epipolar.variance, options_.gate_chi2_1dof) +
                  std::log(2 * M_PI * epipolar.variance));
    else
      result->log_likelihood += -0.5 * (std::min(upd.mahalanobis2, gate) + upd.log_det_2pi_S);
    if (upd.updated) {
      ++result->associated;
      ++l.num_observed;
      l.last_observed_frame = frame.frame_index;
      if (write && l.kind == LandmarkKind::kInverseDepth &&
          LinearityIndex(l, T_w_c.translation()) < options_.linearity_threshold)
        ConvertToXyz(&l);
    } else {
      ++result->gated;
    }
    if (!maybe_delete(id, mapped, l)) store(id, mapped, std::move(l));
  }

  // Recently seen landmarks not observed this frame (StateLookups::carried):
  // predicted in view? A landmark leaving the window gets its count back.
  auto leave = [&](size_t k) {  // seen this frame, or out of the window
    const UnobservedLandmark& e = before[k];
    if (count_taken[k]) return;
    if (e.first_sighting) {  // into the map
      if (!write) return store(e.id, false, Landmark());
      Landmark l = make_landmark(*e.first_sighting);
      l.num_predicted += e.predicted_since_seen;
      store(e.id, false, std::move(l));
      return;
    }
    if (!e.landmark || e.predicted_since_seen == 0) return;
    if (!write) return store(e.id, true, Landmark());
    Landmark l = *e.landmark;
    l.num_predicted += e.predicted_since_seen;
    store(e.id, true, std::move(l));
  };
  for (const int32_t k : state.leaving) leave(static_cast<size_t>(k));
  // Counting only, the carried entries are tested one by one on the stack;
  // writing, in the particle's new list.
  int held_sightings = association.num_new_sightings;
  auto test_visibility = [&](UnobservedLandmark& e) {
    if (!e.first_sighting && !e.landmark) return;  // none, or deleted
    if (PredictedVisible(sensor_, HomogeneousInCamera(e.q_w, e.w, T_w_c), e.w)) {
      ++e.predicted_since_seen;
      // The landmark's counts; a held sighting's are MakeLandmark's.
      const int observed = e.landmark ? e.landmark->num_observed : FirstSightings::kObserved;
      const int predicted = e.landmark ? e.landmark->num_predicted : FirstSightings::kPredicted;
      if (poorly_observed(observed, predicted + e.predicted_since_seen)) {
        if (e.first_sighting) ++result->deleted;  // in no map: nothing to erase
        else erase(e.id, true);
        e.landmark = nullptr;
        e.first_sighting = nullptr;
      }
    }
    held_sightings += e.first_sighting ? 1 : 0;
  };
  if (!write) {
    for (const UnobservedLandmark& carried : state.carried) {
      UnobservedLandmark e = carried;
      test_visibility(e);
    }
    result->landmarks = static_cast<int64_t>(map.size()) + size_change + held_sightings;
    return;
  }
  auto written = std::make_shared<std::vector<UnobservedLandmark>>(state.carried);
  for (UnobservedLandmark& e : *written) test_visibility(e);
  particle.unobserved = std::move(written);
  particle.first_sightings = association.sightings;
  particle.num_first_sightings = held_sightings;
  std::sort(pending.begin(), pending.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  map.SetSorted(pending);
  result->landmarks = static_cast<int64_t>(ParticleLandmarks(particle).size());
}

std::vector<int> FastSlam::FirstOfSameState() const {
  // Copies share their map, path, lists and table (particle.h) and have the
  // same pose and velocity bits; the pose is compared too, in case a caller
  // moved one copy without extending its path.
  auto same = [](const Particle& a, const Particle& b) {
    return a.history == b.history && a.map.root() == b.map.root() && a.unobserved == b.unobserved &&
           a.first_sightings == b.first_sightings && a.num_first_sightings == b.num_first_sightings &&
           a.T_w_c.rotation() == b.T_w_c.rotation() && a.T_w_c.translation() == b.T_w_c.translation() &&
           a.velocity == b.velocity;
  };
  const int n = static_cast<int>(particles_.size());
  std::vector<int> first(n);
  std::unordered_map<const PoseHistory*, int> by_history;  // the first particle on each path node
  for (int i = 0; i < n; ++i) {
    const auto [it, inserted] = by_history.emplace(particles_[i].history.get(), i);
    first[i] = !inserted && same(particles_[it->second], particles_[i]) ? it->second : i;
  }
  return first;
}

StepSummary FastSlam::Step(const FrameMeasurements& frame, const std::optional<SE3>& T_w_c_true) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = static_cast<int>(particles_.size());
  const bool first = !previous_frame_.has_value();
  StepSummary summary;
  summary.step = step_;
  summary.frame_index = frame.frame_index;
  summary.timestamp = frame.timestamp;
  summary.first_frame = first;
  summary.num_particles = n;
  summary.num_features = static_cast<int>(frame.features.size());

  // Association by track id (with loop-closure aliases), once for all particles.
  FrameAssociation association;
  std::vector<int64_t>& landmark_ids = association.landmark_ids;
  landmark_ids.resize(frame.features.size());
  for (size_t k = 0; k < frame.features.size(); ++k)
    landmark_ids[k] = LandmarkIdOf(frame.features[k].track_id);

  ProposalContext context;
  const Particle best_snapshot = particles_[best_];  // two pointer copies; read by Sample()
  if (!first) {
    context.frame = &frame;
    context.previous_frame = &*previous_frame_;
    context.dt = frame.timestamp - previous_frame_->timestamp;
    context.step = step_;
    context.seed = options_.seed;
    context.sensor = &sensor_;
    context.best_particle = &best_snapshot;
    context.T_w_c_mean_previous = T_w_c_mean_;
    context.landmark_ids = &landmark_ids;
    proposal_->Prepare(context);
    const ProposalStats stats = proposal_->stats();
    summary.num_hypotheses = stats.num_hypotheses;
    summary.inlier_ratio = stats.inlier_ratio;
    summary.noise_px = stats.noise_px;
    summary.degeneracy = stats.degeneracy;
    const bool lost = stats.degeneracy == "too_few_matches" || stats.degeneracy == "low_inlier_ratio";
    summary.tracking = lost ? "lost" : (lost_frames_ > 0 ? "reinitialised" : "ok");
    lost_frames_ = lost ? lost_frames_ + 1 : 0;
  }
  if (!first && proposal_->HoldsFrame()) return HoldFrame(frame, T_w_c_true, t0, std::move(summary));

  {
    std::vector<int>& by_id = association.by_id;
    by_id.resize(landmark_ids.size());
    std::iota(by_id.begin(), by_id.end(), 0);
    std::stable_sort(by_id.begin(), by_id.end(),
                     [&](int x, int y) { return landmark_ids[x] < landmark_ids[y]; });
    std::vector<int64_t>& observed = association.sorted_ids;
    observed.resize(by_id.size());
    for (size_t r = 0; r < by_id.size(); ++r) observed[r] = landmark_ids[by_id[r]];
    association.batch_updates =
        std::adjacent_find(observed.begin(), observed.end()) == observed.end();
    std::vector<int64_t>& unobserved_active = association.unobserved_active;
    for (auto it = last_seen_frame_.begin(); it != last_seen_frame_.end();) {
      if (step_ - it->second > options_.active_window) {
        it = last_seen_frame_.erase(it);
        continue;
      }
      if (!std::binary_search(observed.begin(), observed.end(), it->first))
        unobserved_active.push_back(it->first);
      ++it;
    }
    // Hash-map order is not part of the contract: sort for reproducibility.
    std::sort(unobserved_active.begin(), unobserved_active.end());
    for (int64_t id : landmark_ids) last_seen_frame_[id] = step_;
  }
  UpdateFirstSightings(frame, &association);
  association.previous_sightings = first_sightings_.get();
  association.previous_sighting.assign(frame.features.size(), nullptr);
  if (first_sightings_)
    for (size_t k = 0; k < frame.features.size(); ++k)
      association.previous_sighting[k] = first_sightings_->Find(landmark_ids[k]);

  const auto t1 = std::chrono::steady_clock::now();

  // A resampled step keeps the updated maps of the few particles it copies
  // (RS-SLAM's weights are peaked: on KITTI and the street the next set
  // descends from 2 to 7 of 100). So after a resampling, when the next one is
  // likely, every particle's update first only weighs it and counts its
  // landmarks, and the maps of the particles that go on are written after
  // resampling, by the same function on the same inputs (the same bits).
  // Most of an update's time is in writing the map (new values, tree paths,
  // the unobserved list) and in freeing what the dropped particles wrote.
  const bool deferred_writes =
      options_.defer_map_writes && !first && association.batch_updates && resampled_last_step_;
  std::vector<ParticleResult> results(n);
  // Per particle the first with its state, and that particle's lookups.
  std::vector<int> same_as(n, 0);
  std::vector<StateLookups> lookups(n);
  if (first) {
    // All particles sit at the same pose and initialisation is deterministic:
    // build the first map once and share it.
    LookUpState(0, association, &lookups[0]);
    SamplePose(0, context, frame, first, nullptr, &results[0]);
    UpdateLandmarks(0, frame, association, lookups[0], /*write=*/true, &results[0]);
    for (int i = 1; i < n; ++i) {
      particles_[i].map = particles_[0].map;
      particles_[i].history = particles_[0].history;
      particles_[i].unobserved = particles_[0].unobserved;
      particles_[i].first_sightings = particles_[0].first_sightings;
      particles_[i].num_first_sightings = particles_[0].num_first_sightings;
      results[i] = results[0];
    }
    summary.map_writes = 1;
  } else {
    // The proposal's and the map lookups' per-state work once per distinct
    // state, then every particle.
    if (options_.share_state_work) {
      same_as = FirstOfSameState();
    } else {
      std::iota(same_as.begin(), same_as.end(), 0);
    }
    std::vector<int> distinct;
    for (int i = 0; i < n; ++i)
      if (same_as[i] == i) distinct.push_back(i);
    std::vector<std::shared_ptr<const ParticleDensity>> densities(n);
    pool_->ParallelFor(static_cast<int>(distinct.size()), [&](int d) {
      const int i = distinct[d];
      densities[i] = proposal_->PrepareParticle(ParticleView{i, &particles_[i]});
      LookUpState(i, association, &lookups[i]);
    });
    pool_->ParallelFor(n, [&](int i) {
      SamplePose(i, context, frame, first, densities[same_as[i]].get(), &results[i]);
      UpdateLandmarks(i, frame, association, lookups[same_as[i]], /*write=*/!deferred_writes,
                      &results[i]);
    });
    if (!deferred_writes) summary.map_writes = n;
  }
  first_sightings_ = association.sightings;
  const auto t2 = std::chrono::steady_clock::now();

  // Weights.
  std::vector<double> log_w(n);
  for (int i = 0; i < n; ++i) {
    double delta = 0;
    if (!first) {
      delta = results[i].log_likelihood;
      if (options_.weighting == Weighting::kImportance)
        delta += results[i].log_prior - results[i].log_q;
    }
    log_w[i] = particles_[i].log_weight + delta;
  }
  NormalizeLogWeights(&log_w);
  std::vector<double> w(n);
  for (int i = 0; i < n; ++i) {
    particles_[i].log_weight = log_w[i];
    w[i] = std::exp(log_w[i]);
  }
  // Estimates before resampling.
  std::vector<int64_t> landmarks(n);
  for (int i = 0; i < n; ++i) landmarks[i] = results[i].landmarks;
  Summarise(w, landmarks, true, T_w_c_true, &summary);
  summary.associated = results[best_].associated;
  summary.gated = results[best_].gated;
  summary.new_landmarks = results[best_].created;
  summary.deleted_landmarks = results[best_].deleted;

  // Adaptive resampling; copying a particle copies its map and history roots.
  const bool resample = !first && summary.ess_ratio < options_.resampling.ess_threshold;
  std::vector<int> ancestors;
  if (resample) {
    CounterRng rng(options_.seed, static_cast<uint64_t>(step_), 0, RngStream::kResampling);
    ancestors = Resample(options_.resampling.scheme, w, n, &rng);
  }
  if (deferred_writes) {
    // The map updates of the particles that go on: the resampled ones (their
    // copies share the result), or all without resampling.
    std::vector<int> writers;
    if (resample) {
      writers = ancestors;
      std::sort(writers.begin(), writers.end());
      writers.erase(std::unique(writers.begin(), writers.end()), writers.end());
    } else {
      writers.resize(n);
      std::iota(writers.begin(), writers.end(), 0);
    }
    summary.map_writes = static_cast<int>(writers.size());
    std::vector<ParticleResult> written(writers.size());
    pool_->ParallelFor(static_cast<int>(writers.size()), [&](int k) {
      UpdateLandmarks(writers[k], frame, association, lookups[same_as[writers[k]]], /*write=*/true,
                      &written[k]);
      // A bug, not bad input: the step is left half done and the filter
      // with it.
      if (!written[k].SameUpdate(results[writers[k]]))
        throw std::logic_error("FastSlam: particle " + std::to_string(writers[k]) +
                               "'s map update differs from its counted update");
    });
  }
  if (resample) {
    std::vector<Particle> next(n);
    const double uniform = -std::log(static_cast<double>(n));
    for (int i = 0; i < n; ++i) {
      next[i] = particles_[ancestors[i]];
      next[i].log_weight = uniform;
    }
    // The best particle's first copy keeps being "best" for the estimates.
    best_ = static_cast<int>(std::lower_bound(ancestors.begin(), ancestors.end(), best_) - ancestors.begin());
    std::swap(particles_, next);
    // The dropped particles free the landmarks and tree nodes no survivor
    // shares (without deferred writes most of a frame's new ones): one
    // particle a task (the counts are atomic), on every thread, not serially
    // here.
    pool_->ParallelFor(n, [&](int i) { next[i] = Particle(); });
    summary.resampled = true;
  }
  resampled_last_step_ = resample;
  const auto t3 = std::chrono::steady_clock::now();

  previous_frame_ = frame;
  ++step_;
  summary.prepare_ms = Ms(t0, t1);
  summary.particles_ms = Ms(t1, t2);
  summary.resample_ms = Ms(t2, t3);
  summary.total_ms = Ms(t0, t3);
  return summary;
}

void FastSlam::Summarise(const std::vector<double>& w, const std::vector<int64_t>& landmarks,
                         bool new_mean, const std::optional<SE3>& T_w_c_true, StepSummary* summary) {
  const int n = static_cast<int>(particles_.size());
  summary->ess = EffectiveSampleSize(w);
  summary->ess_ratio = summary->ess / n;
  if (new_mean) best_ = static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
  std::vector<SE3> poses(n);
  double landmark_sum = 0;
  for (int i = 0; i < n; ++i) {
    poses[i] = particles_[i].T_w_c;
    landmark_sum += static_cast<double>(landmarks[i]);
  }
  if (new_mean) T_w_c_mean_ = AveragePoses(poses, w);
  summary->T_w_c_mean = T_w_c_mean_;
  summary->T_w_c_best = particles_[best_].T_w_c;
  summary->best_particle = best_;
  summary->landmarks = static_cast<int>(landmarks[best_]);
  summary->mean_landmarks = landmark_sum / n;
  if (T_w_c_true) {
    summary->has_ground_truth = true;
    const SE3 mean_inv = T_w_c_mean_.Inverse();
    const Vector6d e = (mean_inv * *T_w_c_true).Log();
    Matrix6d cov = Matrix6d::Zero();
    for (int i = 0; i < n; ++i) {
      const Vector6d d = (mean_inv * poses[i]).Log();
      cov += w[i] * d * d.transpose();
    }
    Eigen::LLT<Matrix6d> llt(cov);
    if (llt.info() == Eigen::Success) summary->nees = e.dot(llt.solve(e));
    summary->position_error = (T_w_c_true->translation() - T_w_c_mean_.translation()).norm();
  }
}

StepSummary FastSlam::HoldFrame(const FrameMeasurements& frame, const std::optional<SE3>& T_w_c_true,
                                std::chrono::steady_clock::time_point t0, StepSummary summary) {
  // Each particle's path gets its pose again; nothing else changes, and the
  // previous frame stays the one the proposal pairs the next frame with.
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<double> w(particles_.size());
  std::vector<int64_t> landmarks(particles_.size());
  for (size_t i = 0; i < particles_.size(); ++i) {
    Particle& p = particles_[i];
    p.history = ExtendHistory(p.history, step_, frame.frame_index, frame.timestamp, p.T_w_c);
    w[i] = std::exp(p.log_weight);
    landmarks[i] = static_cast<int64_t>(ParticleLandmarks(p).size());
  }
  // The estimates are the last ones too: a resampled set's mean differs from
  // it by noise, and its weights are all equal (best_ stays the copy of the
  // best particle that Step kept).
  Summarise(w, landmarks, false, T_w_c_true, &summary);
  ++step_;
  const auto t2 = std::chrono::steady_clock::now();
  summary.prepare_ms = Ms(t0, t1);
  summary.particles_ms = Ms(t1, t2);
  summary.total_ms = Ms(t0, t2);
  return summary;
}

SE3 FastSlam::MeanPose() const { return T_w_c_mean_; }

Trajectory FastSlam::BestTrajectory() const {
  return HistoryToTrajectory(particles_[best_].history.get());
}

LandmarkMap FastSlam::MapOf(int particle) const {
  return ParticleLandmarks(particles_.at(static_cast<size_t>(particle))).ToMap();
}

LandmarkMap::MemoryUsage FastSlam::MapMemory() const {
  std::vector<const LandmarkMap*> maps;
  maps.reserve(particles_.size());
  for (const Particle& p : particles_) maps.push_back(&p.map);
  return LandmarkMap::Memory(maps);
}

void WriteLandmarksPly(const LandmarkMap& map, const std::string& path) {
  std::vector<std::pair<Eigen::Vector3d, int>> points;
  map.ForEach([&](int64_t, const Landmark& l) {
    if (l.kind == LandmarkKind::kInverseDepth && !(l.x[2] > 0)) return;
    points.emplace_back(l.PointWorld(), l.num_observed);
  });
  WritePointsPly(points, "num_observed", path);
}

}  // namespace rsslam
