// Loop closure inside FastSLAM (experiments/fastslam_loop_closure.h): the
// loop proposal's alignment with a particle's old landmarks, the config's
// checks, and a rendered room flown twice around, with and without.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "rsslam/core/errors.h"
#include "rsslam/core/rng.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/fastslam_loop_closure.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/runner.h"
#include "rsslam/experiments/vocabulary_training.h"
#include "rsslam/frontends/features.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/vocab/vocabulary.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::rsslam::testing::WriteText;
using ::testing::HasSubstr;

// The inner proposal of these tests: always the same pose, so a fallback to
// it is visible.
class FixedProposal : public Proposal {
 public:
  explicit FixedProposal(const SE3& T) : T_(T) {}
  std::string name() const override { return "fixed"; }
  void Prepare(const ProposalContext&) override {}
  PoseSample Sample(const ParticleView&, CounterRng&) const override { return {T_, 0, {}, {}}; }

 private:
  SE3 T_;
};

struct Scene {
  Particle particle;
  FrameMeasurements frame;
  std::vector<std::pair<int64_t, int64_t>> anchors;  // (track, landmark)
  SE3 T_w_c_true;
};

StereoRig Rig() {
  StereoRig rig;
  rig.left.fx = rig.left.fy = 225;
  rig.left.cx = 159.5;
  rig.left.cy = 119.5;
  rig.left.width = 320;
  rig.left.height = 240;
  rig.baseline = 0.11;
  return rig;
}

// `n` old landmarks around the camera, seen again by tracks 1000 + i as
// stereo measurements with `noise_px` of pixel noise; landmark 0 is
// `outlier_m` off; depth_scale moves the points that much further out.
Scene MakeScene(int n, double noise_px, double outlier_m, double depth_scale = 1.0) {
  Scene s;
  s.T_w_c_true = SE3::Exp((Vector6d() << 0.3, -0.2, 0.1, 0.05, -0.1, 0.2).finished());
  const StereoRig rig = Rig();
  CounterRng rng(7, 0, 0, RngStream::kProposal);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p_c = depth_scale * Eigen::Vector3d(rng.Uniform() * 2 - 1,
                                                              rng.Uniform() * 1.5 - 0.75,
                                                              1 + 2 * rng.Uniform());
    Landmark l;
    l.x = s.T_w_c_true * p_c;
    if (i == 0) l.x.x() += outlier_m;
    s.particle.map.Set(i, l);
    const Eigen::Vector3d z = rig.Project(p_c) + noise_px * rng.NormalVector<3>();
    Feature f;
    f.track_id = 1000 + i;
    f.uv = {z.x(), z.z()};
    f.u_right = z.y();
    f.p_c = rig.Triangulate(z);
    s.frame.features.push_back(f);
    s.anchors.emplace_back(1000 + i, i);
  }
  return s;
}

ProposalContext ContextFor(const FrameMeasurements& frame) {
  ProposalContext c;
  c.frame = &frame;
  c.previous_frame = &frame;
  c.dt = 0.1;
  return c;
}

TEST(LoopClosureMode, NamesRoundTripAndUnknownListsThem) {
  for (LoopClosureMode m :
       {LoopClosureMode::kOff, LoopClosureMode::kReassociate, LoopClosureMode::kRelocalise})
    EXPECT_EQ(LoopClosureModeFromString(ToString(m)), m);
  try {
    LoopClosureModeFromString("on");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("off, reassociate, relocalise"));
  }
  FastSlamLoopClosureOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.min_aligned = 2;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("min_aligned"));
}

TEST(LoopClosureProposal, SamplesTheAlignmentWithTheParticlesOldLandmarks) {
  const SE3 elsewhere = SE3::Exp((Vector6d() << 5, 5, 5, 0, 0, 0).finished());
  Scene s = MakeScene(40, 0.5, /*outlier_m=*/1.5);
  LoopClosureProposal proposal(std::make_shared<FixedProposal>(elsewhere), Rig(), {});
  proposal.SetAnchors(s.anchors);
  proposal.Prepare(ContextFor(s.frame));
  const ParticleView view{0, &s.particle};
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double max_angle = 0;
  const int draws = 200;
  for (int k = 0; k < draws; ++k) {
    CounterRng rng(3, 1, k, RngStream::kProposal);
    const PoseSample p = proposal.Sample(view, rng);
    mean += p.T_w_c.translation() / draws;
    max_angle = std::max(max_angle, RotationAngle(s.T_w_c_true.rotation().transpose() *
                                                  p.T_w_c.rotation()));
    EXPECT_TRUE(std::isfinite(p.log_q));
    ASSERT_TRUE(p.velocity.has_value());  // the particle's own, not the jump
    EXPECT_EQ(*p.velocity, s.particle.velocity);
  }
  // The 1.5 m outlier is no inlier; 0.5 px on 39 points 1-3 m away leaves mm.
  EXPECT_LT((mean - s.T_w_c_true.translation()).norm(), 0.01);
  EXPECT_LT(max_angle, 0.02);

  // The next frame, without anchors, is the inner proposal's.
  proposal.Prepare(ContextFor(s.frame));
  CounterRng rng(3, 2, 0, RngStream::kProposal);
  EXPECT_LT((proposal.Sample(view, rng).T_w_c.translation() - elsewhere.translation()).norm(),
            1e-12);
}

TEST(LoopClosureProposal, TooFewUsableAnchorsFallBackToTheInnerProposal) {
  const SE3 elsewhere = SE3::Exp((Vector6d() << 5, 5, 5, 0, 0, 0).finished());
  Scene s = MakeScene(7, 0.0, 0.0);  // min_aligned is 8
  LoopClosureProposal proposal(std::make_shared<FixedProposal>(elsewhere), Rig(), {});
  proposal.SetAnchors(s.anchors);
  proposal.Prepare(ContextFor(s.frame));
  CounterRng rng(3, 1, 0, RngStream::kProposal);
  EXPECT_LT((proposal.Sample({0, &s.particle}, rng).T_w_c.translation() - elsewhere.translation())
                .norm(),
            1e-12);
  // Landmarks the particle no longer has do not count either.
  Scene t = MakeScene(12, 0.0, 0.0);
  for (int i = 0; i < 6; ++i) t.particle.map.Erase(i);
  proposal.SetAnchors(t.anchors);
  proposal.Prepare(ContextFor(t.frame));
  EXPECT_LT((proposal.Sample({0, &t.particle}, rng).T_w_c.translation() - elsewhere.translation())
                .norm(),
            1e-12);
}

// An imprecise alignment (10 anchors 10-30 m away from an 11 cm baseline: a
// position std of decimetres) is not sampled from; the same anchors at 1-3 m
// are.
TEST(LoopClosureProposal, AnImpreciseAlignmentLeavesThePoseToTheInnerProposal) {
  const SE3 elsewhere = SE3::Exp((Vector6d() << 5, 5, 5, 0, 0, 0).finished());
  FastSlamLoopClosureOptions o;
  for (const double depth_scale : {10.0, 1.0}) {
    Scene s = MakeScene(10, 0.3, 0.0, depth_scale);
    LoopClosureProposal proposal(std::make_shared<FixedProposal>(elsewhere), Rig(), o);
    proposal.SetAnchors(s.anchors);
    proposal.Prepare(ContextFor(s.frame));
    CounterRng rng(3, 1, 0, RngStream::kProposal);
    const double from_elsewhere =
        (proposal.Sample({0, &s.particle}, rng).T_w_c.translation() - elsewhere.translation()).norm();
    if (depth_scale > 1) EXPECT_LT(from_elsewhere, 1e-12);
    else EXPECT_GT(from_elsewhere, 1.0);
  }
  // The far alignment itself succeeds: without the gate it is sampled.
  FastSlamLoopClosureOptions ungated = o;
  ungated.max_std_m = 100;
  Scene far = MakeScene(10, 0.3, 0.0, 10.0);
  LoopClosureProposal proposal(std::make_shared<FixedProposal>(elsewhere), Rig(), ungated);
  proposal.SetAnchors(far.anchors);
  proposal.Prepare(ContextFor(far.frame));
  CounterRng rng(3, 1, 0, RngStream::kProposal);
  EXPECT_GT((proposal.Sample({0, &far.particle}, rng).T_w_c.translation() - elsewhere.translation()).norm(),
            1.0);
  o.max_std_m = 0.001;  // below min_std_m
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("max_std_m"));
}

// ---------------------------------------------------------------- config

InputError ConfigError(const std::string& text) {
  try {
    ParseExperimentConfig(text, "run.yaml");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return InputError("", 0, "");
}

TEST(LoopClosureConfig, ModeNeedsAVocabularyImagesAndFastSlam) {
  const std::string sim = "dataset: {kind: sim, path: w.yaml, sensor: stereo}\n";
  EXPECT_THAT(ConfigError(sim + "estimator: {loop_closure: {mode: relocalise}}\n").what(),
              HasSubstr("loop_closure.vocabulary"));
  EXPECT_THAT(ConfigError("dataset: {kind: sim, path: w.yaml, sensor: stereo, sim: {render: "
                          "false}}\nestimator: {loop_closure: {mode: reassociate, vocabulary: "
                          "v.voc}}\n")
                  .what(),
              HasSubstr("render: true"));
  EXPECT_THAT(ConfigError("dataset: {kind: sim, path: w.yaml, sensor: rgbd}\nestimator: {kind: "
                          "rgbd_graph, loop_closure: {mode: relocalise, vocabulary: v.voc}}\n")
                  .what(),
              HasSubstr("rgbd_graph has its own loop detection"));
  EXPECT_THAT(ConfigError(sim + "estimator: {loop_closure: {mode: on}}\n").what(),
              HasSubstr("off, reassociate, relocalise"));
  const ExperimentConfig ok = ParseExperimentConfig(
      sim + "estimator: {loop_closure: {mode: relocalise, vocabulary: v.voc}}\n", "run.yaml");
  EXPECT_EQ(ok.estimator.loop_closure.options.mode, LoopClosureMode::kRelocalise);
}

// ------------------------------------------------------- rendered loop run

// experiments/worlds/room_loop_fastslam.yaml at 5 Hz: two laps, 136 frames.
std::string RoomWorld(int seed, double rate) {
  return "seed: " + std::to_string(seed) +
         "\ncamera: {fx: 225, fy: 225, cx: 159.5, cy: 119.5, width: 320, height: 240, rate: " +
         std::to_string(rate) +
         "}\nstereo: {baseline: 0.11}\nimage_noise: {sigma: 1.0}\n"
         "preset: {name: room, size: [8, 6, 3], objects: 14, texture: {kind: mixed, scale: 0.4}}\n"
         "trajectory: {profile: loop, duration: 27, radius: 1.7, speed: 0.8, start: [0, -1.7, "
         "1.4], start_yaw_deg: 0}\n";
}

// A vocabulary from another room (seed 1000), as the experiment does.
void TrainRoomVocabulary(const fs::path& world, const fs::path& out) {
  FeatureOptions fo;
  fo.num_features = 500;
  VocabularyOptions vo;
  vo.k = 10;
  vo.L = 3;
  TrainOnSimulation(Simulation(ParseSimulationOptions(ReadText(world), world.string())), fo, 2, vo)
      .Save(out.string());
}

struct LoopRun {
  double ate = 0, end_error = 0;
  int detections = 0, false_detections = 0, closures = 0;
  double max_pose_error_m = 0;  // of the verified stereo geometry against the truth
};

LoopRun RunRoom(const fs::path& dir, const std::string& mode) {
  const std::string config =
      "dataset: {kind: sim, path: " + (dir / "room.yaml").string() +
      ", sensor: stereo}\nfrontend: {features: {num_features: 500}}\n"
      "estimator: {proposal: rs_stereo_3pt, fastslam: {num_particles: 30}, loop_closure: {mode: " +
      mode + ", vocabulary: " + (dir / "room.voc").string() +
      "}}\nseeds: {filter: 1}\noutput: {progress: false}\n";
  RunOptions options;
  options.out_dir = (dir / mode).string();
  options.handle_signals = false;
  const RunResult r = RunExperiment(ParseExperimentConfig(config, "run.yaml"), options);
  EXPECT_EQ(r.status, RunStatus::kFinished);
  LoopRun out;
  const Json metrics = ReadJsonFile((dir / mode / "metrics.json").string());
  out.ate = metrics.FindPath("ate_se3.rmse")->AsNumber();
  const auto lines = Lines(ReadText(dir / mode / "steps.csv"));
  std::vector<std::string> header;
  std::stringstream h(lines.at(0));
  for (std::string c; std::getline(h, c, ',');) header.push_back(c);
  auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int error = column("position_error"), status = column("loop_status"),
            distance = column("loop_true_distance_m"), angle = column("loop_true_angle_deg"),
            pose_m = column("loop_pose_error_m"), closed = column("loop_closed");
  for (size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> cells;
    std::stringstream row(lines[i]);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
    out.end_error = std::stod(cells.at(error));
    if (status < 0 || cells.at(status) != "detected") continue;
    ++out.detections;
    // A false loop is one at another place: the two views do not overlap
    // (the 320x240 camera sees 70 degrees; the room's walls are 2-4 m away).
    if (!(std::stod(cells.at(distance)) <= 1.5 && std::stod(cells.at(angle)) <= 45))
      ++out.false_detections;
    out.max_pose_error_m = std::max(out.max_pose_error_m, std::stod(cells.at(pose_m)));
    out.closures += cells.at(closed) == "1";
  }
  return out;
}

TEST(FastSlamLoopClosureRun, ARenderedSecondLapClosesOnTheFirstAndEndsNearTheTruth) {
  TempDir tmp;
  WriteText(tmp.path() / "vocab_room.yaml", RoomWorld(1000, 2));
  TrainRoomVocabulary(tmp.path() / "vocab_room.yaml", tmp.path() / "room.voc");
  WriteText(tmp.path() / "room.yaml", RoomWorld(11, 5));
  const LoopRun off = RunRoom(tmp.path(), "off");
  const LoopRun on = RunRoom(tmp.path(), "relocalise");
  std::cout << "[loop numbers] off: ATE " << off.ate << " end error " << off.end_error
            << "; relocalise: ATE " << on.ate << " end error " << on.end_error << ", "
            << on.detections << " detections (" << on.false_detections << " false), "
            << on.closures << " closures, largest stereo geometry error " << on.max_pose_error_m
            << " m\n";
  EXPECT_EQ(off.detections, 0);
  EXPECT_GT(on.closures, 10);
  EXPECT_EQ(on.false_detections, 0);  // precision 100%
  // Back at the start the old map is the least drifted: the closure pulls
  // the end pose onto it (measured 0.047 against 0.31 m). The whole run's
  // ATE drops less (0.052 against 0.078 m): the second lap inherits the
  // first lap's drift where it relocalises; fastslam_loop.sweep.yaml
  // compares 10 rooms. The run is repeatable, so the small margin is no
  // flake.
  EXPECT_LT(on.end_error, 0.5 * off.end_error);
  EXPECT_LT(on.ate, off.ate);
}

}  // namespace
}  // namespace rsslam
