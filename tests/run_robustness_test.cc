// `rsslam run` on degenerate but valid input (issue 12, item 4): a static
// camera, a pure rotation, frames where every feature is an outlier; and on
// a run killed with SIGKILL (item 5): a readable prefix, a manifest that does
// not say finished, and a sweep restart that completes it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <iostream>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <thread>

#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/run_outputs.h"
#include "rsslam/experiments/runner.h"
#include "rsslam/experiments/sweep.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::rsslam::testing::WriteText;

std::string World(const std::string& trajectory) {
  return "camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}\n"
         "stereo: {baseline: 0.3}\n"
         "preset: {name: room, size: [12, 10, 4]}\n"
         "trajectory: {" + trajectory + "}\n";
}

// The column `name` of steps.csv, one string a row.
std::vector<std::string> Column(const fs::path& steps, const std::string& name) {
  const auto lines = Lines(ReadText(steps));
  std::vector<std::string> out;
  if (lines.empty()) return out;
  std::vector<std::string> header;
  std::stringstream h(lines[0]);
  for (std::string c; std::getline(h, c, ',');) header.push_back(c);
  const size_t k = std::find(header.begin(), header.end(), name) - header.begin();
  for (size_t i = 1; i < lines.size(); ++i) {
    std::stringstream row(lines[i]);
    std::string cell;
    for (size_t j = 0; j <= k && std::getline(row, cell, ','); ++j) {
    }
    out.push_back(cell);
  }
  return out;
}

// Runs the config text `yaml` into `out` (no signal handlers).
RunResult RunConfig(const std::string& yaml, const fs::path& out) {
  RunOptions options;
  options.out_dir = out.string();
  options.handle_signals = false;
  return RunExperiment(ParseExperimentConfig(yaml, "run.yaml"), options);
}

// The largest distance (m) of a pose of `est` from its first.
double MaxDistanceFromFirst(const Trajectory& est) {
  double moved = 0;
  for (const StampedPose& p : est)
    moved = std::max(moved, (p.T_w_c.translation() - est[0].T_w_c.translation()).norm());
  return moved;
}

class DegenerateRun : public ::testing::Test {
 protected:
  RunResult Run(const std::string& trajectory, const std::string& sensor,
                const std::string& proposal, double outliers = 0.0) {
    WriteText(tmp_.path() / "world.yaml", World(trajectory));
    const std::string config =
        "dataset: {kind: sim, path: " + (tmp_.path() / "world.yaml").string() + ", sensor: " +
        sensor + ", sim: {render: false, features: {layout: room_walls, num_points: 3000, "
        "outlier_ratio: " + std::to_string(outliers) + "}}}\n"
        "estimator: {proposal: " + proposal + ", fastslam: {num_particles: 20}}\n"
        "output: {progress: false}\n";
    return RunConfig(config, tmp_.path() / "out");
  }
  fs::path Steps() const { return tmp_.path() / "out" / "steps.csv"; }
  std::map<std::string, int> DegeneracyCounts() const {
    std::map<std::string, int> counts;
    for (const std::string& d : Column(Steps(), "degeneracy")) ++counts[d];
    return counts;
  }
  Trajectory Estimate() const {
    return ReadTumTrajectory((tmp_.path() / "out" / "trajectory.tum").string());
  }
  TempDir tmp_;
};

TEST_F(DegenerateRun, StaticCameraIsReportedAsStandstillAndStaysPut) {
  for (const char* sensor_proposal : {"mono rs_mono_5pt", "stereo rs_stereo_3pt"}) {
    std::string sensor(sensor_proposal), proposal;
    proposal = sensor.substr(sensor.find(' ') + 1);
    sensor = sensor.substr(0, sensor.find(' '));
    const RunResult r = Run("profile: static, duration: 3, start: [0, 0, 1.5]", sensor, proposal);
    ASSERT_EQ(r.status, RunStatus::kFinished) << sensor;
    const auto counts = DegeneracyCounts();
    if (sensor == "mono") {
      // No parallax: the 5-point proposal must say so rather than invent motion.
      EXPECT_GT(counts.count("standstill") ? counts.at("standstill") : 0, 20) << sensor;
    }
    const Trajectory est = Estimate();
    const double moved = MaxDistanceFromFirst(est);
    // Stereo has no standstill test: its 3-point hypotheses carry the
    // covariance floor (2 mm a frame), so the estimate random-walks (4.4 cm
    // over these 3 s, measured); bounded here, a weakness to fix.
    EXPECT_LT(moved, sensor == "mono" ? 0.05 : 0.1) << sensor << ": a static camera drifted";
  }
}

TEST_F(DegenerateRun, PureRotationIsReportedAndTheCameraTurnsInPlace) {
  const RunResult r =
      Run("profile: pure_rotation, duration: 3, angular_rate: 0.3, start: [0, 0, 1.5]", "mono",
          "rs_mono_5pt");
  ASSERT_EQ(r.status, RunStatus::kFinished);
  const auto counts = DegeneracyCounts();
  EXPECT_GT(counts.count("pure_rotation") ? counts.at("pure_rotation") : 0, 10);
  const Trajectory est = Estimate();
  const Trajectory truth = ReadTumTrajectory((tmp_.path() / "out" / "ground_truth.tum").string());
  ASSERT_EQ(est.size(), truth.size());
  const double angle_true =
      Eigen::AngleAxisd(truth.front().T_w_c.rotation().transpose() * truth.back().T_w_c.rotation())
          .angle();
  const double angle_est =
      Eigen::AngleAxisd(est.front().T_w_c.rotation().transpose() * est.back().T_w_c.rotation())
          .angle();
  EXPECT_GT(angle_true, 0.5);
  EXPECT_NEAR(angle_est, angle_true, 0.05) << "the rotation is observable without parallax";
}

// Issue 5: on the static EuRoC excerpt (V1_01_easy's first 95 frames; the
// MAV hovers, 2 mm and 0.2 degrees by the ground truth) mono and stereo runs
// drift less than 5 cm and 1 degree. Seeds 1-5 at 100 particles: stereo at
// most 1.2 cm and 0.52 degrees; mono 0.26 cm and 0.25 degrees. Monocular:
// most frames are standstills, and the few whose flow is above the noise
// never reach the parallax that would set the map's unit
// (init_min_parallax_sigmas), so they are held and no frame takes the first
// baseline (the rest translate by the floor only).
// Before the hold each took the first baseline: 3.3-10.4 cm.
TEST(EurocStatic, MonoAndStereoDriftLessThan5cmAnd1Degree) {
  RSSLAM_REQUIRE_SHARED_DATA(euroc, "euroc/V1_01_easy_head95");
  TempDir tmp;
  for (const std::string sensor : {"stereo", "mono"}) {
    for (const int seed : {1, 2}) {
      const std::string name = sensor + "_seed" + std::to_string(seed);
      const std::string config = "dataset: {kind: euroc, path: " + euroc.string() + ", sensor: " + sensor +
                                 "}\nestimator: {proposal: rs_" + sensor + (sensor == "mono" ? "_5pt" : "_3pt") +
                                 ", fastslam: {num_particles: 100, num_threads: 2}}\nseeds: {filter: " +
                                 std::to_string(seed) + "}\noutput: {progress: false, map_ply: false}\n";
      ASSERT_EQ(RunConfig(config, tmp.path() / name).status, RunStatus::kFinished);
      const Trajectory est = ReadTumTrajectory((tmp.path() / name / "trajectory.tum").string());
      ASSERT_EQ(est.size(), 95u);
      const double moved = MaxDistanceFromFirst(est);
      double turned = 0;
      for (const StampedPose& p : est)
        turned = std::max(turned, Eigen::AngleAxisd(est[0].T_w_c.rotation().transpose() *
                                                    p.T_w_c.rotation()).angle());
      std::map<std::string, int> labels;
      for (const std::string& d : Column(tmp.path() / name / "steps.csv", "degeneracy")) ++labels[d];
      std::cout << name << ": drifted at most " << moved << " m and " << turned * 180 / M_PI << " deg;";
      for (const auto& [label, n] : labels) std::cout << " " << (label.empty() ? "none" : label) << " " << n;
      std::cout << "\n";
      EXPECT_LT(moved, 0.05) << name;
      EXPECT_LT(turned * 180 / M_PI, 1.0) << name;
      if (sensor == "mono") {
        EXPECT_GT(labels["initialising"], 0) << "the excerpt no longer tests the hold";
        EXPECT_EQ(labels[""], 1) << "only frame 0 unlabelled: the unit is never set";
      }
    }
  }
}

// The demo street's start, rendered (0.4 m a frame, most points tens of
// metres away): frames 1 and 2 show flow above the noise but too little
// parallax to triangulate. They are held at the first pose, and frame 3,
// paired with frame 0, takes the first baseline once per frame it spans;
// the unit it sets holds (the median later step over the true one is within
// 30% of the first's). Without the hold frame 1 takes the baseline alone.
TEST(MonoInitialisation, TheStreetsSlowStartIsHeldUntilItCanSetTheUnit) {
  TempDir tmp;
  const double baseline = 0.05;  // scale.initial_baseline's default
  auto run = [&](const std::string& name, const std::string& extra) {
    const std::string config =
        "dataset: {kind: sim, path: " + (fs::path(RSSLAM_SOURCE_DIR) / "experiments/worlds/street_erratic.yaml").string() +
        ", sensor: mono, max_frames: 14}\nfrontend: {features: {num_features: 500}}\n"
        "estimator: {proposal: rs_mono_5pt, fastslam: {num_particles: 50}" + extra + "}\n"
        "output: {progress: false, map_ply: false}\n";
    EXPECT_EQ(RunConfig(config, tmp.path() / name).status, RunStatus::kFinished);
  };
  run("held", "");
  run("unheld", ", proposals: {ransac: {init_min_parallax_sigmas: 0}}");
  const Trajectory est = ReadTumTrajectory((tmp.path() / "held" / "trajectory.tum").string());
  const Trajectory truth = ReadTumTrajectory((tmp.path() / "held" / "ground_truth.tum").string());
  const auto labels = Column(tmp.path() / "held" / "steps.csv", "degeneracy");
  ASSERT_EQ(est.size(), 14u);
  ASSERT_EQ(truth.size(), 14u);
  auto step = [](const Trajectory& t, size_t a, size_t b) {
    return (t[b].T_w_c.translation() - t[a].T_w_c.translation()).norm();
  };
  size_t first = 1;  // the first frame that moves
  while (first < labels.size() && labels[first] == "initialising") ++first;
  ASSERT_GE(first, 2u) << "the start is no longer slow";
  ASSERT_LT(first + 5, labels.size());
  for (size_t k = 1; k < first; ++k) EXPECT_EQ(step(est, 0, k), 0.0) << k;
  EXPECT_EQ(labels[first], "");
  const double first_ratio = step(est, 0, first) / step(truth, 0, first);
  const Eigen::Vector3d moved = est[first].T_w_c.translation() - est[0].T_w_c.translation();
  // The estimate's world is the first camera's, as the truth's.
  const Eigen::Vector3d true_moved = truth[first].T_w_c.translation() - truth[0].T_w_c.translation();
  const double direction_deg =
      std::acos(std::clamp(moved.normalized().dot(true_moved.normalized()), -1.0, 1.0)) * 180 / M_PI;
  std::vector<double> later;  // step over true step, frames that move
  for (size_t k = first + 1; k < labels.size(); ++k)
    if (labels[k].empty()) later.push_back(step(est, k - 1, k) / step(truth, k - 1, k));
  ASSERT_FALSE(later.empty());
  std::sort(later.begin(), later.end());
  const Trajectory unheld = ReadTumTrajectory((tmp.path() / "unheld" / "trajectory.tum").string());
  const auto unheld_labels = Column(tmp.path() / "unheld" / "steps.csv", "degeneracy");
  std::cout << first - 1 << " frames held; frame " << first << " moves " << step(est, 0, first) << " ("
            << first * baseline << "), " << direction_deg << " deg off the true direction; step over "
            << "true step " << first_ratio << " then median " << later[later.size() / 2]
            << "; without the hold frame 1 moves " << step(unheld, 0, 1) << "\n";
  EXPECT_NEAR(step(est, 0, first), first * baseline, 0.1 * first * baseline);
  EXPECT_LT(direction_deg, 10.0);
  EXPECT_NEAR(later[later.size() / 2], first_ratio, 0.3 * first_ratio);
  EXPECT_EQ(unheld_labels[1], "");
  EXPECT_GT(step(unheld, 0, 1), 0.2 * baseline);
}

// Forward motion among far points is not pure rotation: KITTI 06 frames
// 18-26 (1.2 m a frame) have a median rotation-compensated parallax near the
// no-parallax threshold but a 90th percentile of 10-30 sigma. With the 90th
// percentile test and GRIC both switched off (a low median alone meaning no
// parallax) several of them are mislabelled, and the translation comes from
// the motion model; either one alone keeps them.
TEST(KittiMonoDegeneracy, ForwardMotionAmongFarPointsIsNotPureRotation) {
  RSSLAM_REQUIRE_SHARED_DATA(kitti, "kitti_odometry");
  TempDir tmp;
  auto pure_rotation_frames = [&](const std::string& extra, const std::string& name) {
    const std::string config = "dataset: {kind: kitti, path: " + kitti.string() +
                               ", sequence: \"06\", sensor: mono, max_frames: 27}\n"
                               "estimator: {proposal: rs_mono_5pt, fastslam: {num_particles: 10}" +
                               extra + "}\noutput: {progress: false, map_ply: false}\n";
    EXPECT_EQ(RunConfig(config, tmp.path() / name).status, RunStatus::kFinished);
    const auto labels = Column(tmp.path() / name / "steps.csv", "degeneracy");
    int n = 0;
    for (size_t k = 18; k < labels.size(); ++k) n += labels[k] == "pure_rotation";
    std::cout << name << ": " << n << " of frames 18-" << labels.size() - 1
              << " labelled pure_rotation\n";
    return n;
  };
  // At the configured 1 px (the noise measured on each pair, about 0.4 px,
  // lowers both thresholds and would hide what the 90th percentile does).
  const std::string fixed = ", proposals: {ransac: {mono: {measure_noise: false";
  const std::string no_p90 = fixed + ", min_parallax_p90_sigmas: 1.0e9}";
  EXPECT_EQ(pure_rotation_frames(fixed + "}, pure_rotation_gric: false}}", "p90"), 0);
  EXPECT_EQ(pure_rotation_frames(no_p90 + "}}", "gric"), 0);
  EXPECT_GE(pure_rotation_frames(no_p90 + ", pure_rotation_gric: false}}", "median_only"), 3)
      << "the frames no longer test the rules";
  EXPECT_EQ(pure_rotation_frames("", "defaults"), 0);
  // steps.csv gives the noise measured on each pair (about 0.4 px on 06;
  // frame 0 has no pair), nan where none was measured.
  auto noise = [&](const std::string& name) {
    std::vector<double> v;
    for (const std::string& x : Column(tmp.path() / name / "steps.csv", "noise_px"))
      if (x != "nan") v.push_back(std::stod(x));
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_TRUE(noise("p90").empty()) << "measure_noise: false measures nothing";
  const std::vector<double> measured = noise("defaults");
  ASSERT_GE(measured.size(), 20u);
  const double median = measured[measured.size() / 2];
  EXPECT_GT(median, 0.25);
  EXPECT_LT(median, 0.6);
}

TEST_F(DegenerateRun, AllFeaturesOutliersFailsFramesButFinishes) {
  const RunResult r = Run("profile: smooth, duration: 3, speed: 1.0, start: [0, 0, 1.5]", "stereo",
                          "rs_stereo_3pt", 0.999);
  ASSERT_EQ(r.status, RunStatus::kFinished);
  // This used to crash: RANSAC "succeeded" with weightless hypotheses and
  // the proposal sampled an empty mixture. Such frames are reported as
  // low_inlier_ratio and fall back to the motion model; so are models with
  // fewer inliers than twice their minimal sample (RansacOptions::
  // min_inliers), which chance alone gives here.
  const Json& m = r.metrics;
  const auto counts = DegeneracyCounts();
  const int64_t no_model = (counts.count("low_inlier_ratio") ? counts.at("low_inlier_ratio") : 0) +
                           (counts.count("too_few_matches") ? counts.at("too_few_matches") : 0);
  std::cout << "[robustness numbers] 99.9% outliers: " << m.Find("frames_failed")->AsInteger()
            << " frames failed, " << no_model << " without a model, of " << Estimate().size()
            << "\n";
  // Measured: 30 of the 31 frames (all after the first) have no model; before
  // min_inliers 26 of them got one.
  const int64_t frames = static_cast<int64_t>(Estimate().size());
  EXPECT_GE(m.Find("frames_failed")->AsInteger(), frames - 3) << "RANSAC must report no model";
  EXPECT_GE(no_model, frames - 3);
  for (const StampedPose& p : Estimate()) ASSERT_TRUE(p.T_w_c.translation().allFinite());
}

// The camera covered for half a second (rendered black frames through the
// frontend): the frames say "lost", the first good frame after them
// "reinitialised", the run goes on with the frontend's new tracks and
// finishes; the pose error after the gap stays bounded by what the motion
// model extrapolated over it.
TEST(BlackFrames, TrackingIsLostAndReinitialisedAndTheRunFinishes) {
  TempDir tmp;
  WriteText(tmp.path() / "world.yaml",
            World("profile: smooth, duration: 3, speed: 1.0, start: [0, 0, 1.5]") +
                "blackout: {start: 1.0, duration: 0.5}\n");
  const std::string config =
      "dataset: {kind: sim, path: " + (tmp.path() / "world.yaml").string() + ", sensor: stereo}\n"
      "frontend: {features: {num_features: 500}}\n"
      "estimator: {proposal: rs_stereo_3pt, fastslam: {num_particles: 20}}\n"
      "output: {progress: false}\n";
  const RunResult r = RunConfig(config, tmp.path() / "out");
  ASSERT_EQ(r.status, RunStatus::kFinished);
  const fs::path steps = tmp.path() / "out" / "steps.csv";
  const std::vector<std::string> tracking = Column(steps, "tracking");
  const std::vector<std::string> features = Column(steps, "features");
  ASSERT_EQ(tracking.size(), 31u);
  int lost = 0, reinitialised = 0, last_lost = -1, first_reinit = -1;
  for (size_t i = 0; i < tracking.size(); ++i) {
    if (tracking[i] == "lost") {
      ++lost;
      last_lost = static_cast<int>(i);
    }
    if (tracking[i] == "reinitialised") {
      ++reinitialised;
      if (first_reinit < 0) first_reinit = static_cast<int>(i);
    }
  }
  // Frames 10-14 are black (no features); frame 15 has nothing to match
  // against the black frame 14, so it is lost too.
  for (int i = 10; i <= 14; ++i) EXPECT_EQ(features[i], "0") << "frame " << i;
  EXPECT_GE(lost, 6);
  EXPECT_EQ(reinitialised, 1);
  EXPECT_EQ(first_reinit, last_lost + 1);
  EXPECT_GT(first_reinit, 14);
  for (size_t i = first_reinit; i < tracking.size(); ++i) EXPECT_NE(tracking[i], "lost") << i;
  EXPECT_EQ(r.metrics.Find("frames_failed")->AsInteger(), lost);
  // Re-initialised, not relocalised: the error the motion model made over the
  // gap stays (about 0.4 m of position and a heading error, growing to 1.2 m
  // at the end, measured), but each frame's motion is right again. Compared
  // in the camera frame (T_i^-1 T_i+1), which the heading offset leaves alone.
  const Trajectory est = ReadTumTrajectory((tmp.path() / "out" / "trajectory.tum").string());
  const Trajectory truth =
      ReadTumTrajectory((tmp.path() / "out" / "ground_truth.tum").string());
  ASSERT_EQ(est.size(), truth.size());
  auto step_error = [&](size_t i) {
    const Eigen::Vector3d d_est = (est[i].T_w_c.Inverse() * est[i + 1].T_w_c).translation();
    const Eigen::Vector3d d_true = (truth[i].T_w_c.Inverse() * truth[i + 1].T_w_c).translation();
    return (d_est - d_true).norm();
  };
  double before = 0, after = 0;  // worst frame-to-frame error, m (0.1 m a frame)
  for (size_t i = 1; i < 9; ++i) before = std::max(before, step_error(i));
  for (size_t i = first_reinit + 1; i + 1 < est.size(); ++i) after = std::max(after, step_error(i));
  EXPECT_LT(after, std::max(1.5 * before, 0.02)) << "before the gap " << before;
}

// SIGKILL: no handler runs. What was appended must still be whole rows, the
// manifest must not claim the run finished, and a sweep restart must run it
// again to completion.
TEST(KilledRun, LeavesAReadablePrefixAndASweepRestartCompletesIt) {
  TempDir tmp;
  WriteText(tmp.path() / "world.yaml", World("profile: smooth, duration: 5, speed: 1.0, start: [0, 0, 1.5]"));
  WriteText(tmp.path() / "base.yaml",
            "dataset: {kind: sim, path: " + (tmp.path() / "world.yaml").string() +
                ", sim: {render: false, features: {layout: room_walls}}}\n"
                "estimator: {proposal: rs_stereo_3pt, fastslam: {num_particles: 150}}\n"
                "output: {progress: false}\n");
  WriteText(tmp.path() / "sweep.yaml", "base: base.yaml\ngrid:\n  seeds.filter: [1]\n");
  const Sweep sweep = LoadSweep((tmp.path() / "sweep.yaml").string());
  ASSERT_EQ(sweep.runs.size(), 1u);
  const fs::path out = tmp.path() / "out";
  const fs::path run_dir = out / sweep.runs[0].name;
  fs::create_directories(run_dir);
  WriteText(run_dir / "config.yaml", sweep.runs[0].config_yaml);

  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(RSSLAM_CLI, RSSLAM_CLI, "run", (run_dir / "config.yaml").c_str(), "--out",
          run_dir.c_str(), "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline && Lines(ReadText(run_dir / "steps.csv")).size() < 5)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));

  EXPECT_NE(ReadRunStatus(run_dir.string()), RunStatus::kFinished);
  const std::string steps = ReadText(run_dir / "steps.csv");
  ASSERT_FALSE(steps.empty());
  EXPECT_EQ(steps.back(), '\n') << "a row cut in half";
  const auto rows = Lines(steps);
  const size_t columns = std::count(rows[0].begin(), rows[0].end(), ',');
  for (size_t i = 1; i < rows.size(); ++i) {
    EXPECT_EQ(static_cast<size_t>(std::count(rows[i].begin(), rows[i].end(), ',')), columns) << i;
    EXPECT_EQ(rows[i].substr(0, rows[i].find(',')), std::to_string(i - 1));
  }

  SweepOptions options;
  options.out_dir = out.string();
  options.command = {RSSLAM_CLI, "run", "{config}", "--out", "{out}", "--quiet"};
  const SweepResult result = RunSweep(sweep, options);
  EXPECT_EQ(result.launched, 1u) << "the killed run is not complete";
  EXPECT_EQ(result.finished, 1u);
  EXPECT_TRUE(IsRunComplete(run_dir.string()));
  EXPECT_EQ(Lines(ReadText(run_dir / "steps.csv")).size(), 52u);  // header + 51 frames
}

}  // namespace
}  // namespace rsslam
