// TUM RGB-D reader: PATH/{rgb.txt, depth.txt, groundtruth.txt, rgb/, depth/}.
// RGB and depth are associated by nearest timestamp (TUM's associate.py:
// greedy, closest pairs first, each image used once, within
// tum.max_association_dt); depth PNG / depth_scale = metres. Intrinsics and
// distortion from the TUM website for fr1/fr2/fr3, picked by folder name or
// given in the options.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/frontends/dataset.h"

namespace rsslam {

// The calibration TUM publishes for each camera (640x480).
void TumCalibration(TumCamera camera, PinholeCamera* intrinsics, Distortion* distortion);

class TumRgbdDataset : public Dataset {
 public:
  // Throws InputError for a missing folder or file, a malformed list, an
  // image listed but absent, unsorted or duplicate timestamps, a camera that
  // cannot be told from the folder name under tum.camera == auto, or no
  // RGB-depth pair within the association limit.
  explicit TumRgbdDataset(const DatasetOptions& options);

  std::string name() const override { return "tum_" + name_; }
  SensorKind sensor() const override { return sensor_; }
  size_t size() const override { return frames_.size(); }
  double timestamp(size_t i) const override { return frames_.at(i).timestamp; }
  Frame Load(size_t i) const override;
  const DatasetCalibration& calibration() const override { return calibration_; }
  const Trajectory* ground_truth() const override {
    return ground_truth_.empty() ? nullptr : &ground_truth_;
  }

  // Timestamp of the depth image paired with frame i (s).
  double depth_timestamp(size_t i) const { return frames_.at(i).depth_timestamp; }

 private:
  struct FrameFiles {
    double timestamp = 0;  // of the RGB image, s
    double depth_timestamp = 0;
    std::string color, depth;
  };

  std::string name_;
  SensorKind sensor_;
  double depth_scale_ = 5000;
  std::vector<FrameFiles> frames_;
  DatasetCalibration calibration_;
  cv::Mat map_x_, map_y_;  // undistortion, empty when the images are returned raw
  Trajectory ground_truth_;
  double ground_truth_max_gap_ = 0;
};

}  // namespace rsslam
