// `rsslam eval` as a user runs it: the evo reference values through the CLI
// and its JSON, mixed formats with association, and bad input exiting
// non-zero with one message naming the file and the line.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <sys/wait.h>

#include "test_data.h"

namespace rsslam {
namespace {

using ::rsslam::testing::TempDir;

struct CliRun {
  int status = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

CliRun RunEval(const std::string& arguments, const TempDir& dir) {
  const std::string err_path = (dir.path() / "stderr.txt").string();
  const std::string command =
      std::string(RSSLAM_CLI) + " eval " + arguments + " 2>" + err_path;
  CliRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return run;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) run.out.append(buf.data(), n);
  const int status = pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream err(err_path);
  std::stringstream ss;
  ss << err.rdbuf();
  run.err = ss.str();
  return run;
}

std::string Quote(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

std::string WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path.string();
}

// The value of `"key": number` in a flat JSON object.
double JsonValue(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": ([-+0-9.eE]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) {
    ADD_FAILURE() << key << " not in " << json;
    return std::nan("");
  }
  return std::stod(m[1]);
}

// The number after `name` at the start of a line of the printed table.
double PrintedValue(const std::string& out, const std::string& name) {
  const std::regex re("(^|\n)" + name + " +([-+0-9.eE]+)");
  std::smatch m;
  if (!std::regex_search(out, m, re)) {
    ADD_FAILURE() << name << " not printed in:\n" << out;
    return std::nan("");
  }
  return std::stod(m[2]);
}

using ::rsslam::testing::ReadText;

double RelativeError(double value, double expected) {
  return std::abs(value - expected) / std::abs(expected);
}

TEST(EvalCli, ReproducesEvoApeOnKitti00) {
  RSSLAM_REQUIRE_SHARED_DATA(data, "trajectories");
  TempDir dir;
  const auto json = dir.path() / "ape.json";
  const CliRun run = RunEval("--ref " + Quote(data / "KITTI_00_gt.txt") + " --est " +
                              Quote(data / "KITTI_00_ORB.txt") +
                              " --format kitti --align se3 --json " + Quote(json),
                          dir);
  ASSERT_EQ(run.status, 0) << run.err;
  const std::string j = ReadText(json);
  EXPECT_LT(RelativeError(JsonValue(j, "rmse"), 1.3034497145650266), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "mean"), 1.1569971285389768), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "median"), 1.065624769555848), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "max"), 3.587949120678954), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "min"), 0.06931322021483087), 1e-6);
  // The printed table (10 significant digits) agrees too.
  EXPECT_LT(RelativeError(PrintedValue(run.out, "rmse"), 1.3034497145650266), 1e-9);
  for (const char* name : {"mean", "median", "std", "min", "max"}) {
    EXPECT_FALSE(std::isnan(PrintedValue(run.out, name))) << name;
  }
}

TEST(EvalCli, ReproducesEvoRpe10MetresOnKitti00) {
  RSSLAM_REQUIRE_SHARED_DATA(data, "trajectories");
  TempDir dir;
  const auto json = dir.path() / "rpe.json";
  const CliRun run = RunEval("--ref " + Quote(data / "KITTI_00_gt.txt") + " --est " +
                              Quote(data / "KITTI_00_ORB.txt") +
                              " --metric rpe --delta 10 --delta-unit m --json " + Quote(json),
                          dir);
  ASSERT_EQ(run.status, 0) << run.err;
  const std::string j = ReadText(json);
  EXPECT_LT(RelativeError(JsonValue(j, "rmse"), 0.22626134329310163), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "mean"), 0.16901737200653275), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "median"), 0.13848432516645606), 1e-6);
  EXPECT_LT(RelativeError(JsonValue(j, "max"), 1.2722090778658726), 1e-6);
}

TEST(EvalCli, KittiMetricAndDrift) {
  RSSLAM_REQUIRE_SHARED_DATA(data, "trajectories");
  TempDir dir;
  const std::string files =
      "--ref " + Quote(data / "KITTI_00_gt.txt") + " --est " + Quote(data / "KITTI_00_ORB.txt");
  const CliRun kitti = RunEval(files + " --metric kitti --json " + Quote(dir.path() / "k.json"), dir);
  ASSERT_EQ(kitti.status, 0) << kitti.err;
  const double t = JsonValue(ReadText(dir.path() / "k.json"), "translation_percent");
  EXPECT_GT(t, 0.1);
  EXPECT_LT(t, 2.0);
  const CliRun drift = RunEval(files + " --metric drift --json " + Quote(dir.path() / "d.json"), dir);
  ASSERT_EQ(drift.status, 0) << drift.err;
  const std::string d = ReadText(dir.path() / "d.json");
  EXPECT_NEAR(JsonValue(d, "drift_percent"),
              100 * JsonValue(d, "end_point_error") / JsonValue(d, "path_length"), 1e-12);
}

TEST(EvalCli, KittiMetricSaysTooShort) {
  RSSLAM_REQUIRE_SHARED_DATA(gt, "kitti_odometry/poses/01.txt");
  TempDir dir;
  const CliRun run = RunEval("--ref " + Quote(gt) + " --est " + Quote(gt) + " --metric kitti", dir);
  EXPECT_NE(run.status, 0);
  EXPECT_NE(run.err.find("too short"), std::string::npos) << run.err;
}

TEST(EvalCli, TumPairsAssociateByTimestamp) {
  RSSLAM_REQUIRE_SHARED_DATA(data, "trajectories");
  TempDir dir;
  const CliRun run = RunEval("--ref " + Quote(data / "freiburg1_xyz-groundtruth.txt") + " --est " +
                              Quote(data / "freiburg1_xyz-rgbdslam.txt") +
                              " --format tum --align se3 --max-diff 0.01",
                          dir);
  ASSERT_EQ(run.status, 0) << run.err;
  const std::regex pairs_re("([0-9]+) pose pairs, associated by timestamp");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(run.out, m, pairs_re)) << run.out;
  const int pairs = std::stoi(m[1]);
  EXPECT_GT(pairs, 700);  // 788 estimate poses, the ground truth at 100 Hz
  EXPECT_LE(pairs, 788);
  const double rmse = PrintedValue(run.out, "rmse");
  EXPECT_GT(rmse, 0.001);
  EXPECT_LT(rmse, 0.05);  // RGB-D SLAM on fr1/xyz: about 1-2 cm
  // A tighter window can only lose pairs.
  const CliRun tight = RunEval("--ref " + Quote(data / "freiburg1_xyz-groundtruth.txt") + " --est " +
                                Quote(data / "freiburg1_xyz-rgbdslam.txt") + " --max-diff 0.001",
                            dir);
  ASSERT_EQ(tight.status, 0) << tight.err;
  ASSERT_TRUE(std::regex_search(tight.out, m, pairs_re));
  EXPECT_LT(std::stoi(m[1]), pairs);
}

TEST(EvalCli, EurocGroundTruthAgainstTumEstimate) {
  RSSLAM_REQUIRE_SHARED_DATA(data, "trajectories");
  TempDir dir;
  // V102.txt is TUM format (seconds, quaternion w last); the ground truth is
  // EuRoC csv (ns, w first). Auto-detection and explicit formats agree.
  const std::string files =
      "--ref " + Quote(data / "V102_groundtruth.csv") + " --est " + Quote(data / "V102.txt");
  const CliRun strict = RunEval(files, dir);
  EXPECT_NE(strict.status, 0);
  EXPECT_NE(strict.err.find("V102.txt:433: duplicate timestamp"), std::string::npos) << strict.err;
  EXPECT_NE(strict.err.find("--allow-duplicate-timestamps"), std::string::npos) << strict.err;

  const CliRun autodetect = RunEval(files + " --allow-duplicate-timestamps --align se3", dir);
  ASSERT_EQ(autodetect.status, 0) << autodetect.err;
  EXPECT_NE(autodetect.out.find("(euroc, 16702 poses)"), std::string::npos) << autodetect.out;
  EXPECT_NE(autodetect.out.find("(tum, 807 poses)"), std::string::npos) << autodetect.out;
  const CliRun explicit_formats = RunEval(
      files + " --ref-format euroc --est-format tum --allow-duplicate-timestamps --align se3", dir);
  ASSERT_EQ(explicit_formats.status, 0) << explicit_formats.err;
  EXPECT_EQ(PrintedValue(autodetect.out, "rmse"), PrintedValue(explicit_formats.out, "rmse"));
  const double rmse = PrintedValue(autodetect.out, "rmse");
  EXPECT_GT(rmse, 0.001);
  EXPECT_LT(rmse, 0.5);
  // Reading the estimate as EuRoC (ns) puts it 1e9 times too early: no pair.
  const CliRun wrong = RunEval(files + " --est-format euroc --allow-duplicate-timestamps", dir);
  EXPECT_NE(wrong.status, 0);
}

// --- Bad input: non-zero exit, one message naming file and line ------------

void ExpectFailure(const CliRun& run, const std::string& file_and_line, const std::string& what) {
  EXPECT_NE(run.status, 0);
  EXPECT_NE(run.err.find(file_and_line), std::string::npos) << run.err;
  EXPECT_NE(run.err.find(what), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

class EvalCliBadInput : public ::testing::Test {
 protected:
  std::string Good() {
    return WriteText(dir_.path() / "good.txt", "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n"
                                               "3.0 1 1 0 0 0 0 1\n4.0 0 1 1 0 0 0 1\n");
  }
  CliRun Eval(const std::string& est, const std::string& format = "tum") {
    return RunEval("--ref " + Quote(Good()) + " --est " + Quote(est) + " --format " + format,
                   dir_);
  }
  TempDir dir_;
};

TEST_F(EvalCliBadInput, MissingFile) {
  const std::string missing = (dir_.path() / "missing.txt").string();
  ExpectFailure(Eval(missing), missing, "cannot open file");
}

TEST_F(EvalCliBadInput, WrongColumnCount) {
  const std::string est = WriteText(dir_.path() / "e.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 1\n");
  ExpectFailure(Eval(est), est + ":2:", "expected 8 columns");
}

TEST_F(EvalCliBadInput, NonNumericValue) {
  const std::string est = WriteText(dir_.path() / "e.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 x 0 0 0 0 1\n");
  ExpectFailure(Eval(est), est + ":2:", "expected a number");
}

TEST_F(EvalCliBadInput, NanValue) {
  const std::string est = WriteText(dir_.path() / "e.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 nan 0 0 0 1\n");
  ExpectFailure(Eval(est), est + ":2:", "finite number");
}

TEST_F(EvalCliBadInput, NonOrthonormalRotation) {
  const std::string est = WriteText(dir_.path() / "e.kitti",
                                    "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 0\n"
                                    "1 0 0 0 0 1 0 0 0 0 1 0\n1 0.2 0 0 0 1 0 0 0 0 1 0\n");
  const std::string ref = WriteText(dir_.path() / "r.kitti",
                                    "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 1 0 1 0 0 0 0 1 0\n"
                                    "1 0 0 1 0 1 0 1 0 0 1 0\n1 0 0 0 0 1 0 1 0 0 1 1\n");
  const CliRun run =
      RunEval("--ref " + Quote(ref) + " --est " + Quote(est) + " --format kitti", dir_);
  ExpectFailure(run, est + ":4:", "orthonormal rotation");
}

TEST_F(EvalCliBadInput, UnsortedTimestamps) {
  const std::string est = WriteText(dir_.path() / "e.txt",
                                    "1.0 0 0 0 0 0 0 1\n3.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n");
  ExpectFailure(Eval(est), est + ":3:", "strictly increasing");
}

TEST_F(EvalCliBadInput, DuplicateTimestamps) {
  const std::string est = WriteText(dir_.path() / "e.txt",
                                    "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0 1\n");
  ExpectFailure(Eval(est), est + ":3:", "duplicate timestamp");
}

TEST_F(EvalCliBadInput, KittiPoseCountMismatch) {
  const std::string ref = WriteText(dir_.path() / "r.kitti", "1 0 0 0 0 1 0 0 0 0 1 0\n");
  const std::string est = WriteText(dir_.path() / "e.kitti",
                                    "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 0\n");
  const CliRun run =
      RunEval("--ref " + Quote(ref) + " --est " + Quote(est) + " --format kitti", dir_);
  ExpectFailure(run, est, "pair by index");
}

}  // namespace
}  // namespace rsslam
