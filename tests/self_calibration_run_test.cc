// The stereo self-calibration pass of `rsslam run` (self_calibration.frames,
// proposals/stereo_self_calibration.h): on the simulator's perfect rig it
// finds no offset; on KITTI 01 it finds the offset that the published
// calibration leaves, and the metric scale of the run comes right.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iterator>
#include <vector>

#include "rsslam/experiments/config.h"
#include "rsslam/experiments/frame_source.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/runner.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::rsslam::testing::WriteText;

Json RunAndReadMetrics(const std::string& config_text, const fs::path& out,
                       const std::string& base_dir = ".", const std::string& cache_dir = "") {
  const ExperimentConfig config = ParseExperimentConfig(config_text, "run.yaml", base_dir);
  RunOptions options;
  options.out_dir = out.string();
  options.cache_dir = cache_dir;
  options.handle_signals = false;
  EXPECT_EQ(RunExperiment(config, options).status, RunStatus::kFinished);
  return ReadJsonFile((out / "metrics.json").string());
}

double Number(const Json& j, const char* path) {
  const Json* v = j.FindPath(path);
  EXPECT_NE(v, nullptr) << path;
  return v ? v->AsNumber() : NAN;
}

TEST(SelfCalibrationRun, RenderedStereoRigHasNoOffset) {
  TempDir tmp;
  WriteText(tmp.path() / "street.yaml",
            "seed: 5\n"
            "camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}\n"
            "stereo: {baseline: 0.54}\n"
            "image_noise: {sigma: 1.0}\n"
            "preset: {name: street_canyon, size: [160, 16, 12], texture: {kind: mixed, scale: 0.8, "
            "texel_size: 0.03}}\n"
            "trajectory: {profile: smooth, duration: 10, speed: 4.0, start: [-70, 0, 1.6], "
            "seed: 22}\n"
            "frames: 25\n");
  const std::string config = "dataset: {kind: sim, path: " + (tmp.path() / "street.yaml").string() +
                             ", sensor: stereo}\n"
                             "estimator: {proposal: rs_stereo_3pt, fastslam: {num_particles: 10}}\n"
                             "self_calibration: {frames: 25}\n"
                             "output: {progress: false}\n";
  const Json m = RunAndReadMetrics(config, tmp.path() / "run");
  ASSERT_NE(m.Find("self_calibration"), nullptr);
  EXPECT_TRUE(m.FindPath("self_calibration.success")->AsBool());
  const double offset = Number(m, "self_calibration.disparity_offset_px");
  const double sd = Number(m, "self_calibration.std_px");
  EXPECT_GT(sd, 0.0);
  EXPECT_LT(std::abs(offset), std::max(4 * sd, 0.05)) << "std " << sd;
  EXPECT_LT(std::abs(offset), 0.3);
  EXPECT_GE(Number(m, "self_calibration.pairs"), 20);
  const Json manifest = ReadJsonFile((tmp.path() / "run" / "manifest.json").string());
  EXPECT_NE(manifest.FindPath("self_calibration.disparity_offset_px"), nullptr);
}

// KITTI 01 (highway, most points far): with the published calibration the
// stereo odometry is about 14% too long; the pass finds an offset near
// 0.9 px from the images alone, and the run's Sim(3) scale moves to 1.
TEST(SelfCalibrationRun, KittiHighwayOffsetBringsTheScaleBack) {
  RSSLAM_REQUIRE_SHARED_DATA(kitti, "kitti_odometry");
  TempDir tmp;
  const std::string base = "dataset: {kind: kitti, path: " + kitti.string() +
                           ", sequence: \"01\", sensor: stereo, max_frames: 25}\n"
                           "estimator: {proposal: rs_stereo_3pt_single, "
                           "fastslam: {num_particles: 1}}\n"
                           "output: {progress: false, map_ply: false}\n";
  const Json plain = RunAndReadMetrics(base, tmp.path() / "plain");
  const Json calibrated =
      RunAndReadMetrics(base + "self_calibration: {frames: 25}\n", tmp.path() / "calibrated");
  EXPECT_EQ(plain.Find("self_calibration"), nullptr);
  ASSERT_TRUE(calibrated.FindPath("self_calibration.success")->AsBool());
  const double offset = Number(calibrated, "self_calibration.disparity_offset_px");
  EXPECT_GT(offset, 0.6);
  EXPECT_LT(offset, 1.3);
  // Errors shared within a frame pair: the pairs' spread says more than
  // independent residuals (0.18 against 0.04 px).
  EXPECT_LT(Number(calibrated, "self_calibration.std_px"), DisparityOffsetOptions().max_std_px);
  EXPECT_GT(Number(calibrated, "self_calibration.std_between_pairs_px"),
            2 * Number(calibrated, "self_calibration.std_independent_px"));
  const double scale_plain = Number(plain, "ate_sim3.scale");
  const double scale_calibrated = Number(calibrated, "ate_sim3.scale");
  EXPECT_LT(scale_plain, 0.93) << "the published calibration's scale error is gone?";
  EXPECT_LT(std::abs(scale_calibrated - 1), 0.5 * std::abs(scale_plain - 1));
  EXPECT_LT(Number(calibrated, "ate_se3.rmse"), Number(plain, "ate_se3.rmse"));
}

// The pass's inlier rounds on KITTI 01 with seed 4. With the refinements'
// earlier damping (a single Levenberg lambda, before session 21) they ended
// in a cycle, 0.988 and 1.007 px in turn from round 6 on, which the pass
// must take as converged (the midpoint) rather than refuse and keep the
// published calibration, 14% too long. With Marquardt's damping no seed of
// 1-70 cycles any more (4-8 rounds, 0.87-1.04 px; seed 4: 6 rounds, 0.978),
// so this run no longer reaches the cycle branch; it still checks that the
// seed's pass converges, to its offset of now.
TEST(SelfCalibrationRun, PassWithSeedFourConverges) {
  RSSLAM_REQUIRE_SHARED_DATA(kitti, "kitti_odometry");
  TempDir tmp;
  const Json m = RunAndReadMetrics("dataset: {kind: kitti, path: " + kitti.string() +
                                       ", sequence: \"01\", sensor: stereo, max_frames: 50}\n"
                                       "estimator: {proposal: rs_stereo_3pt_single, "
                                       "fastslam: {num_particles: 1}}\n"
                                       "self_calibration: {frames: 50, seed: 4}\n"
                                       "output: {progress: false, map_ply: false}\n",
                                   tmp.path() / "run");
  EXPECT_TRUE(m.FindPath("self_calibration.converged")->AsBool());
  EXPECT_TRUE(m.FindPath("self_calibration.success")->AsBool());
  const double offset = Number(m, "self_calibration.disparity_offset_px");
  EXPECT_NEAR(offset, 0.978, 0.02);
}

// A flat profile's std is unbounded; the cache entry writes it as null and
// must read it back, or every later run would compute the pass again.
TEST(SelfCalibrationRun, EstimateWithAnUnboundedStdRoundTripsThroughJson) {
  DisparityOffsetEstimate e;
  e.reason = "the profile cost is flat (all points at one depth?)";
  e.offset_px = 0.3;
  e.std_px = e.std_independent_px = HUGE_VAL;
  e.rounds = 2;
  const DisparityOffsetEstimate back =
      SelfCalibrationFromJson(ParseJson(SelfCalibrationJson(e).Dump(), "entry.json"));
  EXPECT_FALSE(back.success);
  EXPECT_EQ(back.reason, e.reason);
  EXPECT_EQ(back.offset_px, 0.3);
  EXPECT_TRUE(std::isinf(back.std_px));
  EXPECT_TRUE(std::isinf(back.std_independent_px));
  EXPECT_EQ(back.std_between_pairs_px, 0.0);
  EXPECT_EQ(back.rounds, 2);
}

// The cache of the pass (`rsslam run --cache`, shared by a sweep's runs): a
// run with another estimator reuses the entry and gives the same output as
// without the cache; another frontend, or a damaged entry, runs the pass.
TEST(SelfCalibrationRun, CachedPassGivesTheSameRunAndIsKeyedByTheFrontend) {
  RSSLAM_REQUIRE_SHARED_DATA(kitti, "kitti_odometry");
  TempDir tmp;
  const std::string dataset = "dataset: {kind: kitti, path: " + kitti.string() +
                              ", sequence: \"06\", sensor: stereo, max_frames: 12}\n"
                              "self_calibration: {frames: 12}\n"
                              "output: {progress: false, map_ply: false}\n";
  const std::string one = dataset + "estimator: {proposal: rs_stereo_3pt_single, "
                                    "fastslam: {num_particles: 2}}\n";
  const std::string other = dataset + "estimator: {proposal: rs_stereo_3pt, "
                                      "fastslam: {num_particles: 3}}\nseeds: {filter: 4}\n";
  const fs::path cache = tmp.path() / "cache";
  auto manifest = [&](const char* run) {
    return ReadJsonFile((tmp.path() / run / "manifest.json").string());
  };
  auto from_cache = [&](const char* run) {
    const Json* hit = manifest(run).FindPath("self_calibration.from_cache");
    EXPECT_NE(hit, nullptr) << run;
    return hit && hit->AsBool();
  };
  const Json plain = RunAndReadMetrics(one, tmp.path() / "plain");
  EXPECT_EQ(manifest("plain").FindPath("self_calibration.from_cache"), nullptr);
  const Json first = RunAndReadMetrics(one, tmp.path() / "first", ".", cache.string());
  EXPECT_FALSE(from_cache("first"));
  const Json again = RunAndReadMetrics(one, tmp.path() / "again", ".", cache.string());
  EXPECT_TRUE(from_cache("again"));
  const Json estimator = RunAndReadMetrics(other, tmp.path() / "estimator", ".", cache.string());
  EXPECT_TRUE(from_cache("estimator"));
  for (const Json* m : {&first, &again, &estimator})
    EXPECT_EQ(*m->Find("self_calibration"), *plain.Find("self_calibration"));
  for (const char* file : {"trajectory.tum", "steps.csv"}) {
    const std::string expected = ReadText(tmp.path() / "plain" / file);
    EXPECT_EQ(ReadText(tmp.path() / "first" / file), expected) << file;
    EXPECT_EQ(ReadText(tmp.path() / "again" / file), expected) << file;
  }
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(cache / "self_calibration")) entries.push_back(e.path());
  ASSERT_EQ(entries.size(), 1u);

  // Another frontend is another entry.
  RunAndReadMetrics(one + "frontend: {features: {num_features: 800}}\n", tmp.path() / "frontend",
                    ".", cache.string());
  EXPECT_FALSE(from_cache("frontend"));
  EXPECT_EQ(std::distance(fs::directory_iterator(cache / "self_calibration"), {}), 2);

  // A damaged entry is a miss, and is written anew.
  WriteText(entries[0], "{\"key\": ");
  RunAndReadMetrics(one, tmp.path() / "damaged", ".", cache.string());
  EXPECT_FALSE(from_cache("damaged"));
  RunAndReadMetrics(one, tmp.path() / "repaired", ".", cache.string());
  EXPECT_TRUE(from_cache("repaired"));
}

}  // namespace
}  // namespace rsslam
