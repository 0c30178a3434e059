// `rsslam bench proposals`: FastSLAM on the simulator's erratic trajectory
// (feature level) with every proposal, over 10 seeds and two outlier ratios
// (issue 5, "What it must show"): ATE in % of the path length (stereo after
// SE(3), mono after Sim(3) alignment), and multi- against single-hypothesis
// RANSAC proposals, paired by seed; the RANSAC proposals also with
// map_update (their mixture updated by each particle's landmarks).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "command.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"
#include "rsslam/proposals/proposal_factory.h"

namespace rsslam::app {
namespace {

struct RunResult {
  double ate_percent = 0;  // ATE rmse / path length, %
  double path = 0;         // m
  int degenerate = 0;      // frames the proposal reported degenerate
  double ms_per_frame = 0;
};

RunResult RunErratic(ProposalType type, bool map_update, SensorKind sensor, double outlier_ratio,
                     uint64_t seed, int frames, int particles) {
  TrajectoryOptions traj;
  traj.profile = TrajectoryProfile::kErratic;
  traj.rate_hz = 20.0;
  traj.duration_s = (frames - 1) / traj.rate_hz + 0.5;
  traj.speed = 1.5;
  traj.jerk = 1.0;
  traj.seed = seed;
  const ContinuousTrajectory curve(traj);
  Trajectory truth = curve.Sample();
  truth.resize(frames);
  FeatureSimOptions fo;
  fo.sensor = sensor;
  fo.num_points = 6000;
  fo.max_depth = 15.0;
  fo.max_features_per_frame = 150;
  fo.outlier_ratio = outlier_ratio;
  fo.seed = seed + 1000;
  const FeatureSimulator sim(fo, truth);
  ImuOptions io;
  io.seed = seed + 2000;
  const ImuSimulator imu(io, curve);
  SensorModel model;
  model.kind = sensor;
  model.camera = fo.camera;
  model.baseline = fo.baseline;
  model.min_depth = fo.min_depth;
  model.max_depth = fo.max_depth;
  ProposalOptions po;
  po.imu.gravity_w = imu.gravity_w();
  po.ransac.map_update = map_update;
  FastSlamOptions so;
  so.num_particles = particles;
  so.num_threads = 2;
  so.seed = seed;
  FastSlam slam(so, model, std::shared_ptr<Proposal>(CreateProposal(type, po)));
  slam.Initialize(truth[0].T_w_c);
  std::vector<SE3> estimate, reference;
  RunResult r;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) {
    FrameMeasurements m = sim.Frame(i);
    if (i > 0) m.imu = imu.Between(truth[i - 1].timestamp, truth[i].timestamp);
    const StepSummary s = slam.Step(m);
    estimate.push_back(s.T_w_c_mean);
    reference.push_back(truth[i].T_w_c);
    if (i > 0) r.path += (truth[i].T_w_c.translation() - truth[i - 1].T_w_c.translation()).norm();
  }
  r.ms_per_frame = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / frames;
  const AteResult ate = ComputeAte(reference, estimate, sensor == SensorKind::kMono ? Alignment::kSim3 : Alignment::kSE3);
  r.ate_percent = ate.success ? 100.0 * ate.stats.rmse / r.path : NAN;
  return r;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}
double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::vector<std::string> Run(bool quick) {
  const int seeds = quick ? 2 : 10;
  const int frames = quick ? 80 : 150;
  const int particles = 50;
  const std::vector<double> outliers = quick ? std::vector<double>{0.5} : std::vector<double>{0.1, 0.5};
  struct Config {
    SensorKind sensor;
    ProposalType type;
    bool map_update = false;
    std::string Label() const { return std::string(ToString(type)) + (map_update ? "+map" : ""); }
  };
  const std::vector<Config> configs = {
      {SensorKind::kStereo, ProposalType::kConstantVelocity},
      {SensorKind::kStereo, ProposalType::kFastSlam2},
      {SensorKind::kStereo, ProposalType::kImu},
      {SensorKind::kStereo, ProposalType::kP3PMap},
      {SensorKind::kStereo, ProposalType::kRsStereo3pt},
      {SensorKind::kStereo, ProposalType::kRsStereo3ptSingle},
      {SensorKind::kStereo, ProposalType::kRsStereo3pt, true},
      {SensorKind::kStereo, ProposalType::kRsStereo3ptSingle, true},
      {SensorKind::kMono, ProposalType::kConstantVelocity},
      {SensorKind::kMono, ProposalType::kRsMono5pt},
      {SensorKind::kMono, ProposalType::kRsMono5ptSingle},
      {SensorKind::kMono, ProposalType::kRsMono5pt, true},
      {SensorKind::kMono, ProposalType::kRsMono5ptSingle, true},
  };
  std::printf("proposals: erratic trajectory (jerk 1, 1.5 m/s, 20 Hz), %d frames, %d particles, "
              "%d seeds; ATE rmse in %% of path (stereo SE(3), mono Sim(3)); +map: map_update\n",
              frames, particles, seeds);
  std::printf("%-7s %-24s %8s %9s %9s %9s %9s %9s\n", "sensor", "proposal", "outliers", "mean%",
              "median%", "max%", "path_m", "ms/frame");
  std::vector<std::string> rows;
  // ate[(sensor, type, map_update, outliers)][seed]
  std::map<std::tuple<int, int, bool, double>, std::vector<double>> ate;
  for (double eps : outliers) {
    for (const Config& c : configs) {
      std::vector<double> a, ms;
      double path = 0;
      for (int s = 1; s <= seeds; ++s) {
        const RunResult r =
            RunErratic(c.type, c.map_update, c.sensor, eps, static_cast<uint64_t>(s), frames, particles);
        a.push_back(r.ate_percent);
        ms.push_back(r.ms_per_frame);
        path += r.path / seeds;
        std::ostringstream json;
        json << "{\"sensor\": \"" << ToString(c.sensor) << "\", \"proposal\": \"" << ToString(c.type)
             << "\", \"map_update\": " << (c.map_update ? "true" : "false") << ", \"outlier_ratio\": " << eps << ", \"seed\": " << s << ", \"frames\": " << frames
             << ", \"particles\": " << particles << ", \"ate_percent\": " << r.ate_percent
             << ", \"path_m\": " << r.path << ", \"ms_per_frame\": " << r.ms_per_frame << "}";
        rows.push_back(json.str());
      }
      ate[{static_cast<int>(c.sensor), static_cast<int>(c.type), c.map_update, eps}] = a;
      std::printf("%-7s %-24s %8.2f %9.3f %9.3f %9.3f %9.1f %9.1f\n", ToString(c.sensor), c.Label().c_str(),
                  eps, Mean(a), Median(a), *std::max_element(a.begin(), a.end()), path, Mean(ms));
      std::fflush(stdout);
    }
  }
  // Multi against single hypothesis, paired by seed.
  std::printf("\nmulti vs single hypothesis (paired by seed): seeds where multi has the lower ATE\n");
  const std::pair<SensorKind, std::pair<ProposalType, ProposalType>> pairs[] = {
      {SensorKind::kStereo, {ProposalType::kRsStereo3pt, ProposalType::kRsStereo3ptSingle}},
      {SensorKind::kMono, {ProposalType::kRsMono5pt, ProposalType::kRsMono5ptSingle}}};
  for (bool map_update : {false, true}) {
    for (double eps : outliers) {
      for (const auto& [sensor, p] : pairs) {
        const auto& m = ate[{static_cast<int>(sensor), static_cast<int>(p.first), map_update, eps}];
        const auto& s = ate[{static_cast<int>(sensor), static_cast<int>(p.second), map_update, eps}];
        int wins = 0;
        for (size_t k = 0; k < m.size(); ++k) wins += m[k] < s[k];
        const std::string label = std::string(ToString(p.first)) + (map_update ? "+map" : "");
        std::printf("%-7s %-24s outliers %.2f: multi %.3f%% vs single %.3f%% (mean), multi better on %d of %zu\n",
                    ToString(sensor), label.c_str(), eps, Mean(m), Mean(s), wins, m.size());
      }
    }
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"proposals", "FastSLAM ATE per proposal on the erratic simulated trajectory, 10 seeds", Run});

}  // namespace
}  // namespace rsslam::app
