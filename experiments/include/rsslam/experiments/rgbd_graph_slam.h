// RGB-D 6DoF graph SLAM of Munoz et al. ("Using a RGB-D camera for 6DoF
// SLAM", the RGB-D seed paper; issue 9), on the framework's parts:
//   frontend (frontends/): optical-flow gate (a frame that barely moved is
//     skipped), Shi-Tomasi corners, ORB descriptors, matching with the five
//     filters, registered depth per feature;
//   egomotion (proposals/): 3-point RANSAC (Arun, OpenGV) with LO and the
//     final Gauss-Newton refinement on the inliers, from the matches with
//     depth in both frames, giving the relative pose and its covariance
//     (the edge's information);
//   dense refinement (depth_alignment.h; not in the paper, on by default):
//     the RANSAC pose refined by point-to-plane ICP on the two depth images
//     jointly with the sparse inliers (Henry et al.'s RGBD-ICP); on TUM
//     fr1/desk it takes the ATE from ~3.7 mm to ~0.85 mm;
//   pose graph (core/pose_graph.h, Ceres in place of TORO): one node per
//     processed frame, an odometry edge per egomotion, loop edges;
//   loop detection: in the graph neighbourhood of the current pose (the
//     paper's scheme: nodes whose estimated pose lies close to the current
//     one; recent ones give local edges, old ones loop closures) and by the
//     vocabulary tree (vocab/loop_detector.h), both verified by the same
//     3-point RANSAC; the graph is optimised on loop closures;
//   map (core/voxel_map.h): each node keeps its depth cloud reduced to
//     voxels in its own frame; the map fuses them at the current poses.
//
// RGB-D as a virtual stereo rig. A depth d at pixel (u, v) is written as the
// stereo measurement (u, u - f b / d, v) of a rig with a virtual baseline b
// (the trick of ORB-SLAM2's RGB-D mode), so that the stereo 3-point estimator
// and the loop detector's stereo verification work unchanged. With the Kinect
// noise sigma_z = k z^2 (Khoshelham & Elberink 2012), the virtual column has
// sigma = f b sigma_z / z^2 = f b k, a constant; b = pixel_sigma / (f k)
// makes it equal to the pixel noise, so the image-space error weighs depth
// as the noise model says.
//
// Failure and recovery: a frame whose egomotion fails (too few matches with
// depth, too few inliers, an implausible jump) is recorded as failed with
// the reason, adds no node, and the estimate stays at the last good pose;
// the next frame is matched against the last good node. After
// max_consecutive_failures failures in a row the system re-anchors: the
// next failing frame with enough depth features becomes a node at the last
// good pose, tied to it by a weak edge, and tracking goes on from it (a loop
// closure may later put the two pieces together).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/pose_graph.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"
#include "rsslam/core/voxel_map.h"
#include "rsslam/experiments/depth_alignment.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/proposals/ransac.h"
#include "rsslam/vocab/loop_detector.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam {

struct RgbdGraphSlamOptions {
  FrontendOptions frontend = DefaultFrontend();

  // Half-window (px) of the sub-pixel corner refinement; 0: off.
  int subpixel_window_px = 0;

  // Egomotion: 3-point RANSAC in virtual-stereo pixels (see above).
  RansacOptions ransac = DefaultEgomotionRansac();
  // Virtual baseline (m); <= 0: pixel_sigma / (fx k_quadratic) of the
  // camera's depth noise model (0.1 m when the model has no k).
  double virtual_baseline_m = 0;
  int min_correspondences = 12;    // matches with depth in both frames, fewer: failed
  int min_inliers = 12;            // fewer: failed
  double min_inlier_ratio = 0.25;  // of the correspondences, lower: failed
  // A frame-to-frame motion beyond these is implausible at video rate: failed.
  double max_translation_m = 0.5;
  double max_rotation_deg = 45;
  // The edge information is (RANSAC covariance)^-1 times this (< 1 when the
  // features' errors are correlated, so the covariance is optimistic).
  double information_scale = 1.0;

  // Dense refinement of every edge's mean by point-to-plane ICP on the two
  // depth images (depth_alignment.h; Henry et al.'s RGBD-ICP, an addition to
  // the paper). The edge's information stays the sparse RANSAC one: the dense
  // J^T W J of thousands of correlated residuals would be far too confident
  // and drown the loop edges. Surfaces are kept for the last dense_keep_nodes
  // nodes and, for loop closures, for every dense_keyframe_every-th node
  // (memory: ~0.5 MB a surface at 640x480, stride 4); an edge to a node
  // without one is sparse only, and loop candidates with one are tried first.
  bool dense_refinement = true;
  DepthAlignmentOptions dense = DefaultDense();
  int dense_keep_nodes = 30;
  int dense_keyframe_every = 5;  // 0: no keyframe surfaces

  // Loop detection in the graph neighbourhood of the current pose: nodes
  // whose estimated pose lies close to the current one. Those at least
  // loop_separation nodes back are loop closures (the camera came back);
  // nearer ones (from neighbourhood_min_separation on) are local edges that
  // tie a node to more than its predecessor. The nearest candidates of each
  // kind are tried.
  bool neighbourhood_loops = true;
  double neighbourhood_radius_m = 0.5;        // camera centres at most this far apart
  double neighbourhood_max_angle_deg = 35;    // optical axes at most this far apart
  int neighbourhood_min_separation = 2;       // nodes between (1 is the odometry edge)
  int loop_separation = 30;                   // nodes: from here on an edge is a loop closure
  int local_candidates = 1;                   // nearest local candidates tried (0: none)
  int loop_candidates = 2;                    // nearest loop candidates tried
  // Candidates are tried only for every this-many-th node (1: every node).
  int neighbourhood_every = 1;
  // Verification of any loop edge (both detectors).
  int loop_min_inliers = 25;
  double loop_min_inlier_ratio = 0.3;  // of the descriptor matches
  double loop_max_hamming = 64;        // descriptor matching for loops (ORB bits)
  double loop_ratio = 0.85;

  // Loop detection by the vocabulary tree (only when one is given).
  bool vocabulary_loops = true;
  LoopDetectorOptions loop_detector;

  // Pose graph. An optimisation runs when a loop closure (an edge spanning
  // loop_separation nodes or more) was added, at most once every
  // optimize_interval nodes (a revisit closes loops at every frame);
  // Finish() runs a last one.
  PoseGraphOptions pose_graph;
  int optimize_interval = 10;
  // Optimise in a background thread; its result is applied this many
  // Process calls later (a fixed point: results stay deterministic).
  bool background_optimization = false;
  int background_apply_after = 5;

  int max_consecutive_failures = 10;
  // Information of the weak edge of a re-anchor (per unit of xi).
  double reanchor_information = 1e-2;

  // Map: node clouds from every map_pixel_stride-th pixel of every
  // map_every_nodes-th node, voxelised (map.voxel_size) in the node's frame.
  bool build_map = true;
  VoxelMapOptions map;
  int map_pixel_stride = 6;
  int map_every_nodes = 2;
  double map_max_depth_m = 4.0;

  bool IsValid(std::string* error) const;

  static RansacOptions DefaultEgomotionRansac();
  // MunozRgbdOptions() with the exact (linear) descriptor index: FLANN's LSH
  // tables are shuffled from std::random_device, so runs would differ.
  static FrontendOptions DefaultFrontend();
  static DepthAlignmentOptions DefaultDense();
};

// Wall time of one frame by stage (ms), grouped as the paper reports them.
struct RgbdSlamTimings {
  double shi_tomasi = 0;    // corner detection of the features (frontend "detect")
  double optical_flow = 0;  // the gate: LK tracking and its reference corners ("gate")
  double descriptor = 0;    // ORB descriptors ("describe")
  double matching = 0;      // matching and the five filters ("match" + "filter")
  double depth = 0;         // depth lookup per feature
  double ransac = 0;        // egomotion: 3-point RANSAC with refinement
  double dense = 0;         // dense refinement: depth surface and ICP (not in the paper)
  double loop = 0;          // loop candidates, matching and RANSAC verification
  double pose_graph = 0;    // graph update and optimisation (this thread)
  double map = 0;           // node cloud
  double total = 0;
};

// One frame (STYLE.md rule 5), returned by value.
struct RgbdSlamStep {
  int frame_index = 0;
  double timestamp = 0;
  bool skipped = false;        // gated: too little image motion, nothing estimated
  bool failed = false;         // egomotion failed; pose is the last good one
  std::string failure_reason;  // why, when failed
  bool reanchored = false;     // failed too often: new node at the last good pose
  bool fallback_matching = false;  // egomotion needed the direct descriptor matching
  bool dense_refined = false;  // the odometry edge was refined by the dense alignment
  int node = -1;               // the frame's graph node, -1 when none
  int features = 0;
  int with_depth = 0;          // features with a valid depth
  int matches = 0;             // correspondences with depth in both frames
  int inliers = 0;
  double inlier_ratio = 0;
  int loop_candidates = 0;     // nodes tried (neighbourhood + vocabulary)
  int local_edges = 0;         // verified edges to nodes less than loop_separation back
  int loop_closures = 0;       // verified edges loop_separation or more back
  int neighbourhood_loops = 0; // of the loop closures, found in the neighbourhood
  int vocabulary_loops = 0;    // ... by the vocabulary tree
  bool optimized = false;      // a pose-graph optimisation finished in this step
  PoseGraphSummary optimization;
  SE3 T_w_c;                   // estimate after this step
  RgbdSlamTimings ms;
};

struct RgbdSlamStats {
  int frames = 0, skipped = 0, failed = 0, nodes = 0, reanchors = 0;
  int odometry_edges = 0, local_edges = 0, loop_closures = 0;
  int neighbourhood_loops = 0, vocabulary_loops = 0;
  int optimizations = 0;
};

class RgbdGraphSlam {
 public:
  // `vocabulary` may be null (no vocabulary-tree loops). Throws
  // std::invalid_argument for invalid options or a calibration without an
  // RGB-D camera.
  RgbdGraphSlam(const RgbdGraphSlamOptions& options, const DatasetCalibration& calibration,
                std::shared_ptr<const Vocabulary> vocabulary = nullptr);
  ~RgbdGraphSlam();

  // The pose of the first node (default identity); before the first frame.
  void SetInitialPose(const SE3& T_w_c0);

  // Processes one frame (throws InputError for a bad frame, as Frontend).
  RgbdSlamStep Process(const Frame& frame);
  // Finishes a background optimisation and runs a last one over every edge.
  PoseGraphSummary Finish();

  // Every frame given to Process, at the current graph estimate: a frame
  // with a node takes its node's pose, any other its reference node's pose
  // (the last node before it).
  Trajectory EstimatedTrajectory() const;
  // The same from odometry edges alone, chained (no loop edge, no optimisation).
  Trajectory OdometryTrajectory() const;
  // The voxel map of the node clouds at the current poses (or `node_poses`).
  VoxelMap BuildMap() const;
  VoxelMap BuildMap(const std::vector<SE3>& node_poses) const;

  const PoseGraph& graph() const { return graph_; }
  // Index of the frame (Frame::index) that made node `node`.
  int node_frame(int node) const;
  std::vector<SE3> OdometryNodePoses() const;
  RgbdSlamStats Stats() const { return stats_; }
  const RgbdGraphSlamOptions& options() const { return options_; }
  const StereoRig& virtual_rig() const { return rig_; }

 private:
  struct NodeData;
  struct Egomotion;
  Egomotion EstimateMotion(const NodeData& a, const NodeData& b,
                           const std::vector<std::pair<int, int>>& pairs) const;
  // Refines e->T_a_b densely when both nodes keep a surface; true if it did.
  bool RefineDense(const NodeData& a, const NodeData& b, Egomotion* e) const;
  std::vector<std::pair<int, int>> MatchByTrack(const NodeData& a, const NodeData& b) const;
  std::vector<std::pair<int, int>> MatchByDescriptor(const NodeData& a, const NodeData& b,
                                                     const MatchFilterOptions* filters) const;
  void DetectLoops(int node, RgbdSlamStep* step);
  bool TryLoop(int from_node, int to_node, const std::vector<std::pair<int, int>>& pairs,
               int descriptor_matches);
  void MaybeOptimize(bool loop_added, RgbdSlamStep* step);
  void AddNodeCloud(const Frame& frame, NodeData* node) const;

  RgbdGraphSlamOptions options_;
  DatasetCalibration calibration_;
  StereoRig rig_;  // virtual
  std::unique_ptr<Frontend> frontend_;
  std::unique_ptr<LoopDetector> loop_detector_;
  PoseGraph graph_;
  std::vector<std::unique_ptr<NodeData>> nodes_;
  std::vector<SE3> odometry_poses_;  // per node, chained odometry
  struct FrameRef {
    double timestamp;
    int node;  // its own node or the reference node (-1 before the first)
  };
  std::vector<FrameRef> frames_;
  SE3 T_w_c0_;
  int consecutive_failures_ = 0;
  int processed_since_start_ = 0;  // processed frames since the background run started
  int last_optimized_node_ = -1000000;
  bool pending_loop_ = false;  // a loop closure waits for its optimisation
  RgbdSlamStats stats_;
};

}  // namespace rsslam
