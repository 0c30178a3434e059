// IMU simulator: noise-free samples integrate back to the trajectory, the
// noise and bias statistics match the continuous-time densities, gravity and
// the frame bookkeeping are right.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {
namespace {

constexpr TrajectoryProfile kAllProfiles[] = {
    TrajectoryProfile::kSmooth, TrajectoryProfile::kErratic, TrajectoryProfile::kStatic,
    TrajectoryProfile::kPureRotation, TrajectoryProfile::kLoop, TrajectoryProfile::kUav};

TrajectoryOptions TrajOptions(TrajectoryProfile profile, double duration = 10) {
  TrajectoryOptions o;
  o.profile = profile;
  o.duration_s = duration;
  o.seed = 5;
  if (profile == TrajectoryProfile::kStatic) o.static_jitter = 0.002;
  return o;
}

ImuOptions NoiseFree() {
  ImuOptions o;
  o.gyro_noise_density = o.accel_noise_density = 0;
  o.gyro_bias_random_walk = o.accel_bias_random_walk = 0;
  return o;
}

struct NavState {
  Eigen::Quaterniond q;  // R_w_b
  Eigen::Vector3d v, p;
};

// Classic RK4 on (q, v, p) with step 2 / rate: the stage at the half step
// uses the sample in between, so every stage sees an exact measurement.
NavState Integrate(const ImuSimulator& imu, const NavState& start, size_t last) {
  const auto& s = imu.samples();
  const Eigen::Vector3d g = imu.gravity_w();
  auto deriv = [&](const NavState& x, const ImuSample& m, NavState* d) {
    const Eigen::Quaterniond w(0, m.gyro.x(), m.gyro.y(), m.gyro.z());
    d->q.coeffs() = 0.5 * (x.q * w).coeffs();
    d->v = x.q.toRotationMatrix() * m.accel + g;
    d->p = x.v;
  };
  auto add = [](const NavState& x, const NavState& d, double h) {
    NavState y;
    y.q.coeffs() = x.q.coeffs() + h * d.q.coeffs();
    y.v = x.v + h * d.v;
    y.p = x.p + h * d.p;
    return y;
  };
  NavState x = start;
  for (size_t k = 0; k + 2 <= last; k += 2) {
    const double h = s[k + 2].timestamp - s[k].timestamp;
    NavState k1, k2, k3, k4;
    deriv(x, s[k], &k1);
    deriv(add(x, k1, h / 2), s[k + 1], &k2);
    deriv(add(x, k2, h / 2), s[k + 1], &k3);
    deriv(add(x, k3, h), s[k + 2], &k4);
    x.q.coeffs() += h / 6 * (k1.q.coeffs() + 2 * k2.q.coeffs() + 2 * k3.q.coeffs() + k4.q.coeffs());
    x.q.normalize();
    x.v += h / 6 * (k1.v + 2 * k2.v + 2 * k3.v + k4.v);
    x.p += h / 6 * (k1.p + 2 * k2.p + 2 * k3.p + k4.p);
  }
  return x;
}

NavState TrueNav(const ImuTruth& t) {
  return {Eigen::Quaterniond(t.T_w_b.rotation()), t.v_w_b, t.T_w_b.translation()};
}

class ImuProfileTest : public ::testing::TestWithParam<TrajectoryProfile> {};

TEST_P(ImuProfileTest, NoiseFreeSamplesIntegrateBackToTheTrajectory) {
  const ContinuousTrajectory traj(TrajOptions(GetParam()));
  for (bool lever_arm : {false, true}) {
    ImuOptions o = NoiseFree();
    if (lever_arm) o.T_b_c = SE3(ExpSO3(Eigen::Vector3d(0.1, 0.2, -0.3)), Eigen::Vector3d(0.05, -0.1, 0.2));
    const ImuSimulator imu(o, traj);
    ASSERT_EQ(imu.samples().size(), 2001u);  // 10 s at 200 Hz
    const size_t last = imu.samples().size() - 1;
    const NavState end = Integrate(imu, TrueNav(imu.truth()[0]), last);
    const ImuTruth& truth = imu.truth()[last];
    const double pos_err = (end.p - truth.T_w_b.translation()).norm();
    const double rot_err_deg =
        RotationAngle(end.q.toRotationMatrix().transpose() * truth.T_w_b.rotation()) * 180 / M_PI;
    EXPECT_LT(pos_err, 0.01) << ToString(GetParam()) << " lever arm " << lever_arm;
    EXPECT_LT(rot_err_deg, 0.1) << ToString(GetParam()) << " lever arm " << lever_arm;
    RecordProperty(std::string("pos_err_m_") + (lever_arm ? "lever" : "colocated"), std::to_string(pos_err));
    std::printf("%s lever=%d pos_err=%.3g m rot_err=%.3g deg\n", ToString(GetParam()), lever_arm, pos_err, rot_err_deg);
    // The body pose is the camera pose moved by the extrinsic.
    const SE3 T_w_c = truth.T_w_b * o.T_b_c;
    EXPECT_LT((T_w_c.Matrix() - traj.Pose(truth.timestamp).Matrix()).norm(), 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(AllProfiles, ImuProfileTest, ::testing::ValuesIn(kAllProfiles),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(ImuSimulatorTest, DefaultOptionsValidBadOptionsRejected) {
  std::string error;
  EXPECT_TRUE(ImuOptions().IsValid(&error)) << error;
  ImuOptions o;
  o.rate_hz = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("rate_hz"), std::string::npos);
  o = ImuOptions();
  o.accel_noise_density = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("accel_noise_density"), std::string::npos);
  const ContinuousTrajectory traj(TrajOptions(TrajectoryProfile::kSmooth));
  EXPECT_THROW(ImuSimulator(o, traj), std::invalid_argument);
}

TEST(ImuSimulatorTest, StaticMeasuresOnlyGravity) {
  TrajectoryOptions t = TrajOptions(TrajectoryProfile::kStatic);
  t.static_jitter = 0;
  const ImuSimulator imu(NoiseFree(), ContinuousTrajectory(t));
  // Level camera (y down) in a z-up world: the specific force points up, -y.
  for (const ImuSample& s : imu.samples()) {
    EXPECT_LT((s.accel - Eigen::Vector3d(0, -9.81, 0)).norm(), 1e-9);
    EXPECT_LT(s.gyro.norm(), 1e-12);
  }
  // The same in a camera-convention world, where gravity is +y.
  t.T_w_start = StartFrameForCameraWorld();
  const ImuSimulator imu_cam(NoiseFree(), ContinuousTrajectory(t));
  EXPECT_LT((imu_cam.gravity_w() - Eigen::Vector3d(0, 9.81, 0)).norm(), 1e-12);
  EXPECT_LT((imu_cam.samples()[0].accel - Eigen::Vector3d(0, -9.81, 0)).norm(), 1e-9);
}

TEST(ImuSimulatorTest, NoiseStdMatchesDensityTimesSqrtRate) {
  const ContinuousTrajectory traj(TrajOptions(TrajectoryProfile::kSmooth, 30));
  ImuOptions o;
  o.gyro_noise_density = 2e-3;
  o.accel_noise_density = 3e-2;
  o.gyro_bias_random_walk = o.accel_bias_random_walk = 0;
  o.initial_gyro_bias = Eigen::Vector3d(0.01, -0.02, 0.03);
  o.initial_accel_bias = Eigen::Vector3d(-0.1, 0.05, 0.2);
  o.seed = 9;
  const ImuSimulator imu(o, traj);
  double sg = 0, sa = 0;
  Eigen::Vector3d mean_g = Eigen::Vector3d::Zero(), mean_a = Eigen::Vector3d::Zero();
  const double n = imu.samples().size();
  for (size_t k = 0; k < imu.samples().size(); ++k) {
    const ImuTruth& t = imu.truth()[k];
    const Eigen::Vector3d eg = imu.samples()[k].gyro - t.omega_b - t.gyro_bias;
    const Eigen::Vector3d ea = imu.samples()[k].accel - t.specific_force_b - t.accel_bias;
    sg += eg.squaredNorm();
    sa += ea.squaredNorm();
    mean_g += (imu.samples()[k].gyro - t.omega_b) / n;
    mean_a += (imu.samples()[k].accel - t.specific_force_b) / n;
  }
  const double expected_g = o.gyro_noise_density * std::sqrt(o.rate_hz);
  const double expected_a = o.accel_noise_density * std::sqrt(o.rate_hz);
  // 18003 values: the std estimate is good to about 0.5 %.
  EXPECT_NEAR(std::sqrt(sg / (3 * n)) / expected_g, 1.0, 0.03);
  EXPECT_NEAR(std::sqrt(sa / (3 * n)) / expected_a, 1.0, 0.03);
  EXPECT_LT((mean_g - o.initial_gyro_bias).norm(), 4 * expected_g / std::sqrt(n));
  EXPECT_LT((mean_a - o.initial_accel_bias).norm(), 4 * expected_a / std::sqrt(n));
}

TEST(ImuSimulatorTest, BiasRandomWalkIncrementsMatchDensity) {
  const ContinuousTrajectory traj(TrajOptions(TrajectoryProfile::kSmooth, 30));
  ImuOptions o;
  o.gyro_bias_random_walk = 1e-3;
  o.accel_bias_random_walk = 1e-2;
  const ImuSimulator imu(o, traj);
  double sg = 0, sa = 0;
  const size_t n = imu.truth().size() - 1;
  for (size_t k = 0; k < n; ++k) {
    sg += (imu.truth()[k + 1].gyro_bias - imu.truth()[k].gyro_bias).squaredNorm();
    sa += (imu.truth()[k + 1].accel_bias - imu.truth()[k].accel_bias).squaredNorm();
  }
  EXPECT_NEAR(std::sqrt(sg / (3 * n)) / (o.gyro_bias_random_walk / std::sqrt(o.rate_hz)), 1.0, 0.03);
  EXPECT_NEAR(std::sqrt(sa / (3 * n)) / (o.accel_bias_random_walk / std::sqrt(o.rate_hz)), 1.0, 0.03);
}

TEST(ImuSimulatorTest, DeterministicAndSeeded) {
  const ContinuousTrajectory traj(TrajOptions(TrajectoryProfile::kErratic));
  ImuOptions o;
  o.seed = 3;
  const ImuSimulator a(o, traj), b(o, traj);
  o.seed = 4;
  const ImuSimulator c(o, traj);
  double diff = 0;
  for (size_t k = 0; k < a.samples().size(); ++k) {
    ASSERT_TRUE(a.samples()[k].gyro == b.samples()[k].gyro);
    ASSERT_TRUE(a.samples()[k].accel == b.samples()[k].accel);
    diff += (a.samples()[k].gyro - c.samples()[k].gyro).norm();
  }
  EXPECT_GT(diff, 0);
}

TEST(ImuSimulatorTest, BetweenGivesTheSamplesOfEachCameraInterval) {
  const ContinuousTrajectory traj(TrajOptions(TrajectoryProfile::kSmooth));
  const ImuSimulator imu(ImuOptions(), traj);
  const Trajectory frames = traj.Sample();  // 20 Hz
  size_t total = 0;
  for (size_t i = 1; i < frames.size(); ++i) {
    const std::vector<ImuSample> s = imu.Between(frames[i - 1].timestamp, frames[i].timestamp);
    ASSERT_EQ(s.size(), 10u) << "frame " << i;
    EXPECT_GT(s.front().timestamp, frames[i - 1].timestamp);
    EXPECT_EQ(s.back().timestamp, frames[i].timestamp);
    total += s.size();
  }
  EXPECT_EQ(total + 1, imu.samples().size());
  EXPECT_TRUE(imu.Between(5.0, 4.0).empty());
}

}  // namespace
}  // namespace rsslam
