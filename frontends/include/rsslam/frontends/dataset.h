// Dataset readers: one interface over KITTI odometry, EuRoC MAV and TUM RGB-D
// (issue 2, item 5). A reader checks the layout, the lists and the
// calibration when it is opened (InputError naming file, line or key and what
// was expected) and reads images only in Load(i), so the sequence is never
// held in memory.
//
// Images returned are the ones the estimators assume (camera.h): ideal
// pinhole, i.e. undistorted, and for stereo rectified; `calibration().camera`
// describes them. Ground truth is always the pose T_w_c of the returned left
// (or colour) camera.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/se3.h"
#include "rsslam/core/trajectory.h"

namespace rsslam {

enum class DatasetKind { kKitti, kEuroc, kTumRgbd };
const char* ToString(DatasetKind kind);  // "kitti", "euroc", "tum_rgbd"
// Throws std::invalid_argument listing the known names.
DatasetKind DatasetKindFromString(const std::string& name);

// TUM RGB-D camera calibration, from the TUM website ("File formats",
// "Intrinsic camera calibration"): fr1, fr2, fr3, the ROS default, or
// given in the options. kAuto picks fr1/fr2/fr3 from the folder name
// (rgbd_dataset_freiburgN_...).
enum class TumCamera { kAuto, kFr1, kFr2, kFr3, kRosDefault, kCustom };
const char* ToString(TumCamera camera);  // "auto", "fr1", "fr2", "fr3", "ros_default", "custom"
TumCamera TumCameraFromString(const std::string& name);

struct EurocOptions {
  // Free scaling of cv::stereoRectify / getOptimalNewCameraMatrix: 0 keeps
  // only valid pixels, 1 keeps every source pixel (black borders).
  double rectify_alpha = 0.0;
  // cam0 and cam1 frames are paired when their timestamps differ by at most
  // this (s); the VI-sensor triggers both together, so equal in practice.
  // cam0 frames without a partner are left out.
  double stereo_max_dt = 0.001;
};

struct TumOptions {
  TumCamera camera = TumCamera::kAuto;
  // Used when camera == kCustom (width/height may be 0: taken as 640x480).
  PinholeCamera custom_camera;
  Distortion custom_distortion;
  // RGB and depth are paired by nearest timestamp, each used once, within
  // this difference (s); TUM's associate.py default.
  double max_association_dt = 0.02;
  // Depth PNG value / depth_scale = metres (TUM: 5000).
  double depth_scale = 5000.0;
  // Undistort colour and depth with the camera's distortion, keeping the
  // intrinsics. TUM depth is registered to the raw colour image pixel by
  // pixel, so both go through the same map (depth with nearest-neighbour, so
  // no depth is invented across edges) and stay registered. When false the
  // images are returned raw and calibration().original_distortion is nonzero
  // for fr1/fr2.
  bool undistort = true;
};

struct DatasetOptions {
  DatasetKind kind = DatasetKind::kKitti;
  // KITTI: the odometry root holding sequences/ and poses/.
  // EuRoC: the folder holding mav0/ (or its parent when `sequence` is set).
  // TUM:   the folder holding rgb.txt (or its parent when `sequence` is set).
  std::string path;
  // KITTI: the sequence, "00".."21" (required). EuRoC / TUM: optional
  // sub-folder of `path`.
  std::string sequence;
  // KITTI, EuRoC: mono or stereo. TUM: rgbd or mono (colour only).
  SensorKind sensor = SensorKind::kStereo;
  // A frame's ground-truth pose is interpolated between the two ground-truth
  // samples around its timestamp when they are at most this far apart (s);
  // otherwise Frame::T_w_c is empty. KITTI has one pose per frame.
  double ground_truth_max_gap = 0.05;
  EurocOptions euroc;
  TumOptions tum;

  bool IsValid(std::string* error) const;
};

struct Frame {
  size_t index = 0;
  double timestamp = 0;  // s
  cv::Mat left;          // 8-bit grey, undistorted / rectified; TUM: grey of `color`
  cv::Mat right;         // stereo: 8-bit grey, rectified with `left`
  cv::Mat color;         // TUM: 8-bit BGR, undistorted as `left`
  cv::Mat depth;         // TUM rgbd: CV_32F metres, 0 = no measurement
  std::vector<ImuSample> imu;  // EuRoC: samples with timestamp in (previous frame, this frame]
  std::optional<SE3> T_w_c;    // ground truth of the returned left camera, when known
};

struct DatasetCalibration {
  // The images Load returns (left / colour), after undistortion and rectification.
  PinholeCamera camera;
  std::optional<StereoRig> stereo;  // stereo: rectified rig, baseline in m
  std::optional<RgbdCamera> rgbd;   // TUM rgbd: camera of the registered depth
  // The raw left / colour camera before undistortion (KITTI: already
  // rectified, equal to `camera`, zero distortion).
  PinholeCamera original_camera;
  Distortion original_distortion;
  // EuRoC: pose of the returned (rectified) left camera in the IMU frame b,
  // p_b = T_b_c p_c; ImuSample values are in b.
  std::optional<SE3> T_b_c;
  double imu_rate_hz = 0;  // EuRoC: nominal IMU rate from imu0/sensor.yaml, 0 without IMU
};

class Dataset {
 public:
  virtual ~Dataset() = default;

  // "kitti_01", "euroc_V1_01_easy", "tum_rgbd_dataset_freiburg1_desk", ...
  virtual std::string name() const = 0;
  virtual SensorKind sensor() const = 0;
  virtual size_t size() const = 0;
  // Timestamp of frame i (s), without reading its images. i < size().
  virtual double timestamp(size_t i) const = 0;
  // Reads frame i from disk (i < size(), else std::out_of_range). Throws
  // InputError for a missing, truncated or wrongly sized image. Safe to call
  // from several threads.
  virtual Frame Load(size_t i) const = 0;
  virtual const DatasetCalibration& calibration() const = 0;
  // Ground truth of the returned left / colour camera, T_w_c over the whole
  // file (not only the frames); nullptr when the dataset has none.
  virtual const Trajectory* ground_truth() const = 0;
};

// Opens the reader for options.kind. Throws std::invalid_argument when the
// options are not valid and InputError when the data is bad.
std::unique_ptr<Dataset> OpenDataset(const DatasetOptions& options);

}  // namespace rsslam
