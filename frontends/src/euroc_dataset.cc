#include "rsslam/frontends/euroc_dataset.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "dataset_internal.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/text_table.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/frontends/image_io.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using dataset_internal::CameraMatrix;
using dataset_internal::DistortionVector;
using dataset_internal::ListedFile;
using dataset_internal::ReadFileList;
using dataset_internal::RequireDirectory;
using dataset_internal::RequireFile;
using dataset_internal::SizeText;

std::string LastFolderName(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  return p.filename().string();
}

// sensor.yaml starts with OpenCV's "%YAML:1.0", which yaml-cpp rejects as a
// directive; it is blanked (keeping line numbers) before parsing.
YAML::Node LoadSensorYaml(const std::string& path) {
  RequireFile(path, "sensor.yaml (EuRoC sensor calibration)");
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  std::string text = buffer.str();
  if (text.rfind("%YAML:", 0) == 0) text.erase(0, text.find('\n'));
  try {
    YAML::Node root = YAML::Load(text);
    if (!root.IsMap()) throw InputError(path, 0, "expected a YAML map of sensor keys");
    return root;
  } catch (const YAML::Exception& e) {
    throw InputError(path, e.mark.line >= 0 ? e.mark.line + 1 : 0, "not valid YAML: " + e.msg);
  }
}

int LineOf(const YAML::Node& node) { return node.Mark().line >= 0 ? node.Mark().line + 1 : 0; }

std::vector<double> ReadNumbers(const YAML::Node& parent, const std::string& key, size_t count,
                                const std::string& path, const std::string& what) {
  const YAML::Node node = parent[key];
  if (!node) {
    throw InputError(path, 0, "missing key '" + key + "': expected " + what);
  }
  if (!node.IsSequence() || node.size() != count) {
    throw InputError(path, LineOf(node),
                     "key '" + key + "': expected a list of " + std::to_string(count) +
                         " numbers (" + what + ")");
  }
  std::vector<double> values;
  for (size_t k = 0; k < count; ++k) {
    const std::string text = node[k].IsScalar() ? node[k].Scalar() : std::string("<not a scalar>");
    values.push_back(ParseFiniteDouble(text, path, LineOf(node[k]),
                                       key + " value " + std::to_string(k + 1)));
  }
  return values;
}

double ReadNumber(const YAML::Node& root, const std::string& key, const std::string& path,
                  const std::string& what) {
  const YAML::Node node = root[key];
  if (!node) throw InputError(path, 0, "missing key '" + key + "': expected " + what);
  if (!node.IsScalar()) throw InputError(path, LineOf(node), "key '" + key + "': expected " + what);
  return ParseFiniteDouble(node.Scalar(), path, LineOf(node), key);
}

std::string ReadString(const YAML::Node& root, const std::string& key, const std::string& path,
                       const std::string& what) {
  const YAML::Node node = root[key];
  if (!node || !node.IsScalar()) {
    throw InputError(path, node ? LineOf(node) : 0, "missing key '" + key + "': expected " + what);
  }
  return node.Scalar();
}

// T_BS: the sensor frame S in the body frame B, a 4x4 row-major "data" list.
SE3 ReadTBS(const YAML::Node& root, const std::string& path) {
  const YAML::Node tbs = root["T_BS"];
  if (!tbs) {
    throw InputError(path, 0, "missing key 'T_BS': expected the 4x4 sensor-to-body transform");
  }
  if (!tbs.IsMap() || !tbs["data"]) {
    throw InputError(path, LineOf(tbs),
                     "key 'T_BS': expected a map with 'data', the 4x4 row-major matrix");
  }
  const std::vector<double> v = ReadNumbers(tbs, "data", 16, path, "T_BS, 4x4 row-major");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) M(r, c) = v[4 * r + c];
  }
  const int line = LineOf(tbs["data"]);
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    throw InputError(path, line, "T_BS: expected a last row 0 0 0 1");
  }
  // The files give rotations to about 1e-9; a looser check catches a wrong
  // matrix, and the projection removes the rounding.
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if (!IsRotation(R, 1e-4)) throw InputError(path, line, "T_BS: expected a rotation matrix");
  return SE3(ProjectToSO3(R), M.topRightCorner<3, 1>());
}

struct EurocCamera {
  PinholeCamera camera;
  Distortion distortion;
  SE3 T_B_S;
};

EurocCamera ReadCameraYaml(const std::string& path) {
  const YAML::Node root = LoadSensorYaml(path);
  EurocCamera out;
  out.T_B_S = ReadTBS(root, path);
  const std::vector<double> resolution =
      ReadNumbers(root, "resolution", 2, path, "[width, height] in pixels");
  const std::vector<double> intrinsics =
      ReadNumbers(root, "intrinsics", 4, path, "[fu, fv, cu, cv] in pixels");
  // Checked before the cast (a double outside int's range is undefined
  // behaviour there) and bounded, since the undistortion maps cost 8 bytes a
  // pixel: a side of 8192 px (8K) keeps them under 512 MB a camera.
  constexpr double kMaxSide = 8192;
  for (const double side : resolution) {
    if (!(side >= 1 && side <= kMaxSide && side == std::floor(side))) {
      std::ostringstream got;
      got << resolution[0] << ", " << resolution[1];
      throw InputError(path, LineOf(root["resolution"]),
                       "resolution: expected [width, height] in whole pixels, each in [1, 8192], "
                       "got [" + got.str() + "]");
    }
  }
  out.camera.width = static_cast<int>(resolution[0]);
  out.camera.height = static_cast<int>(resolution[1]);
  out.camera.fx = intrinsics[0];
  out.camera.fy = intrinsics[1];
  out.camera.cx = intrinsics[2];
  out.camera.cy = intrinsics[3];
  std::string why;
  if (resolution[0] != out.camera.width || resolution[1] != out.camera.height ||
      !out.camera.IsValid(&why)) {
    throw InputError(path, LineOf(root["intrinsics"]),
                     "intrinsics / resolution: expected a valid pinhole camera (" + why + ")");
  }
  if (root["camera_model"] &&
      ReadString(root, "camera_model", path, "pinhole") != "pinhole") {
    throw InputError(path, LineOf(root["camera_model"]),
                     "camera_model: expected 'pinhole', got '" + root["camera_model"].Scalar() + "'");
  }
  const std::string model =
      ReadString(root, "distortion_model", path, "'radial-tangential'");
  if (model != "radial-tangential") {
    throw InputError(path, LineOf(root["distortion_model"]),
                     "distortion_model: expected 'radial-tangential' (the only one supported), got '" +
                         model + "'");
  }
  const std::vector<double> d =
      ReadNumbers(root, "distortion_coefficients", 4, path, "[k1, k2, p1, p2]");
  out.distortion.k1 = d[0];
  out.distortion.k2 = d[1];
  out.distortion.p1 = d[2];
  out.distortion.p2 = d[3];
  return out;
}

int64_t ParseNanoseconds(const std::string& text, const std::string& file, int line) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const long long value = std::strtoll(begin, &end, 10);
  if (end == begin || *end != '\0' || errno == ERANGE || value < 0) {
    throw InputError(file, line,
                     "expected a timestamp in integer nanoseconds, got '" + text + "'");
  }
  return value;
}

struct ListedImage {
  int64_t ns = 0;
  int line = 0;
  std::string path;
};

// cam*/data.csv: "#timestamp [ns],filename", images in cam*/data/.
std::vector<ListedImage> ReadImageCsv(const std::string& cam_dir) {
  const std::string csv = (fs::path(cam_dir) / "data.csv").string();
  const std::vector<ListedFile> rows = ReadFileList(csv, ',', "timestamp [ns], filename");
  std::vector<ListedImage> out;
  out.reserve(rows.size());
  for (const ListedFile& row : rows) {
    ListedImage image;
    image.ns = ParseNanoseconds(row.stamp, csv, row.line);
    image.line = row.line;
    image.path = (fs::path(cam_dir) / "data" / row.filename).string();
    if (!out.empty()) {
      dataset_internal::CheckIncreasing(static_cast<double>(out.back().ns),
                                        static_cast<double>(image.ns), csv, row.line,
                                        "timestamp " + row.stamp);
    }
    out.push_back(image);
  }
  if (out.empty()) throw InputError(csv, 0, "expected at least one image, the list is empty");
  return out;
}

void RequireListedImage(const ListedImage& image, const std::string& csv) {
  if (!fs::is_regular_file(image.path)) {
    throw InputError(csv, image.line, "image listed here not found: expected " + image.path);
  }
}

double Seconds(int64_t ns) { return static_cast<double>(ns) / 1e9; }

}  // namespace

EurocDataset::EurocDataset(const DatasetOptions& options)
    : sensor_(options.sensor), ground_truth_max_gap_(options.ground_truth_max_gap) {
  const std::string root =
      options.sequence.empty() ? options.path : (fs::path(options.path) / options.sequence).string();
  RequireDirectory(root, "an EuRoC sequence folder holding mav0/");
  name_ = LastFolderName(root);
  const fs::path mav0 = fs::path(root) / "mav0";
  RequireDirectory(mav0.string(), "mav0/ (EuRoC ASL layout)");
  const bool stereo = sensor_ == SensorKind::kStereo;
  const std::string cam0_dir = (mav0 / "cam0").string();
  const std::string cam1_dir = (mav0 / "cam1").string();
  RequireDirectory(cam0_dir, "cam0/ (left camera)");
  if (stereo) RequireDirectory(cam1_dir, "cam1/ (right camera) for stereo");

  // Calibration.
  const EurocCamera cam0 = ReadCameraYaml((fs::path(cam0_dir) / "sensor.yaml").string());
  raw_width_ = cam0.camera.width;
  raw_height_ = cam0.camera.height;
  const cv::Size size(raw_width_, raw_height_);
  const cv::Mat K0 = CameraMatrix(cam0.camera), D0 = DistortionVector(cam0.distortion);
  calibration_.original_camera = cam0.camera;
  calibration_.original_distortion = cam0.distortion;
  SE3 T_c0_c;  // the returned (rectified / undistorted) camera in the raw cam0 frame
  if (stereo) {
    const std::string yaml1 = (fs::path(cam1_dir) / "sensor.yaml").string();
    const EurocCamera cam1 = ReadCameraYaml(yaml1);
    if (cam1.camera.width != raw_width_ || cam1.camera.height != raw_height_) {
      throw InputError(yaml1, LineOf(LoadSensorYaml(yaml1)["resolution"]),
                       "resolution: expected the same as cam0 (" + std::to_string(raw_width_) +
                           "x" + std::to_string(raw_height_) + ") for stereo rectification");
    }
    // cv::stereoRectify wants (R, T) taking cam0 coordinates into cam1.
    const SE3 T_c1_c0 = cam1.T_B_S.Inverse() * cam0.T_B_S;
    cv::Mat R(3, 3, CV_64F), T(3, 1, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R.at<double>(r, c) = T_c1_c0.rotation()(r, c);
      T.at<double>(r) = T_c1_c0.translation()(r);
    }
    cv::Mat R1, R2, P1, P2, Q;
    const cv::Mat K1 = CameraMatrix(cam1.camera), D1 = DistortionVector(cam1.distortion);
    cv::stereoRectify(K0, D0, K1, D1, size, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY,
                      options.euroc.rectify_alpha, size);
    cv::initUndistortRectifyMap(K0, D0, R1, P1.colRange(0, 3), size, CV_32FC1, map0_x_, map0_y_);
    cv::initUndistortRectifyMap(K1, D1, R2, P2.colRange(0, 3), size, CV_32FC1, map1_x_, map1_y_);
    PinholeCamera rectified;
    rectified.fx = P1.at<double>(0, 0);
    rectified.fy = P1.at<double>(1, 1);
    rectified.cx = P1.at<double>(0, 2);
    rectified.cy = P1.at<double>(1, 2);
    rectified.width = raw_width_;
    rectified.height = raw_height_;
    calibration_.camera = rectified;
    // P2 = K [I | (-b, 0, 0)] with b the rectified baseline.
    StereoRig rig;
    rig.left = rectified;
    rig.baseline = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
    std::string why;
    if (!rig.IsValid(&why)) {
      throw InputError(yaml1, 0, "T_BS of cam0 and cam1: expected cam1 to the right of cam0 (" +
                                     why + ")");
    }
    calibration_.stereo = rig;
    // R1 rotates raw cam0 coordinates into the rectified frame: p_r = R1 p_c0.
    Eigen::Matrix3d R_r_c0;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R_r_c0(r, c) = R1.at<double>(r, c);
    }
    T_c0_c = SE3(R_r_c0.transpose(), Eigen::Vector3d::Zero());
  } else {
    const cv::Mat K_new =
        cv::getOptimalNewCameraMatrix(K0, D0, size, options.euroc.rectify_alpha, size);
    cv::initUndistortRectifyMap(K0, D0, cv::Mat(), K_new, size, CV_32FC1, map0_x_, map0_y_);
    PinholeCamera undistorted;
    undistorted.fx = K_new.at<double>(0, 0);
    undistorted.fy = K_new.at<double>(1, 1);
    undistorted.cx = K_new.at<double>(0, 2);
    undistorted.cy = K_new.at<double>(1, 2);
    undistorted.width = raw_width_;
    undistorted.height = raw_height_;
    calibration_.camera = undistorted;
  }

  // Frames: cam0 rows, paired with the cam1 row of the same time for stereo.
  const std::string csv0 = (fs::path(cam0_dir) / "data.csv").string();
  const std::vector<ListedImage> list0 = ReadImageCsv(cam0_dir);
  if (stereo) {
    const std::string csv1 = (fs::path(cam1_dir) / "data.csv").string();
    const std::vector<ListedImage> list1 = ReadImageCsv(cam1_dir);
    const int64_t max_dt = static_cast<int64_t>(std::llround(options.euroc.stereo_max_dt * 1e9));
    size_t j = 0;
    for (const ListedImage& left : list0) {
      while (j < list1.size() && list1[j].ns < left.ns - max_dt) ++j;
      if (j < list1.size() && std::llabs(list1[j].ns - left.ns) <= max_dt) {
        RequireListedImage(left, csv0);
        RequireListedImage(list1[j], csv1);
        frames_.push_back({Seconds(left.ns), left.path, list1[j].path});
        ++j;
      }
    }
    if (frames_.empty()) {
      throw InputError(csv1, 0, "expected cam1 images at the times of cam0's, found no pair");
    }
  } else {
    for (const ListedImage& left : list0) {
      RequireListedImage(left, csv0);
      frames_.push_back({Seconds(left.ns), left.path, ""});
    }
  }

  // IMU: "timestamp [ns], w_x, w_y, w_z [rad/s], a_x, a_y, a_z [m/s^2]" in
  // the IMU frame; T_b_c places the returned camera in it.
  const fs::path imu_dir = mav0 / "imu0";
  RequireDirectory(imu_dir.string(), "imu0/ (EuRoC ASL layout)");
  const std::string imu_yaml = (imu_dir / "sensor.yaml").string();
  const YAML::Node imu_root = LoadSensorYaml(imu_yaml);
  const SE3 T_B_imu = ReadTBS(imu_root, imu_yaml);
  calibration_.imu_rate_hz = ReadNumber(imu_root, "rate_hz", imu_yaml, "the IMU rate in Hz");
  calibration_.T_b_c = T_B_imu.Inverse() * cam0.T_B_S * T_c0_c;
  {
    const std::string csv = (imu_dir / "data.csv").string();
    TextTableOptions table;
    table.separators = ", \t";
    table.columns = 7;
    table.column_names = "timestamp [ns], w_x, w_y, w_z [rad/s], a_x, a_y, a_z [m/s^2]";
    const std::vector<TextRow> rows = ReadTextTable(csv, table);
    imu_.reserve(rows.size());
    for (const TextRow& row : rows) {
      ImuSample sample;
      sample.timestamp = row.values[0] / 1e9;
      sample.gyro = Eigen::Vector3d(row.values[1], row.values[2], row.values[3]);
      sample.accel = Eigen::Vector3d(row.values[4], row.values[5], row.values[6]);
      if (!imu_.empty()) {
        dataset_internal::CheckIncreasing(imu_.back().timestamp, sample.timestamp, csv, row.line,
                                          "IMU timestamp");
      }
      imu_.push_back(sample);
    }
  }

  // Ground truth: poses T_w_s of the estimate's frame s (the body, T_BS = I
  // in EuRoC); the returned camera is T_w_c = T_w_s T_B_s^-1 T_B_cam0 T_c0_c.
  const fs::path gt_dir = mav0 / "state_groundtruth_estimate0";
  const std::string gt_csv = (gt_dir / "data.csv").string();
  if (fs::exists(gt_csv)) {
    SE3 T_B_s;
    const std::string gt_yaml = (gt_dir / "sensor.yaml").string();
    if (fs::exists(gt_yaml)) T_B_s = ReadTBS(LoadSensorYaml(gt_yaml), gt_yaml);
    const SE3 T_s_c = T_B_s.Inverse() * cam0.T_B_S * T_c0_c;
    ground_truth_ = ReadEurocTrajectory(gt_csv);
    for (StampedPose& pose : ground_truth_) pose.T_w_c = pose.T_w_c * T_s_c;
  }
}

cv::Mat EurocDataset::Remap(const cv::Mat& raw, const cv::Mat& map_x, const cv::Mat& map_y) const {
  cv::Mat out;
  cv::remap(raw, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  return out;
}

Frame EurocDataset::Load(size_t i) const {
  if (i >= size()) {
    throw std::out_of_range("EurocDataset::Load: frame " + std::to_string(i) + " of " +
                            std::to_string(size()));
  }
  const FrameFiles& files = frames_[i];
  Frame frame;
  frame.index = i;
  frame.timestamp = files.timestamp;
  const cv::Mat left = LoadImage(files.left, ImageKind::kGray8);
  if (left.cols != raw_width_ || left.rows != raw_height_) {
    throw InputError(files.left, 0,
                     "expected a " + std::to_string(raw_width_) + "x" +
                         std::to_string(raw_height_) +
                         " image (resolution in cam0/sensor.yaml), got " + SizeText(left));
  }
  frame.left = Remap(left, map0_x_, map0_y_);
  if (sensor_ == SensorKind::kStereo) {
    const cv::Mat right = LoadImage(files.right, ImageKind::kGray8);
    if (right.size() != left.size()) {
      throw InputError(files.right, 0,
                       "stereo pair of different sizes: expected the size of the left image " +
                           files.left + " (" + SizeText(left) + "), got " + SizeText(right));
    }
    frame.right = Remap(right, map1_x_, map1_y_);
  }
  // IMU samples in (t_{i-1}, t_i]; frame 0 gets none (nothing to integrate).
  if (i > 0) {
    const double t_prev = frames_[i - 1].timestamp;
    auto after = [](const ImuSample& s, double t) { return s.timestamp <= t; };
    const auto first = std::lower_bound(imu_.begin(), imu_.end(), t_prev, after);
    const auto last = std::lower_bound(first, imu_.end(), files.timestamp, after);
    frame.imu.assign(first, last);
  }
  if (!ground_truth_.empty()) {
    frame.T_w_c = dataset_internal::PoseAt(ground_truth_, files.timestamp, ground_truth_max_gap_);
  }
  return frame;
}

}  // namespace rsslam
