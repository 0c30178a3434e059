// One FastSLAM particle: a pose, a velocity, a log-weight, a persistent
// landmark map and a persistent trajectory. Copying a Particle (resampling)
// copies two root pointers: the map and the history are shared until one of
// the copies changes them (landmark_map.h).
#pragma once

#include <memory>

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

struct Particle {
  SE3 T_w_c;
  // Body-frame twist per second, xi = Log(T_prev^-1 T_w_c) / dt ([rho; phi]).
  Vector6d velocity = Vector6d::Zero();
  double log_weight = 0;
  LandmarkMap map;
  std::shared_ptr<const PoseHistory> history;
};

}  // namespace rsslam
