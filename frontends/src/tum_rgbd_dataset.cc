#include "rsslam/frontends/tum_rgbd_dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "dataset_internal.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/text_table.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/frontends/image_io.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using dataset_internal::ListedFile;
using dataset_internal::RequireDirectory;
using dataset_internal::SizeText;

constexpr int kTumWidth = 640, kTumHeight = 480;

struct ListedImage {
  double timestamp = 0;
  int line = 0;
  std::string path;
};

// rgb.txt / depth.txt: "timestamp filename", '#' comments, filename relative
// to the sequence folder.
std::vector<ListedImage> ReadImageList(const std::string& root, const std::string& list_name) {
  const std::string list = (fs::path(root) / list_name).string();
  const std::vector<ListedFile> rows =
      dataset_internal::ReadFileList(list, ' ', "timestamp filename");
  std::vector<ListedImage> out;
  out.reserve(rows.size());
  for (const ListedFile& row : rows) {
    ListedImage image;
    image.timestamp = ParseFiniteDouble(row.stamp, list, row.line, "timestamp (s)");
    image.line = row.line;
    image.path = (fs::path(root) / row.filename).string();
    if (!out.empty()) {
      dataset_internal::CheckIncreasing(out.back().timestamp, image.timestamp, list, row.line,
                                        "timestamp " + row.stamp);
    }
    if (!fs::is_regular_file(image.path)) {
      throw InputError(list, row.line, "image listed here not found: expected " + image.path);
    }
    out.push_back(image);
  }
  if (out.empty()) throw InputError(list, 0, "expected at least one image, the list is empty");
  return out;
}

// TUM's associate.py: every pair closer than max_dt is a candidate; the
// closest are taken first, each image at most once; result in RGB order.
std::vector<std::pair<size_t, size_t>> Associate(const std::vector<ListedImage>& rgb,
                                                 const std::vector<ListedImage>& depth,
                                                 double max_dt) {
  struct Candidate {
    double dt;
    size_t i, j;
  };
  std::vector<Candidate> candidates;
  size_t start = 0;
  for (size_t i = 0; i < rgb.size(); ++i) {
    while (start < depth.size() && depth[start].timestamp < rgb[i].timestamp - max_dt) ++start;
    for (size_t j = start; j < depth.size() && depth[j].timestamp <= rgb[i].timestamp + max_dt;
         ++j) {
      const double dt = std::abs(depth[j].timestamp - rgb[i].timestamp);
      if (dt <= max_dt) candidates.push_back({dt, i, j});
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.dt < b.dt; });
  std::vector<bool> rgb_used(rgb.size(), false), depth_used(depth.size(), false);
  std::vector<std::pair<size_t, size_t>> pairs;
  for (const Candidate& c : candidates) {
    if (rgb_used[c.i] || depth_used[c.j]) continue;
    rgb_used[c.i] = depth_used[c.j] = true;
    pairs.emplace_back(c.i, c.j);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

std::string LastFolderName(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  return p.filename().string();
}

}  // namespace

void TumCalibration(TumCamera camera, PinholeCamera* K, Distortion* D) {
  *K = PinholeCamera();
  *D = Distortion();
  K->width = kTumWidth;
  K->height = kTumHeight;
  // https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats
  // ("Intrinsic Camera Calibration of the Kinect"), colour camera.
  switch (camera) {
    case TumCamera::kFr1:
      *K = {517.3, 516.5, 318.6, 255.3, kTumWidth, kTumHeight};
      *D = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
      return;
    case TumCamera::kFr2:
      *K = {520.9, 521.0, 325.1, 249.7, kTumWidth, kTumHeight};
      *D = {0.2312, -0.7849, -0.0033, -0.0001, 0.9172};
      return;
    case TumCamera::kFr3:  // fr3 images are published undistorted
      *K = {535.4, 539.2, 320.1, 247.6, kTumWidth, kTumHeight};
      return;
    case TumCamera::kRosDefault:
      *K = {525.0, 525.0, 319.5, 239.5, kTumWidth, kTumHeight};
      return;
    case TumCamera::kAuto:
    case TumCamera::kCustom:
      break;
  }
  throw std::invalid_argument(std::string("TumCalibration: no published calibration for '") +
                              ToString(camera) + "'");
}

TumRgbdDataset::TumRgbdDataset(const DatasetOptions& options)
    : sensor_(options.sensor),
      depth_scale_(options.tum.depth_scale),
      ground_truth_max_gap_(options.ground_truth_max_gap) {
  const std::string root =
      options.sequence.empty() ? options.path : (fs::path(options.path) / options.sequence).string();
  RequireDirectory(root, "a TUM RGB-D sequence folder holding rgb.txt and depth.txt");
  name_ = LastFolderName(root);

  TumCamera which = options.tum.camera;
  if (which == TumCamera::kAuto) {
    if (name_.find("freiburg1") != std::string::npos) which = TumCamera::kFr1;
    else if (name_.find("freiburg2") != std::string::npos) which = TumCamera::kFr2;
    else if (name_.find("freiburg3") != std::string::npos) which = TumCamera::kFr3;
    else {
      throw InputError(root, 0,
                       "cannot tell the TUM camera from the folder name: expected 'freiburg1', "
                       "'freiburg2' or 'freiburg3' in it, or tum.camera set to fr1, fr2, fr3, "
                       "ros_default or custom");
    }
  }
  PinholeCamera K;
  Distortion D;
  if (which == TumCamera::kCustom) {
    K = options.tum.custom_camera;
    if (K.width == 0 && K.height == 0) {
      K.width = kTumWidth;
      K.height = kTumHeight;
    }
    D = options.tum.custom_distortion;
  } else {
    TumCalibration(which, &K, &D);
  }
  calibration_.original_camera = K;
  calibration_.original_distortion = D;
  calibration_.camera = K;  // undistortion keeps the intrinsics
  if (options.tum.undistort && !D.IsZero()) {
    cv::initUndistortRectifyMap(dataset_internal::CameraMatrix(K),
                                dataset_internal::DistortionVector(D), cv::Mat(),
                                dataset_internal::CameraMatrix(K), cv::Size(K.width, K.height),
                                CV_32FC1, map_x_, map_y_);
  }
  if (sensor_ == SensorKind::kRgbd) {
    RgbdCamera rgbd;
    rgbd.intrinsics = K;
    calibration_.rgbd = rgbd;
  }

  const std::vector<ListedImage> rgb = ReadImageList(root, "rgb.txt");
  if (sensor_ == SensorKind::kRgbd) {
    const std::vector<ListedImage> depth = ReadImageList(root, "depth.txt");
    for (const auto& [i, j] : Associate(rgb, depth, options.tum.max_association_dt)) {
      frames_.push_back({rgb[i].timestamp, depth[j].timestamp, rgb[i].path, depth[j].path});
    }
    if (frames_.empty()) {
      throw InputError((fs::path(root) / "depth.txt").string(), 0,
                       "expected depth images within " +
                           std::to_string(options.tum.max_association_dt) +
                           " s of the RGB images, found no pair");
    }
  } else {
    for (const ListedImage& image : rgb) frames_.push_back({image.timestamp, 0, image.path, ""});
  }

  const std::string gt = (fs::path(root) / "groundtruth.txt").string();
  if (fs::exists(gt)) ground_truth_ = ReadTumTrajectory(gt);  // T_w_c of the colour camera
}

Frame TumRgbdDataset::Load(size_t i) const {
  if (i >= size()) {
    throw std::out_of_range("TumRgbdDataset::Load: frame " + std::to_string(i) + " of " +
                            std::to_string(size()));
  }
  const FrameFiles& files = frames_[i];
  Frame frame;
  frame.index = i;
  frame.timestamp = files.timestamp;
  const PinholeCamera& K = calibration_.camera;
  cv::Mat color = LoadImage(files.color, ImageKind::kColor8);
  if (color.cols != K.width || color.rows != K.height) {
    throw InputError(files.color, 0,
                     "expected a " + std::to_string(K.width) + "x" + std::to_string(K.height) +
                         " colour image, got " + SizeText(color));
  }
  cv::Mat depth;
  if (sensor_ == SensorKind::kRgbd) {
    const cv::Mat raw = LoadImage(files.depth, ImageKind::kDepth16);
    if (raw.size() != color.size()) {
      throw InputError(files.depth, 0,
                       "expected a depth image of the colour image's size (" + files.color +
                           ", " + SizeText(color) + "), got " + SizeText(raw));
    }
    raw.convertTo(depth, CV_32F, 1.0 / depth_scale_);  // 0 stays 0: no measurement
  }
  if (!map_x_.empty()) {
    cv::Mat undistorted;
    cv::remap(color, undistorted, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    color = undistorted;
    if (!depth.empty()) {
      // Nearest neighbour: interpolating depth would invent points between
      // foreground and background.
      cv::Mat d;
      cv::remap(depth, d, map_x_, map_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
      depth = d;
    }
  }
  frame.color = color;
  cv::cvtColor(color, frame.left, cv::COLOR_BGR2GRAY);
  frame.depth = depth;
  if (!ground_truth_.empty()) {
    frame.T_w_c = dataset_internal::PoseAt(ground_truth_, files.timestamp, ground_truth_max_gap_);
  }
  return frame;
}

}  // namespace rsslam
