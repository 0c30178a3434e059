#include "rsslam/frontends/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "dataset_internal.h"
#include "rsslam/core/errors.h"
#include "rsslam/frontends/euroc_dataset.h"
#include "rsslam/frontends/kitti_dataset.h"
#include "rsslam/frontends/tum_rgbd_dataset.h"

namespace rsslam {

const char* ToString(DatasetKind kind) {
  switch (kind) {
    case DatasetKind::kKitti: return "kitti";
    case DatasetKind::kEuroc: return "euroc";
    case DatasetKind::kTumRgbd: return "tum_rgbd";
  }
  return "unknown";
}

DatasetKind DatasetKindFromString(const std::string& name) {
  for (DatasetKind k : {DatasetKind::kKitti, DatasetKind::kEuroc, DatasetKind::kTumRgbd}) {
    if (name == ToString(k)) return k;
  }
  throw std::invalid_argument("unknown dataset '" + name + "' (known: kitti, euroc, tum_rgbd)");
}

const char* ToString(TumCamera camera) {
  switch (camera) {
    case TumCamera::kAuto: return "auto";
    case TumCamera::kFr1: return "fr1";
    case TumCamera::kFr2: return "fr2";
    case TumCamera::kFr3: return "fr3";
    case TumCamera::kRosDefault: return "ros_default";
    case TumCamera::kCustom: return "custom";
  }
  return "unknown";
}

TumCamera TumCameraFromString(const std::string& name) {
  for (TumCamera c : {TumCamera::kAuto, TumCamera::kFr1, TumCamera::kFr2, TumCamera::kFr3,
                      TumCamera::kRosDefault, TumCamera::kCustom}) {
    if (name == ToString(c)) return c;
  }
  throw std::invalid_argument("unknown TUM camera '" + name +
                              "' (known: auto, fr1, fr2, fr3, ros_default, custom)");
}

bool DatasetOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (path.empty()) return fail("path: expected the dataset folder, got an empty string");
  switch (kind) {
    case DatasetKind::kKitti:
      if (sequence.empty()) return fail("sequence: KITTI needs a sequence (\"00\" .. \"21\")");
      [[fallthrough]];
    case DatasetKind::kEuroc:
      if (sensor != SensorKind::kMono && sensor != SensorKind::kStereo) {
        return fail(std::string("sensor: ") + ToString(kind) + " has mono or stereo, not " +
                    ToString(sensor));
      }
      break;
    case DatasetKind::kTumRgbd:
      if (sensor != SensorKind::kMono && sensor != SensorKind::kRgbd) {
        return fail(std::string("sensor: tum_rgbd has rgbd or mono, not ") + ToString(sensor));
      }
      break;
  }
  if (!(ground_truth_max_gap > 0)) return fail("ground_truth_max_gap: expected > 0 s");
  if (!(euroc.rectify_alpha >= 0 && euroc.rectify_alpha <= 1)) {
    return fail("euroc.rectify_alpha: expected a value in [0, 1]");
  }
  if (!(euroc.stereo_max_dt >= 0)) return fail("euroc.stereo_max_dt: expected >= 0 s");
  if (!(tum.max_association_dt > 0)) return fail("tum.max_association_dt: expected > 0 s");
  if (!(tum.depth_scale > 0)) return fail("tum.depth_scale: expected > 0");
  if (kind == DatasetKind::kTumRgbd && tum.camera == TumCamera::kCustom) {
    PinholeCamera c = tum.custom_camera;
    if (c.width == 0 && c.height == 0) {
      c.width = 640;
      c.height = 480;
    }
    std::string why;
    if (!c.IsValid(&why)) return fail("tum.custom_camera: " + why);
  }
  return true;
}

std::unique_ptr<Dataset> OpenDataset(const DatasetOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("DatasetOptions: " + error);
  switch (options.kind) {
    case DatasetKind::kKitti: return std::make_unique<KittiDataset>(options);
    case DatasetKind::kEuroc: return std::make_unique<EurocDataset>(options);
    case DatasetKind::kTumRgbd: return std::make_unique<TumRgbdDataset>(options);
  }
  throw std::invalid_argument("OpenDataset: unknown dataset kind");
}

namespace dataset_internal {
namespace {

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

}  // namespace

std::vector<ListedFile> ReadFileList(const std::string& path, char separator,
                                     const std::string& columns) {
  RequireFile(path, "image list (" + columns + ")");
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  std::vector<ListedFile> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    std::vector<std::string> fields;
    if (separator == ' ') {  // runs of blanks separate
      std::string field;
      for (char ch : trimmed) {
        if (ch == ' ' || ch == '\t') {
          if (!field.empty()) fields.push_back(field);
          field.clear();
        } else {
          field.push_back(ch);
        }
      }
      if (!field.empty()) fields.push_back(field);
    } else {  // one separator between fields, blanks around it ignored
      size_t start = 0;
      while (true) {
        const size_t end = trimmed.find(separator, start);
        fields.push_back(Trim(trimmed.substr(start, end == std::string::npos ? end : end - start)));
        if (end == std::string::npos) break;
        start = end + 1;
      }
    }
    if (fields.size() != 2 || fields[0].empty() || fields[1].empty()) {
      throw InputError(path, line_no,
                       "expected 2 columns (" + columns + "), found " +
                           std::to_string(fields.size()));
    }
    out.push_back({line_no, fields[0], fields[1]});
  }
  return out;
}

void RequireDirectory(const std::string& path, const std::string& what) {
  if (!std::filesystem::is_directory(path)) {
    throw InputError(path, 0, "folder not found: expected " + what);
  }
}

void RequireFile(const std::string& path, const std::string& what) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError(path, 0, "file not found: expected " + what);
  }
}

void CheckIncreasing(double previous, double t, const std::string& file, int line,
                     const std::string& what) {
  if (t == previous) {
    throw InputError(file, line, "duplicate " + what + ": expected strictly increasing timestamps");
  }
  if (t < previous) {
    throw InputError(file, line,
                     what + " is before the previous one: expected strictly increasing timestamps");
  }
}

std::optional<SE3> PoseAt(const Trajectory& trajectory, double t, double max_gap) {
  if (trajectory.empty()) return std::nullopt;
  constexpr double kSame = 1e-6;  // s
  const auto it = std::lower_bound(
      trajectory.begin(), trajectory.end(), t,
      [](const StampedPose& p, double time) { return p.timestamp < time; });
  if (it != trajectory.end() && std::abs(it->timestamp - t) <= kSame) return it->T_w_c;
  if (it != trajectory.begin() && std::abs((it - 1)->timestamp - t) <= kSame) {
    return (it - 1)->T_w_c;
  }
  if (it == trajectory.begin() || it == trajectory.end()) return std::nullopt;
  const StampedPose& a = *(it - 1);
  const StampedPose& b = *it;
  if (b.timestamp - a.timestamp > max_gap) return std::nullopt;
  return Interpolate(a.T_w_c, b.T_w_c, (t - a.timestamp) / (b.timestamp - a.timestamp));
}

std::string SizeText(const cv::Mat& image) {
  return std::to_string(image.cols) + "x" + std::to_string(image.rows);
}

cv::Mat CameraMatrix(const PinholeCamera& c) {
  return (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
}

cv::Mat DistortionVector(const Distortion& d) {
  return (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
}

}  // namespace dataset_internal
}  // namespace rsslam
