// Trajectory profiles: names, options, determinism, continuity, exact
// derivatives and the geometric property each profile promises.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "rsslam/frontends/sim/sim_random.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr TrajectoryProfile kAllProfiles[] = {
    TrajectoryProfile::kSmooth, TrajectoryProfile::kErratic, TrajectoryProfile::kStatic,
    TrajectoryProfile::kPureRotation, TrajectoryProfile::kLoop, TrajectoryProfile::kUav};

TrajectoryOptions Options(TrajectoryProfile profile, uint64_t seed = 7) {
  TrajectoryOptions o;
  o.profile = profile;
  o.duration_s = 20;
  o.seed = seed;
  if (profile == TrajectoryProfile::kStatic) o.static_jitter = 0.002;  // exercise the spline
  return o;
}

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

TEST(TrajectoryProfileTest, NamesRoundTripAndUnknownListsKnown) {
  for (TrajectoryProfile p : kAllProfiles) EXPECT_EQ(TrajectoryProfileFromString(ToString(p)), p);
  try {
    TrajectoryProfileFromString("wobbly");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pure_rotation"), std::string::npos) << e.what();
  }
}

TEST(TrajectoryProfileTest, DefaultOptionsValidBadOptionsRejected) {
  std::string error;
  EXPECT_TRUE(TrajectoryOptions().IsValid(&error)) << error;
  auto rejects = [](auto mutate, const char* word) {
    TrajectoryOptions o;
    mutate(o);
    std::string e;
    EXPECT_FALSE(o.IsValid(&e));
    EXPECT_NE(e.find(word), std::string::npos) << e;
    EXPECT_THROW(ContinuousTrajectory{o}, std::invalid_argument);
  };
  rejects([](TrajectoryOptions& o) { o.duration_s = -1; }, "duration_s");
  rejects([](TrajectoryOptions& o) { o.rate_hz = 0; }, "rate_hz");
  rejects([](TrajectoryOptions& o) { o.jerk = -0.5; }, "jerk");
  rejects([](TrajectoryOptions& o) { o.radius = 0; }, "radius");
  rejects([](TrajectoryOptions& o) { o.knot_interval_s = 0; }, "knot_interval_s");
  rejects([](TrajectoryOptions& o) { o.camera_tilt_deg = 120; }, "camera_tilt_deg");
  rejects([](TrajectoryOptions& o) { o.speed = std::nan(""); }, "speed");
  rejects([](TrajectoryOptions& o) { o.T_w_start = SE3(2 * Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()); },
          "T_w_start");
}

TEST(SimRandomTest, DeterministicAndStandardNormal) {
  SimRandom a(3), b(3), c(4);
  double sum = 0, sum2 = 0, diff = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = a.Normal();
    EXPECT_EQ(x, b.Normal());
    diff += std::abs(x - c.Normal());
    sum += x;
    sum2 += x * x;
  }
  EXPECT_GT(diff, 0);
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(sum2 / n - (sum / n) * (sum / n)), 1.0, 0.01);
  SimRandom u(5);
  for (int i = 0; i < 1000; ++i) {
    const int64_t k = u.UniformInt(-2, 2);
    EXPECT_GE(k, -2);
    EXPECT_LE(k, 2);
    const double x = u.Uniform();
    EXPECT_GE(x, 0.0);
    EXPECT_LT(x, 1.0);
  }
  EXPECT_NE(MixSeed(1, 0), MixSeed(1, 1));
}

class ProfileTest : public ::testing::TestWithParam<TrajectoryProfile> {};

TEST_P(ProfileTest, SameSeedIdenticalOtherSeedDifferent) {
  const Trajectory a = ContinuousTrajectory(Options(GetParam(), 11)).Sample();
  const Trajectory b = ContinuousTrajectory(Options(GetParam(), 11)).Sample();
  const Trajectory c = ContinuousTrajectory(Options(GetParam(), 12)).Sample();
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), 401u);  // 20 s at 20 Hz, both ends included
  double differs = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].timestamp, static_cast<double>(k) / 20.0);
    EXPECT_TRUE(a[k].T_w_c.Matrix() == b[k].T_w_c.Matrix()) << "frame " << k;
    differs += (a[k].T_w_c.Matrix() - c[k].T_w_c.Matrix()).norm();
  }
  EXPECT_GT(differs, 1e-3) << "the seed must matter";
}

// Central differences of the pose against the analytic derivatives, at random
// times and right at the knots (where the cubic spline's jerk jumps).
TEST_P(ProfileTest, AnalyticDerivativesMatchNumerical) {
  const ContinuousTrajectory traj(Options(GetParam()));
  SimRandom rng(1);
  const double h = 1e-5;
  double max_err_v = 0, max_err_a = 0, max_err_w = 0, max_err_alpha = 0;
  for (int n = 0; n < 400; ++n) {
    const double t = n < 200 ? rng.Uniform(0.01, traj.duration() - 0.01)
                             : traj.knot_interval() * (1 + n - 200);
    if (t > traj.duration() - 0.01) continue;
    const TrajectoryState s = traj.State(t), sm = traj.State(t - h), sp = traj.State(t + h);
    const Eigen::Vector3d v_num = (sp.T_w_c.translation() - sm.T_w_c.translation()) / (2 * h);
    const Eigen::Vector3d a_num = (sp.v_w - sm.v_w) / (2 * h);
    const Eigen::Vector3d w_num =
        LogSO3(sm.T_w_c.rotation().transpose() * sp.T_w_c.rotation()) / (2 * h);
    const Eigen::Vector3d alpha_num = (sp.omega_c - sm.omega_c) / (2 * h);
    max_err_v = std::max(max_err_v, (v_num - s.v_w).norm() / (1 + s.v_w.norm()));
    max_err_a = std::max(max_err_a, (a_num - s.a_w).norm() / (1 + s.a_w.norm()));
    max_err_w = std::max(max_err_w, (w_num - s.omega_c).norm() / (1 + s.omega_c.norm()));
    max_err_alpha = std::max(max_err_alpha, (alpha_num - s.alpha_c).norm() / (1 + s.alpha_c.norm()));
  }
  EXPECT_LT(max_err_v, 1e-6);
  // At a knot the jerk jumps, so the central difference of v is off by
  // O(h * jump): a looser bound for the second derivatives.
  EXPECT_LT(max_err_a, 1e-3);
  EXPECT_LT(max_err_w, 1e-6);
  EXPECT_LT(max_err_alpha, 1e-3);
}

// C2: pose, velocity, acceleration and angular velocity and acceleration are
// continuous across the knots.
TEST_P(ProfileTest, ContinuousAcrossKnots) {
  const ContinuousTrajectory traj(Options(GetParam()));
  const double e = 1e-9;
  for (double t = traj.knot_interval(); t < traj.duration() - 1e-3; t += traj.knot_interval()) {
    const TrajectoryState a = traj.State(t - e), b = traj.State(t + e);
    ASSERT_LT((a.T_w_c.translation() - b.T_w_c.translation()).norm(), 1e-6) << t;
    ASSERT_LT(RotationAngle(a.T_w_c.rotation().transpose() * b.T_w_c.rotation()), 1e-6) << t;
    ASSERT_LT((a.v_w - b.v_w).norm(), 1e-5) << t;
    ASSERT_LT((a.a_w - b.a_w).norm(), 1e-4 * (1 + a.a_w.norm())) << t;
    ASSERT_LT((a.omega_c - b.omega_c).norm(), 1e-5) << t;
    ASSERT_LT((a.alpha_c - b.alpha_c).norm(), 1e-4 * (1 + a.alpha_c.norm())) << t;
  }
}

TEST_P(ProfileTest, StartsAtTheStartFrame) {
  TrajectoryOptions o = Options(GetParam());
  o.T_w_start = SE3(ExpSO3(Eigen::Vector3d(0.1, -0.2, 0.7)), Eigen::Vector3d(3, -1, 2));
  const ContinuousTrajectory traj(o);
  const TrajectoryState s = traj.State(0);
  const Eigen::Vector3d p_s =
      o.profile == TrajectoryProfile::kUav ? Eigen::Vector3d(0, 0, o.altitude) : Eigen::Vector3d::Zero();
  EXPECT_LT((s.T_w_c.translation() - o.T_w_start * p_s).norm(), 1e-9);
  EXPECT_LT((traj.UpWorld() - o.T_w_start.rotation().col(2)).norm(), 1e-12);
  // The camera's -y (up in the image) leans at most a little from up.
  EXPECT_LT(AngleBetween(-s.T_w_c.rotation().col(1), traj.UpWorld()), 0.2);
}

INSTANTIATE_TEST_SUITE_P(AllProfiles, ProfileTest, ::testing::ValuesIn(kAllProfiles),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(TrajectoryProfileTest, LoopReturnsExactlyToItsStart) {
  for (uint64_t seed : {1, 2, 3}) {
    TrajectoryOptions o = Options(TrajectoryProfile::kLoop, seed);
    o.duration_s = 37;  // not a multiple of the knot interval
    const ContinuousTrajectory traj(o);
    const TrajectoryState a = traj.State(0), b = traj.State(o.duration_s);
    EXPECT_LT((a.T_w_c.translation() - b.T_w_c.translation()).norm(), 1e-9);
    EXPECT_LT(RotationAngle(a.T_w_c.rotation().transpose() * b.T_w_c.rotation()), 1e-9);
    EXPECT_LT((a.v_w - b.v_w).norm(), 1e-9);
    EXPECT_LT((a.a_w - b.a_w).norm(), 1e-8);
    // It is a real circuit: it goes about radius x 2 away and back.
    double far = 0;
    for (const StampedPose& p : traj.Sample()) far = std::max(far, p.T_w_c.translation().norm());
    EXPECT_GT(far, 1.5 * o.radius);
    EXPECT_LT(far, 2.6 * o.radius);
  }
}

TEST(TrajectoryProfileTest, StaticHasZeroMotion) {
  TrajectoryOptions o = Options(TrajectoryProfile::kStatic);
  o.static_jitter = 0;
  o.T_w_start = SE3(ExpSO3(Eigen::Vector3d(0.3, 0, 0)), Eigen::Vector3d(1, 2, 3));
  const ContinuousTrajectory traj(o);
  const SE3 T0 = traj.Pose(0);
  for (double t = 0; t <= o.duration_s; t += 0.0137) {
    const TrajectoryState s = traj.State(t);
    EXPECT_LT((s.T_w_c.Matrix() - T0.Matrix()).norm(), 1e-12);
    EXPECT_EQ(s.v_w.norm(), 0.0);
    EXPECT_EQ(s.a_w.norm(), 0.0);
    EXPECT_EQ(s.omega_c.norm(), 0.0);
  }
}

TEST(TrajectoryProfileTest, PureRotationHasZeroTranslation) {
  const ContinuousTrajectory traj(Options(TrajectoryProfile::kPureRotation));
  const Eigen::Vector3d p0 = traj.Pose(0).translation();
  double max_angle = 0, max_rate = 0;
  for (double t = 0; t <= traj.duration(); t += 0.01) {
    const TrajectoryState s = traj.State(t);
    EXPECT_LT((s.T_w_c.translation() - p0).norm(), 1e-12);
    EXPECT_LT(s.v_w.norm(), 1e-12);
    max_angle = std::max(max_angle, RotationAngle(traj.Pose(0).rotation().transpose() * s.T_w_c.rotation()));
    max_rate = std::max(max_rate, s.omega_c.norm());
  }
  EXPECT_GT(max_angle, 10 * kPi / 180);  // it does pan and tilt
  EXPECT_LT(max_rate, 1.3 * traj.options().angular_rate);
}

double MaxAcceleration(const ContinuousTrajectory& traj) {
  double m = 0;
  for (double t = 0; t <= traj.duration(); t += 0.005) m = std::max(m, traj.State(t).a_w.norm());
  return m;
}

TEST(TrajectoryProfileTest, ErraticAcceleratesMuchHarderThanSmooth) {
  for (uint64_t seed : {1, 2, 3}) {
    const ContinuousTrajectory smooth(Options(TrajectoryProfile::kSmooth, seed));
    const ContinuousTrajectory erratic(Options(TrajectoryProfile::kErratic, seed));
    const double a_smooth = MaxAcceleration(smooth), a_erratic = MaxAcceleration(erratic);
    EXPECT_GT(a_erratic, 5 * a_smooth) << "smooth " << a_smooth << " erratic " << a_erratic;
    // A larger jerk makes sharper changes.
    TrajectoryOptions mild = Options(TrajectoryProfile::kErratic, seed);
    mild.jerk = 0.3;
    EXPECT_LT(MaxAcceleration(ContinuousTrajectory(mild)), a_erratic);
  }
}

TEST(TrajectoryProfileTest, GroundCameraLooksAlongTravel) {
  for (TrajectoryProfile p : {TrajectoryProfile::kSmooth, TrajectoryProfile::kLoop}) {
    const ContinuousTrajectory traj(Options(p));
    double worst = 0;
    for (double t = 0; t <= traj.duration(); t += 0.05) {
      const TrajectoryState s = traj.State(t);
      worst = std::max(worst, AngleBetween(s.T_w_c.rotation().col(2), s.v_w));
    }
    EXPECT_LT(worst, 3 * kPi / 180) << ToString(p);
  }
}

TEST(TrajectoryProfileTest, CameraWorldStartFrame) {
  TrajectoryOptions o = Options(TrajectoryProfile::kSmooth);
  o.T_w_start = StartFrameForCameraWorld();
  const ContinuousTrajectory traj(o);
  // At t = 0 the camera frame is the camera-convention world.
  EXPECT_LT(RotationAngle(traj.Pose(0).rotation()), 1e-2);
  EXPECT_LT((traj.GravityWorld() - Eigen::Vector3d(0, 9.81, 0)).norm(), 1e-12);
}

TEST(TrajectoryProfileTest, UavHoversBanksAndKeepsAltitude) {
  TrajectoryOptions o = Options(TrajectoryProfile::kUav);
  o.duration_s = 60;
  const ContinuousTrajectory traj(o);
  double min_z = 1e9, max_z = -1e9, min_speed = 1e9, max_speed = 0, max_tilt = 0;
  for (double t = 0; t <= traj.duration(); t += 0.05) {
    const TrajectoryState s = traj.State(t);
    min_z = std::min(min_z, s.T_w_c.translation().z());
    max_z = std::max(max_z, s.T_w_c.translation().z());
    min_speed = std::min(min_speed, s.v_w.norm());
    max_speed = std::max(max_speed, s.v_w.norm());
    max_tilt = std::max(max_tilt, AngleBetween(-s.T_w_c.rotation().col(1), Eigen::Vector3d::UnitZ()));
  }
  EXPECT_GT(min_z, 0.4 * o.altitude);
  EXPECT_LT(max_z, 1.6 * o.altitude);
  EXPECT_LT(min_speed, 0.05);           // hovering
  EXPECT_GT(max_speed, 0.8 * o.speed);  // and flying
  EXPECT_GT(max_tilt, 2 * kPi / 180);   // banking / pitching: 6 DoF
}

TEST(TrajectoryProfileTest, NadirCameraLooksDown) {
  TrajectoryOptions o = Options(TrajectoryProfile::kUav);
  o.camera_tilt_deg = 90;
  const ContinuousTrajectory traj(o);
  EXPECT_LT(AngleBetween(traj.Pose(0).rotation().col(2), -Eigen::Vector3d::UnitZ()), 0.05);
}

}  // namespace
}  // namespace rsslam
