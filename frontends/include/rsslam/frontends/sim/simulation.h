// The whole simulator (issue 3): a world, a trajectory and the sensors
// (mono, rectified stereo, RGB-D, IMU) turned into frames with ground truth.
// LoadSimulationOptions reads a world file (experiments/worlds/*.yaml);
// every key is checked, and a bad file is an InputError naming the key, its
// line and what was expected.
//
// World file (all sections but one primitive source optional):
//   seed: 7
//   sensor: mono | stereo | rgbd          (default: stereo if `stereo:`,
//                                          rgbd if `rgbd:`, else mono)
//   camera: {fx, fy, cx, cy, width, height, rate}     rate in Hz
//   stereo: {baseline}                                m, > 0
//   rgbd: {sigma_0, k, min_depth, max_depth}          DepthNoiseModel (camera.h)
//   image_noise: {sigma, blur, exposure_change}       grey levels, px, log-gain std
//   blackout: {start, duration}                       s: images black, no depth (camera covered)
//   render: {near_clip, background, mipmaps}
//   clearance: 0.05                                   m, camera to any surface
//   frames: 200                                       0 / absent: the whole trajectory
//   trajectory: {profile, duration, speed, jerk, radius, altitude, max_turn_rate,
//                angular_rate, static_jitter, camera_tilt_deg, knot_interval,
//                start: [x, y, z], start_yaw_deg, seed}   TrajectoryOptions
//   imu: {rate, gyro_noise_density, accel_noise_density, gyro_bias_random_walk,
//         accel_bias_random_walk, initial_gyro_bias, initial_accel_bias,
//         gravity, T_b_c: [16 values, row-major], seed}    ImuOptions
//   preset: {name: room|corridor|street_canyon|field, size, center, objects,
//            texture, seed_offset}                    (or a list of them)
//   planes: [{center, normal, extent, up, texture} | {corners: [4 x [x,y,z]], texture}]
//   boxes:  [{center, size, yaw_deg, faces: outside|inside, texture}]
//   texture: {kind: noise|blobs|marks|mixed, scale, contrast, seed_offset,
//             texel_size, max_atlas_side}
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"
#include "rsslam/core/trajectory.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/renderer.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"
#include "rsslam/frontends/sim/world.h"

namespace rsslam {

struct ImageNoiseOptions {
  double sigma = 0;            // grey levels, std of additive Gaussian noise
  double blur = 0;             // px, std of a Gaussian blur (0: none)
  double exposure_change = 0;  // std of the per-frame log gain (0: constant exposure)

  bool IsValid(std::string* error) const;
  bool Active() const { return sigma > 0 || blur > 0 || exposure_change > 0; }
};

struct SimulationOptions {
  std::string source;  // the world file, for messages ("" when built in code)
  uint64_t seed = 0;   // world seed; trajectory / IMU / noise seeds derive from it unless set
  World world;
  SensorKind sensor = SensorKind::kMono;
  PinholeCamera camera{500, 500, 319.5, 239.5, 640, 480};
  double rate_hz = 20;   // camera frame rate
  double baseline = 0.12;  // m, stereo
  DepthNoiseModel depth_noise{0.0, 0.0};  // RGB-D; zero: exact depth
  double min_depth = 0.1, max_depth = 10.0;  // m, RGB-D valid range
  ImageNoiseOptions image_noise;
  // Frames with start <= t - t0 < start + duration (t0 the first frame's
  // time) are black, with no depth: the camera covered, for tests of
  // tracking loss and recovery. duration 0: none.
  double blackout_start = 0, blackout_duration = 0;  // s
  RenderOptions render;
  TrajectoryOptions trajectory;
  std::optional<ImuOptions> imu;
  int frames = 0;           // 0: every sample of the trajectory
  double clearance = 0.05;  // m
  uint64_t noise_seed = 0;  // image and depth noise
  // Lines in `source` for messages (0 when unknown).
  int trajectory_line = 0;
  int stereo_line = 0;

  bool IsValid(std::string* error) const;
  StereoRig Rig() const { return StereoRig{camera, baseline}; }
  RgbdCamera Rgbd() const;
};

// Throws InputError(file, line, ...) for a missing file, bad YAML, an unknown
// key (listing the valid ones), a wrong type or an invalid value.
SimulationOptions LoadSimulationOptions(const std::string& path);
// The same from text; `name` stands for the file in messages.
SimulationOptions ParseSimulationOptions(const std::string& yaml_text, const std::string& name);

struct SimFrame {
  size_t index = 0;
  double timestamp = 0;  // s
  SE3 T_w_c;             // ground truth of the left / colour camera
  cv::Mat left;          // CV_8U grey (mono, stereo left, RGB-D grey)
  cv::Mat right;         // CV_8U grey, stereo only
  cv::Mat color;         // CV_8UC3 BGR, RGB-D only
  cv::Mat depth;         // CV_32F m, RGB-D only, with the noise model; 0 = no measurement
  cv::Mat true_depth;    // CV_32F m, exact depth of `left` (every sensor), 0 = nothing hit
  std::vector<ImuSample> imu;  // samples in (previous frame, this frame]
};

class Simulation {
 public:
  // Builds the trajectory, the IMU and the texture atlases, and checks that
  // the camera (both cameras of a stereo rig) stays clear of every surface at
  // every frame: InputError naming the world file, the trajectory line and
  // the primitive otherwise. std::invalid_argument for invalid options.
  explicit Simulation(const SimulationOptions& options);

  const SimulationOptions& options() const { return options_; }
  size_t size() const { return ground_truth_.size(); }
  double timestamp(size_t i) const { return ground_truth_.at(i).timestamp; }
  // T_w_c of the left / colour camera at every frame.
  const Trajectory& ground_truth() const { return ground_truth_; }
  const ContinuousTrajectory& trajectory() const { return *trajectory_; }
  const ImuSimulator* imu() const { return imu_.get(); }  // nullptr without IMU
  const Renderer& renderer() const { return *renderer_; }

  // Renders frame i (i < size(), else std::out_of_range); deterministic:
  // the same options give byte-identical images, whatever the order of calls.
  SimFrame Render(size_t i) const;

 private:
  SimulationOptions options_;
  std::unique_ptr<ContinuousTrajectory> trajectory_;
  std::unique_ptr<ImuSimulator> imu_;
  std::unique_ptr<Renderer> renderer_;
  Trajectory ground_truth_;
};

// A rendered frame as a dataset reader's Frame (images, IMU samples, ground
// truth), so rendered sequences go through the same frontends and systems.
Frame ToDatasetFrame(const SimFrame& frame);
// The calibration a dataset reader would give for the simulation's sensor:
// the camera, the stereo rig or RGB-D camera, and the IMU mounting and rate.
DatasetCalibration SimulationCalibration(const SimulationOptions& options);

// Throws InputError (the world file, the trajectory line, the primitive and
// its line) when a camera centre of `poses` (and, for stereo, the right
// camera's) is closer than options.clearance to a surface, inside a solid box,
// outside an enclosure, or passes through a face between two poses.
void CheckCameraClearance(const SimulationOptions& options, const Trajectory& poses);

// Exposure change, blur and noise in that order (the sensor's gain acts on
// the light, blur on the optics, noise on the read-out); `gain` multiplies
// the grey values. Deterministic for a given seed.
void ApplyImageNoise(const ImageNoiseOptions& options, double gain, uint64_t seed, cv::Mat* gray);

}  // namespace rsslam
