// Writing a simulation in the standard dataset layouts (issue 3, item 6), so
// that the readers of dataset.h read it unchanged:
//   KITTI odometry (mono / stereo): DIR/sequences/00/{image_0,image_1}/%06d.png,
//     calib.txt (P0..P3), times.txt; DIR/poses/00.txt (T_w_c of the left camera).
//   TUM RGB-D (rgbd): DIR/rgb/T.png (BGR), DIR/depth/T.png (16-bit, metres * 5000),
//     rgb.txt, depth.txt, groundtruth.txt; DIR/camera.yaml with the intrinsics
//     (TUM has no calibration file: open with TumCamera::kCustom, ReaderOptions).
//   EuRoC (stereo or mono, with IMU): DIR/mav0/cam0, cam1 (data.csv, data/NS.png,
//     sensor.yaml), imu0 (data.csv, sensor.yaml), state_groundtruth_estimate0/data.csv
//     (17 columns: IMU pose, velocity, biases at the IMU rate), body frame = IMU.
// Images are written as frames arrive (never the whole sequence in memory);
// the lists and ground truth at Finish.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/sim/simulation.h"

namespace rsslam {

enum class SimDatasetFormat { kAuto, kKitti, kTum, kEuroc };
const char* ToString(SimDatasetFormat format);  // "auto", "kitti", "tum", "euroc"
SimDatasetFormat SimDatasetFormatFromString(const std::string& name);

// kAuto: RGB-D -> TUM, stereo or mono with IMU -> EuRoC, otherwise KITTI.
// Throws std::invalid_argument when the format cannot hold the sensor (TUM
// without RGB-D, KITTI or EuRoC with RGB-D).
SimDatasetFormat ResolveFormat(SimDatasetFormat requested, SensorKind sensor, bool has_imu);

class SimDatasetWriter {
 public:
  virtual ~SimDatasetWriter() = default;
  virtual void Write(const SimFrame& frame) = 0;
  // Writes the lists, calibration and ground truth of the frames written.
  virtual void Finish() = 0;
};

// Creates the folders under `root` (which may exist; files are overwritten).
std::unique_ptr<SimDatasetWriter> MakeSimDatasetWriter(SimDatasetFormat format,
                                                       const Simulation& simulation,
                                                       const std::string& root);

struct SimWriteSummary {
  SimDatasetFormat format = SimDatasetFormat::kKitti;
  size_t frames = 0;
  double seconds = 0;  // wall time
};

// Renders and writes frames [0, frames) (0: all). `progress(done, total)` is
// called after each frame.
SimWriteSummary WriteSimulation(const Simulation& simulation, SimDatasetFormat format,
                                const std::string& root, size_t frames = 0,
                                const std::function<void(size_t, size_t)>& progress = {});

// How to open what WriteSimulation wrote with OpenDataset.
DatasetOptions ReaderOptions(SimDatasetFormat format, const Simulation& simulation,
                             const std::string& root);

}  // namespace rsslam
