// KITTI odometry reader: PATH/sequences/XX/{image_0, image_1, calib.txt,
// times.txt} and PATH/poses/XX.txt (ground truth, sequences 00-10 only).
// Images are already rectified; calib.txt's P0/P1 give the rig
// (baseline = -P1[0,3] / P1[0,0]).
#pragma once

#include <string>
#include <vector>

#include "rsslam/frontends/dataset.h"

namespace rsslam {

class KittiDataset : public Dataset {
 public:
  // Throws InputError for a missing folder or file, a malformed calib.txt
  // (no P0:, or no P1: for stereo), bad times.txt, an image count different
  // from the timestamp count, or a pose count different from it.
  explicit KittiDataset(const DatasetOptions& options);

  std::string name() const override { return "kitti_" + sequence_; }
  SensorKind sensor() const override { return sensor_; }
  size_t size() const override { return times_.size(); }
  double timestamp(size_t i) const override { return times_.at(i); }
  Frame Load(size_t i) const override;
  const DatasetCalibration& calibration() const override { return calibration_; }
  const Trajectory* ground_truth() const override {
    return ground_truth_.empty() ? nullptr : &ground_truth_;
  }

  std::string LeftImagePath(size_t i) const;
  std::string RightImagePath(size_t i) const;

 private:
  std::string sequence_;
  std::string sequence_dir_;
  SensorKind sensor_;
  std::vector<double> times_;
  DatasetCalibration calibration_;
  Trajectory ground_truth_;
};

}  // namespace rsslam
