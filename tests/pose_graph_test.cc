// SE(3) pose graph on Ceres (issue 9): validation, exact chains, loop closure
// against drift, the Cauchy loss against a wrong loop, information
// weighting, the background run, and the residual against Log.
#include "rsslam/core/pose_graph.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

namespace rsslam {
namespace {

SE3 RandomSmallMotion(std::mt19937_64* rng, double sigma_t, double sigma_r) {
  std::normal_distribution<double> g(0.0, 1.0);
  Vector6d xi;
  for (int k = 0; k < 3; ++k) xi[k] = sigma_t * g(*rng);
  for (int k = 3; k < 6; ++k) xi[k] = sigma_r * g(*rng);
  return SE3::Exp(xi);
}

// A circle of n poses (radius r, looking along the tangent), closed.
std::vector<SE3> Circle(int n, double r) {
  std::vector<SE3> poses;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
    poses.emplace_back(R, Eigen::Vector3d(r * std::sin(a), 0.1 * std::sin(3 * a), r * (1 - std::cos(a))));
  }
  return poses;
}

double PositionRmse(const std::vector<SE3>& a, const std::vector<SE3>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i].translation() - b[i].translation()).squaredNorm();
  return std::sqrt(s / a.size());
}

Matrix6d Information(double sigma_t, double sigma_r) {
  Vector6d d;
  d << Eigen::Vector3d::Constant(1 / (sigma_t * sigma_t)), Eigen::Vector3d::Constant(1 / (sigma_r * sigma_r));
  return d.asDiagonal();
}

TEST(PoseGraphOptions, DefaultsAreValidAndBadValuesRejected) {
  PoseGraphOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.max_iterations = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_iterations"), std::string::npos);
  o = PoseGraphOptions();
  o.num_threads = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = PoseGraphOptions();
  o.loop_loss_scale = std::nan("");
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(PoseGraph g(o), std::invalid_argument);
}

TEST(PoseGraph, RejectsBadEdges) {
  PoseGraph g;
  g.AddNode(SE3());
  g.AddNode(SE3());
  PoseGraphEdge e;
  e.from = 0;
  e.to = 2;
  EXPECT_THROW(g.AddEdge(e), std::invalid_argument);  // unknown node
  e.to = 0;
  EXPECT_THROW(g.AddEdge(e), std::invalid_argument);  // self edge
  e.to = 1;
  e.information(0, 0) = -1;
  EXPECT_THROW(g.AddEdge(e), std::invalid_argument);  // not positive definite
  e.information = Matrix6d::Identity();
  e.information(0, 1) = 0.5;
  EXPECT_THROW(g.AddEdge(e), std::invalid_argument);  // not symmetric
  e.information = Matrix6d::Identity();
  e.information(2, 2) = std::nan("");
  EXPECT_THROW(g.AddEdge(e), std::invalid_argument);
  e.information = Matrix6d::Identity();
  EXPECT_EQ(g.AddEdge(e), 0);
  EXPECT_EQ(g.num_edges(), 1);
}

TEST(PoseGraph, NothingToOptimiseIsReported) {
  PoseGraph g;
  g.AddNode(SE3());
  const PoseGraphSummary s = g.Optimize();
  EXPECT_FALSE(s.success);
  EXPECT_NE(s.message.find("nothing"), std::string::npos);
}

TEST(PoseGraph, ConsistentChainStaysPut) {
  const std::vector<SE3> truth = Circle(20, 2.0);
  PoseGraph g;
  for (const SE3& T : truth) g.AddNode(T);
  for (int i = 0; i + 1 < 20; ++i) {
    PoseGraphEdge e;
    e.from = i;
    e.to = i + 1;
    e.T_from_to = truth[i].Inverse() * truth[i + 1];
    e.information = Information(0.01, 0.01);
    g.AddEdge(e);
  }
  const PoseGraphSummary s = g.Optimize();
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_LT(s.final_cost, 1e-12);
  EXPECT_LT(PositionRmse(g.poses(), truth), 1e-9);
}

// Noisy odometry drifts; one loop edge with the true relative pose, and the
// optimisation brings the trajectory back towards the truth.
TEST(PoseGraph, LoopClosureReducesDrift) {
  const int n = 60;
  const std::vector<SE3> truth = Circle(n, 3.0);
  std::mt19937_64 rng(7);
  PoseGraph g;
  std::vector<SE3> odometry{truth[0]};
  g.AddNode(truth[0]);
  const double st = 0.01, sr = 0.005;
  for (int i = 0; i + 1 < n; ++i) {
    PoseGraphEdge e;
    e.from = i;
    e.to = i + 1;
    e.T_from_to = truth[i].Inverse() * truth[i + 1] * RandomSmallMotion(&rng, st, sr);
    e.information = Information(st, sr);
    odometry.push_back(odometry.back() * e.T_from_to);
    g.AddNode(odometry.back());
    g.AddEdge(e);
  }
  PoseGraphEdge loop;
  loop.from = 0;
  loop.to = n - 1;
  loop.T_from_to = truth[0].Inverse() * truth[n - 1];
  loop.information = Information(st, sr);
  loop.kind = PoseEdgeKind::kLoop;
  const int loop_index = g.AddEdge(loop);
  EXPECT_EQ(g.num_loop_edges(), 1);
  const double chi2_before = g.EdgeChi2(loop_index);
  const double before = PositionRmse(odometry, truth);
  const double end_before = (odometry.back().translation() - truth.back().translation()).norm();
  const PoseGraphSummary s = g.Optimize();
  ASSERT_TRUE(s.success) << s.message;
  const double after = PositionRmse(g.poses(), truth);
  const double end_after = (g.pose(n - 1).translation() - truth.back().translation()).norm();
  EXPECT_GT(before, 0.05);  // the drift is real
  // One loop cannot undo the noise inside the loop, but most of the drift.
  EXPECT_LT(after, 0.7 * before);
  EXPECT_LT(end_after, 0.2 * end_before);
  EXPECT_LT(g.EdgeChi2(loop_index), 0.01 * chi2_before);
  // The first node is the gauge.
  EXPECT_LT((g.pose(0).translation() - truth[0].translation()).norm(), 1e-12);
  EXPECT_EQ(s.nodes, n);
  EXPECT_EQ(s.loop_edges, 1);
}

// With graduated non-convexity the Cauchy loss still closes a true loop
// after long drift (the residual starts at ~14 sigma) as the squared loss does.
TEST(PoseGraph, GraduatedCauchyClosesATrueLoopAfterDrift) {
  const int n = 60;
  const std::vector<SE3> truth = Circle(n, 3.0);
  auto run = [&](double loop_scale, int stages) {
    std::mt19937_64 rng(7);
    PoseGraphOptions o;
    o.loop_loss_scale = loop_scale;
    o.graduated_stages = stages;
    PoseGraph g(o);
    std::vector<SE3> odometry{truth[0]};
    g.AddNode(truth[0]);
    for (int i = 0; i + 1 < n; ++i) {
      PoseGraphEdge e;
      e.from = i;
      e.to = i + 1;
      e.T_from_to = truth[i].Inverse() * truth[i + 1] * RandomSmallMotion(&rng, 0.01, 0.005);
      e.information = Information(0.01, 0.005);
      odometry.push_back(odometry.back() * e.T_from_to);
      g.AddNode(odometry.back());
      g.AddEdge(e);
    }
    PoseGraphEdge loop;
    loop.from = 0;
    loop.to = n - 1;
    loop.T_from_to = truth[0].Inverse() * truth[n - 1];
    loop.information = Information(0.01, 0.005);
    loop.kind = PoseEdgeKind::kLoop;
    g.AddEdge(loop);
    EXPECT_GT(g.EdgeChi2(n - 1), 100.0);
    EXPECT_TRUE(g.Optimize().success);
    return (g.pose(n - 1).translation() - truth.back().translation()).norm();
  };
  const double squared = run(0.0, 1), graduated = run(3.0, 3), single = run(3.0, 1);
  EXPECT_LT(std::abs(graduated - squared), 0.1 * squared + 1e-3);
  EXPECT_LE(graduated, single + 1e-9);
}

// A loop edge that is plainly wrong (1 m off): the Cauchy loss keeps the
// graph near its odometry; a squared loss lets it bend the whole graph.
TEST(PoseGraph, CauchyLossResistsAWrongLoop) {
  const int n = 30;
  const std::vector<SE3> truth = Circle(n, 3.0);
  auto build = [&](double loop_scale) {
    PoseGraphOptions o;
    o.loop_loss_scale = loop_scale;
    auto g = std::make_unique<PoseGraph>(o);
    for (const SE3& T : truth) g->AddNode(T);
    for (int i = 0; i + 1 < n; ++i) {
      PoseGraphEdge e;
      e.from = i;
      e.to = i + 1;
      e.T_from_to = truth[i].Inverse() * truth[i + 1];
      e.information = Information(0.01, 0.005);
      g->AddEdge(e);
    }
    PoseGraphEdge bad;
    bad.from = 0;
    bad.to = n / 2;
    bad.T_from_to = truth[0].Inverse() * truth[n / 2] *
                    SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1.0, 0, 0));
    bad.information = Information(0.01, 0.005);
    bad.kind = PoseEdgeKind::kLoop;
    g->AddEdge(bad);
    EXPECT_TRUE(g->Optimize().success);
    return PositionRmse(g->poses(), truth);
  };
  const double robust = build(3.0), squared = build(0.0);
  EXPECT_GT(squared, 0.1);
  EXPECT_LT(robust, 0.1 * squared);
}

// Two measurements of one relative translation, information 1 and 3: the
// optimum is their information-weighted mean (the residual is linear in the
// translation when the rotations agree).
TEST(PoseGraph, InformationWeightsTheMeasurements) {
  PoseGraphOptions o;
  o.function_tolerance = 1e-14;  // converge to the exact optimum
  PoseGraph g(o);
  g.AddNode(SE3());
  g.AddNode(SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.5, 0, 0)));
  PoseGraphEdge a, b;
  a.from = b.from = 0;
  a.to = b.to = 1;
  a.T_from_to = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1.0, 0, 0));
  b.T_from_to = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(2.0, 0, 0));
  a.information = Matrix6d::Identity() * 100;
  b.information = Matrix6d::Identity() * 300;
  g.AddEdge(a);
  g.AddEdge(b);
  ASSERT_TRUE(g.Optimize().success);
  EXPECT_NEAR(g.pose(1).translation().x(), 1.75, 1e-6);
  EXPECT_NEAR(g.pose(1).translation().y(), 0.0, 1e-9);
  EXPECT_LT(RotationAngle(g.pose(1).rotation()), 1e-9);
}

// Ceres' residual is the first-order equivalent of Log(T_m^-1 T_a^-1 T_b):
// for small errors its cost matches EdgeChi2 (which uses Log).
TEST(PoseGraph, ResidualMatchesLogForSmallErrors) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const SE3 T_w_a = RandomSmallMotion(&rng, 1.0, 1.0);
    const SE3 T_a_b = RandomSmallMotion(&rng, 0.5, 0.5);
    const SE3 err = RandomSmallMotion(&rng, 1e-3, 1e-3);
    PoseGraph g;
    g.AddNode(T_w_a);
    g.AddNode(T_w_a * T_a_b * err);
    PoseGraphEdge e;
    e.from = 0;
    e.to = 1;
    e.T_from_to = T_a_b;
    Matrix6d A = Matrix6d::Random();
    e.information = A * A.transpose() + Matrix6d::Identity();
    g.AddEdge(e);
    const double chi2 = g.EdgeChi2(0);
    const PoseGraphSummary s = g.Optimize();
    EXPECT_NEAR(2 * s.initial_cost, chi2, 0.01 * chi2);
  }
}

TEST(PoseGraph, BackgroundRunMatchesForegroundAndKeepsNewNodes) {
  const int n = 40;
  const std::vector<SE3> truth = Circle(n, 2.0);
  std::mt19937_64 rng(11);
  auto make = [&](PoseGraph* g, std::vector<PoseGraphEdge>* tail_edges) {
    std::vector<SE3> odo{truth[0]};
    g->AddNode(truth[0]);
    for (int i = 0; i + 1 < n; ++i) {
      PoseGraphEdge e;
      e.from = i;
      e.to = i + 1;
      e.T_from_to = truth[i].Inverse() * truth[i + 1] * RandomSmallMotion(&rng, 0.01, 0.005);
      e.information = Information(0.01, 0.005);
      odo.push_back(odo.back() * e.T_from_to);
      g->AddNode(odo.back());
      g->AddEdge(e);
    }
    PoseGraphEdge loop;
    loop.from = 0;
    loop.to = n - 1;
    loop.T_from_to = truth[0].Inverse() * truth[n - 1];
    loop.information = Information(0.01, 0.005);
    loop.kind = PoseEdgeKind::kLoop;
    g->AddEdge(loop);
    // Two more nodes beyond the snapshot.
    tail_edges->clear();
    for (int k = 0; k < 2; ++k) {
      PoseGraphEdge e;
      e.from = n - 1 + k;
      e.to = n + k;
      e.T_from_to = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.1, 0, 0));
      tail_edges->push_back(e);
    }
  };
  PoseGraph fg, bg;
  std::vector<PoseGraphEdge> tail;
  rng.seed(11);
  make(&fg, &tail);
  ASSERT_TRUE(fg.Optimize().success);
  rng.seed(11);
  make(&bg, &tail);
  ASSERT_TRUE(bg.StartOptimize());
  EXPECT_FALSE(bg.StartOptimize());  // one at a time
  EXPECT_TRUE(bg.optimizing());
  for (const PoseGraphEdge& e : tail) {
    bg.AddNode(bg.pose(e.from) * e.T_from_to);
    bg.AddEdge(e);
  }
  const auto s = bg.FinishOptimize();
  ASSERT_TRUE(s.has_value());
  EXPECT_TRUE(s->success);
  EXPECT_TRUE(s->background);
  EXPECT_FALSE(bg.optimizing());
  EXPECT_FALSE(bg.FinishOptimize().has_value());
  for (int i = 0; i < n; ++i)
    EXPECT_LT((bg.pose(i).translation() - fg.pose(i).translation()).norm(), 1e-12) << i;
  // The new nodes keep their offsets from the last snapshot node.
  for (int k = 0; k < 2; ++k) {
    const SE3 rel = bg.pose(n - 1 + k).Inverse() * bg.pose(n + k);
    EXPECT_LT((rel.translation() - Eigen::Vector3d(0.1, 0, 0)).norm(), 1e-9);
  }
}

}  // namespace
}  // namespace rsslam
