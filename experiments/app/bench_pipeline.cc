// `rsslam bench pipeline`: frames per second of `rsslam run`, end to end
// (images read or rendered, frontend, FastSLAM, outputs), for issue 10's
// targets of 30 fps: rs_stereo_3pt with 100 particles on KITTI 01 and 06
// (1241x376), and rs_mono_5pt with 100 particles at 640x480 (the demo's
// rendered street). FastSLAM on 2 threads; the frontend runs one frame ahead
// of it (frame_source.h). Repetitions are interleaved and the median is
// reported, since a shared machine's speed drifts over minutes. The CPU time
// a frame (user + system, all threads, over the frames: metrics.json
// cpu_ms_per_frame, without the start-up such as the simulated world's
// textures) moves less with the machine's load than the wall time, so it is
// the number to compare two builds by; 30 fps on 2 cores needs at most 66 ms
// of it.
// Data: $RSSLAM_SHARED_DATA, else ../shared/data; the street's world file
// from experiments/worlds/ (run from the repository root, like the README).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/hamming.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/runner.h"

namespace rsslam::app {
namespace {

namespace fs = std::filesystem;

struct Case {
  std::string name;
  std::string config;  // YAML
  bool target = true;  // issue 10's 30 fps is asked of it (100 particles, the paper's proposal)
};

double Metric(const Json& metrics, const std::string& path) {
  const Json* j = metrics.FindPath(path);
  return j && j->is_number() ? j->AsNumber() : -1;
}

std::vector<Case> Cases() {
  const fs::path kitti = BenchSharedData("kitti_odometry/") / "kitti_odometry";
  const fs::path world = "experiments/worlds/street_erratic.yaml";
  if (!fs::is_regular_file(world))
    throw InputError(world.string(), 0, "world file not found (run from the repository root)");
  // The proposal with 100 particles, or with map_update and 10 (as accurate
  // on KITTI: README, proposal distributions).
  auto with = [&](std::string text, const std::string& proposal, bool map_update = false) {
    return text + "estimator: {kind: fastslam, proposal: " + proposal +
           ", fastslam: {num_particles: " + (map_update ? "10" : "100") + ", num_threads: 2}" +
           (map_update ? ", proposals: {ransac: {map_update: true}}" : "") +
           "}\noutput: {progress: false, map_ply: false}\n";
  };
  std::vector<Case> cases;
  // kitti_base.yaml's dataset, without the calibration pass (it runs before
  // the run's clock starts, but would double the benchmark's time).
  auto kitti_dataset = [&](const std::string& seq) {
    return "dataset: {kind: kitti, path: " + kitti.string() + ", sequence: \"" + seq +
           "\", sensor: stereo}\n";
  };
  for (const std::string seq : {"01", "06"})
    cases.push_back({"kitti_" + seq + " stereo rs_stereo_3pt", with(kitti_dataset(seq), "rs_stereo_3pt")});
  // demo_street_mono.yaml at 100 particles: 640x480, 500 ORB features.
  const std::string street = "dataset: {kind: sim, path: " + world.string() +
                             ", sensor: mono}\nfrontend: {features: {num_features: 500}}\nseeds: {filter: 1}\n";
  cases.push_back({"street_640x480 mono rs_mono_5pt", with(street, "rs_mono_5pt")});
  cases.push_back({"kitti_01 stereo, map_update, N=10", with(kitti_dataset("01"), "rs_stereo_3pt", true), false});
  cases.push_back({"street mono, map_update, N=10", with(street, "rs_mono_5pt", true), false});
  return cases;
}

std::vector<std::string> Run(bool quick) {
  const std::vector<Case> cases = Cases();
  const int reps = quick ? 1 : 3;
  const fs::path tmp = fs::temp_directory_path() / ("rsslam_bench_pipeline_" + std::to_string(getpid()));
  std::printf("pipeline: rsslam run end to end, 100 particles (N=10: with map_update), FastSLAM on "
              "2 threads, %d interleaved run(s) a case, medians; Hamming kernel %s\n",
              reps, ToString(HammingKernelInUse()));
  std::vector<std::vector<double>> fps(cases.size()), ms(cases.size()), cpu(cases.size());
  std::vector<size_t> frames(cases.size(), 0);
  for (int rep = 0; rep < reps; ++rep) {
    for (size_t c = 0; c < cases.size(); ++c) {
      RunOptions options;
      options.out_dir = (tmp / ("case" + std::to_string(c) + "_" + std::to_string(rep))).string();
      options.handle_signals = false;
      const ExperimentConfig config = ParseExperimentConfig(cases[c].config, cases[c].name);
      const RunResult r = RunExperiment(config, options);
      if (r.status != RunStatus::kFinished)
        throw std::runtime_error("bench pipeline: " + cases[c].name + " did not finish");
      fps[c].push_back(Metric(r.metrics, "fps"));
      ms[c].push_back(Metric(r.metrics, "ms_per_frame.median"));
      frames[c] = r.frames;
      cpu[c].push_back(Metric(r.metrics, "cpu_ms_per_frame"));
    }
  }
  std::error_code ignored;
  fs::remove_all(tmp, ignored);
  std::printf("%-34s %7s %9s %10s %11s %12s %s\n", "case", "frames", "fps", "ms/frame",
              "fps range", "CPU ms/frame", "target 30 fps");
  std::vector<std::string> rows;
  for (size_t c = 0; c < cases.size(); ++c) {
    const auto [lo, hi] = std::minmax_element(fps[c].begin(), fps[c].end());
    const double f = BenchMedian(fps[c]);
    std::printf("%-34s %7zu %9.1f %10.1f %5.1f-%-5.1f %12.1f %s\n", cases[c].name.c_str(),
                frames[c], f, BenchMedian(ms[c]), *lo, *hi, BenchMedian(cpu[c]),
                !cases[c].target ? "(not asked)" : f >= 30 ? "met" : "not met");
    std::ostringstream json;
    json << "{\"case\": \"" << cases[c].name << "\", \"frames\": " << frames[c]
         << ", \"runs\": " << reps << ", \"fps_median\": " << f << ", \"fps_min\": " << *lo
         << ", \"fps_max\": " << *hi << ", \"ms_per_frame_median\": " << BenchMedian(ms[c])
         << ", \"cpu_ms_per_frame_median\": " << BenchMedian(cpu[c]) << "}";
    rows.push_back(json.str());
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"pipeline", "rsslam run end to end: fps of rs_stereo_3pt (KITTI) and rs_mono_5pt (640x480)",
     Run});

}  // namespace
}  // namespace rsslam::app
