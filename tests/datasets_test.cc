// Dataset readers on the real excerpts in ../shared/data (skipped, with a
// message, where absent): sizes, calibration, ground truth, IMU slicing,
// RGB-D association and depth, and geometric properties of the returned
// images (rectified rows, gravity in the ground-truth frame).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/features2d.hpp>
#include <sstream>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/image_io.h"
#include "rsslam/frontends/kitti_dataset.h"
#include "rsslam/frontends/tum_rgbd_dataset.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;

// Median |v_left - v_right| and the fraction of positive disparities over
// ORB matches (cross-checked) of a stereo pair. For a rectified pair the
// rows agree, so the median is well below a pixel.
struct StereoRowStats {
  double median_dv = 0;
  double positive_disparity = 0;
  size_t matches = 0;
};

StereoRowStats MeasureRows(const cv::Mat& left, const cv::Mat& right) {
  cv::Ptr<cv::ORB> orb = cv::ORB::create(1500);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(left, cv::noArray(), kl, dl);
  orb->detectAndCompute(right, cv::noArray(), kr, dr);
  cv::BFMatcher matcher(cv::NORM_HAMMING, /*crossCheck=*/true);
  std::vector<cv::DMatch> matches;
  matcher.match(dl, dr, matches);
  std::vector<double> dv;
  size_t positive = 0;
  for (const cv::DMatch& m : matches) {
    if (m.distance > 40) continue;  // keep confident matches only
    const cv::Point2f a = kl[m.queryIdx].pt, b = kr[m.trainIdx].pt;
    dv.push_back(std::abs(a.y - b.y));
    if (a.x - b.x > 0) ++positive;
  }
  StereoRowStats stats;
  stats.matches = dv.size();
  if (dv.empty()) return stats;
  std::nth_element(dv.begin(), dv.begin() + dv.size() / 2, dv.end());
  stats.median_dv = dv[dv.size() / 2];
  stats.positive_disparity = static_cast<double>(positive) / dv.size();
  return stats;
}

TEST(DatasetOptions, NamesRoundTripAndUnknownNamesListTheKnownOnes) {
  for (DatasetKind k : {DatasetKind::kKitti, DatasetKind::kEuroc, DatasetKind::kTumRgbd}) {
    EXPECT_EQ(DatasetKindFromString(ToString(k)), k);
  }
  for (TumCamera c : {TumCamera::kAuto, TumCamera::kFr1, TumCamera::kFr2, TumCamera::kFr3,
                      TumCamera::kRosDefault, TumCamera::kCustom}) {
    EXPECT_EQ(TumCameraFromString(ToString(c)), c);
  }
  try {
    DatasetKindFromString("kitty");
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("kitty"), std::string::npos);
    EXPECT_NE(what.find("kitti, euroc, tum_rgbd"), std::string::npos) << what;
  }
  EXPECT_THROW(TumCameraFromString("fr4"), std::invalid_argument);
}

TEST(DatasetOptions, DefaultsAreValidOnceAPathAndSequenceAreGiven) {
  DatasetOptions options;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));  // no path
  EXPECT_NE(error.find("path"), std::string::npos);
  options.path = "/somewhere";
  EXPECT_FALSE(options.IsValid(&error));  // KITTI needs a sequence
  options.sequence = "00";
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.kind = DatasetKind::kTumRgbd;
  EXPECT_FALSE(options.IsValid(&error));  // default sensor stereo: TUM has none
  options.sensor = SensorKind::kRgbd;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.tum.max_association_dt = 0;
  EXPECT_FALSE(options.IsValid(&error));
  options.tum.max_association_dt = 0.02;
  options.kind = DatasetKind::kEuroc;
  EXPECT_FALSE(options.IsValid(&error));  // EuRoC has no depth
  options.sensor = SensorKind::kMono;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.euroc.rectify_alpha = 2;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THROW(OpenDataset(options), std::invalid_argument);
}

TEST(TumCalibration, PublishedValuesAreValidCameras) {
  for (TumCamera c : {TumCamera::kFr1, TumCamera::kFr2, TumCamera::kFr3, TumCamera::kRosDefault}) {
    PinholeCamera K;
    Distortion D;
    TumCalibration(c, &K, &D);
    std::string error;
    EXPECT_TRUE(K.IsValid(&error)) << ToString(c) << ": " << error;
    EXPECT_EQ(K.width, 640);
    EXPECT_EQ(K.height, 480);
    // fr1 and fr2 are distorted; fr3 was published undistorted.
    EXPECT_EQ(D.IsZero(), c == TumCamera::kFr3 || c == TumCamera::kRosDefault) << ToString(c);
  }
}

// ---------------------------------------------------------------- KITTI

struct KittiCase {
  std::string sequence;
  SensorKind sensor;
  int width, height;  // from ../shared/data/README.md
};

void PrintTo(const KittiCase& c, std::ostream* os) {
  *os << "kitti " << c.sequence << " " << ToString(c.sensor);
}

class KittiReal : public ::testing::TestWithParam<KittiCase> {};

TEST_P(KittiReal, ReadsTheExcerpt) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  const KittiCase& c = GetParam();
  DatasetOptions options;
  options.kind = DatasetKind::kKitti;
  options.path = root.string();
  options.sequence = c.sequence;
  options.sensor = c.sensor;
  const std::unique_ptr<Dataset> dataset = OpenDataset(options);
  EXPECT_EQ(dataset->name(), "kitti_" + c.sequence);
  ASSERT_EQ(dataset->size(), 51u);
  EXPECT_EQ(dataset->timestamp(0), 0.0);
  for (size_t i = 1; i < dataset->size(); ++i) {
    EXPECT_GT(dataset->timestamp(i), dataset->timestamp(i - 1));
  }
  // Roughly 10 Hz.
  EXPECT_NEAR((dataset->timestamp(50) - dataset->timestamp(0)) / 50, 0.1037, 0.002);

  const DatasetCalibration& calib = dataset->calibration();
  EXPECT_EQ(calib.camera.width, c.width);
  EXPECT_EQ(calib.camera.height, c.height);
  EXPECT_TRUE(calib.original_distortion.IsZero());
  EXPECT_FALSE(calib.T_b_c.has_value());
  if (c.sensor == SensorKind::kStereo) {
    ASSERT_TRUE(calib.stereo.has_value());
    EXPECT_NEAR(calib.stereo->baseline, 0.54, 0.01);
    EXPECT_EQ(calib.stereo->left.fx, calib.camera.fx);
  } else {
    EXPECT_FALSE(calib.stereo.has_value());
  }

  const Trajectory* gt = dataset->ground_truth();
  ASSERT_NE(gt, nullptr);
  ASSERT_EQ(gt->size(), dataset->size());
  EXPECT_LT((gt->front().T_w_c.Matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(),
            1e-6);
  EXPECT_EQ(gt->back().timestamp, dataset->timestamp(50));
  double path = 0;
  for (size_t i = 1; i < gt->size(); ++i) {
    path += ((*gt)[i].T_w_c.translation() - (*gt)[i - 1].T_w_c.translation()).norm();
  }
  EXPECT_GT(path, 30.0);  // path length: 51.8 m (01, 44.7 m end to end), 59.9 m (06)
  EXPECT_LT(path, 70.0);

  // Lazy: the last frame loads first, without the others.
  const Frame last = dataset->Load(50);
  EXPECT_EQ(last.index, 50u);
  EXPECT_EQ(last.timestamp, dataset->timestamp(50));
  EXPECT_EQ(last.left.type(), CV_8UC1);
  EXPECT_EQ(last.left.cols, c.width);
  EXPECT_EQ(last.left.rows, c.height);
  ASSERT_TRUE(last.T_w_c.has_value());
  EXPECT_TRUE(last.T_w_c->Matrix().isApprox(gt->back().T_w_c.Matrix()));
  EXPECT_TRUE(last.color.empty());
  EXPECT_TRUE(last.depth.empty());
  EXPECT_TRUE(last.imu.empty());
  if (c.sensor == SensorKind::kStereo) {
    ASSERT_EQ(last.right.size(), last.left.size());
    EXPECT_EQ(last.right.type(), CV_8UC1);
    // The images are rectified: matched features lie on the same row, and
    // the left image sees them further right.
    const StereoRowStats rows = MeasureRows(last.left, last.right);
    EXPECT_GT(rows.matches, 100u);
    EXPECT_LT(rows.median_dv, 1.0);
    EXPECT_GT(rows.positive_disparity, 0.9);
  } else {
    EXPECT_TRUE(last.right.empty());
  }
  // Loading is deterministic and independent of order.
  const Frame again = dataset->Load(50);
  EXPECT_EQ(cv::norm(again.left, last.left, cv::NORM_INF), 0.0);
  const Frame first = dataset->Load(0);
  EXPECT_GT(cv::norm(first.left, last.left, cv::NORM_L1), 0.0);
  EXPECT_THROW(dataset->Load(51), std::out_of_range);
}

INSTANTIATE_TEST_SUITE_P(
    Sequences, KittiReal,
    ::testing::Values(KittiCase{"01", SensorKind::kMono, 1241, 376},
                      KittiCase{"01", SensorKind::kStereo, 1241, 376},
                      KittiCase{"06", SensorKind::kMono, 1226, 370},
                      KittiCase{"06", SensorKind::kStereo, 1226, 370}),
    [](const ::testing::TestParamInfo<KittiCase>& info) {
      return "seq" + info.param.sequence + "_" + ToString(info.param.sensor);
    });

// A frame whose file is broken after opening fails on its own Load, while
// the others still load: images are read on demand, never at open time.
TEST(KittiLaziness, ImagesAreReadOnlyWhenLoaded) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry/sequences/01");
  const testing::TempDir tmp;
  const fs::path seq = tmp.path() / "sequences" / "01";
  fs::create_directories(seq / "image_0");
  fs::copy_file(root / "calib.txt", seq / "calib.txt");
  fs::copy_file(root / "times.txt", seq / "times.txt");
  for (const auto& entry : fs::directory_iterator(root / "image_0")) {
    fs::create_symlink(entry.path(), seq / "image_0" / entry.path().filename());
  }
  DatasetOptions options;
  options.path = tmp.path().string();
  options.sequence = "01";
  options.sensor = SensorKind::kMono;
  const std::unique_ptr<Dataset> dataset = OpenDataset(options);
  EXPECT_EQ(dataset->ground_truth(), nullptr);  // no poses/01.txt in the copy
  EXPECT_FALSE(dataset->Load(7).T_w_c.has_value());

  // Replace frame 10 by a truncated copy after opening.
  const fs::path ten = seq / "image_0" / "000010.png";
  std::ifstream in(root / "image_0" / "000010.png", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::remove(ten);
  std::ofstream(ten, std::ios::binary) << bytes.substr(0, bytes.size() / 2);

  EXPECT_NO_THROW(dataset->Load(9));
  EXPECT_NO_THROW(dataset->Load(11));
  try {
    dataset->Load(10);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(fs::path(e.file()), ten);
    EXPECT_NE(e.detail().find("truncated"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- EuRoC

DatasetOptions EurocOptionsFor(const fs::path& root, SensorKind sensor) {
  DatasetOptions options;
  options.kind = DatasetKind::kEuroc;
  options.path = root.string();
  options.sensor = sensor;
  return options;
}

Eigen::Vector3d TranslationOfTBS(const fs::path& yaml_path) {
  std::ifstream in(yaml_path);
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  s.erase(0, s.find('\n'));  // %YAML:1.0
  const YAML::Node data = YAML::Load(s)["T_BS"]["data"];
  return Eigen::Vector3d(data[3].as<double>(), data[7].as<double>(), data[11].as<double>());
}

TEST(EurocReal, StereoIsRectifiedWithIMUAndCameraGroundTruth) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "euroc/V1_01_easy_head95");
  const std::unique_ptr<Dataset> dataset = OpenDataset(EurocOptionsFor(root, SensorKind::kStereo));
  EXPECT_EQ(dataset->name(), "euroc_V1_01_easy_head95");
  ASSERT_EQ(dataset->size(), 95u);  // cam1 lists more rows, but only 95 pair with cam0
  for (size_t i = 1; i < dataset->size(); ++i) {
    EXPECT_NEAR(dataset->timestamp(i) - dataset->timestamp(i - 1), 0.05, 1e-3);  // 20 Hz
  }

  const DatasetCalibration& calib = dataset->calibration();
  ASSERT_TRUE(calib.stereo.has_value());
  EXPECT_EQ(calib.camera.width, 752);
  EXPECT_EQ(calib.camera.height, 480);
  EXPECT_NEAR(calib.stereo->baseline, 0.11, 0.005);
  EXPECT_FALSE(calib.original_distortion.IsZero());
  EXPECT_EQ(calib.imu_rate_hz, 200);
  ASSERT_TRUE(calib.T_b_c.has_value());
  // In the rectified frame the right camera sits at (b, 0, 0); placed in the
  // body (= IMU) frame that must be cam1's position from its own sensor.yaml.
  const Eigen::Vector3d p_b_right = *calib.T_b_c * Eigen::Vector3d(calib.stereo->baseline, 0, 0);
  EXPECT_LT((p_b_right - TranslationOfTBS(root / "mav0/cam1/sensor.yaml")).norm(), 1e-6);
  EXPECT_LT((calib.T_b_c->translation() - TranslationOfTBS(root / "mav0/cam0/sensor.yaml")).norm(),
            1e-9);

  const Trajectory* gt = dataset->ground_truth();
  ASSERT_NE(gt, nullptr);
  EXPECT_GT(gt->size(), 1000u);  // the whole sequence's ground truth

  Eigen::Vector3d first_position = Eigen::Vector3d::Zero();
  double max_motion = 0;
  size_t imu_total = 0;
  for (size_t i = 0; i < dataset->size(); i += (i < 5 ? 1 : 9)) {
    const Frame frame = dataset->Load(i);
    ASSERT_EQ(frame.left.type(), CV_8UC1);
    ASSERT_EQ(frame.right.size(), frame.left.size());
    EXPECT_EQ(frame.left.cols, 752);
    EXPECT_EQ(frame.left.rows, 480);
    ASSERT_TRUE(frame.T_w_c.has_value()) << "frame " << i;
    if (i == 0) first_position = frame.T_w_c->translation();
    max_motion = std::max(max_motion, (frame.T_w_c->translation() - first_position).norm());
    // IMU samples in (t_{i-1}, t_i]: about 10 at 200 Hz between 20 Hz frames.
    if (i == 0) {
      EXPECT_TRUE(frame.imu.empty());
    } else {
      EXPECT_GE(frame.imu.size(), 9u);
      EXPECT_LE(frame.imu.size(), 11u);
      for (const ImuSample& s : frame.imu) {
        EXPECT_GT(s.timestamp, dataset->timestamp(i - 1));
        EXPECT_LE(s.timestamp, dataset->timestamp(i));
      }
      imu_total += frame.imu.size();
      // The MAV stands still: the accelerometer measures -g, i.e. "up" in
      // the (z-up) Vicon world once rotated by R_w_b = R_w_c R_b_c^T.
      Eigen::Vector3d accel = Eigen::Vector3d::Zero();
      for (const ImuSample& s : frame.imu) accel += s.accel;
      accel /= frame.imu.size();
      const Eigen::Vector3d a_w =
          frame.T_w_c->rotation() * calib.T_b_c->rotation().transpose() * accel;
      EXPECT_NEAR(a_w.z(), 9.81, 0.3) << "frame " << i << ": " << a_w.transpose();
      EXPECT_LT(a_w.head<2>().norm(), 0.5) << "frame " << i << ": " << a_w.transpose();
    }
  }
  EXPECT_GT(imu_total, 0u);
  EXPECT_LT(max_motion, 0.02);  // README: 1.7 cm of path (jitter) over the clip

  // Rectified rows agree to well under a pixel; the raw images do not.
  const Frame frame = dataset->Load(40);
  const StereoRowStats rectified = MeasureRows(frame.left, frame.right);
  EXPECT_GT(rectified.matches, 50u);
  EXPECT_LT(rectified.median_dv, 0.75);
  EXPECT_GT(rectified.positive_disparity, 0.9);
}

TEST(EurocReal, RawStereoRowsDisagreeMoreThanRectified) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "euroc/V1_01_easy_head95/mav0");
  const std::unique_ptr<Dataset> dataset =
      OpenDataset(EurocOptionsFor(root.parent_path(), SensorKind::kStereo));
  // Frame 0 is the first row of both cam0 and cam1 data.csv.
  std::ifstream csv(root / "cam0/data.csv");
  std::string line;
  std::getline(csv, line);  // header
  std::getline(csv, line);
  const std::string file = line.substr(line.find(',') + 1);
  const cv::Mat raw_left = LoadImage((root / "cam0/data" / file).string(), ImageKind::kGray8);
  const cv::Mat raw_right = LoadImage((root / "cam1/data" / file).string(), ImageKind::kGray8);
  const Frame frame = dataset->Load(0);
  const StereoRowStats raw = MeasureRows(raw_left, raw_right);
  const StereoRowStats rectified = MeasureRows(frame.left, frame.right);
  EXPECT_LT(rectified.median_dv, 0.75);
  EXPECT_GT(raw.median_dv, rectified.median_dv + 0.5)
      << "raw " << raw.median_dv << " px, rectified " << rectified.median_dv << " px";
}

TEST(EurocReal, MonoIsUndistortedCam0) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "euroc/V1_01_easy_head95");
  const std::unique_ptr<Dataset> dataset = OpenDataset(EurocOptionsFor(root, SensorKind::kMono));
  ASSERT_EQ(dataset->size(), 95u);
  const DatasetCalibration& calib = dataset->calibration();
  EXPECT_FALSE(calib.stereo.has_value());
  ASSERT_TRUE(calib.T_b_c.has_value());
  // No rectifying rotation in mono: T_b_c is cam0's T_BS itself.
  EXPECT_LT((calib.T_b_c->translation() - TranslationOfTBS(root / "mav0/cam0/sensor.yaml")).norm(),
            1e-9);
  const Frame frame = dataset->Load(94);
  EXPECT_TRUE(frame.right.empty());
  EXPECT_EQ(frame.left.cols, calib.camera.width);
  EXPECT_EQ(frame.left.type(), CV_8UC1);
  ASSERT_TRUE(frame.T_w_c.has_value());
  EXPECT_FALSE(frame.imu.empty());
}

// ---------------------------------------------------------------- TUM RGB-D

TEST(TumReal, AssociatesRgbAndDepthInMetresWithGroundTruth) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "tum_rgbd/rgbd_dataset_freiburg1_desk_head9");
  DatasetOptions options;
  options.kind = DatasetKind::kTumRgbd;
  options.path = root.string();
  options.sensor = SensorKind::kRgbd;
  const std::unique_ptr<Dataset> dataset = OpenDataset(options);
  EXPECT_EQ(dataset->name(), "tum_rgbd_dataset_freiburg1_desk_head9");
  ASSERT_EQ(dataset->size(), 9u);

  // fr1 picked from the folder name.
  PinholeCamera fr1;
  Distortion fr1_d;
  TumCalibration(TumCamera::kFr1, &fr1, &fr1_d);
  const DatasetCalibration& calib = dataset->calibration();
  EXPECT_EQ(calib.camera.fx, fr1.fx);
  EXPECT_EQ(calib.camera.cy, fr1.cy);
  EXPECT_EQ(calib.original_distortion.k1, fr1_d.k1);
  ASSERT_TRUE(calib.rgbd.has_value());
  EXPECT_EQ(calib.rgbd->intrinsics.fx, fr1.fx);

  const auto* tum = dynamic_cast<const TumRgbdDataset*>(dataset.get());
  ASSERT_NE(tum, nullptr);
  const Trajectory* gt = dataset->ground_truth();
  ASSERT_NE(gt, nullptr);
  for (size_t i = 0; i < dataset->size(); ++i) {
    EXPECT_LE(std::abs(tum->depth_timestamp(i) - dataset->timestamp(i)), 0.02);
    if (i > 0) {
      EXPECT_GT(dataset->timestamp(i), dataset->timestamp(i - 1));
    }
  }

  for (size_t i : {8u, 0u, 4u}) {
    const Frame frame = dataset->Load(i);
    ASSERT_EQ(frame.color.type(), CV_8UC3);
    ASSERT_EQ(frame.left.type(), CV_8UC1);
    ASSERT_EQ(frame.depth.type(), CV_32FC1);
    EXPECT_EQ(frame.color.size(), cv::Size(640, 480));
    EXPECT_EQ(frame.depth.size(), frame.color.size());
    std::vector<float> valid;
    for (int r = 0; r < frame.depth.rows; ++r) {
      for (int c = 0; c < frame.depth.cols; ++c) {
        const float d = frame.depth.at<float>(r, c);
        EXPECT_GE(d, 0.0f);
        if (d > 0) valid.push_back(d);
      }
    }
    EXPECT_GT(valid.size(), frame.depth.total() / 2);
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
    const double median = valid[valid.size() / 2];
    EXPECT_GT(median, 0.5) << "frame " << i;  // a desk seen from ~1 m
    EXPECT_LT(median, 3.0) << "frame " << i;

    // Ground truth at the RGB time: within 1 cm of the nearest sample
    // (100 Hz, hand-held at well under 1 m/s).
    ASSERT_TRUE(frame.T_w_c.has_value());
    const auto nearest = std::min_element(
        gt->begin(), gt->end(), [&](const StampedPose& a, const StampedPose& b) {
          return std::abs(a.timestamp - frame.timestamp) < std::abs(b.timestamp - frame.timestamp);
        });
    EXPECT_LT(std::abs(nearest->timestamp - frame.timestamp), 0.01);
    EXPECT_LT((nearest->T_w_c.translation() - frame.T_w_c->translation()).norm(), 0.01);
  }
}

TEST(TumReal, UndistortionChangesTheImageAndMonoHasNoDepth) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "tum_rgbd/rgbd_dataset_freiburg1_desk_head9");
  DatasetOptions options;
  options.kind = DatasetKind::kTumRgbd;
  options.path = root.parent_path().string();
  options.sequence = root.filename().string();
  options.sensor = SensorKind::kMono;
  const std::unique_ptr<Dataset> undistorted = OpenDataset(options);
  options.tum.undistort = false;
  const std::unique_ptr<Dataset> raw = OpenDataset(options);
  ASSERT_EQ(undistorted->size(), 9u);  // every RGB image, no association needed
  const Frame a = undistorted->Load(3), b = raw->Load(3);
  EXPECT_TRUE(a.depth.empty());
  EXPECT_FALSE(undistorted->calibration().rgbd.has_value());
  // The raw image is what is on disk; the undistorted one differs.
  const cv::Mat on_disk =
      LoadImage((root / "rgb" / "1305031453.459685.png").string(), ImageKind::kColor8);
  EXPECT_EQ(cv::norm(b.color, on_disk, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a.color, on_disk, cv::NORM_L1) / a.color.total(), 1.0);
  // fr3 / ROS default: no distortion, so nothing to undistort.
  options.tum.undistort = true;
  options.tum.camera = TumCamera::kRosDefault;
  const Frame c = OpenDataset(options)->Load(3);
  EXPECT_EQ(cv::norm(c.color, on_disk, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace rsslam
