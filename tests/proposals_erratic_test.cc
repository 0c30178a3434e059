// Issue 5, "What it must show", at feature level: on the simulator's erratic
// trajectory FastSLAM with the constant-velocity proposal loses track while
// rs_stereo_3pt keeps the ATE under 1% of the path and rs_mono_5pt under 3%
// after Sim(3) alignment. The 10-seed table (and multi against single
// hypothesis at a high outlier ratio) is `rsslam bench proposals`.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <memory>

#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"
#include "rsslam/proposals/proposal_factory.h"

namespace rsslam {
namespace {

struct RunResult {
  double ate_percent = 0;
  double path = 0;
  int degenerate = 0;
};

RunResult RunErratic(ProposalType type, SensorKind sensor, double outlier_ratio, uint64_t seed,
                     int frames, int particles) {
  TrajectoryOptions traj;
  traj.profile = TrajectoryProfile::kErratic;
  traj.rate_hz = 20.0;
  traj.duration_s = (frames - 1) / traj.rate_hz + 0.5;
  traj.speed = 1.5;
  traj.jerk = 1.0;
  traj.seed = seed;
  Trajectory truth = ContinuousTrajectory(traj).Sample();
  truth.resize(frames);
  FeatureSimOptions fo;
  fo.sensor = sensor;
  fo.num_points = 6000;
  fo.max_depth = 15.0;
  fo.max_features_per_frame = 150;
  fo.outlier_ratio = outlier_ratio;
  fo.seed = seed + 1000;
  const FeatureSimulator sim(fo, truth);
  SensorModel model;
  model.kind = sensor;
  model.camera = fo.camera;
  model.baseline = fo.baseline;
  model.min_depth = fo.min_depth;
  model.max_depth = fo.max_depth;
  FastSlamOptions so;
  so.num_particles = particles;
  so.num_threads = 2;
  so.seed = seed;
  FastSlam slam(so, model, std::shared_ptr<Proposal>(CreateProposal(type, ProposalOptions())));
  slam.Initialize(truth[0].T_w_c);
  std::vector<SE3> estimate, reference;
  RunResult r;
  for (int i = 0; i < frames; ++i) {
    const StepSummary s = slam.Step(sim.Frame(i));
    estimate.push_back(s.T_w_c_mean);
    reference.push_back(truth[i].T_w_c);
    if (i > 0) r.path += (truth[i].T_w_c.translation() - truth[i - 1].T_w_c.translation()).norm();
  }
  const AteResult ate =
      ComputeAte(reference, estimate, sensor == SensorKind::kMono ? Alignment::kSim3 : Alignment::kSE3);
  EXPECT_TRUE(ate.success);
  r.ate_percent = 100.0 * ate.stats.rmse / r.path;
  std::cout << ToString(sensor) << " " << ToString(type) << " outliers " << outlier_ratio << " seed "
            << seed << ": ATE " << r.ate_percent << "% of " << r.path << " m\n";
  return r;
}

constexpr int kFrames = 150;
constexpr int kParticles = 50;

TEST(ErraticTrajectory, StereoRansacKeepsTrackWhereConstantVelocityLosesIt) {
  const RunResult rs = RunErratic(ProposalType::kRsStereo3pt, SensorKind::kStereo, 0.1, 1, kFrames, kParticles);
  const RunResult cv = RunErratic(ProposalType::kConstantVelocity, SensorKind::kStereo, 0.1, 1, kFrames, kParticles);
  EXPECT_LT(rs.ate_percent, 1.0);
  EXPECT_GT(cv.ate_percent, 3.0 * rs.ate_percent) << "constant velocity should lose track";
}

TEST(ErraticTrajectory, MonoRansacUnderThreePercentAfterSim3) {
  const RunResult rs = RunErratic(ProposalType::kRsMono5pt, SensorKind::kMono, 0.1, 1, kFrames, kParticles);
  const RunResult cv = RunErratic(ProposalType::kConstantVelocity, SensorKind::kMono, 0.1, 1, kFrames, kParticles);
  EXPECT_LT(rs.ate_percent, 3.0);
  EXPECT_GT(cv.ate_percent, rs.ate_percent);
}

}  // namespace
}  // namespace rsslam
