#include "rsslam/experiments/frame_source.h"

#include <sys/stat.h>

#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "rsslam/core/errors.h"
#include "rsslam/core/worker_thread.h"
#include "rsslam/experiments/config_options.h"
#include "rsslam/experiments/config_schema.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/run_outputs.h"
#include "rsslam/experiments/sweep.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/sim_random.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {

namespace {

namespace fs = std::filesystem;

// The estimator's measurement model for a calibration. The depth range of
// stereo follows from the disparities the stereo matcher accepts (after
// its offset: StereoMatcher checks the corrected disparity).
SensorModel SensorFor(SensorKind kind, const DatasetCalibration& calibration,
                      const FrontendOptions& frontend) {
  SensorModel model;
  model.kind = kind;
  model.camera = calibration.camera;
  if (kind == SensorKind::kStereo) {
    model.baseline = calibration.stereo->baseline;
    const double fb = calibration.camera.fx * model.baseline;
    model.min_depth = fb / frontend.stereo.max_disparity_px;
    model.max_depth = fb / frontend.stereo.min_disparity_px;
  } else if (kind == SensorKind::kRgbd) {
    model.depth_noise = calibration.rgbd->depth_noise;
    model.min_depth = calibration.rgbd->min_depth;
    model.max_depth = calibration.rgbd->max_depth;
  }
  return model;
}

// dataset.camera replaces the calibration's (left / colour) camera.
void OverrideCamera(const DatasetConfig& dataset, DatasetCalibration* calibration) {
  if (!dataset.camera) return;
  calibration->camera = *dataset.camera;
  if (calibration->stereo) calibration->stereo->left = *dataset.camera;
  if (calibration->rgbd) calibration->rgbd->intrinsics = *dataset.camera;
}

size_t FramesToRun(size_t available, size_t max_frames) {
  return max_frames > 0 && max_frames < available ? max_frames : available;
}

// Frame i + 1 loaded (read or rendered) on a second thread while the caller
// works on frame i. Loading is a pure function of the index, so what comes
// out does not depend on the overlap.
class Prefetcher {
 public:
  using Loader = std::function<Frame(size_t)>;
  Prefetcher(Loader load, size_t frames) : load_(std::move(load)), frames_(frames) {}
  // Frame i; the calls must come with i = 0, 1, 2, ... (i + 1 is prefetched).
  Frame Get(size_t i) {
    Frame frame = pending_.valid() ? pending_.get() : load_(i);
    if (i + 1 < frames_) pending_ = worker_.Submit([this, i] { return load_(i + 1); });
    return frame;
  }

 private:
  Loader load_;
  size_t frames_;
  std::future<Frame> pending_;
  WorkerThread worker_;  // last: its destructor finishes the pending load first
};

// Images through the frontend (none: the images themselves), one frame
// ahead: while the caller's estimator works on frame i, frame i + 1 goes
// through the frontend on a second thread (and frame i + 2 is loaded). The
// frontend does not depend on the estimator, and its frames still go
// through it in order, one at a time, so the measurements are the same as
// without the overlap. An error of frame i + 1 (a bad image) is thrown by
// the Next() that returns it, after frame i's outputs are written.
class ImageSource : public FrameSource {
 public:
  using Loader = Prefetcher::Loader;

  ImageSource(SourceInfo info, std::unique_ptr<Frontend> frontend, Loader load)
      : frontend_(std::move(frontend)), images_(std::move(load), info.frames) {
    info_ = std::move(info);
  }
  SourceFrame Next() override {
    if (next_ >= info_.frames) throw std::out_of_range("FrameSource::Next: past the last frame");
    // After an error the frontend and the prefetch are a frame apart.
    if (failed_) throw std::logic_error("FrameSource::Next: called again after an error");
    SourceFrame out;
    try {
      out = pending_.valid() ? pending_.get() : Produce(next_);
    } catch (...) {
      failed_ = true;
      throw;
    }
    ++next_;
    if (next_ < info_.frames)
      pending_ = worker_.Submit([this, i = next_] { return Produce(i); });
    return out;
  }

 private:
  // Runs on one thread at a time: the next Produce starts after this one's
  // result was taken.
  SourceFrame Produce(size_t i) {
    const Stopwatch wait;
    Frame frame = images_.Get(i);
    SourceFrame out;
    out.load_ms = wait.Milliseconds();
    out.index = frame.index;
    out.timestamp = frame.timestamp;
    out.T_w_c_true = frame.T_w_c;
    if (frontend_) {
      out.measurements = frontend_->Process(frame);
      out.descriptors = frontend_->descriptors();
    } else {
      out.image = std::move(frame);
    }
    return out;
  }

  std::unique_ptr<Frontend> frontend_;
  Prefetcher images_;
  size_t next_ = 0;
  bool failed_ = false;
  std::future<SourceFrame> pending_;  // frame next_, under way
  WorkerThread worker_;  // last: its destructor finishes the pending frame first
};

class FeatureSimSource : public FrameSource {
 public:
  FeatureSimSource(SourceInfo info, std::unique_ptr<FeatureSimulator> sim,
                   std::unique_ptr<ContinuousTrajectory> curve, std::unique_ptr<ImuSimulator> imu)
      : sim_(std::move(sim)), curve_(std::move(curve)), imu_(std::move(imu)) {
    info_ = std::move(info);
  }
  SourceFrame Next() override {
    if (next_ >= info_.frames) throw std::out_of_range("FrameSource::Next: past the last frame");
    const size_t i = next_++;
    const StampedPose& truth = sim_->truth()[i];
    SourceFrame out;
    out.index = i;
    out.timestamp = truth.timestamp;
    out.T_w_c_true = truth.T_w_c;
    out.measurements = sim_->Frame(i);
    if (imu_ && i > 0)
      out.measurements.imu = imu_->Between(sim_->truth()[i - 1].timestamp, truth.timestamp);
    return out;
  }

 private:
  std::unique_ptr<FeatureSimulator> sim_;
  std::unique_ptr<ContinuousTrajectory> curve_;  // the IMU simulator refers to it
  std::unique_ptr<ImuSimulator> imu_;
  size_t next_ = 0;
};

FrontendOptions FrontendFor(const ExperimentConfig& config) {
  FrontendOptions o = config.frontend;
  o.sensor = config.dataset.reader.sensor;
  return o;
}

std::unique_ptr<Frontend> CreateFrontend(const FrontendOptions& options,
                                         const DatasetCalibration& calibration) {
  try {
    return Frontend::Create(options, calibration);
  } catch (const std::invalid_argument& e) {
    throw InputError("frontend", 0, e.what());
  }
}

// The calibration pass (stereo_self_calibration.h): the frontend, without
// an offset, over the first self_calibration.frames frames; the stereo
// points each frame shares with the max_frame_gap frames before it go to
// EstimateDisparityOffset.
DisparityOffsetEstimate CalibrateDisparityOffset(const ExperimentConfig& config,
                                                 const DatasetCalibration& calibration,
                                                 const std::function<Frame(size_t)>& load,
                                                 size_t frames) {
  auto frontend = CreateFrontend(FrontendFor(config), calibration);
  std::vector<StereoPointPairs> pairs;
  const size_t max_gap = static_cast<size_t>(config.self_calibration.max_frame_gap);
  std::deque<std::unordered_map<int64_t, Eigen::Vector3d>> previous;  // the last max_gap, newest last
  // Never past the run's own frames (dataset.max_frames).
  const size_t n = std::min(frames, static_cast<size_t>(config.self_calibration.frames));
  Prefetcher images(load, n);
  for (size_t i = 0; i < n; ++i) {
    const FrameMeasurements m = frontend->Process(images.Get(i));
    if (m.skipped) continue;  // the gate matches the next frame against the last processed one
    std::unordered_map<int64_t, Eigen::Vector3d> current;
    for (const Feature& f : m.features)
      if (f.HasStereo()) current.emplace(f.track_id, Eigen::Vector3d(f.uv.x(), f.u_right, f.uv.y()));
    for (size_t gap = 1; gap <= previous.size(); ++gap) {
      const auto& before = previous[previous.size() - gap];
      StereoPointPairs pair;
      pair.frame = static_cast<int>(i);
      for (const Feature& f : m.features) {  // the features' order, not the hash map's
        if (!f.HasStereo()) continue;
        const auto it = before.find(f.track_id);
        if (it == before.end()) continue;
        pair.z1.push_back(it->second);
        pair.z2.push_back(current.at(f.track_id));
      }
      if (!pair.z1.empty()) pairs.push_back(std::move(pair));
    }
    previous.push_back(std::move(current));
    if (previous.size() > max_gap) previous.pop_front();
  }
  DisparityOffsetEstimate e =
      EstimateDisparityOffset(pairs, *calibration.stereo, config.self_calibration);
  e.frames = static_cast<int>(n);
  return e;
}

// This program's file, size and modification time: a rebuilt rsslam may
// calibrate differently, so its cache entries must not be reused.
std::string ProgramIdentity() {
  const std::string path = SelfExecutable();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return path;
  std::ostringstream id;
  id << path << ' ' << st.st_size << ' ' << st.st_mtim.tv_sec << '.' << st.st_mtim.tv_nsec;
  return id.str();
}

// Everything the calibration pass reads: the dataset, frontend and
// self_calibration sections, the simulator's seeds and world file (by
// content), and the program. The estimator's options and seeds.filter are
// left out, so the runs of a sweep over proposals, particles and filter
// seeds share a pass.
std::string CalibrationCacheKey(const ExperimentConfig& config) {
  ExperimentConfig copy = config;
  copy.seeds.filter = 0;
  ConfigSchema schema(&copy, [](Binder& b, ExperimentConfig* c) {
    b.Section("dataset", &c->dataset, BindDatasetConfig);
    b.Section("frontend", &c->frontend, BindFrontendOptions);
    b.Section("self_calibration", &c->self_calibration, BindDisparityOffsetOptions);
    b.Section("seeds", &c->seeds, BindSeedsConfig);
  });
  std::string key = schema.ToYaml();
  key += "# program: " + ProgramIdentity() + "\n";
  if (config.dataset.kind == DatasetSource::kSim) {
    std::ifstream world(config.dataset.reader.path, std::ios::binary);
    key += "# world file:\n" + std::string(std::istreambuf_iterator<char>(world), {});
  }
  return key;
}

// The pass's estimate from CACHE_DIR/self_calibration/HASH.json when an
// entry with the same key is there, else from the pass (then stored). The
// entry holds the whole key, so a hash collision is a miss. Two runs that
// miss at once both compute it and store the same entry.
DisparityOffsetEstimate CachedCalibration(const ExperimentConfig& config,
                                          const std::string& cache_dir,
                                          const std::function<DisparityOffsetEstimate()>& compute,
                                          std::string* cache_file, bool* from_cache) {
  const std::string key = CalibrationCacheKey(config);
  const fs::path dir = fs::path(cache_dir) / "self_calibration";
  const fs::path file = dir / (ConfigHash(key) + ".json");
  *cache_file = file.string();
  *from_cache = false;
  std::ifstream in(file);
  if (in) {
    std::stringstream text;
    text << in.rdbuf();
    try {
      const Json entry = ParseJson(text.str(), file.string());
      const Json* k = entry.Find("key");
      const Json* e = entry.Find("estimate");
      if (k && k->is_string() && k->AsString() == key && e) {
        const DisparityOffsetEstimate cached = SelfCalibrationFromJson(*e);
        *from_cache = true;
        return cached;
      }
    } catch (const std::exception&) {
      // A damaged entry is a miss; the pass below replaces it.
    }
  }
  const DisparityOffsetEstimate estimate = compute();
  Json entry = Json::Object();
  entry.Set("key", key);
  entry.Set("estimate", SelfCalibrationJson(estimate));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
  WriteFileAtomically(file.string(), entry.Dump() + "\n");
  return estimate;
}

// The frontend of an image source: with self_calibration.frames > 0, after
// the calibration pass, with its offset (the estimate goes to *info).
std::unique_ptr<Frontend> ImageFrontend(const ExperimentConfig& config,
                                        const DatasetCalibration& calibration,
                                        const std::function<Frame(size_t)>& load,
                                        const std::string& cache_dir, SourceInfo* info) {
  FrontendOptions options = FrontendFor(config);
  if (config.self_calibration.frames > 0 && calibration.stereo) {
    const size_t frames = info->frames;
    auto compute = [&] { return CalibrateDisparityOffset(config, calibration, load, frames); };
    if (cache_dir.empty()) {
      info->self_calibration = compute();
    } else {
      std::string file;
      bool hit = false;
      info->self_calibration = CachedCalibration(config, cache_dir, compute, &file, &hit);
      info->self_calibration_cache = SourceInfo::CalibrationCache{file, hit};
    }
    if (info->self_calibration->success)
      options.stereo.disparity_offset_px = info->self_calibration->offset_px;
  }
  return CreateFrontend(options, calibration);
}

std::unique_ptr<FrameSource> OpenDatasetSource(const ExperimentConfig& config, SourceOutput output,
                                               const std::string& cache_dir) {
  std::unique_ptr<Dataset> opened;
  try {
    opened = OpenDataset(config.dataset.ReaderOptions());
  } catch (const std::invalid_argument& e) {
    throw InputError("dataset", 0, e.what());
  }
  std::shared_ptr<const Dataset> dataset(std::move(opened));
  DatasetCalibration calibration = dataset->calibration();
  OverrideCamera(config.dataset, &calibration);
  const SensorKind sensor = config.dataset.reader.sensor;
  SourceInfo info;
  info.name = dataset->name();
  info.frames = FramesToRun(dataset->size(), config.dataset.max_frames);
  if (info.frames == 0) throw InputError(config.dataset.reader.path, 0, "the dataset has no frames");
  info.sensor = SensorFor(sensor, calibration, FrontendFor(config));
  switch (config.dataset.kind) {
    case DatasetSource::kKitti: info.native_format = TrajectoryFormat::kKitti; break;
    case DatasetSource::kEuroc: info.native_format = TrajectoryFormat::kEuroc; break;
    default: info.native_format = TrajectoryFormat::kTum; break;
  }
  info.has_imu = calibration.imu_rate_hz > 0 && calibration.T_b_c.has_value();
  if (calibration.T_b_c) info.T_b_c = *calibration.T_b_c;
  info.has_ground_truth = dataset->ground_truth() != nullptr;
  info.calibration = calibration;
  auto load = [dataset](size_t i) { return dataset->Load(i); };
  auto frontend = output == SourceOutput::kImages ? nullptr
                                                  : ImageFrontend(config, calibration, load,
                                                                  cache_dir, &info);
  return std::make_unique<ImageSource>(std::move(info), std::move(frontend), load);
}

// The world file with the run's sensor and seeds applied: seeds.simulation
// moves the trajectory (and the textures), seeds.noise every noise draw, so
// a seed sweep varies them independently of the world file. 0 keeps the
// world file's seeds.
SimulationOptions SimulationFor(const ExperimentConfig& config) {
  const std::string& path = config.dataset.reader.path;
  if (path.empty())
    throw InputError("dataset.path", 0, "kind: sim needs the world file (experiments/worlds/*.yaml)");
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw InputError(path, 0, "dataset.path: the world file does not exist (kind: sim)");
  SimulationOptions o = LoadSimulationOptions(path);
  o.sensor = config.dataset.reader.sensor;
  if (config.dataset.sim.duration > 0) o.trajectory.duration_s = config.dataset.sim.duration;
  if (config.dataset.max_frames > 0) o.frames = static_cast<int>(config.dataset.max_frames);
  if (config.dataset.camera) o.camera = *config.dataset.camera;
  if (const uint64_t s = config.seeds.simulation; s != 0) {
    o.trajectory.seed = MixSeed(o.trajectory.seed, s);
    o.world.seed = MixSeed(o.world.seed, s);
  }
  if (const uint64_t s = config.seeds.noise; s != 0) {
    o.noise_seed = MixSeed(o.noise_seed, s);
    if (o.imu) o.imu->seed = MixSeed(o.imu->seed, s);
  }
  std::string error;
  if (!o.IsValid(&error)) throw InputError(path, 0, error);
  return o;
}

std::string SimName(const std::string& world_path) {
  return "sim_" + fs::path(world_path).stem().string();
}

std::unique_ptr<FrameSource> OpenRenderedSimSource(const ExperimentConfig& config,
                                                   SourceOutput output,
                                                   const std::string& cache_dir) {
  auto sim = std::make_shared<const Simulation>(SimulationFor(config));
  const SimulationOptions& o = sim->options();
  const DatasetCalibration calibration = SimulationCalibration(o);
  SourceInfo info;
  info.name = SimName(config.dataset.reader.path);
  info.frames = sim->size();
  info.sensor = SensorFor(o.sensor, calibration, FrontendFor(config));
  info.has_imu = sim->imu() != nullptr;
  if (info.has_imu) {
    info.T_b_c = o.imu->T_b_c;
    info.gravity_w = sim->imu()->gravity_w();
  }
  info.has_ground_truth = true;
  info.calibration = calibration;
  auto load = [sim](size_t i) { return ToDatasetFrame(sim->Render(i)); };
  auto frontend = output == SourceOutput::kImages ? nullptr
                                                  : ImageFrontend(config, calibration, load,
                                                                  cache_dir, &info);
  return std::make_unique<ImageSource>(std::move(info), std::move(frontend), load);
}

std::unique_ptr<FrameSource> OpenFeatureSimSource(const ExperimentConfig& config) {
  SimulationOptions o = SimulationFor(config);
  o.trajectory.rate_hz = o.rate_hz;  // as Simulation does
  auto curve = std::make_unique<ContinuousTrajectory>(o.trajectory);
  Trajectory truth = curve->Sample();
  if (o.frames > 0 && static_cast<size_t>(o.frames) < truth.size()) truth.resize(o.frames);
  FeatureSimOptions f = config.dataset.sim.features;
  f.sensor = o.sensor;
  f.camera = o.camera;
  f.baseline = o.baseline;
  if (o.sensor == SensorKind::kRgbd) {
    f.depth_noise = o.depth_noise;
    f.min_depth = std::max(f.min_depth, o.min_depth);
    f.max_depth = std::min(f.max_depth, o.max_depth);
  }
  f.seed = MixSeed(o.noise_seed, 7);
  std::string error;
  if (!f.IsValid(&error)) throw InputError("dataset.sim.features", 0, error);
  std::unique_ptr<ImuSimulator> imu;
  SourceInfo info;
  if (o.imu) {
    imu = std::make_unique<ImuSimulator>(*o.imu, *curve);
    info.has_imu = true;
    info.T_b_c = o.imu->T_b_c;
    info.gravity_w = imu->gravity_w();
  }
  auto sim = std::make_unique<FeatureSimulator>(f, truth);
  info.name = SimName(config.dataset.reader.path);
  info.frames = truth.size();
  info.sensor.kind = f.sensor;
  info.sensor.camera = f.camera;
  info.sensor.baseline = f.baseline;
  info.sensor.depth_noise = f.depth_noise;
  info.sensor.min_depth = f.min_depth;
  info.sensor.max_depth = f.max_depth;
  info.has_ground_truth = true;
  return std::make_unique<FeatureSimSource>(std::move(info), std::move(sim), std::move(curve),
                                            std::move(imu));
}

}  // namespace

// metrics.json and manifest.json "self_calibration", and the cache entry.
Json SelfCalibrationJson(const DisparityOffsetEstimate& e) {
  Json j = Json::Object();
  j.Set("success", e.success);
  if (!e.success) j.Set("reason", e.reason);
  j.Set("disparity_offset_px", e.offset_px);
  j.Set("std_px", e.std_px);
  j.Set("std_independent_px", e.std_independent_px);
  j.Set("std_between_pairs_px", e.std_between_pairs_px);
  j.Set("converged", e.converged);
  j.Set("at_range_edge", e.at_range_edge);
  j.Set("rounds", static_cast<unsigned long>(e.rounds));
  j.Set("frames", static_cast<unsigned long>(e.frames));
  j.Set("pairs", static_cast<unsigned long>(e.pairs_used));
  j.Set("points", static_cast<unsigned long>(e.points_used));
  j.Set("rms_at_zero_px", e.rms_at_zero_px);
  j.Set("rms_at_offset_px", e.rms_at_offset_px);
  return j;
}

DisparityOffsetEstimate SelfCalibrationFromJson(const Json& j) {
  auto get = [&](const char* key) -> const Json& {
    const Json* v = j.Find(key);
    if (!v) throw std::runtime_error(std::string("self_calibration: no ") + key);
    return *v;
  };
  DisparityOffsetEstimate e;
  e.success = get("success").AsBool();
  if (!e.success) e.reason = get("reason").AsString();
  e.offset_px = get("disparity_offset_px").AsNumber();
  // An unbounded std (a flat profile) is written as null.
  auto std_of = [&](const char* key) {
    const Json& v = get(key);
    return v.is_null() ? HUGE_VAL : v.AsNumber();
  };
  e.std_px = std_of("std_px");
  e.std_independent_px = std_of("std_independent_px");
  e.std_between_pairs_px = std_of("std_between_pairs_px");
  e.converged = get("converged").AsBool();
  e.at_range_edge = get("at_range_edge").AsBool();
  e.rounds = static_cast<int>(get("rounds").AsInteger());
  e.frames = static_cast<int>(get("frames").AsInteger());
  e.pairs_used = static_cast<int>(get("pairs").AsInteger());
  e.points_used = static_cast<int>(get("points").AsInteger());
  e.rms_at_zero_px = get("rms_at_zero_px").AsNumber();
  e.rms_at_offset_px = get("rms_at_offset_px").AsNumber();
  return e;
}

std::unique_ptr<FrameSource> OpenFrameSource(const ExperimentConfig& config, SourceOutput output,
                                             const std::string& cache_dir) {
  if (config.dataset.kind != DatasetSource::kSim)
    return OpenDatasetSource(config, output, cache_dir);
  if (config.dataset.sim.render) return OpenRenderedSimSource(config, output, cache_dir);
  if (output == SourceOutput::kImages)
    throw InputError("dataset.sim.render", 0,
                     std::string("estimator.kind: ") + ToString(config.estimator.kind) +
                         " needs images; the feature-level simulator (render: false) has none");
  return OpenFeatureSimSource(config);
}

}  // namespace rsslam
