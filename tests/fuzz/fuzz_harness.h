// One function a parser, shared by the libFuzzer targets (fuzz_target.cc)
// and the regression test (tests/fuzz_regressions_test.cc), so a crashing
// input replays through exactly the code that found it.
//
// Each function takes the raw fuzz input and returns the parser's verdict:
// accepted, or rejected with an InputError (core/errors.h), the only answer
// allowed for bad input. Anything else (another exception, a failed
// round-trip property) propagates; a crash, a hang or an unbounded allocation
// is caught by the sanitizers and libFuzzer.
//
// Parsers that take a path get the input written to a file inside a small
// valid fixture (a 2-frame KITTI / EuRoC / TUM dataset of 8x6 images, made
// once per process in the temp folder), which is reset before every input so
// that one input never sees another's files. Where a dataset has several
// files, the first input byte picks the file (byte % count) and the rest is
// its content.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <iterator>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam::fuzz {

namespace fs = std::filesystem;

struct Outcome {
  bool accepted = false;
  std::string error;  // InputError::what() when rejected
};

// A broken property of an accepted input (e.g. write -> read fails): a bug,
// so it must not look like an InputError.
class PropertyFailure : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

template <typename F>
Outcome Verdict(F parse) {
  try {
    parse();
    return {true, ""};
  } catch (const InputError& e) {
    if (e.detail().empty()) throw PropertyFailure("InputError without a message: " + std::string(e.what()));
    return {false, e.what()};
  }
}

inline void WriteFile(const fs::path& path, const std::string& content) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << content;
  if (!out) throw std::runtime_error("fuzz harness: cannot write " + path.string());
}

// (selector, rest) of an input whose first byte picks one of `count` files.
inline std::pair<size_t, std::string> Split(const std::string& input, size_t count) {
  if (input.empty()) return {0, ""};
  return {static_cast<unsigned char>(input[0]) % count, input.substr(1)};
}

// A folder in the temp dir for one process, removed at exit.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name)
      : path_(fs::temp_directory_path() /
              ("rsslam_fuzz_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

inline void WritePng(const fs::path& path, int type) {
  fs::create_directories(path.parent_path());
  cv::Mat image(6, 8, type);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(type == CV_16UC1 ? 10000 : 255));
  if (!cv::imwrite(path.string(), image)) {
    throw std::runtime_error("fuzz harness: cannot write " + path.string());
  }
}

// Loads at most a few frames (each a PNG decode) so a list of many frames
// stays fast, and touches what the frame carries.
inline void LoadSomeFrames(const Dataset& dataset) {
  const size_t n = std::min<size_t>(dataset.size(), 4);
  for (size_t i = 0; i < n; ++i) {
    const Frame frame = dataset.Load(i);
    if (frame.left.empty()) throw PropertyFailure("Load returned an empty left image");
  }
}

// ---------------------------------------------------------------- KITTI

// sequences/00/{image_0, image_1, times.txt, calib.txt}, poses/00.txt.
struct KittiFixture {
  ScratchDir dir{"kitti"};
  fs::path seq = dir.path() / "sequences" / "00";
  fs::path times = seq / "times.txt";
  fs::path calib = seq / "calib.txt";
  fs::path poses = dir.path() / "poses" / "00.txt";

  KittiFixture() {
    for (const char* name : {"000000.png", "000001.png"}) {
      WritePng(seq / "image_0" / name, CV_8UC1);
      WritePng(seq / "image_1" / name, CV_8UC1);
    }
  }
  void Reset() const {
    WriteFile(times, "0.0\n0.1\n");
    WriteFile(calib, "P0: 10 0 4 0 0 10 3 0 0 0 1 0\nP1: 10 0 4 -1 0 10 3 0 0 0 1 0\n");
    WriteFile(poses, "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.1 0 1 0 0 0 0 1 0.5\n");
  }
  void OpenAndLoad() const {
    DatasetOptions options;
    options.kind = DatasetKind::kKitti;
    options.path = dir.path().string();
    options.sequence = "00";
    options.sensor = SensorKind::kStereo;
    LoadSomeFrames(*OpenDataset(options));
  }
  static const KittiFixture& Get() {
    static const KittiFixture fixture;
    return fixture;
  }
};

inline Outcome KittiCalib(const std::string& input) {
  const KittiFixture& f = KittiFixture::Get();
  f.Reset();
  WriteFile(f.calib, input);
  return Verdict([&] { f.OpenAndLoad(); });
}

inline Outcome KittiTimes(const std::string& input) {
  const KittiFixture& f = KittiFixture::Get();
  f.Reset();
  WriteFile(f.times, input);
  // The whole file is parsed before the image count is compared with it.
  return Verdict([&] { f.OpenAndLoad(); });
}

inline Outcome KittiPoses(const std::string& input) {
  const KittiFixture& f = KittiFixture::Get();
  f.Reset();
  WriteFile(f.poses, input);
  return Verdict([&] { f.OpenAndLoad(); });
}

// ---------------------------------------------------------------- EuRoC

inline std::string EurocCameraYaml(double tx) {
  return "%YAML:1.0\n"
         "sensor_type: camera\n"
         "T_BS:\n  cols: 4\n  rows: 4\n"
         "  data: [1.0, 0.0, 0.0, " + std::to_string(tx) + ",\n"
         "         0.0, 1.0, 0.0, 0.0,\n         0.0, 0.0, 1.0, 0.0,\n         0.0, 0.0, 0.0, 1.0]\n"
         "rate_hz: 20\n"
         "resolution: [8, 6]\n"
         "camera_model: pinhole\n"
         "intrinsics: [10.0, 10.0, 4.0, 3.0]\n"
         "distortion_model: radial-tangential\n"
         "distortion_coefficients: [0.01, -0.01, 0.001, 0.001]\n";
}

// mav0/{cam0, cam1, imu0, state_groundtruth_estimate0}, stereo.
struct EurocFixture {
  ScratchDir dir{"euroc"};
  fs::path mav0 = dir.path() / "mav0";
  // The files an input may replace, in selector order.
  std::vector<fs::path> csvs = {mav0 / "cam0" / "data.csv", mav0 / "cam1" / "data.csv",
                                mav0 / "imu0" / "data.csv",
                                mav0 / "state_groundtruth_estimate0" / "data.csv"};
  std::vector<fs::path> yamls = {mav0 / "cam0" / "sensor.yaml", mav0 / "cam1" / "sensor.yaml",
                                 mav0 / "imu0" / "sensor.yaml",
                                 mav0 / "state_groundtruth_estimate0" / "sensor.yaml"};

  EurocFixture() {
    for (const char* cam : {"cam0", "cam1"}) {
      for (const char* name : {"1000000000.png", "1050000000.png"}) {
        WritePng(mav0 / cam / "data" / name, CV_8UC1);
      }
    }
  }
  void Reset() const {
    const std::string images =
        "#timestamp [ns],filename\n1000000000,1000000000.png\n1050000000,1050000000.png\n";
    WriteFile(csvs[0], images);
    WriteFile(csvs[1], images);
    WriteFile(csvs[2],
              "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
              "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n"
              "1000000000,0.01,0.02,0.03,0.1,0.2,9.81\n"
              "1025000000,0.01,0.02,0.03,0.1,0.2,9.81\n"
              "1050000000,0.01,0.02,0.03,0.1,0.2,9.81\n");
    WriteFile(csvs[3],
              "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
              "q_RS_y [], q_RS_z []\n"
              "1000000000,0.0,0.0,0.0,1.0,0.0,0.0,0.0\n"
              "1050000000,0.1,0.0,0.0,1.0,0.0,0.0,0.0\n");
    WriteFile(yamls[0], EurocCameraYaml(0.0));
    WriteFile(yamls[1], EurocCameraYaml(0.1));
    WriteFile(yamls[2],
              "%YAML:1.0\nsensor_type: imu\nT_BS:\n  cols: 4\n  rows: 4\n"
              "  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
              "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\nrate_hz: 200\n");
    WriteFile(yamls[3],
              "%YAML:1.0\nsensor_type: visual-inertial\nT_BS:\n  cols: 4\n  rows: 4\n"
              "  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
              "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n");
  }
  void OpenAndLoad(SensorKind sensor) const {
    DatasetOptions options;
    options.kind = DatasetKind::kEuroc;
    options.path = dir.path().string();
    options.sensor = sensor;
    LoadSomeFrames(*OpenDataset(options));
  }
  static const EurocFixture& Get() {
    static const EurocFixture fixture;
    return fixture;
  }
};

// Stereo, or mono when bit 2 of the selector byte is set (digits '0'-'3'
// are stereo).
inline SensorKind EurocSensor(const std::string& input) {
  const bool mono = !input.empty() && (static_cast<unsigned char>(input[0]) / 4) % 2 == 1;
  return mono ? SensorKind::kMono : SensorKind::kStereo;
}

// Selector % 4: cam0/data.csv, cam1/data.csv, imu0/data.csv, ground-truth data.csv.
inline Outcome EurocCsv(const std::string& input) {
  const EurocFixture& f = EurocFixture::Get();
  const auto [which, content] = Split(input, f.csvs.size());
  f.Reset();
  WriteFile(f.csvs[which], content);
  return Verdict([&] { f.OpenAndLoad(EurocSensor(input)); });
}

// Selector % 4: cam0, cam1, imu0, ground-truth sensor.yaml.
inline Outcome EurocSensorYaml(const std::string& input) {
  const EurocFixture& f = EurocFixture::Get();
  const auto [which, content] = Split(input, f.yamls.size());
  f.Reset();
  WriteFile(f.yamls[which], content);
  return Verdict([&] { f.OpenAndLoad(EurocSensor(input)); });
}

// ---------------------------------------------------------------- TUM RGB-D

// rgb.txt, depth.txt, groundtruth.txt, rgb/, depth/; a custom 8x6 camera
// with distortion, so undistortion runs too.
struct TumFixture {
  ScratchDir dir{"tum"};
  std::vector<fs::path> lists = {dir.path() / "rgb.txt", dir.path() / "depth.txt"};
  fs::path groundtruth = dir.path() / "groundtruth.txt";

  TumFixture() {
    for (const char* name : {"0.png", "1.png"}) {
      WritePng(dir.path() / "rgb" / name, CV_8UC3);
      WritePng(dir.path() / "depth" / name, CV_16UC1);
    }
  }
  void Reset() const {
    WriteFile(lists[0], "# color images\n# timestamp filename\n0.000 rgb/0.png\n0.033 rgb/1.png\n");
    WriteFile(lists[1], "# depth maps\n# timestamp filename\n0.001 depth/0.png\n0.034 depth/1.png\n");
    WriteFile(groundtruth,
              "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n"
              "0.0 0 0 0 0 0 0 1\n0.02 0.05 0 0 0 0 0.0499792 0.9987503\n"
              "0.05 0.1 0 0 0 0 0.0998334 0.9950042\n");
  }
  void OpenAndLoad() const {
    DatasetOptions options;
    options.kind = DatasetKind::kTumRgbd;
    options.path = dir.path().string();
    options.sensor = SensorKind::kRgbd;
    options.tum.camera = TumCamera::kCustom;
    options.tum.custom_camera = PinholeCamera{10, 10, 4, 3, 8, 6};
    options.tum.custom_distortion = Distortion{0.01, -0.01, 0.001, 0.001, 0.0};
    LoadSomeFrames(*OpenDataset(options));
  }
  static const TumFixture& Get() {
    static const TumFixture fixture;
    return fixture;
  }
};

// Selector: rgb.txt, depth.txt.
inline Outcome TumLists(const std::string& input) {
  const TumFixture& f = TumFixture::Get();
  const auto [which, content] = Split(input, f.lists.size());
  f.Reset();
  WriteFile(f.lists[which], content);
  return Verdict([&] { f.OpenAndLoad(); });
}

inline Outcome TumGroundTruth(const std::string& input) {
  const TumFixture& f = TumFixture::Get();
  f.Reset();
  WriteFile(f.groundtruth, input);
  return Verdict([&] { f.OpenAndLoad(); });
}

// ---------------------------------------------------------------- trajectory files

// Selector byte b: format b % 3 (tum, kitti, euroc), orthonormalize_rotations
// (b / 3) % 2, allow_duplicate_timestamps (b / 6) % 2. An accepted file must
// survive write -> read with the same options: same count, same stamps.
inline Outcome TrajectoryFile(const std::string& input) {
  static const ScratchDir dir("trajectory");
  const uint8_t b = input.empty() ? 0 : static_cast<uint8_t>(input[0]);
  const TrajectoryFormat format = static_cast<TrajectoryFormat>(b % 3);
  TrajectoryReadOptions options;
  options.orthonormalize_rotations = (b / 3) % 2 == 1;
  options.allow_duplicate_timestamps = (b / 6) % 2 == 1;
  const std::string path = (dir.path() / "in.txt").string();
  WriteFile(path, input.empty() ? "" : input.substr(1));
  Trajectory trajectory;
  const Outcome outcome = Verdict([&] { trajectory = ReadTrajectory(path, format, options); });
  if (!outcome.accepted) return outcome;
  const auto pairs = AssociateByTimestamp(trajectory, trajectory, 0.01);
  if (pairs.size() != trajectory.size()) {
    throw PropertyFailure("AssociateByTimestamp of a trajectory with itself paired " +
                          std::to_string(pairs.size()) + " of " +
                          std::to_string(trajectory.size()) + " poses");
  }
  const std::string out = (dir.path() / "out.txt").string();
  WriteTrajectory(out, trajectory, format);
  Trajectory back;
  const Outcome again = Verdict([&] { back = ReadTrajectory(out, format, options); });
  if (!again.accepted) throw PropertyFailure("written trajectory does not read back: " + again.error);
  if (back.size() != trajectory.size()) throw PropertyFailure("written trajectory changed length");
  for (size_t i = 0; i < back.size(); ++i) {
    const double t = trajectory[i].timestamp, u = back[i].timestamp;
    if (!(std::abs(t - u) <= 1e-9 * std::max(1.0, std::abs(t)))) {
      throw PropertyFailure("written trajectory changed timestamp " + std::to_string(i));
    }
  }
  return outcome;
}

// ---------------------------------------------------------------- configs

// `rsslam run` configs, includes resolved in an empty folder. An accepted
// config's effective YAML must parse back to the same config.
inline Outcome ExperimentConfigText(const std::string& input) {
  static const ScratchDir dir("config");
  const std::string base = dir.path().string();
  ExperimentConfig config;
  const Outcome outcome =
      Verdict([&] { config = ParseExperimentConfig(input, "fuzz.yaml", base); });
  if (!outcome.accepted) return outcome;
  const std::string yaml = ExperimentConfigToYaml(config);
  ExperimentConfig back;
  const Outcome again = Verdict([&] { back = ParseExperimentConfig(yaml, "effective.yaml", base); });
  if (!again.accepted) throw PropertyFailure("effective config does not parse: " + again.error);
  if (!SameConfig(config, back)) throw PropertyFailure("effective config parses differently");
  return outcome;
}

// World files of the simulator. An accepted world must be valid.
inline Outcome WorldFile(const std::string& input) {
  SimulationOptions options;
  const Outcome outcome = Verdict([&] { options = ParseSimulationOptions(input, "fuzz.yaml"); });
  std::string why;
  if (outcome.accepted && !options.IsValid(&why)) {
    throw PropertyFailure("accepted world is not valid: " + why);
  }
  return outcome;
}

// JSON (manifest.json, metrics.json). An accepted document must dump and
// parse back to an equal value.
inline Outcome JsonText(const std::string& input) {
  Json value;
  const Outcome outcome = Verdict([&] { value = ParseJson(input, "fuzz.json"); });
  if (!outcome.accepted) return outcome;
  Json back;
  const Outcome again = Verdict([&] { back = ParseJson(value.Dump(-1), "dump.json"); });
  if (!again.accepted) throw PropertyFailure("dumped JSON does not parse: " + again.error);
  if (back != value) throw PropertyFailure("dumped JSON parses to a different value");
  return outcome;
}

// ---------------------------------------------------------------- vocabulary files

// The file checksum of vocabulary_io.cc (FNV-1a 64 over the header up to
// the checksum field, then the payload as 64-bit words, then its tail), so
// that inputs can reach the checks behind it.
inline uint64_t VocabularyChecksum(const std::string& file) {
  constexpr size_t kHeader = 64, kChecksumAt = 56;
  uint64_t h = 0xcbf29ce484222325ull;
  auto bytes = [&h](const char* p, size_t n) {
    for (size_t i = 0; i < n; ++i) {
      h ^= static_cast<unsigned char>(p[i]);
      h *= 0x100000001b3ull;
    }
  };
  bytes(file.data(), kChecksumAt);
  const char* payload = file.data() + kHeader;
  const size_t n = file.size() - kHeader;
  for (size_t i = 0; i < n / 8; ++i) {
    uint64_t w;
    std::memcpy(&w, payload + 8 * i, 8);
    h ^= w;
    h *= 0x100000001b3ull;
  }
  bytes(payload + 8 * (n / 8), n % 8);
  return h;
}

// Selector bit 0: write the right checksum into the header first (else the
// file is taken as it is). An accepted tree must quantise descriptors to
// one of its words.
inline Outcome VocabularyFile(const std::string& input) {
  static const ScratchDir dir("vocabulary");
  const auto [repair, content] = Split(input, 2);
  std::string file = content;
  if (repair && file.size() >= 64) {
    const uint64_t checksum = VocabularyChecksum(file);
    std::memcpy(&file[56], &checksum, 8);
  }
  const std::string path = (dir.path() / "vocabulary.bin").string();
  WriteFile(path, file);
  std::optional<Vocabulary> vocabulary;
  const Outcome outcome = Verdict([&] { vocabulary.emplace(Vocabulary::Load(path)); });
  if (!outcome.accepted) return outcome;
  std::vector<uint64_t> descriptor(RowBytes(vocabulary->type()) / 8, 0);
  for (const uint64_t fill : {uint64_t(0), ~uint64_t(0)}) {
    std::fill(descriptor.begin(), descriptor.end(), fill);
    if (vocabulary->Quantize(descriptor.data()) >= vocabulary->num_words()) {
      throw PropertyFailure("Quantize gave a word outside the vocabulary");
    }
  }
  return outcome;
}

// A k = 2, L = 2 tree over random descriptors of `type`, as the bytes
// Vocabulary::Save writes (the seeds of the vocabulary target).
inline std::string TinyVocabularyFile(DescriptorType type) {
  static const ScratchDir dir("vocabulary_seed");
  std::mt19937_64 rng(1);
  std::vector<DescriptorSet> images;
  for (int i = 0; i < 3; ++i) {
    DescriptorSet set(type);
    for (int r = 0; r < 8; ++r) {
      std::vector<uint64_t> row(RowBytes(type) / 8);
      if (type == DescriptorType::kBinary256) {
        for (uint64_t& w : row) w = rng();
      } else {
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        std::vector<float> values(RowBytes(type) / 4);
        for (float& v : values) v = u(rng);
        std::memcpy(row.data(), values.data(), RowBytes(type));
      }
      set.AppendRow(row.data());
    }
    images.push_back(set);
  }
  VocabularyOptions options;
  options.k = 2;
  options.L = 2;
  options.num_threads = 1;
  const fs::path path = dir.path() / "tiny.voc";
  Vocabulary::Train(images, options).Save(path.string());
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// ---------------------------------------------------------------- registry

struct Target {
  const char* name;  // folder under tests/fuzz/corpus and tests/fuzz/regressions
  Outcome (*run)(const std::string& input);
};

inline const std::vector<Target>& Targets() {
  static const std::vector<Target> targets = {
      {"kitti_calib", KittiCalib},
      {"kitti_times", KittiTimes},
      {"kitti_poses", KittiPoses},
      {"euroc_csv", EurocCsv},
      {"euroc_sensor_yaml", EurocSensorYaml},
      {"tum_lists", TumLists},
      {"tum_groundtruth", TumGroundTruth},
      {"trajectory", TrajectoryFile},
      {"experiment_config", ExperimentConfigText},
      {"world", WorldFile},
      {"json", JsonText},
      {"vocabulary", VocabularyFile},
  };
  return targets;
}

}  // namespace rsslam::fuzz
