// EuRoC MAV reader (ASL format): PATH/mav0/{cam0, cam1}/{data.csv, data/,
// sensor.yaml}, imu0/data.csv, state_groundtruth_estimate0/data.csv.
// The raw images are distorted (radial-tangential); stereo is rectified and
// mono undistorted through OpenCV with maps computed once when opening.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/frontends/dataset.h"

namespace rsslam {

class EurocDataset : public Dataset {
 public:
  // Throws InputError for a missing folder or file, a sensor.yaml missing a
  // key or with the wrong number of values, a bad csv row (columns, numbers,
  // order), or an image listed but absent.
  explicit EurocDataset(const DatasetOptions& options);

  std::string name() const override { return "euroc_" + name_; }
  SensorKind sensor() const override { return sensor_; }
  size_t size() const override { return frames_.size(); }
  double timestamp(size_t i) const override { return frames_.at(i).timestamp; }
  Frame Load(size_t i) const override;
  const DatasetCalibration& calibration() const override { return calibration_; }
  const Trajectory* ground_truth() const override {
    return ground_truth_.empty() ? nullptr : &ground_truth_;
  }

 private:
  struct FrameFiles {
    double timestamp = 0;  // s
    std::string left, right;
  };

  cv::Mat Remap(const cv::Mat& raw, const cv::Mat& map_x, const cv::Mat& map_y) const;

  std::string name_;
  SensorKind sensor_;
  std::vector<FrameFiles> frames_;
  std::vector<ImuSample> imu_;
  DatasetCalibration calibration_;
  int raw_width_ = 0, raw_height_ = 0;
  cv::Mat map0_x_, map0_y_, map1_x_, map1_y_;  // raw -> returned image, per camera
  Trajectory ground_truth_;
  double ground_truth_max_gap_ = 0;
};

}  // namespace rsslam
