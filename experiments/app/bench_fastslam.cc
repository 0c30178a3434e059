// `rsslam bench fastslam`: FastSLAM step time and map memory against the
// number of particles N and of landmarks M, with 200 observations a step
// (issue 4). The M landmarks form a prior map all particles share; each
// step observes a window of 200 of them that slides by 20 ids, so
// particles diverge only along the paths they update (landmark_map.h).
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <unistd.h>

#include "command.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/run_outputs.h"

namespace rsslam::app {
namespace {

// Keeps the camera where it is, with small Gaussian noise (a stand-in for
// odometry: the benchmark measures the filter, not a proposal).
class JitterProposal : public Proposal {
 public:
  std::string name() const override { return "jitter"; }
  void Prepare(const ProposalContext&) override {}
  PoseSample Sample(const ParticleView& view, CounterRng& rng) const override {
    Vector6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = (k < 3 ? 0.002 : 0.0005) * rng.Normal();
    PoseSample s;
    s.T_w_c = view.particle->T_w_c * SE3::Exp(xi);
    return s;
  }
};

struct Row {
  int particles = 0;
  int landmarks = 0;
  double ms_per_step = 0;
  size_t unique_nodes = 0, unique_values = 0;
  double map_mb = 0, rss_mb = 0, peak_rss_mb = 0;
};

Row RunOne(int n, int m, int steps, int threads) {
  constexpr int kObservations = 200, kSlide = 20;
  SensorModel sensor;
  sensor.kind = SensorKind::kStereo;
  sensor.camera = PinholeCamera{500.0, 500.0, 319.5, 239.5, 640, 480};
  sensor.baseline = 0.12;
  // M landmarks 4-8 m in front of the camera, spread over the image.
  CounterRng world(1, 0, 0, RngStream::kTest);
  std::vector<Eigen::Vector3d> points(m);
  LandmarkMap prior;
  for (int k = 0; k < m; ++k) {
    const double z = 4.0 + 4.0 * world.Uniform();
    points[k] = Eigen::Vector3d((world.Uniform() - 0.5) * z * 1.1, (world.Uniform() - 0.5) * z * 0.8, z);
    Landmark l = MakeXyzLandmark(SE3(), points[k], 0.01 * Eigen::Matrix3d::Identity());
    l.num_observed = l.num_predicted = 1;
    prior.Set(k, std::move(l));
  }
  FastSlamOptions options;
  options.num_particles = n;
  options.num_threads = threads;
  FastSlam slam(options, sensor, std::make_shared<JitterProposal>());
  slam.Initialize(SE3(), prior);
  CounterRng noise(2, 0, 0, RngStream::kTest);
  auto frame_at = [&](int s) {
    FrameMeasurements f;
    f.frame_index = s;
    f.timestamp = 0.05 * s;
    f.sensor = SensorKind::kStereo;
    for (int j = 0; j < kObservations; ++j) {
      const int id = (s * kSlide + j) % m;
      Feature feat;
      feat.track_id = id;
      const Eigen::Vector3d z = sensor.ProjectPoint(points[id]);
      feat.uv = Eigen::Vector2d(z.x() + noise.Normal(), z.z() + noise.Normal());
      feat.u_right = z.y() + noise.Normal();
      f.features.push_back(feat);
    }
    return f;
  };
  const int warmup = 3;
  for (int s = 0; s < warmup; ++s) slam.Step(frame_at(s));
  const auto t0 = std::chrono::steady_clock::now();
  for (int s = warmup; s < warmup + steps; ++s) slam.Step(frame_at(s));
  const auto t1 = std::chrono::steady_clock::now();
  Row row;
  row.particles = n;
  row.landmarks = m;
  row.ms_per_step = std::chrono::duration<double, std::milli>(t1 - t0).count() / steps;
  const auto mem = slam.MapMemory();
  row.unique_nodes = mem.unique_nodes;
  row.unique_values = mem.unique_values;
  row.map_mb = mem.bytes / (1024.0 * 1024.0);
  row.rss_mb = CurrentRssMb();
  row.peak_rss_mb = PeakRssMb();
  return row;
}

std::vector<std::string> Run(bool quick) {
  std::vector<int> ns = {10, 100, 1000}, ms = {1000, 10000, 100000};
  int steps = 10;
  if (quick) {
    ns = {10, 100};
    ms = {1000, 100000};
    steps = 4;
  }
  const int threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::printf("fastslam: stereo, 200 observations/step, %d timed steps, %d threads\n", steps, threads);
  std::printf("%6s %8s %12s %12s %12s %10s %10s %10s\n", "N", "M", "ms/step", "nodes", "values",
              "map MB", "RSS MB", "peak MB");
  std::vector<std::string> rows;
  for (int n : ns) {
    for (int m : ms) {
      const Row r = RunOne(n, m, steps, threads);
      std::printf("%6d %8d %12.3f %12zu %12zu %10.1f %10.1f %10.1f\n", r.particles, r.landmarks,
                  r.ms_per_step, r.unique_nodes, r.unique_values, r.map_mb, r.rss_mb, r.peak_rss_mb);
      std::fflush(stdout);
      std::ostringstream json;
      json << "{\"particles\": " << r.particles << ", \"landmarks\": " << r.landmarks
           << ", \"observations\": 200, \"threads\": " << threads << ", \"ms_per_step\": " << r.ms_per_step
           << ", \"unique_nodes\": " << r.unique_nodes << ", \"unique_values\": " << r.unique_values
           << ", \"map_mb\": " << r.map_mb << ", \"rss_mb\": " << r.rss_mb
           << ", \"peak_rss_mb\": " << r.peak_rss_mb << "}";
      rows.push_back(json.str());
    }
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"fastslam", "FastSLAM step time and map memory vs particles N and landmarks M", Run});

}  // namespace
}  // namespace rsslam::app
