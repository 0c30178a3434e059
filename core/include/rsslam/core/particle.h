// One FastSLAM particle: a pose, a velocity, a log-weight, a persistent
// landmark map and a persistent trajectory. Copying a Particle (resampling)
// copies two root pointers: the map and the history are shared until one of
// the copies changes them (landmark_map.h).
#pragma once

#include <cstdint>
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
  int frame_index = 0;
  double timestamp = 0;  // s
  SE3 T_w_c;
  std::shared_ptr<const PoseHistory> parent;

  PoseHistory(int frame, double t, const SE3& pose, std::shared_ptr<const PoseHistory> up)
      : frame_index(frame), timestamp(t), T_w_c(pose), parent(std::move(up)) {}
  PoseHistory(const PoseHistory&) = delete;
  PoseHistory& operator=(const PoseHistory&) = delete;
  ~PoseHistory();
};

// A new history node on top of `parent` (nullptr for the first pose).
std::shared_ptr<const PoseHistory> ExtendHistory(std::shared_ptr<const PoseHistory> parent,
                                                 int frame_index, double timestamp,
                                                 const SE3& T_w_c);
// Oldest first.
Trajectory HistoryToTrajectory(const PoseHistory* newest);

// A landmark whose track the frontend saw in the last active_window frames
// but not in the newest one, with the frames since then in which this
// particle predicted it in view. FastSLAM's deletion test adds that count to
// Landmark::num_predicted; keeping it here and not in the map means an
// unobserved landmark is not copied (with its tree path) every frame, only
// when it is seen again, leaves the window or is deleted.
struct UnobservedLandmark {
  int64_t id = 0;
  // The particle's map value, which does not change while the landmark is
  // unobserved; nullptr when this particle has no such landmark.
  const Landmark* landmark = nullptr;
  int32_t predicted_since_seen = 0;
};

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
};

}  // namespace rsslam
