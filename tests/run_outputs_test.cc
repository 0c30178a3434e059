// Run outputs: the manifest's statuses, steps.csv as a readable prefix after
// an abrupt stop, atomic writes, Ctrl-C, and the JSON writer/reader they use.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/run_outputs.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;

bool HasTmpFiles(const fs::path& dir) {
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (entry.path().extension() == ".tmp") return true;
  return false;
}

RunOutputsOptions Options(bool signals = false) {
  RunOutputsOptions o;
  o.config_yaml = "seeds:\n  filter: 3\n";
  o.command_line = {"rsslam", "run", "config.yaml", "--out", "x"};
  o.handle_signals = signals;
  return o;
}

CsvRow Step(int frame) {
  CsvRow row;
  row.Add("frame", frame).Add("ess", 0.1 * frame).Add("resampled", frame % 2 == 0);
  return row;
}

// Checks steps.csv is a header plus whole rows 0, 1, 2, ...; returns the count.
size_t CheckStepsPrefix(const fs::path& path) {
  const std::string text = ReadText(path);
  EXPECT_TRUE(text.empty() || text.back() == '\n') << "a partial last line";
  const std::vector<std::string> lines = Lines(text);
  EXPECT_FALSE(lines.empty());
  if (lines.empty()) return 0;
  EXPECT_EQ(lines[0], "frame,ess,resampled");
  for (size_t i = 1; i < lines.size(); ++i) {
    std::stringstream in(lines[i]);
    std::string frame, ess, resampled, extra;
    std::getline(in, frame, ',');
    std::getline(in, ess, ',');
    std::getline(in, resampled, ',');
    EXPECT_FALSE(std::getline(in, extra, ',')) << lines[i];
    EXPECT_EQ(std::stoi(frame), static_cast<int>(i - 1));
    EXPECT_EQ(std::stod(ess), 0.1 * static_cast<double>(i - 1));  // round-trip precision
    EXPECT_EQ(resampled, (i - 1) % 2 == 0 ? "1" : "0");
  }
  return lines.size() - 1;
}

TEST(Json, WritesFullPrecisionNullForNaNAndEscapes) {
  Json o = Json::Object();
  o.Set("x", 0.1 + 0.2);
  o.Set("nan", std::numeric_limits<double>::quiet_NaN());
  o.Set("inf", std::numeric_limits<double>::infinity());
  o.Set("big", 18446744073709551615ull);
  o.Set("n", 42);
  o.Set("s", std::string("a\"b\\c\nd\te\x01"));
  Json list = Json::Array();
  list.Append(true).Append(nullptr);
  o.Set("list", list);
  const std::string text = o.Dump(-1);
  EXPECT_THAT(text, HasSubstr("\"x\": 0.30000000000000004"));
  EXPECT_THAT(text, HasSubstr("\"nan\": null"));
  EXPECT_THAT(text, HasSubstr("\"inf\": null"));
  EXPECT_THAT(text, HasSubstr("\"n\": 42"));
  EXPECT_THAT(text, HasSubstr(R"("s": "a\"b\\c\nd\te\u0001")"));
  const Json back = ParseJson(o.Dump(2));
  EXPECT_EQ(back.Find("x")->AsNumber(), 0.1 + 0.2);
  EXPECT_TRUE(back.Find("nan")->is_null());
  EXPECT_EQ(back.Find("s")->AsString(), "a\"b\\c\nd\te\x01");
  EXPECT_EQ(back.Find("n")->AsInteger(), 42);
  EXPECT_EQ(back.Find("big")->AsNumber(), 18446744073709551615.0);
  EXPECT_EQ(back.Find("list")->items().size(), 2u);
  EXPECT_EQ(FormatDouble(0.1), "0.1");  // shortest text that reads back
  EXPECT_EQ(std::strtod(FormatDouble(1.0 / 3.0).c_str(), nullptr), 1.0 / 3.0);
}

TEST(Json, ReaderDecodesAndReportsLines) {
  const Json j = ParseJson(R"({"a": {"b": [1, 2.5e3, -0.5]}, "u": "\u00e9\ud83d\ude00"})");
  EXPECT_EQ(j.FindPath("a.b")->items()[1].AsNumber(), 2500);
  EXPECT_EQ(j.Find("u")->AsString(), "\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_EQ(j.FindPath("a.c"), nullptr);
  for (const std::string bad : {"{\"a\": 1,\n\n}", "{\"a\" 1}", "[1, 2", "\"abc", "{} x", "01x"}) {
    SCOPED_TRACE(bad);
    EXPECT_THROW(ParseJson(bad, "m.json"), InputError);
  }
  try {
    ParseJson("{\"a\": 1,\n\n  ]}", "m.json");
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "m.json");
    EXPECT_EQ(e.line(), 3);
  }
}

TEST(RunOutputs, StartWritesConfigAndARunningManifest) {
  rsslam::testing::TempDir tmp;
  const fs::path dir = tmp.path() / "sweep" / "run_1";
  RunOutputs out(dir.string(), Options());
  EXPECT_EQ(ReadText(dir / "config.yaml"), "seeds:\n  filter: 3\n");
  const Json manifest = ReadJsonFile((dir / "manifest.json").string());
  EXPECT_EQ(manifest.Find("status")->AsString(), "running");
  for (const char* key : {"git_revision", "build_type", "version", "host", "start_time"})
    EXPECT_FALSE(manifest.Find(key)->AsString().empty()) << key;
  EXPECT_TRUE(manifest.Find("end_time")->is_null());
  EXPECT_NE(manifest.Find("dependencies")->Find("eigen"), nullptr);
  EXPECT_EQ(manifest.Find("command_line")->items().size(), 5u);
  EXPECT_EQ(ReadRunStatus(dir.string()), RunStatus::kRunning);
  EXPECT_FALSE(IsRunComplete(dir.string()));
  EXPECT_FALSE(HasTmpFiles(dir));
  out.Finish(RunStatus::kFinished);
}

TEST(RunOutputs, StepsAreAppendedUnderTheFirstRowsHeader) {
  rsslam::testing::TempDir tmp;
  RunOutputs out(tmp.path().string(), Options());
  for (int i = 0; i < 5; ++i) out.AppendStep(Step(i));
  EXPECT_EQ(out.frames_done(), 5u);
  // Visible before Finish: each row is written through at once.
  EXPECT_EQ(CheckStepsPrefix(tmp.path() / "steps.csv"), 5u);
  CsvRow other;
  other.Add("frame", 5).Add("weight", 1.0);
  EXPECT_THROW(out.AppendStep(other), std::logic_error);
  CsvRow text;
  text.Add("name", "a,b \"c\"");
  EXPECT_EQ(text.cells()[0], "\"a,b \"\"c\"\"\"");
  out.Finish(RunStatus::kFinished);
  const Json manifest = ReadJsonFile((tmp.path() / "manifest.json").string());
  EXPECT_EQ(manifest.Find("frames_done")->AsInteger(), 5);
}

TEST(RunOutputs, ManifestSaysFinishedInterruptedOrFailed) {
  rsslam::testing::TempDir tmp;
  for (const RunStatus status : {RunStatus::kFinished, RunStatus::kInterrupted,
                                 RunStatus::kFailed}) {
    const fs::path dir = tmp.path() / ToString(status);
    {
      RunOutputs out(dir.string(), Options());
      out.AppendStep(Step(0));
      out.SetManifestField("dataset", "kitti_06");
      out.Finish(status, status == RunStatus::kFailed ? "tracking lost" : "");
      out.Finish(RunStatus::kFinished);  // ignored: the first Finish stands
    }
    const Json manifest = ReadJsonFile((dir / "manifest.json").string());
    EXPECT_EQ(manifest.Find("status")->AsString(), ToString(status));
    EXPECT_TRUE(manifest.Find("end_time")->is_string());
    EXPECT_EQ(manifest.Find("dataset")->AsString(), "kitti_06");
    EXPECT_EQ(IsRunComplete(dir.string()), status == RunStatus::kFinished);
    if (status == RunStatus::kFailed) {
      EXPECT_EQ(manifest.Find("message")->AsString(), "tracking lost");
    }
  }
  // Unwinding without Finish (an exception in the run) says failed.
  const fs::path dir = tmp.path() / "unwound";
  try {
    RunOutputs out(dir.string(), Options());
    throw std::runtime_error("boom");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(ReadRunStatus(dir.string()), RunStatus::kFailed);
  EXPECT_EQ(ReadRunStatus((tmp.path() / "nothing").string()), std::nullopt);
}

TEST(RunOutputs, AtomicWritesLeaveNoTmpFiles) {
  rsslam::testing::TempDir tmp;
  {
    RunOutputs out(tmp.path().string(), Options());
    Json metrics = Json::Object();
    Json ate = Json::Object();
    ate.Set("rmse", 0.123456789012345678);
    metrics.Set("ate_se3", ate);
    metrics.Set("fps", 31.5);
    out.WriteMetrics(metrics);
    EXPECT_EQ(ReadJsonFile(out.Path("metrics.json")), metrics);
    Trajectory trajectory(3);
    for (int i = 0; i < 3; ++i) {
      trajectory[i].timestamp = 0.1 * i;
      trajectory[i].T_w_c = SE3(ExpSO3(Eigen::Vector3d(0.1 * i, 0.2, -0.3)),
                                Eigen::Vector3d(i, 2.0 * i, 0.5));
    }
    out.WriteTrajectory("trajectory.tum", trajectory, TrajectoryFormat::kTum);
    const Trajectory back = ReadTumTrajectory(out.Path("trajectory.tum"));
    ASSERT_EQ(back.size(), 3u);
    EXPECT_NEAR((back[2].T_w_c.translation() - trajectory[2].T_w_c.translation()).norm(), 0,
                1e-12);
    out.Finish(RunStatus::kFinished);
  }
  WriteFileAtomically((tmp.path() / "a.txt").string(), "first");
  WriteFileAtomically((tmp.path() / "a.txt").string(), "second");
  EXPECT_EQ(ReadText(tmp.path() / "a.txt"), "second");
  EXPECT_THROW(WriteFileAtomically((tmp.path() / "no" / "such" / "b.txt").string(), "x"),
               std::runtime_error);
  EXPECT_FALSE(HasTmpFiles(tmp.path()));
}

// A child that appends rows until it is killed with SIGKILL (no handler, no
// Finish): the rows written stay a readable prefix and the manifest stays a
// valid "running" one, so a sweep reruns it.
TEST(RunOutputs, KilledRunLeavesAReadablePrefix) {
  rsslam::testing::TempDir tmp;
  const fs::path dir = tmp.path() / "run";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    RunOutputs out(dir.string(), Options());
    for (int i = 0;; ++i) out.AppendStep(Step(i));
  }
  // Wait for a few hundred rows, then kill in the middle of writing.
  for (int wait = 0; wait < 1000; ++wait) {
    std::error_code ec;
    if (fs::exists(dir / "steps.csv", ec) && fs::file_size(dir / "steps.csv", ec) > 20000) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_GT(CheckStepsPrefix(dir / "steps.csv"), 100u);
  EXPECT_EQ(ReadRunStatus(dir.string()), RunStatus::kRunning);
  EXPECT_FALSE(IsRunComplete(dir.string()));
}

// Ctrl-C: the handler sets the flag, the loop stops and the manifest says
// interrupted; what was written is still valid.
TEST(RunOutputs, SigintEndsTheRunAsInterrupted) {
  rsslam::testing::TempDir tmp;
  const fs::path dir = tmp.path() / "run";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    RunOutputs out(dir.string(), Options(/*signals=*/true));
    for (int i = 0; !RunOutputs::Interrupted(); ++i) {
      out.AppendStep(Step(i));
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    out.Finish(RunStatus::kInterrupted);
    _exit(kInterruptedExitStatus);
  }
  for (int wait = 0; wait < 1000; ++wait) {
    std::error_code ec;
    if (fs::exists(dir / "steps.csv", ec) && fs::file_size(dir / "steps.csv", ec) > 500) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(kill(child, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), kInterruptedExitStatus);
  EXPECT_EQ(ReadRunStatus(dir.string()), RunStatus::kInterrupted);
  const size_t rows = CheckStepsPrefix(dir / "steps.csv");
  EXPECT_GT(rows, 0u);
  const Json manifest = ReadJsonFile((dir / "manifest.json").string());
  EXPECT_EQ(manifest.Find("frames_done")->AsInteger(), static_cast<int64_t>(rows));
  EXPECT_FALSE(HasTmpFiles(dir));
}

TEST(RunOutputs, InterruptFlagCanBeRequestedAndCleared) {
  RunOutputs::ClearInterrupt();
  EXPECT_FALSE(RunOutputs::Interrupted());
  RunOutputs::RequestInterrupt();
  EXPECT_TRUE(RunOutputs::Interrupted());
  RunOutputs::ClearInterrupt();
  EXPECT_FALSE(RunOutputs::Interrupted());
}

TEST(RunOutputs, PeakRssGrowsWithTouchedMemoryAndTheTimerIsMonotonic) {
  const double before = PeakRssMb();
  EXPECT_GT(before, 0);
  {
    std::vector<char> block(96u << 20);
    for (size_t i = 0; i < block.size(); i += 4096) block[i] = static_cast<char>(i / 4096 + 1);
    volatile char sink = block[block.size() / 2];
    (void)sink;
  }
  EXPECT_GE(PeakRssMb(), before + 64);
  Stopwatch clock;
  const double t0 = clock.Seconds();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const double t1 = clock.Seconds();
  EXPECT_GE(t1 - t0, 0.019);
  EXPECT_GE(clock.Milliseconds(), 1e3 * t1);
}

}  // namespace
}  // namespace rsslam
