// One FastSLAM particle: a pose, a velocity, a log-weight, a persistent
// landmark map and a persistent trajectory. Copying a Particle (resampling)
// copies two root pointers: the map and the history are shared until one of
// the copies changes them (landmark_map.h).
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "rsslam/core/landmark_map.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

// A particle's path as a linked list from the newest pose back to the first,
// shared between the particles that descend from the same ancestor
// (ancestry tree). Destruction is iterative, so a long unshared path cannot
// overflow the stack.
struct PoseHistory {
  int step = 0;  // FastSlam::Step call, from 0
  int frame_index = 0;
  double timestamp = 0;  // s
  SE3 T_w_c;
  std::shared_ptr<const PoseHistory> parent;

  PoseHistory(int filter_step, int frame, double t, const SE3& pose,
              std::shared_ptr<const PoseHistory> up)
      : step(filter_step), frame_index(frame), timestamp(t), T_w_c(pose), parent(std::move(up)) {}
  PoseHistory(const PoseHistory&) = delete;
  PoseHistory& operator=(const PoseHistory&) = delete;
  ~PoseHistory();
};

// A new history node on top of `parent` (nullptr for the first pose).
std::shared_ptr<const PoseHistory> ExtendHistory(std::shared_ptr<const PoseHistory> parent,
                                                 int step, int frame_index, double timestamp,
                                                 const SE3& T_w_c);
// Oldest first.
Trajectory HistoryToTrajectory(const PoseHistory* newest);
// The pose at a step of the path; nullptr when the path does not reach it.
const SE3* PoseAtStep(const PoseHistory* newest, int step);

// A track's first sighting, kept once for all particles instead of as a
// landmark in each particle's map until a particle needs it there.
//
// On KITTI 01 about 230 of a frame's 1000 features start a track; 35% of
// those are seen again, 40% deleted unseen, the rest leave the window.
// Inserting each into 100 maps and deleting most again was the largest part
// of the particle update (`rsslam bench pipeline`). The landmark a
// particle would have made is a function of the measurement and of the
// particle's pose at that step, which its path keeps, so MakeLandmark makes it
// later with the same function on the same inputs: the same bits. A particle
// holds a first sighting until the track is seen again or leaves the
// unobserved window (then the landmark enters its map), or until it deletes
// it as poorly observed (UnobservedLandmark::first_sighting becomes null).
struct FirstSighting {
  enum class Parameterisation : uint8_t {
    kXyz,                    // MakeXyzLandmark(p_c, cov_p_c)
    kInverseDepthFromPoint,  // MakeInverseDepthLandmarkFromPoint(p_c, cov_p_c)
    kInverseDepthFromPixel,  // MakeInverseDepthLandmark(uv, pixel_sigma): monocular
  };
  int64_t id = 0;      // landmark id
  int32_t step = 0;    // PoseHistory::step it was seen at
  int32_t frame_index = 0;
  Parameterisation parameterisation = Parameterisation::kXyz;
  Eigen::Vector3d p_c = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_p_c = Eigen::Matrix3d::Zero();
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  double pixel_sigma = 0;
};

// The particle's pose at the sighting's step, from its path `newest`. The
// filter keeps only sightings younger than every particle's path: a path
// that does not reach the step is a bug (std::logic_error).
const SE3& PoseAtSighting(const PoseHistory* newest, const FirstSighting& sighting);

// The first sightings all particles hold after a step, ascending by id, with
// what a monocular one needs besides its pixel. One table for all particles;
// the sightings are shared with the next step's table, so a pointer to one
// stays valid while any table holds it.
struct FirstSightings {
  int step = -1;  // the step that made the table: its own new sightings have it
  double fx = 0, fy = 0, cx = 0, cy = 0;  // camera
  double rho0 = 0, sigma_rho = 0;         // inverse-depth prior (FastSlamOptions)
  std::vector<std::shared_ptr<const FirstSighting>> sorted;

  const FirstSighting* Find(int64_t id) const;
  // The landmark a particle whose pose at the sighting's step was T_w_c makes:
  // observed and predicted once, first and last seen at its frame.
  Landmark MakeLandmark(const FirstSighting& sighting, const SE3& T_w_c) const;
  // The homogeneous world point (Landmark::HomogeneousWorld) of that
  // landmark for the particle whose pose at the sighting's step was T_w_s,
  // without making it: its ray is rotated, not turned into angles (the
  // visibility test of every held sighting in every particle). The same
  // point as MakeLandmark's to rounding (XYZ: the same bits).
  void HomogeneousWorld(const FirstSighting& sighting, const SE3& T_w_s, Eigen::Vector3d* q, double* w) const;
  // The observation counts MakeLandmark gives: seen and predicted once.
  static constexpr int kObserved = 1, kPredicted = 1;
};

// A landmark whose track the frontend saw in the last active_window frames
// but not in the newest one, with the frames since then in which this
// particle predicted it in view. FastSLAM's deletion test adds that count to
// Landmark::num_predicted; keeping it here and not in the map means an
// unobserved landmark is not copied (with its tree path) every frame, only
// when it is seen again, leaves the window or is deleted.
struct UnobservedLandmark {
  int64_t id = 0;
  // The particle's map value, which does not change while the landmark is
  // unobserved; nullptr when this particle has no such landmark in its map
  // (none, deleted, or held as a first sighting).
  const Landmark* landmark = nullptr;
  // Instead of a map value: the first sighting this particle still holds
  // (Particle::first_sightings); nullptr when it is in the map, absent or
  // deleted. An entry with neither pointer stays in the list: it records
  // that this particle deleted a sighting the table still holds for the
  // others (dropping such entries brought the sightings back, session 25).
  const FirstSighting* first_sighting = nullptr;
  int32_t predicted_since_seen = 0;
  // Of the landmark or the first sighting, whichever is set: its point in
  // homogeneous world coordinates (Landmark::HomogeneousWorld), which does
  // not change while it is unobserved. The visibility test each frame reads
  // it here instead of turning the landmark's angles into a ray again.
  Eigen::Vector3d q_w = Eigen::Vector3d::Zero();
  double w = 0;
};

// The entry for `id` in a list sorted by id, or nullptr.
const UnobservedLandmark* FindUnobserved(const std::vector<UnobservedLandmark>& list, int64_t id);

struct Particle {
  SE3 T_w_c;
  // Body-frame twist per second, xi = Log(T_prev^-1 T_w_c) / dt ([rho; phi]).
  Vector6d velocity = Vector6d::Zero();
  double log_weight = 0;
  LandmarkMap map;
  std::shared_ptr<const PoseHistory> history;
  // Ascending id; rebuilt every frame and shared by the particles resampled
  // from this one (their maps share the values it points to).
  std::shared_ptr<const std::vector<UnobservedLandmark>> unobserved;
  // The filter's first sightings at this particle's last step, and how many
  // of them it holds: its landmarks are `map` and those (ParticleLandmarks).
  std::shared_ptr<const FirstSightings> first_sightings;
  int32_t num_first_sightings = 0;
};

// The first sighting of `id` the particle holds (in its table, not deleted),
// or nullptr.
const FirstSighting* HeldFirstSighting(const Particle& particle, int64_t id);
// The same from what the caller already looked up: `sighting`, the entry
// of the particle's table (first_sightings) for the id or nullptr, and
// `unobserved`, the id's entry in the particle's unobserved list or nullptr.
const FirstSighting* HeldFirstSighting(const FirstSightings& table, const FirstSighting* sighting,
                                       const UnobservedLandmark* unobserved);

// Read access to all of a particle's landmarks, the first sightings it holds
// included (made on demand). For proposals, loop closure and outputs. Find's
// pointers stay valid while this object lives and the particle's map is not
// changed (the next Step or Reassociate); build it from a particle that
// outlives it, not a temporary.
class ParticleLandmarks {
 public:
  explicit ParticleLandmarks(const Particle& particle) : particle_(particle) {}
  // nullptr when the particle has no landmark `id`.
  const Landmark* Find(int64_t id);
  bool Contains(int64_t id) { return Find(id) != nullptr; }
  size_t size() const;
  // Every landmark in one map (the first sightings' made and inserted).
  LandmarkMap ToMap() const;

 private:
  Landmark Make(const FirstSighting& sighting) const;

  const Particle& particle_;
  std::deque<Landmark> made_;  // stable addresses
};

}  // namespace rsslam
