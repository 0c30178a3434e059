// Helpers shared by the dataset readers (not installed).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"

namespace rsslam::dataset_internal {

// One row "timestamp<sep>filename" of an image list (EuRoC data.csv, TUM
// rgb.txt / depth.txt).
struct ListedFile {
  int line = 0;
  std::string stamp;     // as written
  std::string filename;  // relative to the list's folder (or as written)
};

// Reads every non-empty, non-'#' line; each must have exactly two non-empty
// fields, split at `separator` (' ': any run of blanks; otherwise that
// character, blanks around it trimmed). Throws InputError(file, line, ...)
// otherwise; `columns` names the fields for the message.
std::vector<ListedFile> ReadFileList(const std::string& path, char separator,
                                     const std::string& columns);

// Throws InputError when `path` is not an existing folder / regular file.
void RequireDirectory(const std::string& path, const std::string& what);
void RequireFile(const std::string& path, const std::string& what);

// Throws InputError(file, line, ...) when `t` is not after `previous`.
void CheckIncreasing(double previous, double t, const std::string& file, int line,
                     const std::string& what);

// Pose at time t: the sample itself when one lies within 1e-6 s, else the
// geodesic interpolation between the two samples around t when they are at
// most max_gap apart; empty outside the trajectory or across a larger gap.
std::optional<SE3> PoseAt(const Trajectory& trajectory, double t, double max_gap);

// "WxH"
std::string SizeText(const cv::Mat& image);

cv::Mat CameraMatrix(const PinholeCamera& camera);
cv::Mat DistortionVector(const Distortion& distortion);  // 1x5 k1 k2 p1 p2 k3

}  // namespace rsslam::dataset_internal
