// Dense point-to-plane refinement (issue 9, depth_alignment.h): convergence
// on rendered depth from a perturbed start, the information matrix, the
// correction limit, and the sparse term holding what a flat view leaves free.
#include "rsslam/experiments/depth_alignment.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>

#include "rsslam/frontends/sim/simulation.h"

namespace rsslam {
namespace {

// Looking into a corner of a room, floor in view, crates about: enough
// structure for the dense term alone (a floor and a wall alone leave the
// slide along their intersection free: the sparse term's job, below).
SimulationOptions Room() {
  return ParseSimulationOptions(R"(
seed: 3
camera: {fx: 525, fy: 525, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}
rgbd: {sigma_0: 0.001, k: 0.0012, min_depth: 0.4, max_depth: 8.0}
preset:
  name: room
  size: [8, 6, 3]
  objects: 30
trajectory:
  profile: smooth
  duration: 2
  speed: 0.5
  max_turn_rate: 0.05
  camera_tilt_deg: 20
  start: [0, -1.6, 1.4]
  start_yaw_deg: 49
)",
                                "test room corner");
}

SE3 Perturbation(double metres, double degrees) {
  Vector6d xi;
  xi << metres, -0.5 * metres, 0.7 * metres, degrees * M_PI / 180, 0.5 * degrees * M_PI / 180,
      -0.3 * degrees * M_PI / 180;
  return SE3::Exp(xi);
}

void ExpectClose(const SE3& a, const SE3& b, double metres, double degrees) {
  const SE3 d = a.Inverse() * b;
  EXPECT_LT(d.translation().norm(), metres);
  EXPECT_LT(RotationAngle(d.rotation()) * 180 / M_PI, degrees);
}

TEST(DepthAlignmentOptions, DefaultsAreValidAndBadValuesRejected) {
  DepthAlignmentOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.stride_px = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = DepthAlignmentOptions();
  o.max_normal_angle_deg = 120;
  EXPECT_FALSE(o.IsValid(&error));
  o = DepthAlignmentOptions();
  o.min_depth_m = 5;
  o.max_depth_m = 4;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(DepthSurface::FromDepth(cv::Mat(10, 10, CV_16UC1), PinholeCamera(), DepthAlignmentOptions()),
               std::invalid_argument);
}

TEST(DepthAlignment, ConvergesOnRenderedDepthFromAPerturbedStart) {
  const Simulation sim(Room());
  const SimFrame a = sim.Render(0), b = sim.Render(1);
  const PinholeCamera& cam = sim.options().camera;
  const DepthNoiseModel noise = sim.options().depth_noise;
  const DepthAlignmentOptions o;
  const SE3 T_a_b = a.T_w_c.Inverse() * b.T_w_c;
  for (const bool noisy : {false, true}) {
    const DepthSurface sa = DepthSurface::FromDepth(noisy ? a.depth : a.true_depth, cam, o);
    const DepthSurface sb = DepthSurface::FromDepth(noisy ? b.depth : b.true_depth, cam, o);
    EXPECT_GT(sa.valid_points(), 1000);
    const SE3 start = T_a_b * Perturbation(0.01, 0.8);
    const DepthAlignmentResult r = AlignDepth(sa, sb, start, cam, noise, o);
    ASSERT_TRUE(r.success) << r.reason;
    EXPECT_GT(r.associations, o.min_associations);
    // Exact depth: the sampling of the grid is the only error left.
    ExpectClose(r.T_a_b, T_a_b, noisy ? 3e-3 : 1e-3, noisy ? 0.1 : 0.05);
    // The information is symmetric positive definite.
    EXPECT_TRUE(r.information.isApprox(r.information.transpose()));
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Matrix6d>(r.information).eigenvalues().minCoeff(), 0);
  }
}

TEST(DepthAlignment, RejectsACorrectionBeyondTheLimit) {
  const Simulation sim(Room());
  const SimFrame a = sim.Render(0), b = sim.Render(1);
  const PinholeCamera& cam = sim.options().camera;
  DepthAlignmentOptions o;
  o.max_correction_m = 0.002;  // the start is 1 cm off
  const DepthSurface sa = DepthSurface::FromDepth(a.true_depth, cam, o);
  const DepthSurface sb = DepthSurface::FromDepth(b.true_depth, cam, o);
  const SE3 start = a.T_w_c.Inverse() * b.T_w_c * Perturbation(0.01, 0.0);
  const DepthAlignmentResult r = AlignDepth(sa, sb, start, cam, sim.options().depth_noise, o);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.reason.find("too far"), std::string::npos);
  EXPECT_EQ(r.T_a_b.translation(), start.translation());  // the start is returned
}

// A wall seen face-on: sliding along it changes no depth, so the dense term
// cannot see that translation; the sparse correspondences in the cost can.
TEST(DepthAlignment, SparseTermHoldsTheDirectionsAFlatViewLeavesFree) {
  const PinholeCamera cam{262.5, 262.5, 159.5, 119.5, 320, 240};
  const DepthNoiseModel noise{0.001, 0.0012};
  cv::Mat wall(240, 320, CV_32FC1, cv::Scalar(2.0f));
  DepthAlignmentOptions o;
  const DepthSurface s = DepthSurface::FromDepth(wall, cam, o);
  const SE3 T_a_b(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.03, 0, 0));  // slid along the wall
  const SE3 start = SE3();
  // Dense alone stays where it started along x (or gives up).
  const DepthAlignmentResult dense = AlignDepth(s, s, start, cam, noise, o);
  if (dense.success) {
    EXPECT_LT(std::abs(dense.T_a_b.translation().x()), 0.005);
  }
  // With the sparse points of a (virtual) stereo rig the slide is found.
  const StereoRig rig{cam, 0.1};
  SparseTerm sparse;
  sparse.rig = &rig;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d p_a(-0.8 + 0.04 * i, -0.5 + 0.025 * (i % 7), 2.0);
    sparse.p_a.push_back(p_a);
    sparse.z_b.push_back(rig.Project(T_a_b.Inverse() * p_a));
  }
  const DepthAlignmentResult joint = AlignDepth(s, s, start, cam, noise, o, &sparse);
  ASSERT_TRUE(joint.success) << joint.reason;
  ExpectClose(joint.T_a_b, T_a_b, 2e-3, 0.05);
}

}  // namespace
}  // namespace rsslam
