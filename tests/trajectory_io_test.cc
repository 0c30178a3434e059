// Trajectory files: write -> read round trips in the three formats, the real
// evo / TUM / EuRoC files, association, and one test per kind of bad input
// (each InputError must name the file and the line).
#include "rsslam/core/trajectory_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "rsslam/core/errors.h"
#include "test_data.h"

namespace rsslam {
namespace {

using ::rsslam::testing::TempDir;

Trajectory RandomTrajectory(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Trajectory t;
  // Stamps as EuRoC gives them (integer ns read as seconds) so that all
  // three formats can represent them.
  long long ns = 1403715524907143168LL;
  for (size_t i = 0; i < n; ++i) {
    StampedPose p;
    ns += 50000000 + static_cast<long long>(std::abs(g(rng)) * 1e6);
    p.timestamp = static_cast<double>(ns) / 1e9;
    p.T_w_c = SE3(ExpSO3(Eigen::Vector3d(g(rng), g(rng), g(rng))),
                  Eigen::Vector3d(10 * g(rng), 10 * g(rng), 10 * g(rng)));
    t.push_back(p);
  }
  return t;
}

std::string WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path.string();
}

// The InputError thrown by `fn`, failing the test if there is none.
template <typename Fn>
InputError CatchInputError(Fn fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError thrown";
  return InputError("", 0, "none");
}

TEST(TrajectoryFormat, NamesRoundTrip) {
  for (TrajectoryFormat f :
       {TrajectoryFormat::kTum, TrajectoryFormat::kKitti, TrajectoryFormat::kEuroc}) {
    EXPECT_EQ(TrajectoryFormatFromString(ToString(f)), f);
  }
  try {
    TrajectoryFormatFromString("bag");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tum, kitti, euroc"), std::string::npos);
  }
}

TEST(TrajectoryIo, KittiRoundTripIsExact) {
  TempDir dir;
  const Trajectory t = RandomTrajectory(50, 1);
  const std::string path = (dir.path() / "t.kitti").string();
  WriteKittiTrajectory(path, t);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  std::vector<double> times;
  for (const auto& p : t) times.push_back(p.timestamp);
  const Trajectory back = ReadKittiTrajectory(path, times);
  ASSERT_EQ(back.size(), t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(back[i].timestamp, t[i].timestamp);
    // Bitwise: the writer prints round-trip digits and the reader does not
    // re-project a rotation that is orthonormal to machine precision.
    EXPECT_EQ(back[i].T_w_c.Matrix3x4(), t[i].T_w_c.Matrix3x4()) << "pose " << i;
  }
  // Without times the stamps are the frame index.
  const Trajectory indexed = ReadKittiTrajectory(path);
  EXPECT_EQ(indexed[7].timestamp, 7.0);
}

// Quaternion formats: stamps and positions exact; the rotation passes
// through a quaternion, so it is equal to a few ulps (4e-15), not bitwise.
void ExpectQuaternionRoundTrip(TrajectoryFormat format) {
  TempDir dir;
  const Trajectory t = RandomTrajectory(50, 2);
  const std::string path = (dir.path() / "t.txt").string();
  WriteTrajectory(path, t, format);
  const Trajectory back = ReadTrajectory(path, format);
  ASSERT_EQ(back.size(), t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(back[i].timestamp, t[i].timestamp) << "pose " << i;
    EXPECT_EQ(back[i].T_w_c.translation(), t[i].T_w_c.translation()) << "pose " << i;
    EXPECT_LT((back[i].T_w_c.rotation() - t[i].T_w_c.rotation()).cwiseAbs().maxCoeff(), 4e-15);
  }
  // A second round trip reproduces the file: the text is stable.
  const std::string path2 = (dir.path() / "t2.txt").string();
  WriteTrajectory(path2, back, format);
  const Trajectory again = ReadTrajectory(path2, format);
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_LT((again[i].T_w_c.rotation() - t[i].T_w_c.rotation()).cwiseAbs().maxCoeff(), 4e-15);
  }
}

TEST(TrajectoryIo, TumRoundTrip) { ExpectQuaternionRoundTrip(TrajectoryFormat::kTum); }
TEST(TrajectoryIo, EurocRoundTrip) { ExpectQuaternionRoundTrip(TrajectoryFormat::kEuroc); }

TEST(TrajectoryIo, WriterReplacesAtomically) {
  TempDir dir;
  const std::string path = (dir.path() / "t.tum").string();
  WriteTumTrajectory(path, RandomTrajectory(5, 3));
  WriteTumTrajectory(path, RandomTrajectory(3, 4));
  EXPECT_EQ(ReadTumTrajectory(path).size(), 3u);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(TrajectoryIo, ReadsTumEurocAndKittiFilesOfEvo) {
  RSSLAM_REQUIRE_SHARED_DATA(dir, "trajectories");
  const Trajectory kitti = ReadKittiTrajectory((dir / "KITTI_00_gt.txt").string());
  EXPECT_EQ(kitti.size(), 4541u);
  for (const auto& p : kitti) ASSERT_TRUE(IsRotation(p.T_w_c.rotation(), 1e-12));
  // Kept as read: print-rounded, orthonormal only to ~1e-6.
  TrajectoryReadOptions raw;
  raw.orthonormalize_rotations = false;
  const Trajectory kitti_raw = ReadKittiTrajectory((dir / "KITTI_00_ORB.txt").string(), {}, raw);
  EXPECT_EQ(kitti_raw[0].T_w_c.rotation()(1, 1), 0.999999940);

  const Trajectory fr1 = ReadTumTrajectory((dir / "freiburg1_xyz-groundtruth.txt").string());
  EXPECT_EQ(fr1.size(), 3000u);
  EXPECT_DOUBLE_EQ(fr1.front().timestamp, 1305031098.6659);

  // EuRoC: ns -> s, quaternion w first.
  const Trajectory v102 = ReadEurocTrajectory((dir / "V102_groundtruth.csv").string());
  EXPECT_EQ(v102.size(), 16702u);
  EXPECT_NEAR(v102.front().timestamp, 1403715524.907143168, 1e-6);
  const Eigen::Quaterniond q(0.161996, 0.789985, -0.205376, 0.554528);
  EXPECT_LT((v102.front().T_w_c.rotation() - q.normalized().toRotationMatrix()).norm(), 1e-12);
  EXPECT_EQ(v102.front().T_w_c.translation(), Eigen::Vector3d(0.515356, 1.996773, 0.971104));
}

TEST(TrajectoryIo, RealFilesWithRepeatedStampsNeedTheOption) {
  RSSLAM_REQUIRE_SHARED_DATA(dir, "trajectories");
  const std::string gt = (dir / "fr2_desk_groundtruth.txt").string();
  const InputError e = CatchInputError([&] { ReadTumTrajectory(gt); });
  EXPECT_EQ(e.line(), 10863);
  EXPECT_NE(e.detail().find("duplicate timestamp"), std::string::npos);
  TrajectoryReadOptions options;
  options.allow_duplicate_timestamps = true;
  const Trajectory t = ReadTumTrajectory(gt, options);
  size_t repeats = 0;
  for (size_t i = 1; i < t.size(); ++i) repeats += t[i].timestamp == t[i - 1].timestamp;
  EXPECT_EQ(repeats, 1u);
}

TEST(TrajectoryIo, TimestampsFile) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "times.txt", "0.0\n1.036e-01\n2.07e-01\n");
  const std::vector<double> times = ReadTimestamps(path);
  ASSERT_EQ(times.size(), 3u);
  EXPECT_EQ(times[1], 0.1036);
  const std::string poses =
      WriteText(dir.path() / "p.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 1 0 1 0 0 0 0 1 0\n");
  const InputError e = CatchInputError([&] { ReadKittiTrajectory(poses, times); });
  EXPECT_EQ(e.file(), poses);
  EXPECT_NE(e.detail().find("3 timestamps"), std::string::npos);
}

// --- Association -----------------------------------------------------------

Trajectory Stamps(const std::vector<double>& times) {
  Trajectory t;
  for (double s : times) t.push_back({s, SE3()});
  return t;
}

TEST(Associate, NearestWithinMaxDifference) {
  // Binary fractions, so that the tie below is exact.
  const Trajectory ref = Stamps({0.0, 0.25, 0.5, 0.75, 1.0, 1.25});
  const Trajectory est = Stamps({0.00390625, 0.2421875, 0.625, 1.0078125});
  const auto pairs = AssociateByTimestamp(ref, est, 0.01);
  // 0.625 is 0.125 from both neighbours: no pair.
  const std::vector<std::pair<size_t, size_t>> expected = {{0, 0}, {1, 1}, {4, 3}};
  EXPECT_EQ(pairs, expected);
  // With a wide window the tie at 0.625 goes to the earlier stamp (numpy.argmin).
  const auto wide = AssociateByTimestamp(ref, est, 0.2);
  ASSERT_EQ(wide.size(), 4u);
  EXPECT_EQ(wide[2], std::make_pair(size_t{2}, size_t{2}));
}

// Brute force, as evo's matching_time_indices: for every stamp of the shorter
// trajectory, the first argmin over all stamps of the longer one.
std::vector<std::pair<size_t, size_t>> BruteForceAssociate(const Trajectory& ref,
                                                           const Trajectory& est, double max) {
  const bool est_longer = est.size() > ref.size();
  const Trajectory& s = est_longer ? ref : est;
  const Trajectory& l = est_longer ? est : ref;
  std::vector<std::pair<size_t, size_t>> out;
  for (size_t i = 0; i < s.size(); ++i) {
    size_t best = 0;
    for (size_t j = 1; j < l.size(); ++j) {
      if (std::abs(l[j].timestamp - s[i].timestamp) < std::abs(l[best].timestamp - s[i].timestamp))
        best = j;
    }
    if (std::abs(l[best].timestamp - s[i].timestamp) <= max) {
      out.emplace_back(est_longer ? i : best, est_longer ? best : i);
    }
  }
  return out;
}

TEST(Associate, MatchesBruteForceOnRealPairs) {
  RSSLAM_REQUIRE_SHARED_DATA(dir, "trajectories");
  TrajectoryReadOptions options;
  options.allow_duplicate_timestamps = true;
  struct Case {
    std::string ref, est;
    TrajectoryFormat ref_format;
    size_t min_pairs;
  };
  const std::vector<Case> cases = {
      {"fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", TrajectoryFormat::kTum, 2100},  // mocap gaps: 719 of 2893 unmatched
      {"freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", TrajectoryFormat::kTum, 780},
      {"V102_groundtruth.csv", "V102.txt", TrajectoryFormat::kEuroc, 790},
  };
  for (const Case& c : cases) {
    const Trajectory ref = ReadTrajectory((dir / c.ref).string(), c.ref_format, options);
    const Trajectory est = ReadTumTrajectory((dir / c.est).string(), options);
    const auto pairs = AssociateByTimestamp(ref, est, 0.01);
    EXPECT_EQ(pairs, BruteForceAssociate(ref, est, 0.01)) << c.est;
    EXPECT_GE(pairs.size(), c.min_pairs) << c.est;
    EXPECT_LE(pairs.size(), std::min(ref.size(), est.size())) << c.est;
    for (const auto& [i, j] : pairs) {
      ASSERT_LE(std::abs(ref[i].timestamp - est[j].timestamp), 0.01);
    }
  }
}

// --- Bad input: one test per case, each naming file and line ---------------

TEST(TrajectoryBadInput, MissingFile) {
  const std::string path = "/nonexistent/rsslam/traj.txt";
  const InputError e = CatchInputError([&] { ReadTumTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  EXPECT_NE(e.detail().find("cannot open"), std::string::npos);
}

TEST(TrajectoryBadInput, WrongColumnCount) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.txt",
                                     "# timestamp tx ty tz qx qy qz qw\n"
                                     "1.0 0 0 0 0 0 0 1\n"
                                     "2.0 0 0 0 0 0 1\n");
  const InputError e = CatchInputError([&] { ReadTumTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(e.detail().find("expected 8 columns"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find(path + ":3:"), std::string::npos);
}

TEST(TrajectoryBadInput, NonNumericValue) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.kitti",
                                     "1 0 0 0 0 1 0 0 0 0 1 0\n"
                                     "1 0 0 0 0 1 0 abc 0 0 1 0\n");
  const InputError e = CatchInputError([&] { ReadKittiTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(e.detail().find("expected a number"), std::string::npos) << e.what();
}

TEST(TrajectoryBadInput, NanValue) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.csv",
                                     "#timestamp,px,py,pz,qw,qx,qy,qz\n"
                                     "1000,0,0,0,1,0,0,0\n"
                                     "2000,0,nan,0,1,0,0,0\n");
  const InputError e = CatchInputError([&] { ReadEurocTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(e.detail().find("finite number"), std::string::npos) << e.what();
}

TEST(TrajectoryBadInput, NonOrthonormalRotation) {
  TempDir dir;
  // Row 2 scaled by 1.01: far beyond print rounding.
  const std::string path = WriteText(dir.path() / "t.kitti",
                                     "1 0 0 0 0 1 0 0 0 0 1 0\n"
                                     "1 0 0 0 0 1.01 0 0 0 0 1 0\n");
  const InputError e = CatchInputError([&] { ReadKittiTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(e.detail().find("orthonormal"), std::string::npos) << e.what();
  // A reflection (det -1) is no rotation either.
  const std::string mirror = WriteText(dir.path() / "m.kitti", "-1 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_EQ(CatchInputError([&] { ReadKittiTrajectory(mirror); }).line(), 1);
  // Print rounding (1e-6) is accepted and projected onto SO(3).
  const std::string rounded =
      WriteText(dir.path() / "r.kitti", "1 0 0 0 0 0.9999994 0 0 0 0 1.0000004 0\n");
  EXPECT_TRUE(IsRotation(ReadKittiTrajectory(rounded)[0].T_w_c.rotation(), 1e-14));
}

TEST(TrajectoryBadInput, QuaternionFarFromUnit) {
  TempDir dir;
  const std::string path =
      WriteText(dir.path() / "t.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 0.5\n");
  const InputError e = CatchInputError([&] { ReadTumTrajectory(path); });
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(e.detail().find("unit quaternion"), std::string::npos) << e.what();
  // Four printed decimals (|q| - 1 ~ 1e-4) are accepted and normalised.
  const std::string ok = WriteText(dir.path() / "ok.txt", "1.0 0 0 0 0.7071 0 0 0.7071\n");
  EXPECT_TRUE(IsRotation(ReadTumTrajectory(ok)[0].T_w_c.rotation(), 1e-14));
}

TEST(TrajectoryBadInput, UnsortedTimestamps) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.txt",
                                     "1.0 0 0 0 0 0 0 1\n"
                                     "3.0 0 0 0 0 0 0 1\n"
                                     "\n"
                                     "2.0 0 0 0 0 0 0 1\n");
  const InputError e = CatchInputError([&] { ReadTumTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 4);
  EXPECT_NE(e.detail().find("strictly increasing"), std::string::npos) << e.what();
  // Never accepted, not even with repeated stamps allowed.
  TrajectoryReadOptions options;
  options.allow_duplicate_timestamps = true;
  EXPECT_EQ(CatchInputError([&] { ReadTumTrajectory(path, options); }).line(), 4);
}

TEST(TrajectoryBadInput, DuplicateTimestamps) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.csv",
                                     "#timestamp,px,py,pz,qw,qx,qy,qz\n"
                                     "1000,0,0,0,1,0,0,0\n"
                                     "2000,0,0,0,1,0,0,0\n"
                                     "2000,1,0,0,1,0,0,0\n");
  const InputError e = CatchInputError([&] { ReadEurocTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.line(), 4);
  EXPECT_NE(e.detail().find("duplicate timestamp"), std::string::npos) << e.what();
  const std::string times = WriteText(dir.path() / "times.txt", "0\n0.1\n0.1\n");
  EXPECT_EQ(CatchInputError([&] { ReadTimestamps(times); }).line(), 3);
}

TEST(TrajectoryBadInput, EmptyFile) {
  TempDir dir;
  const std::string path = WriteText(dir.path() / "t.txt", "# only a comment\n");
  const InputError e = CatchInputError([&] { ReadTumTrajectory(path); });
  EXPECT_EQ(e.file(), path);
  EXPECT_NE(e.detail().find("at least one pose"), std::string::npos);
}

}  // namespace
}  // namespace rsslam
