#include "rsslam/core/pose_graph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>

namespace rsslam {

const char* ToString(PoseEdgeKind kind) {
  switch (kind) {
    case PoseEdgeKind::kOdometry: return "odometry";
    case PoseEdgeKind::kLoop: return "loop";
  }
  return "unknown";
}

bool PoseGraphOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (max_iterations < 1) return fail("pose_graph.max_iterations must be >= 1");
  if (!std::isfinite(loop_loss_scale)) return fail("pose_graph.loop_loss_scale must be finite");
  if (!std::isfinite(odometry_loss_scale))
    return fail("pose_graph.odometry_loss_scale must be finite");
  if (!(function_tolerance > 0)) return fail("pose_graph.function_tolerance must be > 0");
  if (num_threads < 1) return fail("pose_graph.num_threads must be >= 1");
  if (graduated_stages < 1) return fail("pose_graph.graduated_stages must be >= 1");
  if (!(graduated_factor >= 1)) return fail("pose_graph.graduated_factor must be >= 1");
  return true;
}

namespace {

// r = L^T [R_m^T (p_ab - p_m); 2 vec(q_m^-1 q_ab)] with T_a_b = T_w_a^-1 T_w_b.
class RelativePoseCost {
 public:
  RelativePoseCost(const SE3& T_a_b, const Matrix6d& sqrt_information)
      : q_m_(T_a_b.quaternion().normalized()), p_m_(T_a_b.translation()), L_t_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* q_a_ptr, const T* p_a_ptr, const T* q_b_ptr, const T* p_b_ptr,
                  T* residual_ptr) const {
    Eigen::Map<const Eigen::Quaternion<T>> q_a(q_a_ptr), q_b(q_b_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(p_a_ptr), p_b(p_b_ptr);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab = q_a_inv * q_b;
    const Eigen::Matrix<T, 3, 1> p_ab = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> q_m_inv = q_m_.conjugate().template cast<T>();
    const Eigen::Quaternion<T> dq = q_m_inv * q_ab;
    Eigen::Matrix<T, 6, 1> e;
    e.template head<3>() = q_m_inv * (p_ab - p_m_.template cast<T>());
    // q and -q are one rotation; the hemisphere w >= 0 makes 2 vec(dq) ~ +phi,
    // which matters when the information couples rotation and translation.
    const T sign = dq.w() < T(0) ? T(-1) : T(1);
    e.template tail<3>() = T(2.0) * sign * dq.vec();
    Eigen::Map<Eigen::Matrix<T, 6, 1>> residual(residual_ptr);
    residual = L_t_.template cast<T>() * e;
    return true;
  }

  static ceres::CostFunction* Create(const SE3& T_a_b, const Matrix6d& sqrt_information) {
    return new ceres::AutoDiffCostFunction<RelativePoseCost, 6, 4, 3, 4, 3>(
        new RelativePoseCost(T_a_b, sqrt_information));
  }

 private:
  Eigen::Quaterniond q_m_;
  Eigen::Vector3d p_m_;
  Matrix6d L_t_;  // L^T of information = L L^T
};

bool ValidInformation(const Matrix6d& info, std::string* why) {
  if (!info.allFinite()) {
    *why = "information matrix is not finite";
    return false;
  }
  if (!info.isApprox(info.transpose(), 1e-9 * std::max(1.0, info.cwiseAbs().maxCoeff()))) {
    *why = "information matrix is not symmetric";
    return false;
  }
  Eigen::LLT<Matrix6d> llt(info);
  if (llt.info() != Eigen::Success) {
    *why = "information matrix is not positive definite";
    return false;
  }
  return true;
}

Matrix6d SqrtInformationTransposed(const Matrix6d& info) {
  // info = L L^T, so r^T info r = |L^T r|^2.
  const Matrix6d L = Eigen::LLT<Matrix6d>(info).matrixL();
  return L.transpose();
}

}  // namespace

PoseGraph::PoseGraph(const PoseGraphOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
}

PoseGraph::~PoseGraph() {
  if (worker_.joinable()) worker_.join();
}

int PoseGraph::AddNode(const SE3& T_w_n) {
  Node n;
  n.T_w_n = T_w_n;
  n.fixed = nodes_.empty();
  nodes_.push_back(n);
  return static_cast<int>(nodes_.size()) - 1;
}

int PoseGraph::AddEdge(const PoseGraphEdge& edge) {
  const int n = static_cast<int>(nodes_.size());
  if (edge.from < 0 || edge.from >= n || edge.to < 0 || edge.to >= n)
    throw std::invalid_argument("pose graph edge " + std::to_string(edge.from) + " -> " +
                                std::to_string(edge.to) + ": unknown node (graph has " +
                                std::to_string(n) + ")");
  if (edge.from == edge.to)
    throw std::invalid_argument("pose graph edge " + std::to_string(edge.from) + ": self edge");
  std::string why;
  if (!ValidInformation(edge.information, &why))
    throw std::invalid_argument("pose graph edge " + std::to_string(edge.from) + " -> " +
                                std::to_string(edge.to) + ": " + why);
  edges_.push_back(edge);
  return static_cast<int>(edges_.size()) - 1;
}

void PoseGraph::SetFixed(int node, bool fixed) { nodes_.at(node).fixed = fixed; }

int PoseGraph::num_nodes() const { return static_cast<int>(nodes_.size()); }
int PoseGraph::num_edges() const { return static_cast<int>(edges_.size()); }
int PoseGraph::num_loop_edges() const {
  int k = 0;
  for (const auto& e : edges_) k += e.kind == PoseEdgeKind::kLoop;
  return k;
}
SE3 PoseGraph::pose(int node) const { return nodes_.at(node).T_w_n; }
std::vector<SE3> PoseGraph::poses() const {
  std::vector<SE3> out;
  out.reserve(nodes_.size());
  for (const auto& n : nodes_) out.push_back(n.T_w_n);
  return out;
}
std::vector<PoseGraphEdge> PoseGraph::edges() const { return edges_; }

double PoseGraph::EdgeChi2(int edge) const {
  const PoseGraphEdge& e = edges_.at(edge);
  const SE3 T_a_b = nodes_[e.from].T_w_n.Inverse() * nodes_[e.to].T_w_n;
  const Vector6d xi = (e.T_from_to.Inverse() * T_a_b).Log();
  return xi.dot(e.information * xi);
}

PoseGraphSummary PoseGraph::Solve(const PoseGraphOptions& options, Snapshot* graph) {
  const auto t0 = std::chrono::steady_clock::now();
  PoseGraphSummary s;
  s.nodes = static_cast<int>(graph->nodes.size());
  s.edges = static_cast<int>(graph->edges.size());
  for (const auto& e : graph->edges) s.loop_edges += e.kind == PoseEdgeKind::kLoop;
  if (graph->nodes.size() < 2 || graph->edges.empty()) {
    s.message = "nothing to optimise (" + std::to_string(s.nodes) + " nodes, " +
                std::to_string(s.edges) + " edges)";
    return s;
  }
  const size_t n = graph->nodes.size();
  // Quaternions as Eigen stores them (x, y, z, w), for EigenQuaternionManifold.
  std::vector<Eigen::Quaterniond> q(n);
  std::vector<Eigen::Vector3d> p(n);
  for (size_t i = 0; i < n; ++i) {
    q[i] = graph->nodes[i].T_w_n.quaternion().normalized();
    p[i] = graph->nodes[i].T_w_n.translation();
  }
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion_manifold;
  // One wrapper per robust kind, so that the graduated stages can widen and
  // then narrow the Cauchy scale without rebuilding the problem.
  ceres::LossFunctionWrapper loop_loss(nullptr, ceres::TAKE_OWNERSHIP);
  ceres::LossFunctionWrapper odometry_loss(nullptr, ceres::TAKE_OWNERSHIP);
  std::vector<char> used(n, 0);
  for (const PoseGraphEdge& e : graph->edges) {
    const bool loop = e.kind == PoseEdgeKind::kLoop;
    const double scale = loop ? options.loop_loss_scale : options.odometry_loss_scale;
    ceres::LossFunction* loss = scale > 0 ? (loop ? &loop_loss : &odometry_loss) : nullptr;
    problem.AddResidualBlock(RelativePoseCost::Create(e.T_from_to,
                                                      SqrtInformationTransposed(e.information)),
                             loss, q[e.from].coeffs().data(), p[e.from].data(),
                             q[e.to].coeffs().data(), p[e.to].data());
    used[e.from] = used[e.to] = 1;
  }
  bool any_fixed = false;
  for (size_t i = 0; i < n; ++i) {
    if (!used[i]) continue;
    problem.SetManifold(q[i].coeffs().data(), &quaternion_manifold);
    if (graph->nodes[i].fixed) {
      problem.SetParameterBlockConstant(q[i].coeffs().data());
      problem.SetParameterBlockConstant(p[i].data());
      any_fixed = true;
    }
  }
  if (!any_fixed) {  // the gauge: hold the first node of an edge
    const int first = graph->edges.front().from;
    problem.SetParameterBlockConstant(q[first].coeffs().data());
    problem.SetParameterBlockConstant(p[first].data());
  }

  ceres::Solver::Options so;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = options.function_tolerance;
  so.num_threads = options.num_threads;
  // Eigen's sparse Cholesky: on a 300-node two-lap loop graph ~25% faster
  // here than CHOLMOD over Debian's generic ATLAS BLAS.
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  } else {
    so.linear_solver_type = ceres::DENSE_QR;
  }
  so.logging_type = ceres::SILENT;

  // Graduated non-convexity (Black & Rangarajan 1996): a Cauchy loss started
  // far from the optimum flattens a true loop closure after long drift and
  // ignores it, so the first stage uses a scale graduated_factor^(k-1) times
  // wider (nearly quadratic), and each next stage narrows it, ending at the
  // configured scale, which then rejects what is still inconsistent.
  // Stages wider than needed are skipped: the first stage is the narrowest
  // whose scale covers the largest whitened loop residual at the start.
  double max_residual = 0;
  for (const PoseGraphEdge& e : graph->edges) {
    if (e.kind != PoseEdgeKind::kLoop) continue;
    const SE3 T_a_b = graph->nodes[e.from].T_w_n.Inverse() * graph->nodes[e.to].T_w_n;
    const Vector6d xi = (e.T_from_to.Inverse() * T_a_b).Log();
    max_residual = std::max(max_residual, std::sqrt(xi.dot(e.information * xi)));
  }
  int first_stage = options.graduated_stages - 1;
  while (first_stage > 0 && options.loop_loss_scale *
                                    std::pow(options.graduated_factor, first_stage - 1) >=
                                max_residual)
    --first_stage;
  s.success = true;
  for (int stage = first_stage; stage >= 0; --stage) {
    const double widen = std::pow(options.graduated_factor, stage);
    if (options.loop_loss_scale > 0)
      loop_loss.Reset(new ceres::CauchyLoss(options.loop_loss_scale * widen), ceres::TAKE_OWNERSHIP);
    if (options.odometry_loss_scale > 0)
      odometry_loss.Reset(new ceres::CauchyLoss(options.odometry_loss_scale * widen),
                          ceres::TAKE_OWNERSHIP);
    ceres::Solver::Summary cs;
    ceres::Solve(so, &problem, &cs);
    if (stage == first_stage) s.initial_cost = cs.initial_cost;
    s.final_cost = cs.final_cost;
    s.iterations += static_cast<int>(cs.iterations.size());
    s.message = cs.BriefReport();
    if (!cs.IsSolutionUsable()) {
      s.success = false;
      break;
    }
    const bool robust = options.loop_loss_scale > 0 || options.odometry_loss_scale > 0;
    if (!robust) break;  // the stages would all be the same problem
  }
  if (s.success) {
    for (size_t i = 0; i < n; ++i) graph->nodes[i].T_w_n = SE3(q[i].normalized(), p[i]);
  }
  s.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

PoseGraphSummary PoseGraph::Optimize() {
  if (worker_.joinable()) FinishOptimize();
  Snapshot graph{nodes_, edges_};
  PoseGraphSummary s = Solve(options_, &graph);
  if (s.success) nodes_ = std::move(graph.nodes);
  return s;
}

bool PoseGraph::StartOptimize() {
  if (worker_.joinable() || nodes_.size() < 2 || edges_.empty()) return false;
  snapshot_ = std::make_unique<Snapshot>(Snapshot{nodes_, edges_});
  done_ = false;
  worker_ = std::thread([this] {
    background_summary_ = Solve(options_, snapshot_.get());
    done_ = true;
  });
  return true;
}

std::optional<PoseGraphSummary> PoseGraph::FinishOptimize() {
  if (!worker_.joinable()) return std::nullopt;
  worker_.join();
  PoseGraphSummary s = background_summary_;
  s.background = true;
  if (s.success) {
    const size_t m = snapshot_->nodes.size();
    // Nodes added since the snapshot keep their pose relative to its last node.
    const SE3 correction = snapshot_->nodes[m - 1].T_w_n * nodes_[m - 1].T_w_n.Inverse();
    for (size_t i = 0; i < m; ++i) nodes_[i].T_w_n = snapshot_->nodes[i].T_w_n;
    for (size_t i = m; i < nodes_.size(); ++i) {
      nodes_[i].T_w_n = correction * nodes_[i].T_w_n;
      nodes_[i].T_w_n.Normalize();
    }
  }
  snapshot_.reset();
  return s;
}

}  // namespace rsslam
