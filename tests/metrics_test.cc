// Trajectory metrics: statistics as numpy, Umeyama on synthetic similarity
// transforms, RPE pair selection as evo, the KITTI devkit metric and drift on
// constructed cases, and the evo reference values of ../shared/data.
#include "rsslam/experiments/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "rsslam/core/trajectory_io.h"
#include "test_data.h"

namespace rsslam {
namespace {

std::vector<SE3> Poses(const Trajectory& t) {
  std::vector<SE3> out;
  for (const auto& p : t) out.push_back(p.T_w_c);
  return out;
}

// A smooth random 3D path of n poses.
std::vector<SE3> RandomPath(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<SE3> poses;
  SE3 T;
  for (size_t i = 0; i < n; ++i) {
    Vector6d xi;
    xi << 1.0 + 0.1 * g(rng), 0.2 * g(rng), 0.2 * g(rng), 0.05 * g(rng), 0.05 * g(rng),
        0.05 * g(rng);
    T = T * SE3::Exp(xi);
    poses.push_back(T);
  }
  return poses;
}

// Poses along the x axis, `step` metres apart.
std::vector<SE3> StraightLine(size_t n, double step) {
  std::vector<SE3> poses;
  for (size_t i = 0; i < n; ++i) poses.emplace_back(Eigen::Matrix3d::Identity(),
                                                    Eigen::Vector3d(step * i, 0, 0));
  return poses;
}

double RelativeError(double value, double expected) {
  return std::abs(value - expected) / std::abs(expected);
}

TEST(Names, RoundTripAndListKnownNames) {
  for (Alignment a : {Alignment::kNone, Alignment::kSE3, Alignment::kSim3}) {
    EXPECT_EQ(AlignmentFromString(ToString(a)), a);
  }
  EXPECT_EQ(DeltaUnitFromString("m"), DeltaUnit::kMeters);
  EXPECT_EQ(DeltaUnitFromString("frames"), DeltaUnit::kFrames);
  try {
    AlignmentFromString("sim2");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("none, se3, sim3"), std::string::npos);
  }
  EXPECT_THROW(DeltaUnitFromString("s"), std::invalid_argument);
}

TEST(Statistics, AsNumpy) {
  const Statistics s = ComputeStatistics({4, 1, 3, 2});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);  // mean of the two middle values
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));  // population std (ddof = 0)
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_EQ(s.min, 1);
  EXPECT_EQ(s.max, 4);
  EXPECT_EQ(ComputeStatistics({5, 1, 3}).median, 3);
  EXPECT_THROW(ComputeStatistics({}), std::invalid_argument);
  const std::string json = s.ToJson();
  for (const char* key : {"\"rmse\": ", "\"mean\": 2.5", "\"median\": 2.5", "\"std\": ",
                          "\"min\": 1", "\"max\": 4", "\"count\": 4"}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << " in " << json;
  }
}

TEST(Umeyama, RecoversKnownSim3) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  Sim3 truth;
  truth.R = ExpSO3(Eigen::Vector3d(0.3, -1.2, 2.0));
  truth.t = Eigen::Vector3d(5, -3, 12);
  truth.scale = 2.7;
  std::vector<Eigen::Vector3d> from, to;
  for (int i = 0; i < 100; ++i) {
    from.emplace_back(10 * g(rng), 10 * g(rng), 10 * g(rng));
    to.push_back(truth * from.back());
  }
  const UmeyamaResult sim3 = UmeyamaAlignment(from, to, true);
  ASSERT_TRUE(sim3.success);
  EXPECT_LT((sim3.T_to_from.R - truth.R).norm(), 1e-12);
  EXPECT_LT((sim3.T_to_from.t - truth.t).norm(), 1e-10);
  EXPECT_NEAR(sim3.T_to_from.scale, truth.scale, 1e-12);
  EXPECT_NEAR(sim3.T_to_from.R.determinant(), 1.0, 1e-12);

  // Rigid data: SE(3) alignment recovers the motion with scale 1.
  truth.scale = 1;
  for (size_t i = 0; i < from.size(); ++i) to[i] = truth * from[i];
  const UmeyamaResult se3 = UmeyamaAlignment(from, to, false);
  ASSERT_TRUE(se3.success);
  EXPECT_EQ(se3.T_to_from.scale, 1.0);
  EXPECT_LT((se3.T_to_from.R - truth.R).norm(), 1e-12);
  EXPECT_LT((se3.T_to_from.t - truth.t).norm(), 1e-10);
}

TEST(Umeyama, MirroredPointsGiveARotationNotAReflection) {
  std::vector<Eigen::Vector3d> from, to;
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int i = 0; i < 20; ++i) {
    from.emplace_back(g(rng), g(rng), g(rng));
    to.emplace_back(-from.back().x(), from.back().y(), from.back().z());
  }
  const UmeyamaResult r = UmeyamaAlignment(from, to, false);
  ASSERT_TRUE(r.success);
  EXPECT_TRUE(IsRotation(r.T_to_from.R, 1e-12));
}

TEST(Umeyama, DegenerateInputFails) {
  std::vector<Eigen::Vector3d> same = {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}};
  EXPECT_FALSE(UmeyamaAlignment(same, same, true).success);
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 2, 3}};
  EXPECT_FALSE(UmeyamaAlignment(two, two, false).success);
  EXPECT_THROW(UmeyamaAlignment(two, line, false), std::invalid_argument);
}

// A straight path (collinear positions, e.g. a straight drive): the rotation
// about the line is free, but the alignment, and so the ATE, is still defined.
TEST(Umeyama, CollinearPointsAlignWithAFreeRotationAboutTheLine) {
  std::vector<Eigen::Vector3d> from, to;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  for (int i = 0; i < 6; ++i) {
    from.emplace_back(0.5 * i, 0, 0);
    to.push_back(2.0 * (R * from.back()) + Eigen::Vector3d(1, -2, 4));
  }
  const UmeyamaResult r = UmeyamaAlignment(from, to, true);
  ASSERT_TRUE(r.success);
  EXPECT_TRUE(IsRotation(r.T_to_from.R, 1e-12));
  EXPECT_NEAR(r.T_to_from.scale, 2.0, 1e-12);
  for (size_t i = 0; i < from.size(); ++i)
    EXPECT_LT((r.T_to_from * from[i] - to[i]).norm(), 1e-12) << i;
}

TEST(Ate, ZeroAfterAligningATransformedCopy) {
  const std::vector<SE3> ref = RandomPath(200, 11);
  Sim3 T;
  T.R = ExpSO3(Eigen::Vector3d(0.1, 0.5, -0.7));
  T.t = Eigen::Vector3d(1, 2, 3);
  T.scale = 0.4;
  std::vector<SE3> est;
  for (const SE3& P : ref) est.push_back(T * P);
  const AteResult sim3 = ComputeAte(ref, est, Alignment::kSim3);
  ASSERT_TRUE(sim3.success);
  EXPECT_LT(sim3.stats.max, 1e-9);
  EXPECT_NEAR(sim3.T_ref_est.scale, 1 / T.scale, 1e-12);
  // Without the scale the error cannot vanish; without alignment it is larger still.
  const AteResult se3 = ComputeAte(ref, est, Alignment::kSE3);
  const AteResult none = ComputeAte(ref, est, Alignment::kNone);
  EXPECT_GT(se3.stats.rmse, 1.0);
  EXPECT_GE(none.stats.rmse, se3.stats.rmse);
  EXPECT_EQ(none.stats.count, ref.size());
  EXPECT_THROW(ComputeAte(ref, std::vector<SE3>(ref.begin(), ref.end() - 1), Alignment::kNone),
               std::invalid_argument);
}

TEST(Rpe, ConsecutivePairsInFramesAndMetres) {
  const std::vector<SE3> line = StraightLine(10, 1.0);
  const std::vector<std::pair<size_t, size_t>> frames = {{0, 3}, {3, 6}, {6, 9}};
  EXPECT_EQ(ConsecutivePairs(line, 3, DeltaUnit::kFrames), frames);
  // evo filter_pairs_by_path: indices where the path since the last index
  // reaches 2.5 m (3, 6, 9), pose 0 not among them.
  const std::vector<std::pair<size_t, size_t>> metres = {{3, 6}, {6, 9}};
  EXPECT_EQ(ConsecutivePairs(line, 2.5, DeltaUnit::kMeters), metres);
  EXPECT_TRUE(ConsecutivePairs(line, 20, DeltaUnit::kMeters).empty());
}

TEST(Rpe, RigidMotionOfTheWholeEstimateDoesNotChangeIt) {
  const std::vector<SE3> ref = RandomPath(300, 5);
  const SE3 T = SE3::Exp((Vector6d() << 3, -1, 2, 0.4, -0.2, 1.0).finished());
  std::vector<SE3> est;
  for (const SE3& P : ref) est.push_back(T * P);
  for (DeltaUnit unit : {DeltaUnit::kFrames, DeltaUnit::kMeters}) {
    RpeOptions options;
    options.delta = 10;
    options.delta_unit = unit;
    const RpeResult r = ComputeRpe(ref, est, options);
    ASSERT_TRUE(r.success);
    EXPECT_LT(r.stats.max, 1e-9);
  }
}

TEST(Rpe, MeasuresTheRelativeTranslationError) {
  // One relative motion of the estimate is 0.1 m too long in x: only pairs
  // spanning it see an error, of 0.1 m.
  const std::vector<SE3> ref = StraightLine(11, 1.0);
  std::vector<SE3> est = ref;
  for (size_t i = 5; i < est.size(); ++i) {
    est[i] = SE3(Eigen::Matrix3d::Identity(), ref[i].translation() + Eigen::Vector3d(0.1, 0, 0));
  }
  RpeOptions options;
  options.delta = 2;
  options.pairs_from_reference = true;
  const RpeResult r = ComputeRpe(ref, est, options);
  ASSERT_TRUE(r.success);
  ASSERT_EQ(r.errors.size(), 5u);  // (0,2) (2,4) (4,6) (6,8) (8,10)
  for (size_t k = 0; k < r.errors.size(); ++k) {
    EXPECT_NEAR(r.errors[k], k == 2 ? 0.1 : 0.0, 1e-12) << "pair " << k;
  }
  RpeOptions bad;
  bad.delta = 1.5;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_THROW(ComputeRpe(ref, est, bad), std::invalid_argument);
  EXPECT_TRUE(RpeOptions().IsValid(nullptr));
  RpeOptions far;
  far.delta = 100;
  far.delta_unit = DeltaUnit::kMeters;
  const RpeResult none = ComputeRpe(ref, est, far);
  EXPECT_FALSE(none.success);
  EXPECT_NE(none.message.find("too short"), std::string::npos);
}

TEST(KittiMetric, ScaleErrorOnAStraightLine) {
  // 1% too long everywhere: each segment's error is 1% of the distance its
  // frames actually span (the first frame strictly beyond the segment length).
  const std::vector<SE3> ref = StraightLine(1001, 1.0);
  const std::vector<SE3> est = StraightLine(1001, 1.01);
  const KittiOdometryResult k = ComputeKittiOdometryError(ref, est);
  ASSERT_TRUE(k.success) << k.message;
  double expected = 0;
  size_t segments = 0;
  for (int len = 100; len <= 800; len += 100) {
    for (int first = 0; first + len + 1 <= 1000; first += 10) {
      expected += 0.01 * (len + 1) / len;
      ++segments;
    }
  }
  EXPECT_EQ(k.segments, segments);
  EXPECT_NEAR(k.translation_percent, 100 * expected / segments, 1e-9);
  EXPECT_NEAR(k.rotation_deg_per_m, 0.0, 1e-12);
  EXPECT_EQ(k.per_length.size(), 8u);
  EXPECT_NEAR(k.path_length, 1000, 1e-9);
}

TEST(KittiMetric, RotationErrorInDegreesPerMetre) {
  // The estimate turns 1 degree about z per 100 m, the reference not at all.
  const std::vector<SE3> ref = StraightLine(301, 1.0);
  std::vector<SE3> est;
  for (size_t i = 0; i < ref.size(); ++i) {
    est.emplace_back(ExpSO3(Eigen::Vector3d(0, 0, (M_PI / 180) * i / 100.0)),
                     ref[i].translation());
  }
  const KittiOdometryResult k = ComputeKittiOdometryError(ref, est);
  ASSERT_TRUE(k.success);
  ASSERT_FALSE(k.per_length.empty());
  // Segments of 100 m span 101 frames: 1.01 degrees over 100 m.
  EXPECT_NEAR(k.per_length[0].rotation_deg_per_m, 1.01 / 100, 1e-9);
}

TEST(KittiMetric, SaysWhenTheSequenceIsTooShort) {
  const std::vector<SE3> ref = StraightLine(51, 1.0);  // 50 m, like the KITTI excerpts
  const KittiOdometryResult k = ComputeKittiOdometryError(ref, ref);
  EXPECT_FALSE(k.success);
  EXPECT_EQ(k.segments, 0u);
  EXPECT_NE(k.message.find("too short"), std::string::npos) << k.message;
  EXPECT_NE(k.message.find("100 m"), std::string::npos) << k.message;
}

TEST(Drift, EndPointErrorOverPathLength) {
  const std::vector<SE3> ref = StraightLine(101, 1.0);  // 100 m
  std::vector<SE3> est = ref;
  est.back() = SE3(Eigen::Matrix3d::Identity(), ref.back().translation() + Eigen::Vector3d(0, 2, 0));
  const DriftResult d = ComputeEndPointDrift(ref, est);
  ASSERT_TRUE(d.success);
  EXPECT_NEAR(d.path_length, 100, 1e-12);
  EXPECT_NEAR(d.end_point_error, 2, 1e-12);
  EXPECT_NEAR(d.drift_percent, 2, 1e-12);
  EXPECT_FALSE(ComputeEndPointDrift({SE3()}, {SE3()}).success);  // zero-length path
}

// --- evo's reference values (../shared/data/README.md) ---------------------

class EvoKitti00 : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto dir = ::rsslam::testing::SharedDataPath("trajectories");
    if (dir.empty()) GTEST_SKIP() << "real data not found (set RSSLAM_SHARED_DATA)";
    // As evo reads them: the print-rounded rotations are not re-projected.
    TrajectoryReadOptions raw;
    raw.orthonormalize_rotations = false;
    ref_ = Poses(ReadKittiTrajectory((dir / "KITTI_00_gt.txt").string(), {}, raw));
    est_ = Poses(ReadKittiTrajectory((dir / "KITTI_00_ORB.txt").string(), {}, raw));
  }
  std::vector<SE3> ref_, est_;
};

TEST_F(EvoKitti00, ApeSe3MatchesEvo) {
  const AteResult ate = ComputeAte(ref_, est_, Alignment::kSE3);
  ASSERT_TRUE(ate.success);
  EXPECT_EQ(ate.stats.count, 4541u);
  EXPECT_LT(RelativeError(ate.stats.rmse, 1.3034497145650266), 1e-6);
  EXPECT_LT(RelativeError(ate.stats.mean, 1.1569971285389768), 1e-6);
  EXPECT_LT(RelativeError(ate.stats.median, 1.065624769555848), 1e-6);
  EXPECT_LT(RelativeError(ate.stats.max, 3.587949120678954), 1e-6);
  EXPECT_LT(RelativeError(ate.stats.min, 0.06931322021483087), 1e-6);
}

TEST_F(EvoKitti00, Rpe10MetresMatchesEvo) {
  RpeOptions options;
  options.delta = 10;
  options.delta_unit = DeltaUnit::kMeters;
  const RpeResult rpe = ComputeRpe(ref_, est_, options);
  ASSERT_TRUE(rpe.success) << rpe.message;
  EXPECT_LT(RelativeError(rpe.stats.rmse, 0.22626134329310163), 1e-6);
  EXPECT_LT(RelativeError(rpe.stats.mean, 0.16901737200653275), 1e-6);
  EXPECT_LT(RelativeError(rpe.stats.median, 0.13848432516645606), 1e-6);
  EXPECT_LT(RelativeError(rpe.stats.max, 1.2722090778658726), 1e-6);
  // SE(3) alignment leaves the RPE unchanged (left-invariant).
  options.alignment = Alignment::kSE3;
  EXPECT_LT(RelativeError(ComputeRpe(ref_, est_, options).stats.rmse, 0.22626134329310163), 1e-9);
}

TEST_F(EvoKitti00, ProjectedRotationsMoveTheRpeBeyondTheTolerance) {
  // Why eval reads KITTI without projection: the SVD projection of the
  // 1e-7-rounded rotations shifts the RPE median by ~2e-6 (relative).
  const auto dir = ::rsslam::testing::SharedDataPath("trajectories");
  const std::vector<SE3> ref = Poses(ReadKittiTrajectory((dir / "KITTI_00_gt.txt").string()));
  const std::vector<SE3> est = Poses(ReadKittiTrajectory((dir / "KITTI_00_ORB.txt").string()));
  RpeOptions options;
  options.delta = 10;
  options.delta_unit = DeltaUnit::kMeters;
  const double median = ComputeRpe(ref, est, options).stats.median;
  EXPECT_GT(RelativeError(median, 0.13848432516645606), 1e-6);
  EXPECT_LT(RelativeError(median, 0.13848432516645606), 1e-4);
}

TEST_F(EvoKitti00, KittiMetricIsPlausible) {
  const KittiOdometryResult k = ComputeKittiOdometryError(ref_, est_);
  ASSERT_TRUE(k.success);
  EXPECT_NEAR(k.path_length, 3724.2, 1.0);  // KITTI 00 is 3.7 km
  EXPECT_EQ(k.per_length.size(), 8u);
  // ORB-SLAM2 stereo on 00: well under 2 % and 0.01 deg/m.
  EXPECT_GT(k.translation_percent, 0.1);
  EXPECT_LT(k.translation_percent, 2.0);
  EXPECT_LT(k.rotation_deg_per_m, 0.01);
}

// The TUM and EuRoC pairs after association: the SE(3) alignment must be a
// local minimum of the RMSE (checked by perturbing it in all 6 directions),
// which tests Umeyama independently of its own formulas.
TEST(EvoPairs, AssociatedAteIsALocalMinimum) {
  RSSLAM_REQUIRE_SHARED_DATA(dir, "trajectories");
  TrajectoryReadOptions options;
  options.allow_duplicate_timestamps = true;
  struct Case {
    std::string ref, est;
    TrajectoryFormat ref_format;
    double max_rmse;  // m, plausibility
  };
  for (const Case& c : std::vector<Case>{
           {"fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", TrajectoryFormat::kTum, 0.1},
           {"freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", TrajectoryFormat::kTum,
            0.05},
           {"V102_groundtruth.csv", "V102.txt", TrajectoryFormat::kEuroc, 0.5}}) {
    const Trajectory ref = ReadTrajectory((dir / c.ref).string(), c.ref_format, options);
    const Trajectory est = ReadTumTrajectory((dir / c.est).string(), options);
    std::vector<SE3> r, e;
    for (const auto& [i, j] : AssociateByTimestamp(ref, est, 0.01)) {
      r.push_back(ref[i].T_w_c);
      e.push_back(est[j].T_w_c);
    }
    ASSERT_GT(r.size(), 0.7 * std::min(ref.size(), est.size())) << c.est;
    const AteResult ate = ComputeAte(r, e, Alignment::kSE3);
    ASSERT_TRUE(ate.success) << c.est;
    EXPECT_GT(ate.stats.rmse, 0.0) << c.est;
    EXPECT_LT(ate.stats.rmse, c.max_rmse) << c.est;
    auto rmse_with = [&](const Sim3& T) {
      double sum = 0;
      for (size_t k = 0; k < r.size(); ++k) sum += (T * e[k].translation() - r[k].translation()).squaredNorm();
      return std::sqrt(sum / r.size());
    };
    EXPECT_NEAR(rmse_with(ate.T_ref_est), ate.stats.rmse, 1e-12);
    for (int axis = 0; axis < 6; ++axis) {
      for (double sign : {-1.0, 1.0}) {
        Sim3 T = ate.T_ref_est;
        if (axis < 3) {
          T.t(axis) += sign * 1e-3;
        } else {
          Eigen::Vector3d phi = Eigen::Vector3d::Zero();
          phi(axis - 3) = sign * 1e-3;
          T.R = ExpSO3(phi) * T.R;
        }
        EXPECT_GT(rmse_with(T), ate.stats.rmse) << c.est << " axis " << axis;
      }
    }
    // Sim(3) can only do better.
    EXPECT_LE(ComputeAte(r, e, Alignment::kSim3).stats.rmse, ate.stats.rmse + 1e-12) << c.est;
  }
}

}  // namespace
}  // namespace rsslam
