// SE(3) pose graph on Ceres (issue 9): the back end of Munoz et al.'s RGB-D
// SLAM, who used TORO. Nodes are camera poses T_w_n; an edge (a, b) measures
// T_a_b with an information matrix over the right perturbation
// T_a_b (+) xi = T_a_b Exp(xi), xi = [rho; phi] (se3.h), e.g. the inverse of a
// RANSAC refinement covariance. The residual of an edge is
//   r = L^T [R_m^T (p_ab - p_m); 2 vec(q_m^-1 q_ab)],  L L^T = information,
// the first-order equivalent of Log(T_m^-1 T_a_b) (Ceres' pose_graph_3d
// example, written in the right-perturbation frame of the measurement).
// Rotations live on ceres::EigenQuaternionManifold. Loop edges go through a
// Cauchy loss, so that a wrong loop closure is down-weighted instead of
// bending the whole graph (Lee, Fraundorfer, Pollefeys, "Robust pose-graph
// loop-closures with expectation-maximization", IROS 2013, compare Cauchy and
// similar M-estimators), with graduated non-convexity so that a true loop
// after long drift is not flattened from the start. The first node is held
// fixed (the gauge).
//
// Optimisation runs in the caller's thread (Optimize) or in a background
// thread on a snapshot of the graph (StartOptimize / FinishOptimize); nodes
// and edges added meanwhile are kept, and nodes added after the snapshot are
// moved with the correction of the last snapshot node. The caller decides
// when to finish, so a fixed finishing point keeps results deterministic.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "rsslam/core/se3.h"

namespace rsslam {

enum class PoseEdgeKind { kOdometry, kLoop };
const char* ToString(PoseEdgeKind kind);  // "odometry", "loop"

struct PoseGraphEdge {
  int from = -1, to = -1;  // node ids a, b
  SE3 T_from_to;           // measured T_a_b
  Matrix6d information = Matrix6d::Identity();  // over xi = [rho (m); phi (rad)]
  PoseEdgeKind kind = PoseEdgeKind::kOdometry;
};

struct PoseGraphOptions {
  int max_iterations = 100;          // Levenberg-Marquardt iterations per stage
  // Cauchy scale of the loop edges, in units of the whitened residual
  // (sigma); <= 0: squared loss. 3 keeps a residual within ~3 sigma nearly
  // quadratic and flattens beyond.
  double loop_loss_scale = 3.0;
  double odometry_loss_scale = 0.0;  // the same for odometry edges; <= 0: squared loss
  // Graduated non-convexity: the Cauchy scales start graduated_factor^(n-1)
  // times wider and narrow over n stages (1: the configured scale only).
  int graduated_stages = 3;
  double graduated_factor = 10.0;
  double function_tolerance = 1e-6;  // relative cost change that ends a stage
  int num_threads = 1;               // Ceres threads; 1 keeps results bit-identical

  bool IsValid(std::string* error) const;
};

// One optimisation (STYLE.md rule 5).
struct PoseGraphSummary {
  bool success = false;  // Ceres reported a usable solution
  std::string message;   // Ceres' report or why nothing ran
  int nodes = 0, edges = 0, loop_edges = 0;
  int iterations = 0;                        // over all graduated stages
  double initial_cost = 0, final_cost = 0;  // 0.5 sum of robustified squared residuals
  double time_ms = 0;                       // wall time of the solve (its thread)
  bool background = false;                  // ran through StartOptimize
};

class PoseGraph {
 public:
  // Throws std::invalid_argument when the options are not valid.
  explicit PoseGraph(const PoseGraphOptions& options = {});
  ~PoseGraph();  // waits for a background optimisation (its result is dropped)
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  // Returns the new node's id (0, 1, ...). The first node is fixed.
  int AddNode(const SE3& T_w_n);
  // Returns the edge's index. Throws std::invalid_argument for an unknown
  // node, a self edge, or an information matrix that is not finite,
  // symmetric and positive definite.
  int AddEdge(const PoseGraphEdge& edge);
  void SetFixed(int node, bool fixed);

  int num_nodes() const;
  int num_edges() const;
  int num_loop_edges() const;
  SE3 pose(int node) const;
  std::vector<SE3> poses() const;
  std::vector<PoseGraphEdge> edges() const;
  // Whitened squared error of an edge at the current poses, e^T Info e with
  // e = Log(T_m^-1 T_a^-1 T_b): chi-square with 6 dof for a correct edge.
  double EdgeChi2(int edge) const;

  // Optimises in this thread. Waits first for a background run, if any.
  PoseGraphSummary Optimize();
  // Starts optimising a snapshot in a background thread; false when one is
  // running already or there is nothing to optimise (fewer than 2 nodes).
  bool StartOptimize();
  bool optimizing() const { return worker_.joinable(); }
  // True when the background run has finished (FinishOptimize will not wait).
  bool background_done() const { return done_.load(); }
  // Waits for the background run and applies its poses (nodes added since
  // the snapshot follow the last snapshot node). nullopt when none ran.
  std::optional<PoseGraphSummary> FinishOptimize();

  const PoseGraphOptions& options() const { return options_; }

 private:
  struct Node {
    SE3 T_w_n;
    bool fixed = false;
  };
  struct Snapshot {
    std::vector<Node> nodes;
    std::vector<PoseGraphEdge> edges;
  };
  static PoseGraphSummary Solve(const PoseGraphOptions& options, Snapshot* graph);

  PoseGraphOptions options_;
  // Touched by the caller's thread only; the worker owns its snapshot.
  std::vector<Node> nodes_;
  std::vector<PoseGraphEdge> edges_;
  // Background run.
  std::thread worker_;
  std::atomic<bool> done_{false};
  std::unique_ptr<Snapshot> snapshot_;
  PoseGraphSummary background_summary_;
};

}  // namespace rsslam
