#include "rsslam/frontends/sim/sim_writers.h"

#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"

namespace fs = std::filesystem;

namespace rsslam {

const char* ToString(SimDatasetFormat format) {
  switch (format) {
    case SimDatasetFormat::kAuto: return "auto";
    case SimDatasetFormat::kKitti: return "kitti";
    case SimDatasetFormat::kTum: return "tum";
    case SimDatasetFormat::kEuroc: return "euroc";
  }
  return "unknown";
}

SimDatasetFormat SimDatasetFormatFromString(const std::string& name) {
  for (SimDatasetFormat f : {SimDatasetFormat::kAuto, SimDatasetFormat::kKitti,
                             SimDatasetFormat::kTum, SimDatasetFormat::kEuroc})
    if (name == ToString(f)) return f;
  throw std::invalid_argument("unknown dataset format '" + name +
                              "' (known: auto, kitti, tum, euroc)");
}

SimDatasetFormat ResolveFormat(SimDatasetFormat requested, SensorKind sensor, bool has_imu) {
  if (requested == SimDatasetFormat::kAuto) {
    if (sensor == SensorKind::kRgbd) return SimDatasetFormat::kTum;
    return has_imu ? SimDatasetFormat::kEuroc : SimDatasetFormat::kKitti;
  }
  const bool rgbd = sensor == SensorKind::kRgbd;
  if (requested == SimDatasetFormat::kTum && !rgbd)
    throw std::invalid_argument("the TUM RGB-D layout needs an rgbd sensor, the world has " +
                                std::string(ToString(sensor)));
  if (requested != SimDatasetFormat::kTum && rgbd)
    throw std::invalid_argument(std::string("the ") + ToString(requested) +
                                " layout holds mono or stereo images, not rgbd (use tum)");
  if (requested == SimDatasetFormat::kEuroc && !has_imu)
    throw std::invalid_argument("the EuRoC layout needs an IMU: add an 'imu:' section");
  return requested;
}

namespace {

void MakeDirs(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw InputError(p.string(), 0, "cannot create the folder: " + ec.message());
}

std::ofstream OpenOut(const fs::path& p) {
  std::ofstream out(p);
  if (!out) throw InputError(p.string(), 0, "cannot write the file");
  return out;
}

void WriteImage(const fs::path& p, const cv::Mat& image) {
  if (!cv::imwrite(p.string(), image)) throw InputError(p.string(), 0, "cannot write the image");
}

std::string Format(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

int64_t Nanoseconds(double t) { return static_cast<int64_t>(std::llround(t * 1e9)); }

class KittiWriter : public SimDatasetWriter {
 public:
  KittiWriter(const Simulation& sim, const fs::path& root) : sim_(sim), root_(root) {
    seq_ = root / "sequences" / "00";
    MakeDirs(seq_ / "image_0");
    if (stereo()) MakeDirs(seq_ / "image_1");
    MakeDirs(root / "poses");
  }
  bool stereo() const { return sim_.options().sensor == SensorKind::kStereo; }
  void Write(const SimFrame& f) override {
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.png", poses_.size());
    WriteImage(seq_ / "image_0" / name, f.left);
    if (stereo()) WriteImage(seq_ / "image_1" / name, f.right);
    poses_.push_back({f.timestamp, f.T_w_c});
  }
  void Finish() override {
    const PinholeCamera& c = sim_.options().camera;
    // P_i = K [I | (-b_i, 0, 0)]: the KITTI convention, baseline = -P1[0,3] / P1[0,0].
    auto line = [&c](const char* name, double tx) {
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    "%s: %.12e %.12e %.12e %.12e %.12e %.12e %.12e %.12e %.12e %.12e %.12e %.12e\n",
                    name, c.fx, 0.0, c.cx, tx, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0);
      return std::string(buf);
    };
    const double b = sim_.options().baseline;
    std::ofstream calib = OpenOut(seq_ / "calib.txt");
    calib << line("P0", 0.0);
    if (stereo()) calib << line("P1", -c.fx * b);
    calib << line("P2", 0.0);
    if (stereo()) calib << line("P3", -c.fx * b);
    std::ofstream times = OpenOut(seq_ / "times.txt");
    for (const StampedPose& p : poses_) times << Format("%.9e", p.timestamp) << "\n";
    WriteKittiTrajectory((root_ / "poses" / "00.txt").string(), poses_);
  }

 private:
  const Simulation& sim_;
  fs::path root_, seq_;
  Trajectory poses_;
};

class TumWriter : public SimDatasetWriter {
 public:
  TumWriter(const Simulation& sim, const fs::path& root) : sim_(sim), root_(root) {
    MakeDirs(root / "rgb");
    MakeDirs(root / "depth");
  }
  void Write(const SimFrame& f) override {
    const std::string stamp = Format("%.6f", f.timestamp);
    WriteImage(root_ / "rgb" / (stamp + ".png"), f.color);
    // TUM depth: 16-bit, metres * 5000, 0 = no measurement; beyond 13.1 m is
    // not representable and is left out like the sensor's invalid pixels.
    cv::Mat depth16(f.depth.size(), CV_16U);
    for (int v = 0; v < f.depth.rows; ++v) {
      const float* d = f.depth.ptr<float>(v);
      uint16_t* o = depth16.ptr<uint16_t>(v);
      for (int u = 0; u < f.depth.cols; ++u) {
        const double value = std::round(d[u] * kDepthScale);
        o[u] = (d[u] > 0 && value <= 65535) ? static_cast<uint16_t>(value) : 0;
      }
    }
    WriteImage(root_ / "depth" / (stamp + ".png"), depth16);
    stamps_.push_back(stamp);
    poses_.push_back({f.timestamp, f.T_w_c});
  }
  void Finish() override {
    std::ofstream rgb = OpenOut(root_ / "rgb.txt"), depth = OpenOut(root_ / "depth.txt");
    rgb << "# color images\n# file: 'rsslam simulate'\n# timestamp filename\n";
    depth << "# depth maps\n# file: 'rsslam simulate'\n# timestamp filename\n";
    for (const std::string& s : stamps_) {
      rgb << s << " rgb/" << s << ".png\n";
      depth << s << " depth/" << s << ".png\n";
    }
    WriteTumTrajectory((root_ / "groundtruth.txt").string(), poses_);
    const SimulationOptions& o = sim_.options();
    std::ofstream cam = OpenOut(root_ / "camera.yaml");
    cam << "# Intrinsics of the simulated RGB-D camera (TUM has no calibration file;\n"
           "# open with tum.camera = custom and these values). Depth PNG / depth_scale = m.\n";
    cam << "fx: " << Format("%.9g", o.camera.fx) << "\nfy: " << Format("%.9g", o.camera.fy)
        << "\ncx: " << Format("%.9g", o.camera.cx) << "\ncy: " << Format("%.9g", o.camera.cy)
        << "\nwidth: " << o.camera.width << "\nheight: " << o.camera.height
        << "\ndepth_scale: " << kDepthScale << "\ndepth_sigma_0: " << o.depth_noise.sigma_0
        << "\ndepth_k: " << o.depth_noise.k_quadratic << "\nmin_depth: " << o.min_depth
        << "\nmax_depth: " << o.max_depth << "\n";
  }
  static constexpr double kDepthScale = 5000.0;

 private:
  const Simulation& sim_;
  fs::path root_;
  std::vector<std::string> stamps_;
  Trajectory poses_;
};

class EurocWriter : public SimDatasetWriter {
 public:
  EurocWriter(const Simulation& sim, const fs::path& root) : sim_(sim), mav_(root / "mav0") {
    if (!sim.imu()) throw std::invalid_argument("the EuRoC layout needs an IMU");
    MakeDirs(mav_ / "cam0" / "data");
    if (stereo()) MakeDirs(mav_ / "cam1" / "data");
    MakeDirs(mav_ / "imu0");
    MakeDirs(mav_ / "state_groundtruth_estimate0");
  }
  bool stereo() const { return sim_.options().sensor == SensorKind::kStereo; }
  void Write(const SimFrame& f) override {
    const std::string name = std::to_string(Nanoseconds(f.timestamp)) + ".png";
    WriteImage(mav_ / "cam0" / "data" / name, f.left);
    if (stereo()) WriteImage(mav_ / "cam1" / "data" / name, f.right);
    names_.push_back(name);
    last_t_ = f.timestamp;
  }
  void Finish() override {
    const SimulationOptions& o = sim_.options();
    const SE3 T_b_c0 = o.imu->T_b_c;
    const SE3 T_c0_c1(Eigen::Matrix3d::Identity(), Eigen::Vector3d(o.baseline, 0, 0));
    for (int cam = 0; cam < (stereo() ? 2 : 1); ++cam) {
      const fs::path dir = mav_ / ("cam" + std::to_string(cam));
      std::ofstream csv = OpenOut(dir / "data.csv");
      csv << "#timestamp [ns],filename\n";
      for (const std::string& n : names_) csv << n.substr(0, n.size() - 4) << "," << n << "\n";
      WriteSensorYaml(dir / "sensor.yaml", cam == 0 ? T_b_c0 : T_b_c0 * T_c0_c1,
                      "camera", "simulated cam" + std::to_string(cam));
    }
    // IMU samples and their ground truth up to the last frame written.
    const auto& samples = sim_.imu()->samples();
    const auto& truth = sim_.imu()->truth();
    std::ofstream imu = OpenOut(mav_ / "imu0" / "data.csv");
    imu << "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
           "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";
    std::ofstream gt = OpenOut(mav_ / "state_groundtruth_estimate0" / "data.csv");
    gt << "#timestamp,p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],"
          "q_RS_z [],v_RS_R_x [m s^-1],v_RS_R_y [m s^-1],v_RS_R_z [m s^-1],b_w_RS_S_x [rad s^-1],"
          "b_w_RS_S_y [rad s^-1],b_w_RS_S_z [rad s^-1],b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],"
          "b_a_RS_S_z [m s^-2]\n";
    char buf[1024];
    for (size_t k = 0; k < samples.size() && samples[k].timestamp <= last_t_ + 1e-9; ++k) {
      const ImuSample& s = samples[k];
      std::snprintf(buf, sizeof buf, "%" PRId64 ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                    Nanoseconds(s.timestamp), s.gyro.x(), s.gyro.y(), s.gyro.z(), s.accel.x(),
                    s.accel.y(), s.accel.z());
      imu << buf;
      const ImuTruth& t = truth[k];
      const Eigen::Quaterniond q = t.T_w_b.quaternion();
      const Eigen::Vector3d& p = t.T_w_b.translation();
      std::snprintf(buf, sizeof buf,
                    "%" PRId64 ",%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,"
                    "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                    Nanoseconds(t.timestamp), p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(),
                    t.v_w_b.x(), t.v_w_b.y(), t.v_w_b.z(), t.gyro_bias.x(), t.gyro_bias.y(),
                    t.gyro_bias.z(), t.accel_bias.x(), t.accel_bias.y(), t.accel_bias.z());
      gt << buf;
    }
    WriteSensorYaml(mav_ / "imu0" / "sensor.yaml", SE3(), "imu", "simulated IMU");
  }

 private:
  void WriteSensorYaml(const fs::path& path, const SE3& T_BS, const std::string& type,
                       const std::string& comment) const {
    const SimulationOptions& o = sim_.options();
    std::ofstream y = OpenOut(path);
    y << "%YAML:1.0\n# General sensor definitions.\nsensor_type: " << type
      << "\ncomment: " << comment << "\n\n# Sensor extrinsics wrt. the body-frame.\nT_BS:\n"
      << "  cols: 4\n  rows: 4\n  data: [";
    const Eigen::Matrix4d M = T_BS.Matrix();
    for (int i = 0; i < 16; ++i)
      y << Format("%.17g", M(i / 4, i % 4)) << (i < 15 ? (i % 4 == 3 ? ",\n         " : ", ") : "]\n");
    if (type == "camera") {
      y << "\n# Camera specific definitions.\nrate_hz: " << Format("%.9g", o.rate_hz)
        << "\nresolution: [" << o.camera.width << ", " << o.camera.height
        << "]\ncamera_model: pinhole\nintrinsics: [" << Format("%.17g", o.camera.fx) << ", "
        << Format("%.17g", o.camera.fy) << ", " << Format("%.17g", o.camera.cx) << ", "
        << Format("%.17g", o.camera.cy)
        << "] #fu, fv, cu, cv\ndistortion_model: radial-tangential\n"
           "distortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n";
    } else {
      const ImuOptions& imu = *o.imu;
      y << "rate_hz: " << Format("%.9g", imu.rate_hz)
        << "\n\n# inertial sensor noise model parameters (static)\ngyroscope_noise_density: "
        << Format("%.9g", imu.gyro_noise_density)
        << "     # [ rad / s / sqrt(Hz) ]   ( gyro \"white noise\" )\ngyroscope_random_walk: "
        << Format("%.9g", imu.gyro_bias_random_walk)
        << "       # [ rad / s^2 / sqrt(Hz) ] ( gyro bias diffusion )\naccelerometer_noise_density: "
        << Format("%.9g", imu.accel_noise_density)
        << "  # [ m / s^2 / sqrt(Hz) ]   ( accel \"white noise\" )\naccelerometer_random_walk: "
        << Format("%.9g", imu.accel_bias_random_walk)
        << "    # [ m / s^3 / sqrt(Hz) ].  ( accel bias diffusion )\n";
    }
  }

  const Simulation& sim_;
  fs::path mav_;
  std::vector<std::string> names_;
  double last_t_ = -1;
};

}  // namespace

std::unique_ptr<SimDatasetWriter> MakeSimDatasetWriter(SimDatasetFormat format,
                                                       const Simulation& simulation,
                                                       const std::string& root) {
  const SimDatasetFormat f =
      ResolveFormat(format, simulation.options().sensor, simulation.imu() != nullptr);
  switch (f) {
    case SimDatasetFormat::kKitti: return std::make_unique<KittiWriter>(simulation, root);
    case SimDatasetFormat::kTum: return std::make_unique<TumWriter>(simulation, root);
    case SimDatasetFormat::kEuroc: return std::make_unique<EurocWriter>(simulation, root);
    case SimDatasetFormat::kAuto: break;
  }
  throw std::logic_error("unresolved dataset format");
}

SimWriteSummary WriteSimulation(const Simulation& simulation, SimDatasetFormat format,
                                const std::string& root, size_t frames,
                                const std::function<void(size_t, size_t)>& progress) {
  const auto start = std::chrono::steady_clock::now();
  SimWriteSummary summary;
  summary.format = ResolveFormat(format, simulation.options().sensor, simulation.imu() != nullptr);
  auto writer = MakeSimDatasetWriter(summary.format, simulation, root);
  const size_t n = frames == 0 ? simulation.size() : std::min(frames, simulation.size());
  for (size_t i = 0; i < n; ++i) {
    writer->Write(simulation.Render(i));
    if (progress) progress(i + 1, n);
  }
  writer->Finish();
  summary.frames = n;
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

DatasetOptions ReaderOptions(SimDatasetFormat format, const Simulation& simulation,
                             const std::string& root) {
  const SimulationOptions& o = simulation.options();
  DatasetOptions d;
  d.path = root;
  d.sensor = o.sensor;
  switch (ResolveFormat(format, o.sensor, simulation.imu() != nullptr)) {
    case SimDatasetFormat::kKitti:
      d.kind = DatasetKind::kKitti;
      d.sequence = "00";
      break;
    case SimDatasetFormat::kTum:
      d.kind = DatasetKind::kTumRgbd;
      d.tum.camera = TumCamera::kCustom;
      d.tum.custom_camera = o.camera;
      d.tum.depth_scale = TumWriter::kDepthScale;
      break;
    case SimDatasetFormat::kEuroc:
      d.kind = DatasetKind::kEuroc;
      break;
    case SimDatasetFormat::kAuto:
      break;
  }
  return d;
}

}  // namespace rsslam
