// Simulator writers (issue 3, item 6): a written KITTI / TUM RGB-D / EuRoC
// dataset reads back through the project's readers (dataset.h) unchanged,
// with the same poses, images, depth and IMU samples; and `rsslam simulate`.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/sim/sim_writers.h"
#include "rsslam/frontends/sim/simulation.h"
#include "test_data.h"

namespace rsslam {
namespace {

std::string World(const std::string& sensor_lines, bool imu) {
  return std::string(R"(seed: 9
camera: {fx: 300, fy: 300, cx: 159.5, cy: 119.5, width: 320, height: 240, rate: 10}
)") + sensor_lines + R"(
preset: {name: room, size: [5, 4, 2.6], objects: 3, texture: {texel_size: 0.02}}
trajectory: {profile: loop, radius: 1.0, speed: 0.6, duration: 1.2, start: [0, -1.0, 1.3]}
)" + (imu ? "imu: {rate: 100}\n" : "");
}

void ExpectSamePose(const SE3& a, const SE3& b, double tol) {
  EXPECT_LT((a.translation() - b.translation()).norm(), tol);
  EXPECT_LT(RotationAngle(a.rotation().transpose() * b.rotation()), tol);
}

TEST(SimWriters, FormatResolution) {
  EXPECT_EQ(ResolveFormat(SimDatasetFormat::kAuto, SensorKind::kRgbd, false), SimDatasetFormat::kTum);
  EXPECT_EQ(ResolveFormat(SimDatasetFormat::kAuto, SensorKind::kStereo, true),
            SimDatasetFormat::kEuroc);
  EXPECT_EQ(ResolveFormat(SimDatasetFormat::kAuto, SensorKind::kMono, false),
            SimDatasetFormat::kKitti);
  EXPECT_THROW(ResolveFormat(SimDatasetFormat::kTum, SensorKind::kStereo, false),
               std::invalid_argument);
  EXPECT_THROW(ResolveFormat(SimDatasetFormat::kEuroc, SensorKind::kStereo, false),
               std::invalid_argument);
  EXPECT_THROW(ResolveFormat(SimDatasetFormat::kKitti, SensorKind::kRgbd, false),
               std::invalid_argument);
  for (SimDatasetFormat f : {SimDatasetFormat::kAuto, SimDatasetFormat::kKitti,
                             SimDatasetFormat::kTum, SimDatasetFormat::kEuroc})
    EXPECT_EQ(SimDatasetFormatFromString(ToString(f)), f);
}

TEST(SimWriters, KittiStereoReadsBack) {
  testing::TempDir dir;
  const Simulation sim(ParseSimulationOptions(World("stereo: {baseline: 0.1}", false), "w.yaml"));
  const SimWriteSummary summary = WriteSimulation(sim, SimDatasetFormat::kAuto, dir.path().string());
  EXPECT_EQ(summary.format, SimDatasetFormat::kKitti);
  ASSERT_EQ(summary.frames, sim.size());
  const auto dataset = OpenDataset(ReaderOptions(summary.format, sim, dir.path().string()));
  ASSERT_EQ(dataset->size(), sim.size());
  ASSERT_TRUE(dataset->calibration().stereo.has_value());
  EXPECT_NEAR(dataset->calibration().stereo->baseline, 0.1, 1e-9);
  EXPECT_NEAR(dataset->calibration().camera.fx, 300, 1e-9);
  for (size_t i = 0; i < sim.size(); i += 5) {
    const Frame f = dataset->Load(i);
    const SimFrame s = sim.Render(i);
    EXPECT_NEAR(f.timestamp, s.timestamp, 1e-9);
    ASSERT_TRUE(f.T_w_c.has_value());
    ExpectSamePose(*f.T_w_c, s.T_w_c, 1e-7);
    EXPECT_EQ(cv::norm(f.left, s.left, cv::NORM_INF), 0.0);  // PNG is lossless
    EXPECT_EQ(cv::norm(f.right, s.right, cv::NORM_INF), 0.0);
  }
}

TEST(SimWriters, TumRgbdReadsBack) {
  testing::TempDir dir;
  const Simulation sim(ParseSimulationOptions(
      World("rgbd: {sigma_0: 0.002, k: 0.001, min_depth: 0.2, max_depth: 6}", false), "w.yaml"));
  const SimWriteSummary summary = WriteSimulation(sim, SimDatasetFormat::kAuto, dir.path().string());
  EXPECT_EQ(summary.format, SimDatasetFormat::kTum);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "camera.yaml"));
  const auto dataset = OpenDataset(ReaderOptions(summary.format, sim, dir.path().string()));
  ASSERT_EQ(dataset->size(), sim.size());
  ASSERT_NE(dataset->ground_truth(), nullptr);
  EXPECT_NEAR(dataset->calibration().camera.fx, 300, 1e-9);
  for (size_t i = 0; i < sim.size(); i += 4) {
    const Frame f = dataset->Load(i);
    const SimFrame s = sim.Render(i);
    EXPECT_NEAR(f.timestamp, s.timestamp, 1e-6);
    ASSERT_TRUE(f.T_w_c.has_value());
    ExpectSamePose(*f.T_w_c, s.T_w_c, 1e-5);  // groundtruth.txt has 9 digits
    EXPECT_EQ(cv::norm(f.color, s.color, cv::NORM_INF), 0.0);
    // Depth: quantised to 1/5000 m, the noisy sensor depth, 0 where invalid.
    ASSERT_EQ(f.depth.type(), CV_32F);
    double max_err = 0;
    int valid = 0;
    for (int v = 0; v < f.depth.rows; ++v)
      for (int u = 0; u < f.depth.cols; ++u) {
        const float d = s.depth.at<float>(v, u);
        valid += d > 0;
        max_err = std::max(max_err, std::abs(static_cast<double>(f.depth.at<float>(v, u)) - d));
      }
    EXPECT_LE(max_err, 0.5 / 5000 + 1e-6);
    EXPECT_GT(valid, f.depth.total() / 2);
    // The noise model: (depth - exact) / sigma(exact) has unit variance.
    double sum2 = 0;
    int n = 0;
    const DepthNoiseModel& model = sim.options().depth_noise;
    for (int v = 0; v < s.depth.rows; ++v)
      for (int u = 0; u < s.depth.cols; ++u) {
        const double d = s.depth.at<float>(v, u), z = s.true_depth.at<float>(v, u);
        if (d <= 0) continue;
        sum2 += std::pow((d - z) / model.Sigma(z), 2);
        ++n;
      }
    EXPECT_NEAR(std::sqrt(sum2 / n), 1.0, 0.05);
  }
}

TEST(SimWriters, EurocStereoImuReadsBack) {
  testing::TempDir dir;
  const Simulation sim(ParseSimulationOptions(World("stereo: {baseline: 0.11}", true), "w.yaml"));
  const SimWriteSummary summary = WriteSimulation(sim, SimDatasetFormat::kAuto, dir.path().string());
  EXPECT_EQ(summary.format, SimDatasetFormat::kEuroc);
  const auto dataset = OpenDataset(ReaderOptions(summary.format, sim, dir.path().string()));
  ASSERT_EQ(dataset->size(), sim.size());
  const DatasetCalibration& calib = dataset->calibration();
  ASSERT_TRUE(calib.stereo.has_value());
  EXPECT_NEAR(calib.stereo->baseline, 0.11, 1e-6);
  EXPECT_NEAR(calib.imu_rate_hz, 100, 1e-9);
  ASSERT_TRUE(calib.T_b_c.has_value());
  ExpectSamePose(*calib.T_b_c, sim.options().imu->T_b_c, 1e-6);
  // 17 columns of ground truth.
  std::ifstream gt(dir.path() / "mav0" / "state_groundtruth_estimate0" / "data.csv");
  std::string line;
  std::getline(gt, line);
  std::getline(gt, line);
  EXPECT_EQ(std::count(line.begin(), line.end(), ','), 16);
  for (size_t i = 0; i < sim.size(); i += 3) {
    const Frame f = dataset->Load(i);
    const SimFrame s = sim.Render(i);
    EXPECT_NEAR(f.timestamp, s.timestamp, 1e-9);
    ASSERT_TRUE(f.T_w_c.has_value());
    ExpectSamePose(*f.T_w_c, s.T_w_c, 1e-6);
    // Rectifying an already rectified, undistorted pair changes (almost) nothing.
    cv::Mat diff;
    cv::absdiff(f.left, s.left, diff);
    EXPECT_LT(cv::mean(diff)[0], 3.0);
    if (i == 0) continue;  // the reader gives no samples before the first frame
    ASSERT_EQ(f.imu.size(), s.imu.size()) << "frame " << i;
    for (size_t k = 0; k < f.imu.size(); ++k) {
      EXPECT_NEAR(f.imu[k].timestamp, s.imu[k].timestamp, 1e-9);
      EXPECT_LT((f.imu[k].gyro - s.imu[k].gyro).norm(), 1e-12);
      EXPECT_LT((f.imu[k].accel - s.imu[k].accel).norm(), 1e-12);
    }
  }
}

TEST(SimWriters, SimulateCommandWritesTheDataset) {
  testing::TempDir dir;
  const std::filesystem::path world = dir.path() / "w.yaml";
  std::ofstream(world) << World("", false);
  const std::filesystem::path out = dir.path() / "out";
  const std::string cmd = std::string(RSSLAM_CLI) + " simulate " + world.string() + " --out " +
                          out.string() + " --frames 4 2> " + (dir.path() / "err.txt").string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_TRUE(std::filesystem::exists(out / "world.yaml"));
  EXPECT_TRUE(std::filesystem::exists(out / "sequences" / "00" / "image_0" / "000003.png"));
  EXPECT_FALSE(std::filesystem::exists(out / "sequences" / "00" / "image_0" / "000004.png"));
  std::ifstream err(dir.path() / "err.txt");
  const std::string progress((std::istreambuf_iterator<char>(err)), {});
  EXPECT_NE(progress.find("4/4 frames"), std::string::npos) << progress;
  // A bad world file: exit status 2 and the key in the message.
  std::ofstream(world) << "preset: {name: room}\nstereo: {baseline: -1}\n";
  const std::string bad = std::string(RSSLAM_CLI) + " simulate " + world.string() + " --out " +
                          out.string() + " 2> " + (dir.path() / "err2.txt").string();
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 2);
  std::ifstream err2(dir.path() / "err2.txt");
  const std::string message((std::istreambuf_iterator<char>(err2)), {});
  EXPECT_NE(message.find("stereo.baseline"), std::string::npos) << message;
}

}  // namespace
}  // namespace rsslam
