#include "rsslam/core/particle.h"

#include <algorithm>
#include <stdexcept>

namespace rsslam {

// ---------------------------------------------------------------------------
// Particle history.

PoseHistory::~PoseHistory() {
  // Unlink the chain iteratively: the default recursive destruction of a
  // long unshared list would use one stack frame per pose.
  std::shared_ptr<const PoseHistory> p = std::move(parent);
  while (p && p.use_count() == 1) {
    // Sole owner: nobody else can reach *p, and it was created non-const
    // (ExtendHistory), so taking its parent is safe.
    std::shared_ptr<const PoseHistory> next = std::move(const_cast<PoseHistory&>(*p).parent);
    p = std::move(next);
  }
}

std::shared_ptr<const PoseHistory> ExtendHistory(std::shared_ptr<const PoseHistory> parent,
                                                 int step, int frame_index, double timestamp,
                                                 const SE3& T_w_c) {
  return std::make_shared<PoseHistory>(step, frame_index, timestamp, T_w_c, std::move(parent));
}

Trajectory HistoryToTrajectory(const PoseHistory* newest) {
  Trajectory out;
  for (const PoseHistory* p = newest; p; p = p->parent.get()) out.push_back({p->timestamp, p->T_w_c});
  std::reverse(out.begin(), out.end());
  return out;
}

const SE3* PoseAtStep(const PoseHistory* newest, int step) {
  const PoseHistory* p = newest;
  while (p && p->step > step) p = p->parent.get();
  return p && p->step == step ? &p->T_w_c : nullptr;
}

// ---------------------------------------------------------------------------
// First sightings.

const FirstSighting* FirstSightings::Find(int64_t id) const {
  const auto it = std::lower_bound(
      sorted.begin(), sorted.end(), id,
      [](const std::shared_ptr<const FirstSighting>& s, int64_t key) { return s->id < key; });
  return it != sorted.end() && (*it)->id == id ? it->get() : nullptr;
}

Landmark FirstSightings::MakeLandmark(const FirstSighting& s, const SE3& T_w_c) const {
  Landmark l;
  switch (s.parameterisation) {
    case FirstSighting::Parameterisation::kXyz:
      l = MakeXyzLandmark(T_w_c, s.p_c, s.cov_p_c);
      break;
    case FirstSighting::Parameterisation::kInverseDepthFromPoint:
      l = MakeInverseDepthLandmarkFromPoint(T_w_c, s.p_c, s.cov_p_c);
      break;
    case FirstSighting::Parameterisation::kInverseDepthFromPixel:
      l = MakeInverseDepthLandmark(T_w_c, s.uv, fx, fy, cx, cy, s.pixel_sigma, rho0, sigma_rho);
      break;
  }
  l.first_frame = s.frame_index;
  l.last_observed_frame = s.frame_index;
  l.num_observed = kObserved;
  l.num_predicted = kPredicted;
  return l;
}

void FirstSightings::HomogeneousWorld(const FirstSighting& s, const SE3& T_w_s, Eigen::Vector3d* q,
                                      double* w) const {
  switch (s.parameterisation) {
    case FirstSighting::Parameterisation::kXyz:
      *q = T_w_s * s.p_c;  // MakeXyzLandmark's x
      *w = 1.0;
      return;
    case FirstSighting::Parameterisation::kInverseDepthFromPoint: {
      const Eigen::Vector3d r = T_w_s.rotation() * s.p_c;
      const double n = r.norm();
      *w = 1.0 / n;
      *q = *w * T_w_s.translation() + r / n;
      return;
    }
    case FirstSighting::Parameterisation::kInverseDepthFromPixel: {
      const Eigen::Vector3d m = T_w_s.rotation() * Eigen::Vector3d((s.uv.x() - cx) / fx, (s.uv.y() - cy) / fy, 1.0);
      *w = rho0;
      *q = rho0 * T_w_s.translation() + m.normalized();
      return;
    }
  }
  throw std::logic_error("FirstSightings::HomogeneousWorld: unknown parameterisation");
}

// ---------------------------------------------------------------------------
// Reading a particle's landmarks.

const UnobservedLandmark* FindUnobserved(const std::vector<UnobservedLandmark>& list, int64_t id) {
  const auto it = std::lower_bound(list.begin(), list.end(), id,
                                   [](const UnobservedLandmark& e, int64_t k) { return e.id < k; });
  return it != list.end() && it->id == id ? &*it : nullptr;
}

const FirstSighting* HeldFirstSighting(const Particle& particle, int64_t id) {
  const FirstSightings* table = particle.first_sightings.get();
  if (!table) return nullptr;
  const FirstSighting* s = table->Find(id);
  if (!s) return nullptr;
  const UnobservedLandmark* e = particle.unobserved ? FindUnobserved(*particle.unobserved, id) : nullptr;
  return HeldFirstSighting(*table, s, e);
}

const FirstSighting* HeldFirstSighting(const FirstSightings& table, const FirstSighting* sighting,
                                       const UnobservedLandmark* unobserved) {
  if (!sighting) return nullptr;
  // Made at the particle's last step: seen then, so not in the unobserved
  // list, and not deleted (deletion needs unobserved frames).
  if (sighting->step == table.step) return sighting;
  // Older ones are in the unobserved window, hence in the list, which says
  // whether this particle still holds it.
  return unobserved ? unobserved->first_sighting : nullptr;
}

const SE3& PoseAtSighting(const PoseHistory* newest, const FirstSighting& sighting) {
  const SE3* T_w_c = PoseAtStep(newest, sighting.step);
  if (!T_w_c) throw std::logic_error("first sighting older than the particle's path");
  return *T_w_c;
}

Landmark ParticleLandmarks::Make(const FirstSighting& s) const {
  return particle_.first_sightings->MakeLandmark(s, PoseAtSighting(particle_.history.get(), s));
}

const Landmark* ParticleLandmarks::Find(int64_t id) {
  if (const Landmark* l = particle_.map.Find(id)) return l;
  const FirstSighting* s = HeldFirstSighting(particle_, id);
  if (!s) return nullptr;
  made_.push_back(Make(*s));
  return &made_.back();
}

size_t ParticleLandmarks::size() const {
  return particle_.map.size() + static_cast<size_t>(particle_.num_first_sightings);
}

LandmarkMap ParticleLandmarks::ToMap() const {
  LandmarkMap map = particle_.map;
  if (!particle_.first_sightings) return map;
  std::vector<LandmarkMap::Replacement> held;
  for (const auto& s : particle_.first_sightings->sorted)
    if (HeldFirstSighting(particle_, s->id) == s.get())
      held.emplace_back(s->id, LandmarkMap::MakeValue(Make(*s)));
  map.SetSorted(held);
  return map;
}

}  // namespace rsslam
