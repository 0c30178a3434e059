// `rsslam run` with the estimators beside FastSLAM: Civera et al.'s EKF
// (1-point, 5-point, no RANSAC; IMU prediction) on a simulated UAV flight,
// and Munoz et al.'s RGB-D graph SLAM on a rendered room; the same outputs,
// deterministic, and bad combinations named before anything is written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/runner.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::rsslam::testing::WriteText;
using ::testing::HasSubstr;

// experiments/worlds/uav_field.yaml, 6 s of it, with or without its IMU.
std::string UavWorld(bool imu) {
  return std::string(
             "seed: 5\n"
             "camera: {fx: 450, fy: 450, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 20}\n"
             "stereo: {baseline: 0.2}\n"
             "preset: {name: field, size: [120, 120, 4], objects: 40}\n"
             "trajectory: {profile: uav, duration: 6, altitude: 12, speed: 3.0, "
             "camera_tilt_deg: 60}\n") +
         (imu ? "imu: {rate: 200}\n" : "");
}

// The small room loop of tests/rgbd_graph_slam_test.cc, 30 frames.
std::string RoomWorld() {
  return "seed: 5\n"
         "camera: {fx: 262.5, fy: 262.5, cx: 159.5, cy: 119.5, width: 320, height: 240, rate: 10}\n"
         "rgbd: {sigma_0: 0.001, k: 0.0012, min_depth: 0.4, max_depth: 6.0}\n"
         "image_noise: {sigma: 2.0, blur: 0.6}\n"
         "preset: {name: room, size: [8, 6, 3], objects: 14, texture: {kind: mixed, scale: 0.4}}\n"
         "trajectory: {profile: loop, duration: 10, radius: 1.6, speed: 1.0, start: [0, -1.6, 1.4]}\n"
         "frames: 30\n";
}

class RunEstimatorsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteText(tmp_.path() / "uav.yaml", UavWorld(true));
    WriteText(tmp_.path() / "uav_no_imu.yaml", UavWorld(false));
    WriteText(tmp_.path() / "room.yaml", RoomWorld());
  }

  // The EKF of experiments/configs/ekf_uav.yaml on the short flight.
  std::string EkfConfig(const std::string& rejection, const std::string& world = "uav.yaml") const {
    return "dataset:\n  kind: sim\n  path: " + (tmp_.path() / world).string() +
           "\n  sensor: mono\n  sim: {render: false, features: {num_points: 30000, min_depth: 8, "
           "max_depth: 30, max_features_per_frame: 300, outlier_ratio: 0.05, "
           "near_outlier_ratio: 0.1, pixel_sigma: 0.5}}\n"
           "estimator:\n  kind: ekf_1point\n  ekf: {motion_model: imu, rejection: " + rejection +
           ", inverse_depth_rho0: 0.06, inverse_depth_sigma: 0.07, "
           "consider_immature_features: true, initial_sigma_velocity: 0.01, "
           "initial_sigma_angular_velocity: 0.01}\n"
           "seeds: {filter: 2, noise: 3}\noutput: {progress: false}\n";
  }

  // `rgbd_graph` goes into the estimator section, `extra` after it.
  std::string RgbdConfig(const std::string& rgbd_graph = "", const std::string& extra = "") const {
    return "dataset: {kind: sim, path: " + (tmp_.path() / "room.yaml").string() +
           ", sensor: rgbd}\nestimator: {kind: rgbd_graph" +
           (rgbd_graph.empty() ? "" : ", rgbd_graph: " + rgbd_graph) +
           "}\noutput: {progress: false}\n" + extra;
  }

  RunResult Run(const std::string& config_text, const fs::path& out) const {
    const ExperimentConfig config = ParseExperimentConfig(config_text, "run.yaml");
    RunOptions options;
    options.out_dir = out.string();
    options.handle_signals = false;
    return RunExperiment(config, options);
  }

  // The InputError message of running `config_text`, "" when it ran.
  std::string RunError(const std::string& config_text, const fs::path& out) const {
    try {
      Run(config_text, out);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }

  TempDir tmp_;
};

TEST_F(RunEstimatorsTest, EkfRunsEveryRejectionWithTheSameOutputs) {
  double ate[3] = {0, 0, 0};
  const char* rejections[3] = {"one_point", "five_point", "none"};
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(rejections[k]);
    const fs::path out = tmp_.path() / rejections[k];
    const RunResult r = Run(EkfConfig(rejections[k]), out);
    EXPECT_EQ(r.status, RunStatus::kFinished);
    EXPECT_EQ(r.frames, 121u);
    for (const char* name : {"config.yaml", "manifest.json", "steps.csv", "timings.csv",
                             "metrics.json", "trajectory.tum", "ground_truth.tum", "map.ply"})
      EXPECT_TRUE(fs::exists(out / name)) << name;
    const Json manifest = ReadJsonFile((out / "manifest.json").string());
    EXPECT_EQ(manifest.Find("estimator")->AsString(), "ekf_1point");
    EXPECT_EQ(manifest.Find("rejection")->AsString(), rejections[k]);
    EXPECT_EQ(manifest.Find("motion_model")->AsString(), "imu");
    const auto steps = Lines(ReadText(out / "steps.csv"));
    ASSERT_EQ(steps.size(), 122u);
    EXPECT_THAT(steps[0], HasSubstr(",hypotheses,models,inliers,rescued,rejected,"));
    EXPECT_THAT(Lines(ReadText(out / "timings.csv"))[0], HasSubstr("ransac_ms"));
    EXPECT_EQ(ReadTumTrajectory((out / "trajectory.tum").string()).size(), 121u);
    const Json metrics = ReadJsonFile((out / "metrics.json").string());
    ASSERT_NE(metrics.FindPath("ate_se3.rmse"), nullptr);
    ate[k] = metrics.FindPath("ate_se3.rmse")->AsNumber();
    EXPECT_EQ(metrics.Find("frames_failed")->AsInteger(), 0);
    // The feature map: one vertex per feature in the state, a header that says so.
    const auto ply = Lines(ReadText(out / "map.ply"));
    ASSERT_GT(ply.size(), 10u);
    EXPECT_THAT(ply[3], HasSubstr("property float x"));
  }
  // IMU-driven monocular EKF on 0.5 px features: centimetres over the flight.
  for (int k = 0; k < 3; ++k) EXPECT_LT(ate[k], 0.10) << rejections[k];
  EXPECT_GT(ate[0], 0.0);
  EXPECT_NE(ate[0], ate[1]) << "the rejection must change the run";
}

TEST_F(RunEstimatorsTest, EkfRunIsByteIdenticalWhenRepeated) {
  Run(EkfConfig("one_point"), tmp_.path() / "a");
  Run(EkfConfig("one_point"), tmp_.path() / "b");
  for (const char* name : {"trajectory.tum", "steps.csv", "map.ply"}) {
    const std::string a = ReadText(tmp_.path() / "a" / name);
    ASSERT_FALSE(a.empty()) << name;
    EXPECT_EQ(a, ReadText(tmp_.path() / "b" / name)) << name;
  }
}

TEST_F(RunEstimatorsTest, EkfImuPredictionWithoutAnImuNamesTheKey) {
  const fs::path out = tmp_.path() / "never";
  const std::string error = RunError(EkfConfig("one_point", "uav_no_imu.yaml"), out);
  EXPECT_THAT(error, HasSubstr("estimator.ekf.motion_model"));
  EXPECT_THAT(error, HasSubstr("IMU"));
  EXPECT_FALSE(fs::exists(out));
  // An unknown rejection lists the known ones.
  try {
    ParseExperimentConfig(
        "dataset: {kind: sim, path: w.yaml, sensor: mono}\n"
        "estimator: {kind: ekf_1point, ekf: {rejection: two_point}}\n",
        "run.yaml");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("one_point"));
    EXPECT_THAT(e.what(), HasSubstr("five_point"));
  }
}

TEST_F(RunEstimatorsTest, RgbdGraphRunsOnRenderedImagesAndWritesTheVoxelMap) {
  const fs::path out = tmp_.path() / "rgbd";
  const RunResult r = Run(RgbdConfig(), out);
  EXPECT_EQ(r.status, RunStatus::kFinished);
  const Json metrics = ReadJsonFile((out / "metrics.json").string());
  const int64_t frames = metrics.Find("frames")->AsInteger();
  const int64_t skipped = metrics.Find("frames_skipped")->AsInteger();
  EXPECT_EQ(frames + skipped, 30);
  EXPECT_GT(frames, 20) << "a moving camera: the gate skips few frames";
  EXPECT_EQ(metrics.Find("frames_failed")->AsInteger(), 0);
  // One row and one pose a processed frame; centimetre-level on this room.
  EXPECT_EQ(static_cast<int64_t>(Lines(ReadText(out / "steps.csv")).size()), frames + 1);
  EXPECT_EQ(static_cast<int64_t>(ReadTumTrajectory((out / "trajectory.tum").string()).size()),
            frames);
  ASSERT_NE(metrics.FindPath("ate_se3.rmse"), nullptr);
  EXPECT_LT(metrics.FindPath("ate_se3.rmse")->AsNumber(), 0.02);
  EXPECT_THAT(Lines(ReadText(out / "steps.csv"))[0], HasSubstr(",node,failure,"));
  // Its own frontend's feature count, not the (empty) measurements'.
  const auto rows = Lines(ReadText(out / "steps.csv"));
  const std::string second = rows[2].substr(rows[2].find(',', rows[2].find(',') + 1) + 1);
  EXPECT_GT(std::stoi(second.substr(0, second.find(','))), 50) << rows[2];
  EXPECT_THAT(Lines(ReadText(out / "timings.csv"))[0], HasSubstr("pose_graph_ms"));
  const Json manifest = ReadJsonFile((out / "manifest.json").string());
  EXPECT_EQ(manifest.Find("estimator")->AsString(), "rgbd_graph");
  // The voxel map: a binary PLY with vertices.
  const std::string ply = ReadText(out / "map.ply");
  EXPECT_EQ(ply.rfind("ply\n", 0), 0u);
  EXPECT_GT(ply.size(), 1000u);
  // The estimator's own frontend options are bound by name.
  const ExperimentConfig c = ParseExperimentConfig(
      RgbdConfig("{frontend: {features: {num_features: 222}}, pose_graph: {loop_loss_scale: 2}, "
                 "map: {voxel_size: 0.05}}"),
      "run.yaml");
  EXPECT_EQ(c.estimator.rgbd_graph.slam.frontend.features.num_features, 222);
  EXPECT_DOUBLE_EQ(c.estimator.rgbd_graph.slam.pose_graph.loop_loss_scale, 2);
  EXPECT_DOUBLE_EQ(c.estimator.rgbd_graph.slam.map.voxel_size, 0.05);
}

TEST_F(RunEstimatorsTest, RgbdGraphRejectsWhatItCannotRunBeforeWriting) {
  const fs::path out = tmp_.path() / "never";
  const std::string room = (tmp_.path() / "room.yaml").string();
  struct Case {
    std::string config, expect;
  } cases[] = {
      {"dataset: {kind: sim, path: " + room + ", sensor: stereo}\nestimator: {kind: rgbd_graph}\n",
       "needs dataset.sensor: rgbd"},
      {RgbdConfig("", "frontend: {features: {num_features: 100}}\n"),
       "estimator.rgbd_graph.frontend"},
      {"dataset: {kind: sim, path: " + room +
           ", sensor: rgbd, sim: {render: false}}\nestimator: {kind: rgbd_graph}\n",
       "needs images"},
      {RgbdConfig("{vocabulary: /nonexistent/voc.bin}"),
       "/nonexistent/voc.bin"},
  };
  for (const Case& c : cases) {
    EXPECT_THAT(RunError(c.config, out), HasSubstr(c.expect)) << c.config;
    EXPECT_FALSE(fs::exists(out)) << c.config;
  }
}

}  // namespace
}  // namespace rsslam
