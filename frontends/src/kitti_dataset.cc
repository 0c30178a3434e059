#include "rsslam/frontends/kitti_dataset.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "dataset_internal.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/text_table.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/frontends/image_io.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using dataset_internal::RequireDirectory;
using dataset_internal::RequireFile;
using dataset_internal::SizeText;

using Projection = std::array<double, 12>;  // row-major 3x4

struct KittiCalib {
  std::map<std::string, Projection> matrices;  // "P0" -> values
  std::map<std::string, int> lines;
};

// calib.txt: one "NAME: v1 ... v12" line per matrix (P0..P3, Tr).
KittiCalib ReadCalib(const std::string& path) {
  RequireFile(path, "KITTI calib.txt with 'P0:' (and 'P1:' for stereo) lines");
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  KittiCalib calib;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) {
      throw InputError(path, line_no, "expected 'NAME: 12 values' (e.g. 'P0: ...'), found no ':'");
    }
    std::string name = line.substr(0, colon);
    name.erase(0, name.find_first_not_of(" \t"));
    name.erase(name.find_last_not_of(" \t") + 1);
    std::istringstream values(line.substr(colon + 1));
    std::vector<std::string> fields;
    for (std::string f; values >> f;) fields.push_back(f);
    if (fields.size() != 12) {
      throw InputError(path, line_no,
                       "expected 12 values after '" + name + ":' (row-major 3x4), found " +
                           std::to_string(fields.size()));
    }
    Projection m;
    for (size_t k = 0; k < 12; ++k) {
      m[k] = ParseFiniteDouble(fields[k], path, line_no,
                               name + " value " + std::to_string(k + 1));
    }
    if (calib.matrices.count(name)) {
      throw InputError(path, line_no, "'" + name + ":' given twice: expected it once");
    }
    calib.matrices[name] = m;
    calib.lines[name] = line_no;
  }
  return calib;
}

const Projection& Require(const KittiCalib& calib, const std::string& path,
                          const std::string& name, const std::string& why) {
  const auto it = calib.matrices.find(name);
  if (it == calib.matrices.end()) {
    throw InputError(path, 0,
                     "no '" + name + ":' line: expected '" + name +
                         ": ' followed by 12 values (" + why + ")");
  }
  return it->second;
}

std::string ImageName(size_t i) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%06zu.png", i);
  return buffer;
}

size_t CountPngs(const std::string& dir) {
  size_t n = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().extension() == ".png") ++n;
  }
  return n;
}

}  // namespace

KittiDataset::KittiDataset(const DatasetOptions& options)
    : sequence_(options.sequence), sensor_(options.sensor) {
  RequireDirectory(options.path, "the KITTI odometry root (holding sequences/ and poses/)");
  sequence_dir_ = (fs::path(options.path) / "sequences" / sequence_).string();
  RequireDirectory(sequence_dir_, "KITTI sequence " + sequence_ + " (sequences/" + sequence_ + ")");
  const bool stereo = sensor_ == SensorKind::kStereo;
  const std::string left_dir = (fs::path(sequence_dir_) / "image_0").string();
  const std::string right_dir = (fs::path(sequence_dir_) / "image_1").string();
  RequireDirectory(left_dir, "the left grey images (image_0/)");
  if (stereo) RequireDirectory(right_dir, "the right grey images (image_1/) for stereo");

  const std::string times_path = (fs::path(sequence_dir_) / "times.txt").string();
  RequireFile(times_path, "times.txt, one timestamp (s) per image");
  times_ = ReadTimestamps(times_path);
  if (times_.empty()) throw InputError(times_path, 0, "expected one timestamp per image, found none");

  // Every timestamp needs its image(s), and no image may lack a timestamp.
  for (const std::string& dir : stereo ? std::vector<std::string>{left_dir, right_dir}
                                       : std::vector<std::string>{left_dir}) {
    for (size_t i = 0; i < times_.size(); ++i) {
      const std::string image = (fs::path(dir) / ImageName(i)).string();
      if (!fs::is_regular_file(image)) {
        throw InputError(image, 0,
                         "image not found: times.txt has " + std::to_string(times_.size()) +
                             " timestamps, so expected images 000000.png to " +
                             ImageName(times_.size() - 1) + " in " + dir);
      }
    }
    const size_t pngs = CountPngs(dir);
    if (pngs != times_.size()) {
      throw InputError(times_path, 0,
                       "expected one timestamp per image: " + std::to_string(times_.size()) +
                           " timestamps, but " + dir + " holds " + std::to_string(pngs) +
                           " PNG images");
    }
  }

  const std::string calib_path = (fs::path(sequence_dir_) / "calib.txt").string();
  const KittiCalib calib = ReadCalib(calib_path);
  const Projection& P0 = Require(calib, calib_path, "P0", "the left camera's projection matrix");
  PinholeCamera camera;
  camera.fx = P0[0];
  camera.cx = P0[2];
  camera.fy = P0[5];
  camera.cy = P0[6];
  const cv::Mat first = LoadImage(LeftImagePath(0), ImageKind::kGray8);
  camera.width = first.cols;
  camera.height = first.rows;
  std::string why;
  if (!camera.IsValid(&why)) {
    throw InputError(calib_path, calib.lines.at("P0"), "P0: not a valid camera: " + why);
  }
  calibration_.camera = camera;
  calibration_.original_camera = camera;  // KITTI images are rectified already

  if (stereo) {
    const Projection& P1 =
        Require(calib, calib_path, "P1", "the right camera's projection matrix, needed for stereo");
    const int line = calib.lines.at("P1");
    constexpr double kTol = 1e-6;  // relative: P0 and P1 of a rectified pair share K
    if (std::abs(P1[0] - P0[0]) > kTol * P0[0] || std::abs(P1[5] - P0[5]) > kTol * P0[5] ||
        std::abs(P1[2] - P0[2]) > kTol * P0[0] || std::abs(P1[6] - P0[6]) > kTol * P0[5]) {
      throw InputError(calib_path, line,
                       "P1: expected the same fx, fy, cx, cy as P0 (a rectified pair)");
    }
    // P_k = K [I | t_k] with t_k the offset of rectified camera k; the right
    // camera sits b to the right of the left: b = (P0[0,3] - P1[0,3]) / fx,
    // which is -P1[0,3] / P1[0,0] for the odometry files (P0[0,3] = 0).
    StereoRig rig;
    rig.left = camera;
    rig.baseline = (P0[3] - P1[3]) / P1[0];
    if (!rig.IsValid(&why)) {
      throw InputError(calib_path, line,
                       "P1: expected a right camera at a positive baseline, got " +
                           std::to_string(rig.baseline) + " m (" + why + ")");
    }
    calibration_.stereo = rig;
  }

  const std::string poses_path =
      (fs::path(options.path) / "poses" / (sequence_ + ".txt")).string();
  if (fs::exists(poses_path)) ground_truth_ = ReadKittiTrajectory(poses_path, times_);
}

std::string KittiDataset::LeftImagePath(size_t i) const {
  return (fs::path(sequence_dir_) / "image_0" / ImageName(i)).string();
}

std::string KittiDataset::RightImagePath(size_t i) const {
  return (fs::path(sequence_dir_) / "image_1" / ImageName(i)).string();
}

Frame KittiDataset::Load(size_t i) const {
  if (i >= size()) {
    throw std::out_of_range("KittiDataset::Load: frame " + std::to_string(i) + " of " +
                            std::to_string(size()));
  }
  Frame frame;
  frame.index = i;
  frame.timestamp = times_[i];
  const std::string left_path = LeftImagePath(i);
  frame.left = LoadImage(left_path, ImageKind::kGray8);
  if (frame.left.cols != calibration_.camera.width ||
      frame.left.rows != calibration_.camera.height) {
    throw InputError(left_path, 0,
                     "expected a " + std::to_string(calibration_.camera.width) + "x" +
                         std::to_string(calibration_.camera.height) +
                         " image like the first frame, got " + SizeText(frame.left));
  }
  if (sensor_ == SensorKind::kStereo) {
    const std::string right_path = RightImagePath(i);
    frame.right = LoadImage(right_path, ImageKind::kGray8);
    if (frame.right.size() != frame.left.size()) {
      throw InputError(right_path, 0,
                       "stereo pair of different sizes: expected the size of the left image " +
                           left_path + " (" + SizeText(frame.left) + "), got " +
                           SizeText(frame.right));
    }
  }
  if (!ground_truth_.empty()) frame.T_w_c = ground_truth_[i].T_w_c;
  return frame;
}

}  // namespace rsslam
