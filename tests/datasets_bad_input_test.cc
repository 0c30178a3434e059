// Bad input to the dataset readers, one test per case: each builds a small
// synthetic dataset in a TempDir (tiny PNGs written with cv::imwrite), checks
// that the intact version opens, breaks one thing, and asserts the
// InputError names the file, the line (where there is one) and what was
// expected.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/dataset.h"
#include "test_data.h"

namespace rsslam {
namespace {

using ::rsslam::testing::WriteText;

namespace fs = std::filesystem;

void WritePng(const fs::path& path, int width, int height, int type = CV_8UC1) {
  fs::create_directories(path.parent_path());
  cv::Mat image(height, width, type);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(type == CV_16UC1 ? 10000 : 255));
  ASSERT_TRUE(cv::imwrite(path.string(), image));
}

// Runs f, which must throw InputError; returns it (an empty error fails).
InputError ExpectInputError(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got: " << e.what();
    return InputError("", 0, "");
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return InputError("", 0, "");
}

void ExpectMessage(const InputError& e, const fs::path& file, int line, const std::string& words) {
  EXPECT_EQ(fs::path(e.file()).lexically_normal(), file.lexically_normal()) << e.what();
  EXPECT_EQ(e.line(), line) << e.what();
  EXPECT_NE(e.detail().find(words), std::string::npos) << "'" << words << "' not in: " << e.what();
}

// ---------------------------------------------------------------- KITTI

constexpr int kW = 40, kH = 30;

class KittiBad : public ::testing::Test {
 protected:
  void SetUp() override {
    seq_ = tmp_.path() / "sequences" / "00";
    for (int i = 0; i < 3; ++i) {
      const std::string name = "00000" + std::to_string(i) + ".png";
      WritePng(seq_ / "image_0" / name, kW, kH);
      WritePng(seq_ / "image_1" / name, kW, kH);
    }
    WriteText(seq_ / "times.txt", "0.0\n0.1\n0.2\n");
    WriteText(seq_ / "calib.txt",
              "P0: 50 0 20 0 0 50 15 0 0 0 1 0\n"
              "P1: 50 0 20 -25 0 50 15 0 0 0 1 0\n");
    WriteText(tmp_.path() / "poses" / "00.txt",
              "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 1\n1 0 0 0 0 1 0 0 0 0 1 2\n");
    options_.kind = DatasetKind::kKitti;
    options_.path = tmp_.path().string();
    options_.sequence = "00";
    options_.sensor = SensorKind::kStereo;
  }
  std::unique_ptr<Dataset> Open() const { return OpenDataset(options_); }

  testing::TempDir tmp_;
  fs::path seq_;
  DatasetOptions options_;
};

TEST_F(KittiBad, IntactSyntheticSequenceOpens) {
  const std::unique_ptr<Dataset> d = Open();
  ASSERT_EQ(d->size(), 3u);
  EXPECT_DOUBLE_EQ(d->calibration().stereo->baseline, 0.5);  // -P1[0,3] / P1[0,0]
  ASSERT_NE(d->ground_truth(), nullptr);
  EXPECT_DOUBLE_EQ(d->Load(2).T_w_c->translation().z(), 2.0);
}

TEST_F(KittiBad, MissingSequenceFolder) {
  options_.sequence = "07";
  ExpectMessage(ExpectInputError([&] { Open(); }), tmp_.path() / "sequences" / "07", 0,
                "folder not found");
}

TEST_F(KittiBad, MissingTimesFile) {
  fs::remove(seq_ / "times.txt");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 0, "file not found");
}

TEST_F(KittiBad, TimesWrongColumnCount) {
  WriteText(seq_ / "times.txt", "0.0\n0.1 7\n0.2\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 2, "expected 1 column");
}

TEST_F(KittiBad, TimesNonNumeric) {
  WriteText(seq_ / "times.txt", "0.0\n0.1\nzero\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 3, "expected a number");
}

TEST_F(KittiBad, TimesNaN) {
  WriteText(seq_ / "times.txt", "0.0\nnan\n0.2\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 2, "finite number");
}

TEST_F(KittiBad, TimesUnsorted) {
  WriteText(seq_ / "times.txt", "0.0\n0.2\n0.1\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 3, "strictly increasing");
}

TEST_F(KittiBad, TimesDuplicate) {
  WriteText(seq_ / "times.txt", "0.0\n0.1\n0.1\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 3, "duplicate");
}

TEST_F(KittiBad, ImageListedInTimesButMissing) {
  fs::remove(seq_ / "image_1" / "000001.png");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "image_1" / "000001.png", 0,
                "image not found");
}

TEST_F(KittiBad, MoreImagesThanTimestamps) {
  WriteText(seq_ / "times.txt", "0.0\n0.1\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "times.txt", 0,
                "expected one timestamp per image");
}

TEST_F(KittiBad, CalibWithoutP1ForStereo) {
  WriteText(seq_ / "calib.txt", "P0: 50 0 20 0 0 50 15 0 0 0 1 0\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "calib.txt", 0, "'P1: '");
  options_.sensor = SensorKind::kMono;  // mono needs only P0
  EXPECT_EQ(Open()->size(), 3u);
}

TEST_F(KittiBad, CalibWrongValueCount) {
  WriteText(seq_ / "calib.txt",
            "P0: 50 0 20 0 0 50 15 0 0 0 1 0\nP1: 50 0 20 -25 0 50 15 0 0 0 1\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), seq_ / "calib.txt", 2, "expected 12 values");
}

TEST_F(KittiBad, StereoPairOfDifferentSizes) {
  WritePng(seq_ / "image_1" / "000001.png", kW + 2, kH);
  const std::unique_ptr<Dataset> d = Open();  // sizes are checked lazily, in Load
  EXPECT_NO_THROW(d->Load(0));
  const InputError e = ExpectInputError([&] { d->Load(1); });
  ExpectMessage(e, seq_ / "image_1" / "000001.png", 0, "stereo pair of different sizes");
  EXPECT_NE(e.detail().find((seq_ / "image_0" / "000001.png").string()), std::string::npos)
      << e.what();
  EXPECT_NE(e.detail().find("40x30"), std::string::npos) << e.what();
  EXPECT_NE(e.detail().find("42x30"), std::string::npos) << e.what();
}

TEST_F(KittiBad, TruncatedPng) {
  const fs::path png = seq_ / "image_0" / "000002.png";
  fs::resize_file(png, fs::file_size(png) - 20);
  const std::unique_ptr<Dataset> d = Open();
  ExpectMessage(ExpectInputError([&] { d->Load(2); }), png, 0, "truncated");
}

TEST_F(KittiBad, PoseCountDiffersFromTimes) {
  WriteText(tmp_.path() / "poses" / "00.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), tmp_.path() / "poses" / "00.txt", 0,
                "expected one pose per timestamp");
}

TEST_F(KittiBad, PoseNotARotation) {
  WriteText(tmp_.path() / "poses" / "00.txt",
            "1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 1\n1 0 0 0 0 1 0 0 0 0 1 2\n");
  const InputError e = ExpectInputError([&] { Open(); });
  EXPECT_EQ(fs::path(e.file()), tmp_.path() / "poses" / "00.txt");
  EXPECT_EQ(e.line(), 2) << e.what();
}

// ---------------------------------------------------------------- EuRoC

std::string CameraYaml(const std::string& tbs_translation, const std::string& extra = "",
                       const std::string& skip = "") {
  std::string text = "%YAML:1.0\nsensor_type: camera\n";
  text += "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, " + tbs_translation +
          "]\n";
  const std::vector<std::pair<std::string, std::string>> keys = {
      {"rate_hz", "20"},
      {"resolution", "[40, 30]"},
      {"camera_model", "pinhole"},
      {"intrinsics", "[50.0, 50.0, 20.0, 15.0]"},
      {"distortion_model", "radial-tangential"},
      {"distortion_coefficients", "[-0.01, 0.001, 0.0, 0.0]"}};
  for (const auto& [key, value] : keys) {
    if (key != skip) text += key + ": " + value + "\n";
  }
  return text + extra;
}

class EurocBad : public ::testing::Test {
 protected:
  void SetUp() override {
    mav0_ = tmp_.path() / "MH_synthetic" / "mav0";
    // Both cameras at the body origin, cam1 0.1 m along cam0's x axis.
    const std::string cam0_t = "0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0";
    const std::string cam1_t = "0.1, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0";
    WriteText(mav0_ / "cam0" / "sensor.yaml", CameraYaml(cam0_t));
    WriteText(mav0_ / "cam1" / "sensor.yaml", CameraYaml(cam1_t));
    std::string csv = "#timestamp [ns],filename\n";
    for (int i = 0; i < 3; ++i) {
      const std::string ns = std::to_string(1000000000LL + i * 50000000LL);
      csv += ns + "," + ns + ".png\n";
      WritePng(mav0_ / "cam0" / "data" / (ns + ".png"), kW, kH);
      WritePng(mav0_ / "cam1" / "data" / (ns + ".png"), kW, kH);
    }
    WriteText(mav0_ / "cam0" / "data.csv", csv);
    WriteText(mav0_ / "cam1" / "data.csv", csv);
    WriteText(mav0_ / "imu0" / "sensor.yaml",
              "%YAML:1.0\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, "
              "0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\nrate_hz: 200\n");
    std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
    for (int k = 0; k <= 20; ++k) {
      imu += std::to_string(1000000000LL + k * 5000000LL) + ",0.0,0.0,0.0,0.0,0.0,9.81\n";
    }
    WriteText(mav0_ / "imu0" / "data.csv", imu);
    options_.kind = DatasetKind::kEuroc;
    options_.path = tmp_.path().string();
    options_.sequence = "MH_synthetic";
    options_.sensor = SensorKind::kStereo;
  }
  std::unique_ptr<Dataset> Open() const { return OpenDataset(options_); }

  testing::TempDir tmp_;
  fs::path mav0_;
  DatasetOptions options_;
};

TEST_F(EurocBad, IntactSyntheticSequenceOpens) {
  const std::unique_ptr<Dataset> d = Open();
  ASSERT_EQ(d->size(), 3u);
  EXPECT_EQ(d->name(), "euroc_MH_synthetic");
  EXPECT_NEAR(d->calibration().stereo->baseline, 0.1, 1e-12);
  EXPECT_EQ(d->ground_truth(), nullptr);
  const Frame f = d->Load(2);
  EXPECT_EQ(f.imu.size(), 10u);  // 200 Hz samples in (0.05 s, 0.10 s]
  EXPECT_EQ(f.left.size(), cv::Size(kW, kH));
}

TEST_F(EurocBad, MissingMav0) {
  fs::remove_all(mav0_);
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_, 0, "mav0/");
}

TEST_F(EurocBad, MissingImuFolder) {
  fs::remove_all(mav0_ / "imu0");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "imu0", 0, "imu0/");
}

TEST_F(EurocBad, SensorYamlMissingKey) {
  WriteText(mav0_ / "cam1" / "sensor.yaml",
            CameraYaml("0.1, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0", "",
                       "intrinsics"));
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam1" / "sensor.yaml", 0,
                "missing key 'intrinsics': expected [fu, fv, cu, cv]");
}

TEST_F(EurocBad, SensorYamlWrongValueCount) {
  std::string yaml = CameraYaml("0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0",
                                "distortion_coefficients: [-0.01, 0.001, 0.0]\n",
                                "distortion_coefficients");
  WriteText(mav0_ / "cam0" / "sensor.yaml", yaml);
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam0" / "sensor.yaml", 12,
                "expected a list of 4 numbers");
}

TEST_F(EurocBad, SensorYamlTbsNotARotation) {
  WriteText(mav0_ / "cam0" / "sensor.yaml",
            CameraYaml("0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0"));
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam0" / "sensor.yaml", 6,
                "expected a rotation matrix");
}

TEST_F(EurocBad, ImageCsvWrongColumnCount) {
  WriteText(mav0_ / "cam0" / "data.csv",
            "#timestamp [ns],filename\n1000000000,1000000000.png,extra\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam0" / "data.csv", 2,
                "expected 2 columns");
}

TEST_F(EurocBad, ImageCsvNonIntegerTimestamp) {
  WriteText(mav0_ / "cam0" / "data.csv",
            "#timestamp [ns],filename\n1000000000,1000000000.png\n1.05e9,1050000000.png\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam0" / "data.csv", 3,
                "integer nanoseconds");
}

TEST_F(EurocBad, ImageCsvUnsorted) {
  WriteText(mav0_ / "cam1" / "data.csv",
            "#timestamp [ns],filename\n1050000000,1050000000.png\n1000000000,1000000000.png\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "cam1" / "data.csv", 3,
                "strictly increasing");
}

TEST_F(EurocBad, ImageListedButMissing) {
  fs::remove(mav0_ / "cam0" / "data" / "1050000000.png");
  const InputError e = ExpectInputError([&] { Open(); });
  ExpectMessage(e, mav0_ / "cam0" / "data.csv", 3, "image listed here not found");
  EXPECT_NE(e.detail().find("1050000000.png"), std::string::npos);
}

TEST_F(EurocBad, ImuNaN) {
  WriteText(mav0_ / "imu0" / "data.csv",
            "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n1000000000,0,0,0,0,0,9.81\n"
            "1005000000,0,nan,0,0,0,9.81\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "imu0" / "data.csv", 3,
                "finite number");
}

TEST_F(EurocBad, ImuDuplicateTimestamp) {
  WriteText(mav0_ / "imu0" / "data.csv",
            "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n1000000000,0,0,0,0,0,9.81\n"
            "1000000000,0,0,0,0,0,9.81\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "imu0" / "data.csv", 3, "duplicate");
}

TEST_F(EurocBad, ImuWrongColumnCount) {
  WriteText(mav0_ / "imu0" / "data.csv",
            "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n1000000000,0,0,0,0,0\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), mav0_ / "imu0" / "data.csv", 2,
                "expected 7 columns");
}

TEST_F(EurocBad, StereoPairOfDifferentSizes) {
  WritePng(mav0_ / "cam1" / "data" / "1000000000.png", kW, kH + 4);
  const std::unique_ptr<Dataset> d = Open();
  const InputError e = ExpectInputError([&] { d->Load(0); });
  ExpectMessage(e, mav0_ / "cam1" / "data" / "1000000000.png", 0,
                "stereo pair of different sizes");
  EXPECT_NE(e.detail().find("40x34"), std::string::npos) << e.what();
}

// ---------------------------------------------------------------- TUM RGB-D

class TumBad : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = tmp_.path() / "rgbd_dataset_freiburg2_synthetic";
    std::string rgb = "# color images\n# timestamp filename\n";
    std::string depth = "# depth maps\n# timestamp filename\n";
    for (int i = 0; i < 3; ++i) {
      const std::string t = "100." + std::to_string(10 + 3 * i);  // 100.10, 100.13, 100.16
      const std::string td = "100." + std::to_string(11 + 3 * i);
      rgb += t + " rgb/" + t + ".png\n";
      depth += td + " depth/" + td + ".png\n";
      WritePng(root_ / "rgb" / (t + ".png"), 640, 480, CV_8UC3);
      WritePng(root_ / "depth" / (td + ".png"), 640, 480, CV_16UC1);
    }
    WriteText(root_ / "rgb.txt", rgb);
    WriteText(root_ / "depth.txt", depth);
    WriteText(root_ / "groundtruth.txt",
              "# timestamp tx ty tz qx qy qz qw\n100.0 0 0 0 0 0 0 1\n100.5 1 0 0 0 0 0 1\n");
    options_.kind = DatasetKind::kTumRgbd;
    options_.path = root_.string();
    options_.sensor = SensorKind::kRgbd;
    options_.ground_truth_max_gap = 1.0;
  }
  std::unique_ptr<Dataset> Open() const { return OpenDataset(options_); }

  testing::TempDir tmp_;
  fs::path root_;
  DatasetOptions options_;
};

TEST_F(TumBad, IntactSyntheticSequenceOpens) {
  const std::unique_ptr<Dataset> d = Open();
  ASSERT_EQ(d->size(), 3u);
  EXPECT_EQ(d->calibration().camera.fx, 520.9);  // fr2, from the folder name
  const Frame f = d->Load(1);
  EXPECT_EQ(f.depth.type(), CV_32FC1);
  double max_depth = 0;
  cv::minMaxLoc(f.depth, nullptr, &max_depth);
  EXPECT_LE(max_depth, 10000.0 / 5000.0);  // PNG values below 10000 -> under 2 m
  // Ground truth interpolated between 100.0 and 100.5 s at 100.13 s.
  ASSERT_TRUE(f.T_w_c.has_value());
  EXPECT_NEAR(f.T_w_c->translation().x(), 0.13 / 0.5, 1e-9);
}

TEST_F(TumBad, MissingRgbList) {
  fs::remove(root_ / "rgb.txt");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "rgb.txt", 0, "file not found");
}

TEST_F(TumBad, ListWrongColumnCount) {
  WriteText(root_ / "rgb.txt", "# timestamp filename\n100.10 rgb/100.10.png\n100.13\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "rgb.txt", 3, "expected 2 columns");
}

TEST_F(TumBad, ListNaNTimestamp) {
  WriteText(root_ / "depth.txt", "# timestamp filename\nnan depth/100.11.png\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "depth.txt", 2, "finite number");
}

TEST_F(TumBad, ListDuplicateTimestamp) {
  WriteText(root_ / "depth.txt",
            "# timestamp filename\n100.11 depth/100.11.png\n100.11 depth/100.14.png\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "depth.txt", 3, "duplicate");
}

TEST_F(TumBad, ImageListedButMissing) {
  fs::remove(root_ / "rgb" / "100.13.png");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "rgb.txt", 4,
                "image listed here not found");
}

TEST_F(TumBad, CameraNotInFolderName) {
  const fs::path renamed = tmp_.path() / "my_recording";
  fs::rename(root_, renamed);
  options_.path = renamed.string();
  ExpectMessage(ExpectInputError([&] { Open(); }), renamed, 0, "freiburg1");
  options_.tum.camera = TumCamera::kFr3;  // given in the options instead
  EXPECT_EQ(Open()->calibration().camera.fx, 535.4);
}

TEST_F(TumBad, NoDepthWithinAssociationLimit) {
  options_.tum.max_association_dt = 0.005;  // the synthetic pairs are 0.01 s apart
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "depth.txt", 0, "found no pair");
}

TEST_F(TumBad, DepthImageNot16Bit) {
  WritePng(root_ / "depth" / "100.14.png", 640, 480, CV_8UC1);
  const std::unique_ptr<Dataset> d = Open();
  ExpectMessage(ExpectInputError([&] { d->Load(1); }), root_ / "depth" / "100.14.png", 0,
                "16-bit");
}

TEST_F(TumBad, ColourImageOfWrongSize) {
  WritePng(root_ / "rgb" / "100.16.png", 320, 240, CV_8UC3);
  const std::unique_ptr<Dataset> d = Open();
  ExpectMessage(ExpectInputError([&] { d->Load(2); }), root_ / "rgb" / "100.16.png", 0,
                "expected a 640x480 colour image, got 320x240");
}

TEST_F(TumBad, GroundTruthWrongColumnCount) {
  WriteText(root_ / "groundtruth.txt", "100.0 0 0 0 0 0 0 1\n100.5 1 0 0 0 0 1\n");
  ExpectMessage(ExpectInputError([&] { Open(); }), root_ / "groundtruth.txt", 2,
                "expected 8 columns");
}

}  // namespace
}  // namespace rsslam
