// RGB-D depth measurement: validity checks on a hand-made depth image, the
// covariance against the Backproject Jacobian and the z^2 noise model, TUM
// fr1/desk (p_c is the backprojected depth), and a rendered RGB-D corridor.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <iomanip>
#include <iostream>
#include <opencv2/imgproc.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/rgbd_frontend.h"
#include "rsslam/frontends/sim/simulation.h"
#include "test_data.h"

namespace rsslam {
namespace {

RgbdCamera Camera() {
  RgbdCamera c;
  c.intrinsics = {525, 525, 319.5, 239.5, 640, 480};
  c.depth_noise = {0.001, 0.0012};
  c.min_depth = 0.3;
  c.max_depth = 5.0;
  return c;
}

Feature At(double u, double v) {
  Feature f;
  f.uv = {u, v};
  return f;
}

TEST(DepthLookup, ChecksValidityAndDiscontinuities) {
  std::string error;
  EXPECT_TRUE(DepthLookupOptions{}.IsValid(&error)) << error;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(2.0f));
  depth(cv::Rect(400, 0, 240, 480)) = 4.0f;                    // a step at column 400
  depth.at<float>(100, 100) = 0;                                // no measurement
  depth.at<float>(100, 200) = std::numeric_limits<float>::quiet_NaN();
  depth(cv::Rect(300, 300, 5, 5)) = 9.0f;                      // beyond max_depth
  // Around (200, 300) only the pixel itself holds a depth (speckled holes).
  depth(cv::Rect(198, 298, 5, 5)) = 0.0f;
  depth.at<float>(300, 200) = 2.0f;
  const RgbdCamera cam = Camera();
  const DepthLookupOptions o;
  auto status = [&](double u, double v) { return LookupDepth(depth, {u, v}, cam, o).status; };
  EXPECT_EQ(status(50, 50), DepthStatus::kValid);
  EXPECT_EQ(LookupDepth(depth, {50, 50}, cam, o).z, 2.0);
  EXPECT_EQ(status(100, 100), DepthStatus::kMissing);
  EXPECT_EQ(status(200, 100), DepthStatus::kMissing);
  EXPECT_EQ(status(302, 302), DepthStatus::kOutOfRange);
  EXPECT_EQ(status(399, 200), DepthStatus::kDiscontinuity);  // next to the step
  EXPECT_EQ(status(401, 200), DepthStatus::kDiscontinuity);
  EXPECT_EQ(status(410, 200), DepthStatus::kValid);
  EXPECT_EQ(status(200, 300), DepthStatus::kDiscontinuity);  // mostly holes around it
  EXPECT_EQ(status(-3, 10), DepthStatus::kOutsideImage);
  EXPECT_EQ(status(639.4, 479.4), DepthStatus::kValid);
  EXPECT_THROW(LookupDepth(cv::Mat(10, 10, CV_16U), {1, 1}, cam, o), std::invalid_argument);
  // A slanted plane (depth changes smoothly by 1 mm a pixel) is not an edge.
  cv::Mat slant(480, 640, CV_32F);
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) slant.at<float>(y, x) = 1.0f + 0.001f * x;
  EXPECT_EQ(LookupDepth(slant, {320, 240}, cam, o).status, DepthStatus::kValid);
}

TEST(DepthLookup, CovarianceIsTheBackprojectedNoiseAndGrowsWithZSquared) {
  const RgbdCamera cam = Camera();
  std::vector<Feature> features = {At(100, 80), At(500, 400)};
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(1.0f));
  depth(cv::Rect(320, 240, 320, 240)) = 4.0f;
  const DepthReport rep = MeasureDepth(depth, cam, DepthLookupOptions{}, 1.5, &features);
  EXPECT_EQ(rep.valid, 2);
  for (const auto& f : features) {
    ASSERT_TRUE(f.p_c.has_value());
    Eigen::Matrix3d J;
    const Eigen::Vector3d p = cam.Backproject(Eigen::Vector3d(f.uv.x(), f.uv.y(), f.depth), &J);
    EXPECT_LT((*f.p_c - p).norm(), 1e-12);
    const double sz = cam.depth_noise.Sigma(f.depth);
    const Eigen::Matrix3d expect = J * Eigen::Vector3d(2.25, 2.25, sz * sz).asDiagonal() * J.transpose();
    EXPECT_LT((f.cov_p_c - expect).norm(), 1e-12);
  }
  // Depth variance ratio between 4 m and 1 m: ((s0 + k 16) / (s0 + k))^2.
  const double ratio = features[1].cov_p_c(2, 2) / features[0].cov_p_c(2, 2);
  EXPECT_NEAR(ratio, std::pow((0.001 + 0.0012 * 16) / (0.001 + 0.0012), 2), 1e-9);
  EXPECT_GT(ratio, 50);
}

TEST(RgbdFrontendTum, PointsAreTheBackprojectedDepth) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "tum_rgbd/rgbd_dataset_freiburg1_desk_head9");
  DatasetOptions d;
  d.kind = DatasetKind::kTumRgbd;
  d.path = root.string();
  d.sensor = SensorKind::kRgbd;
  const auto ds = OpenDataset(d);
  auto frontend = Frontend::Create(MunozRgbdOptions(), ds->calibration());
  const RgbdCamera& cam = *ds->calibration().rgbd;
  long long with_depth = 0, total = 0;
  DepthReport sum;
  for (size_t i = 0; i < ds->size(); ++i) {
    const Frame frame = ds->Load(i);
    const FrameMeasurements m = frontend->Process(frame);
    const DepthReport rep = frontend->last_report().depth;
    sum.missing += rep.missing;
    sum.discontinuity += rep.discontinuity;
    sum.out_of_range += rep.out_of_range;
    for (const auto& f : m.features) {
      ++total;
      if (!f.p_c) continue;
      ++with_depth;
      const int u = static_cast<int>(std::lround(f.uv.x())), v = static_cast<int>(std::lround(f.uv.y()));
      const double z = frame.depth.at<float>(v, u);
      EXPECT_EQ(f.depth, z);
      EXPECT_LT((*f.p_c - cam.Backproject(Eigen::Vector3d(f.uv.x(), f.uv.y(), z))).norm(), 1e-9);
      EXPECT_GE(z, cam.min_depth);
      EXPECT_LE(z, cam.max_depth);
    }
  }
  std::cout << "[frontend numbers] " << ds->name() << " depth: " << with_depth << " of " << total
            << " features with depth; rejected missing " << sum.missing << " discontinuity "
            << sum.discontinuity << " out of range " << sum.out_of_range << "\n";
  EXPECT_GT(with_depth, 0.5 * total);
  EXPECT_GT(sum.discontinuity, 0);  // a desk scene has depth edges at corners
}

SimulationOptions Corridor(const std::string& profile, int frames) {
  return ParseSimulationOptions(
      "seed: 3\n"
      "camera: {fx: 525, fy: 525, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 30}\n"
      "rgbd: {sigma_0: 0.001, k: 0.0012, min_depth: 0.3, max_depth: 8.0}\n"
      "image_noise: {sigma: 1.5, seed: 31}\n"
      "preset: {name: corridor, size: [30, 2.6, 2.8], objects: 16, texture: {kind: mixed, scale: 0.35}}\n"
      "trajectory: {profile: " + profile + ", duration: 12, speed: 1.0, max_turn_rate: 0.05, start: [-13, 0, 1.4], seed: 32}\n"
      "frames: " + std::to_string(frames) + "\n",
      "corridor_rgbd.yaml");
}

TEST(RgbdFrontendSim, PointsMatchTheTruthWithinTheNoiseModelAndStaticIsGated) {
  for (const std::string profile : {"smooth", "static"}) {
    const Simulation sim(Corridor(profile, 20));
    DatasetCalibration calib;
    calib.camera = sim.options().camera;
    calib.rgbd = sim.options().Rgbd();
    auto frontend = Frontend::Create(MunozRgbdOptions(), calib);
    std::vector<double> normalized;  // depth error / sigma_z
    for (size_t i = 0; i < sim.size(); ++i) {
      const SimFrame s = sim.Render(i);
      Frame f;
      f.index = s.index;
      f.timestamp = s.timestamp;
      f.left = s.left;
      f.color = s.color;
      f.depth = s.depth;
      const FrameMeasurements m = frontend->Process(f);
      for (const auto& feat : m.features) {
        if (!feat.p_c) continue;
        const int u = static_cast<int>(std::lround(feat.uv.x())), v = static_cast<int>(std::lround(feat.uv.y()));
        const double z_true = s.true_depth.at<float>(v, u);
        normalized.push_back(std::abs(feat.p_c->z() - z_true) / std::sqrt(feat.cov_p_c(2, 2)));
      }
    }
    const FrontendStats stats = frontend->Stats();
    std::cout << "[frontend numbers] sim corridor rgbd " << profile << ": frames " << stats.frames
              << " skipped " << stats.skipped << " points " << normalized.size() << "\n";
    if (profile == "static") {
      EXPECT_EQ(stats.skipped, stats.frames - 1);
      continue;
    }
    EXPECT_EQ(stats.skipped, 0);
    ASSERT_GT(normalized.size(), 2000u);
    // |error| / sigma of a Gaussian: median 0.674; 3 sigma holds ~99.7 %.
    std::sort(normalized.begin(), normalized.end());
    const double median = normalized[normalized.size() / 2];
    EXPECT_GT(median, 0.4);
    EXPECT_LT(median, 1.0);
    EXPECT_LT(normalized[normalized.size() * 98 / 100], 3.5);
  }
}

TEST(RgbdFrontend, BadDepthImagesAreClearErrors) {
  DatasetCalibration calib;
  calib.camera = Camera().intrinsics;
  calib.rgbd = Camera();
  auto frontend = Frontend::Create(MunozRgbdOptions(), calib);
  Frame f;
  f.left = cv::Mat(480, 640, CV_8U, cv::Scalar(0));
  EXPECT_THROW(frontend->Process(f), InputError);  // no depth
  f.depth = cv::Mat(240, 320, CV_32F, cv::Scalar(1));
  EXPECT_THROW(frontend->Process(f), InputError);  // wrong size
  f.depth = cv::Mat(480, 640, CV_32F, cv::Scalar(1));
  const FrameMeasurements m = frontend->Process(f);  // all black: empty, no crash
  EXPECT_TRUE(m.features.empty());
  calib.rgbd.reset();
  EXPECT_THROW(Frontend::Create(MunozRgbdOptions(), calib), std::invalid_argument);
}

}  // namespace
}  // namespace rsslam
