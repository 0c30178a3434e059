#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>

#include "noisy_odometry_proposal.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"
#include "rsslam/proposals/motion_proposals.h"

namespace rsslam {
namespace {

using rsslam::testing::NoisyOdometryProposal;

struct Scenario {
  Trajectory truth;
  std::unique_ptr<FeatureSimulator> sim;
  SensorModel sensor;
};

Scenario MakeScenario(SensorKind kind, int frames, double outlier_ratio, int max_features,
                      uint64_t seed, OutlierKind outlier_kind = OutlierKind::kMismatch) {
  TrajectoryOptions traj;
  traj.profile = TrajectoryProfile::kSmooth;
  traj.rate_hz = 20.0;
  traj.duration_s = (frames - 1) / traj.rate_hz;
  traj.speed = 1.5;
  traj.seed = seed;
  Scenario s;
  s.truth = ContinuousTrajectory(traj).Sample();
  s.truth.resize(frames);
  FeatureSimOptions fo;
  fo.sensor = kind;
  fo.num_points = 6000;
  fo.layout = PointLayout::kFrustum;
  fo.max_depth = 15.0;
  fo.max_features_per_frame = max_features;
  fo.outlier_ratio = outlier_ratio;
  fo.outlier_kind = outlier_kind;
  fo.pixel_sigma = 1.0;
  fo.seed = seed + 100;
  s.sim = std::make_unique<FeatureSimulator>(fo, s.truth);
  s.sensor.kind = kind;
  s.sensor.camera = fo.camera;
  if (kind == SensorKind::kStereo) s.sensor.baseline = fo.baseline;
  s.sensor.min_depth = fo.min_depth;
  s.sensor.max_depth = fo.max_depth;
  return s;
}

Scenario MakeStereoScenario(int frames, double outlier_ratio, int max_features, uint64_t seed) {
  return MakeScenario(SensorKind::kStereo, frames, outlier_ratio, max_features, seed);
}

double PathLength(const Trajectory& t) {
  double L = 0;
  for (size_t i = 1; i < t.size(); ++i) L += (t[i].T_w_c.translation() - t[i - 1].T_w_c.translation()).norm();
  return L;
}

TEST(FastSlamOptions, DefaultsAreValidAndBadValuesAreNamed) {
  FastSlamOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.num_particles = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("num_particles"), std::string::npos);
  o = FastSlamOptions();
  o.resampling.ess_threshold = 2;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(WeightingFromString("importance"), Weighting::kImportance);
  EXPECT_THROW(WeightingFromString("bogus"), std::invalid_argument);
}

// The acceptance test of issue 4: stereo FastSLAM with a noisy-odometry
// proposal over 500 simulated frames.
TEST(FastSlam, StereoTracks500FramesWithinOnePercentAte) {
  const int frames = 500;
  Scenario sc = MakeStereoScenario(frames, 0.0, 120, 1);
  const double sigma_t = 0.01, sigma_r = 0.002;  // per frame: ~13% of the motion
  FastSlamOptions options;
  options.num_particles = 50;
  options.num_threads = 2;
  options.seed = 42;
  auto proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, sigma_t, sigma_r);
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  std::vector<SE3> estimate, reference;
  int resampled = 0;
  double ess_sum = 0;
  for (int i = 0; i < frames; ++i) {
    const StepSummary s = slam.Step(sc.sim->Frame(i), sc.truth[i].T_w_c);
    estimate.push_back(s.T_w_c_mean);
    reference.push_back(sc.truth[i].T_w_c);
    resampled += s.resampled;
    ess_sum += s.ess_ratio;
  }
  const double path = PathLength(sc.truth);
  const AteResult ate = ComputeAte(reference, estimate, Alignment::kSE3);
  ASSERT_TRUE(ate.success);
  std::cout << "[fastslam numbers] FastSLAM 1.0, noisy odometry: path " << path << " m, ATE rmse "
            << ate.stats.rmse << " m (" << 100 * ate.stats.rmse / path << "%), mean ESS/N "
            << ess_sum / frames << ", resampled " << resampled << " of " << frames
            << " frames, landmarks " << slam.BestMap().size() << "\n";
  EXPECT_LT(ate.stats.rmse, 0.01 * path);
  // The proposal is ~10x wider than the likelihood of 120 stereo points, so
  // the weights degenerate (ESS/N ~ 0.02) and NEES is meaningless here; the
  // consistency checks use FastSLAM 2.0 (below).
  // The best particle's full trajectory covers every frame, in order.
  const Trajectory best = slam.BestTrajectory();
  ASSERT_EQ(best.size(), static_cast<size_t>(frames));
  for (int i = 0; i < frames; ++i) EXPECT_EQ(best[i].timestamp, sc.truth[i].timestamp);
  std::vector<SE3> best_poses;
  for (const auto& p : best) best_poses.push_back(p.T_w_c);
  EXPECT_LT(ComputeAte(reference, best_poses, Alignment::kSE3).stats.rmse, 0.01 * path);
  // Landmark covariances are still SPD after the run.
  int bad = 0;
  slam.BestMap().ForEach([&](int64_t, const Landmark& l) { bad += !IsSymmetricPositiveDefinite(l.P); });
  EXPECT_EQ(bad, 0);
  // Memory: particles share most of their maps.
  const auto mem = slam.MapMemory();
  EXPECT_LT(mem.unique_values, static_cast<size_t>(options.num_particles) * slam.BestMap().size() / 2);
}

// NEES of the weighted particle cloud against the truth: FastSLAM 2.0 (the
// noisy odometry as the motion prior, updated by the frame's measurements,
// Montemerlo et al. 2003), `importance` weights.
struct NeesRun {
  double mean_nees = 0;  // over steps 1.., a singular cloud counts as +inf
  double in_band = 0;    // fraction of steps inside the 95% band of chi-square(6)
  double mean_ess = 0;
  double ate = 0, path = 0;
};
NeesRun RunFastSlam2Nees(int frames, int particles, uint64_t seed) {
  Scenario sc = MakeStereoScenario(frames, 0.0, 120, 1);
  FastSlamOptions options;
  options.num_particles = particles;
  options.num_threads = 2;
  options.seed = seed;
  options.weighting = Weighting::kImportance;
  options.far_points_inverse_depth = true;  // XYZ: ATE 0.086 instead of 0.028 m over 500 frames
  auto proposal = std::make_shared<FastSlam2Proposal>(
      FastSlam2Options(), rsslam::testing::NoisyOdometryPrior(sc.truth, 0.01, 0.002));
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  NeesRun r;
  std::vector<SE3> estimate, reference;
  for (int i = 0; i < frames; ++i) {
    const StepSummary s = slam.Step(sc.sim->Frame(i), sc.truth[i].T_w_c);
    estimate.push_back(s.T_w_c_mean);
    reference.push_back(sc.truth[i].T_w_c);
    if (i == 0) continue;
    r.mean_nees += std::isfinite(s.nees) ? s.nees : std::numeric_limits<double>::infinity();
    r.in_band += s.nees >= 1.2373 && s.nees <= 14.449;
    r.mean_ess += s.ess_ratio;
  }
  r.mean_nees /= frames - 1;
  r.in_band /= frames - 1;
  r.mean_ess /= frames - 1;
  r.ate = ComputeAte(reference, estimate, Alignment::kSE3).stats.rmse;
  r.path = PathLength(sc.truth);
  std::cout << "[fastslam numbers] FastSLAM 2.0, " << particles << " particles, " << frames
            << " frames, seed " << seed << ": mean NEES " << r.mean_nees << " (" << 100 * r.in_band
            << "% of steps in the 95% band), mean ESS/N " << r.mean_ess << ", ATE " << r.ate
            << " m of " << r.path << " m\n";
  return r;
}

// Over the first 30 frames (1.5 m) the cloud covers the error: the mean NEES
// (over steps, then over 3 filter seeds, as Bailey et al. average over runs)
// is inside the 95% band of chi-square(6), [1.24, 14.45]. Measured: 10.1,
// 8.5, 4.7 (seeds 1-3); over 100 frames 11-21, over-confident already.
TEST(FastSlam, StereoFastSlam2NeesInsideTheChiSquareBandOver30Frames) {
  double nees = 0;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const NeesRun r = RunFastSlam2Nees(30, 100, seed);
    EXPECT_GT(r.mean_ess, 0.4) << "seed " << seed;  // no weight degeneracy
    EXPECT_LT(r.ate, 0.01 * r.path) << "seed " << seed;
    nees += r.mean_nees / 3;
  }
  EXPECT_GT(nees, 1.2373);
  EXPECT_LT(nees, 14.449);
}

// Over 500 frames the NEES grows with the number of resamplings: each
// prunes the paths, so the cloud keeps only the last few frames' spread
// while the error drifts on (Bailey, Nieto, Nebot, "Consistency of the
// FastSLAM algorithm", ICRA 2006: FastSLAM 2.0 too). More particles keep
// more of the spread. N = 3000 by default; disabled for its cost (about
// N / 2 s on 2 cores; RSSLAM_NEES_PARTICLES sets another N):
//   build/tests/fastslam_test --gtest_also_run_disabled_tests
//       --gtest_filter='*Over500Frames'
// Measured mean NEES: 830 at N = 100, 246 at 300, 41 at 1000 (all over
// the band), 8.8 at 3000 (inside; ATE 1.1 cm over 37 m, 39 min with a
// sweep beside it).
TEST(FastSlam, DISABLED_StereoNeesInsideTheChiSquareBandOver500Frames) {
  const char* env = std::getenv("RSSLAM_NEES_PARTICLES");
  const int particles = env ? std::atoi(env) : 3000;
  ASSERT_GT(particles, 0) << "RSSLAM_NEES_PARTICLES=" << env;
  const NeesRun r = RunFastSlam2Nees(500, particles, 1);
  std::cout << "N = " << particles << ": mean NEES " << r.mean_nees << ", ATE " << r.ate
            << " m over " << r.path << " m, mean ESS/N " << r.mean_ess << "\n";
  EXPECT_LT(r.ate, 0.01 * r.path);
  EXPECT_GT(r.mean_nees, 1.2373);
  EXPECT_LT(r.mean_nees, 14.449);
}

std::vector<StepSummary> RunShort(int threads, std::vector<Particle>* final_particles, Trajectory* best) {
  Scenario sc = MakeStereoScenario(40, 0.05, 80, 3);
  FastSlamOptions options;
  options.num_particles = 37;
  options.num_threads = threads;
  options.seed = 9;
  options.resampling.ess_threshold = 0.9;  // resample often: exercise it
  auto proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, 0.01, 0.003);
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  std::vector<StepSummary> out;
  for (int i = 0; i < 40; ++i) out.push_back(slam.Step(sc.sim->Frame(i), sc.truth[i].T_w_c));
  *final_particles = slam.particles();
  *best = slam.BestTrajectory();
  return out;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }
bool SameBits(const SE3& a, const SE3& b) {
  return std::memcmp(a.rotation().data(), b.rotation().data(), 9 * sizeof(double)) == 0 &&
         std::memcmp(a.translation().data(), b.translation().data(), 3 * sizeof(double)) == 0;
}

TEST(FastSlam, BitIdenticalForOneAndTwoThreads) {
  std::vector<Particle> p1, p2, p1b;
  Trajectory b1, b2, b1b;
  const auto s1 = RunShort(1, &p1, &b1);
  const auto s2 = RunShort(2, &p2, &b2);
  const auto s1b = RunShort(1, &p1b, &b1b);  // and across runs
  ASSERT_EQ(s1.size(), s2.size());
  int resampled = 0;
  for (size_t k = 0; k < s1.size(); ++k) {
    EXPECT_TRUE(SameBits(s1[k].T_w_c_mean, s2[k].T_w_c_mean)) << "step " << k;
    EXPECT_TRUE(SameBits(s1[k].T_w_c_mean, s1b[k].T_w_c_mean)) << "step " << k;
    EXPECT_TRUE(SameBits(s1[k].ess, s2[k].ess)) << "step " << k;
    EXPECT_TRUE(SameBits(s1[k].nees, s2[k].nees) || (std::isnan(s1[k].nees) && std::isnan(s2[k].nees)));
    EXPECT_EQ(s1[k].resampled, s2[k].resampled);
    EXPECT_EQ(s1[k].landmarks, s2[k].landmarks);
    resampled += s1[k].resampled;
  }
  EXPECT_GT(resampled, 0);
  ASSERT_EQ(p1.size(), p2.size());
  for (size_t i = 0; i < p1.size(); ++i) {
    EXPECT_TRUE(SameBits(p1[i].T_w_c, p2[i].T_w_c)) << "particle " << i;
    EXPECT_TRUE(SameBits(p1[i].log_weight, p2[i].log_weight)) << "particle " << i;
    const LandmarkMap m1 = ParticleLandmarks(p1[i]).ToMap(), m2 = ParticleLandmarks(p2[i]).ToMap();
    ASSERT_EQ(m1.Keys(), m2.Keys());
    m1.ForEach([&](int64_t id, const Landmark& l) {
      const Landmark* o = m2.Find(id);
      ASSERT_NE(o, nullptr);
      EXPECT_EQ(std::memcmp(l.x.data(), o->x.data(), 3 * sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(l.P.data(), o->P.data(), 9 * sizeof(double)), 0);
    });
  }
  ASSERT_EQ(b1.size(), b2.size());
  for (size_t k = 0; k < b1.size(); ++k) EXPECT_TRUE(SameBits(b1[k].T_w_c, b2[k].T_w_c));
}

// One grossly wrong measurement: with the capped likelihood every particle
// pays at most gate/2 for it and the weights stay spread; with the cap off
// (a huge gate) the outlier alone decides the weights.
// A track no particle has seen becomes a first sighting, held once for all
// particles until one needs its landmark in its map (particle.h); the filter
// must give the same bits as creating the landmark in every map at once.
// Only ids above every id so far, the prior map's included, become first
// sightings: the same frames with a prior map holding one unused landmark
// at id INT64_MAX (nothing new is ever above it) give the eager reference,
// and at id -1 the lazy run.
struct FirstSightingCase {
  SensorKind kind = SensorKind::kStereo;
  bool fastslam2 = false;        // a proposal that reads the particles' landmarks
  int active_window = 10;
  bool ids_in_first_seen_order = true;  // else the simulator's point ids (not monotonic)
  bool defer_map_writes = true;
  bool share_state_work = true;
  bool reassociate = false;  // one recent track onto an older landmark at step 15
  double ess_threshold = 0.9;
  double proposal_noise = 1;  // times the odometry proposal's 1 cm and 0.003 rad
};

struct FirstSightingRun {
  std::vector<StepSummary> steps;
  std::vector<LandmarkMap> maps;  // per particle, the unused prior landmark removed
  std::vector<std::vector<UnobservedLandmark>> lists;  // per particle, at the end
  int first_sightings_held = 0;   // by the best particle at the end
};

// Every step's estimates and counts and every particle's map (and, with
// `lists`, its unobserved list), bit for bit.
void ExpectSameBits(const FirstSightingRun& a, const FirstSightingRun& b, bool lists = false) {
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t k = 0; k < a.steps.size(); ++k) {
    const StepSummary &x = a.steps[k], &y = b.steps[k];
    EXPECT_TRUE(SameBits(x.T_w_c_mean, y.T_w_c_mean)) << "step " << k;
    EXPECT_TRUE(SameBits(x.T_w_c_best, y.T_w_c_best)) << "step " << k;
    EXPECT_TRUE(SameBits(x.ess, y.ess)) << "step " << k;
    EXPECT_EQ(x.resampled, y.resampled) << "step " << k;
    EXPECT_EQ(x.best_particle, y.best_particle) << "step " << k;
    EXPECT_EQ(x.landmarks, y.landmarks) << "step " << k;
    EXPECT_EQ(x.mean_landmarks, y.mean_landmarks) << "step " << k;
    EXPECT_EQ(x.new_landmarks, y.new_landmarks) << "step " << k;
    EXPECT_EQ(x.deleted_landmarks, y.deleted_landmarks) << "step " << k;
    EXPECT_EQ(x.associated, y.associated) << "step " << k;
    EXPECT_EQ(x.gated, y.gated) << "step " << k;
  }
  ASSERT_EQ(a.maps.size(), b.maps.size());
  for (size_t i = 0; i < a.maps.size(); ++i) {
    ASSERT_EQ(a.maps[i].Keys(), b.maps[i].Keys()) << "particle " << i;
    a.maps[i].ForEach([&](int64_t id, const Landmark& l) {
      const Landmark& o = *b.maps[i].Find(id);
      EXPECT_EQ(std::memcmp(l.x.data(), o.x.data(), 3 * sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(l.P.data(), o.P.data(), 9 * sizeof(double)), 0);
      EXPECT_EQ(l.num_observed, o.num_observed);
      EXPECT_EQ(l.num_predicted, o.num_predicted);
      EXPECT_EQ(l.first_frame, o.first_frame);
      EXPECT_EQ(l.last_observed_frame, o.last_observed_frame);
    });
  }
  if (!lists) return;
  ASSERT_EQ(a.lists.size(), b.lists.size());
  for (size_t i = 0; i < a.lists.size(); ++i) {
    ASSERT_EQ(a.lists[i].size(), b.lists[i].size()) << "particle " << i;
    for (size_t j = 0; j < a.lists[i].size(); ++j) {
      const UnobservedLandmark &x = a.lists[i][j], &y = b.lists[i][j];
      EXPECT_EQ(x.id, y.id);
      EXPECT_EQ(x.predicted_since_seen, y.predicted_since_seen) << "landmark " << x.id;
      // A landmark, a held sighting or a tombstone alike.
      EXPECT_EQ(x.landmark == nullptr, y.landmark == nullptr) << "landmark " << x.id;
      EXPECT_EQ(x.first_sighting == nullptr, y.first_sighting == nullptr) << "landmark " << x.id;
      EXPECT_EQ(std::memcmp(x.q_w.data(), y.q_w.data(), 3 * sizeof(double)), 0);
      EXPECT_TRUE(SameBits(x.w, y.w));
    }
  }
}

FirstSightingRun RunFirstSightingCase(const FirstSightingCase& c, bool eager) {
  // Fresh-track outliers: tracks seen once, most of them deleted while
  // first sightings, the rest leaving the window as one.
  Scenario sc = MakeScenario(c.kind, 30, 0.2, 80, 5, OutlierKind::kFreshTrack);
  FastSlamOptions options;
  options.num_particles = 20;
  options.num_threads = 2;
  options.seed = 4;
  options.resampling.ess_threshold = c.ess_threshold;
  options.defer_map_writes = c.defer_map_writes;
  options.share_state_work = c.share_state_work;
  options.active_window = c.active_window;
  options.far_points_inverse_depth = c.kind == SensorKind::kStereo;
  options.linearity_threshold = 0.4;  // both XYZ and inverse-depth stereo points
  std::shared_ptr<Proposal> proposal;
  if (c.fastslam2) {
    proposal = std::make_shared<FastSlam2Proposal>(
        FastSlam2Options(), rsslam::testing::NoisyOdometryPrior(sc.truth, 0.01, 0.002));
  } else {
    proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, 0.01 * c.proposal_noise,
                                                       0.003 * c.proposal_noise);
  }
  FastSlam slam(options, sc.sensor, proposal);
  const int64_t unused_id = eager ? std::numeric_limits<int64_t>::max() : -1;
  LandmarkMap prior;
  prior.Set(unused_id, Landmark());
  slam.Initialize(sc.truth[0].T_w_c, prior);
  std::unordered_map<int64_t, std::pair<int64_t, int>> ids;  // track -> (id, first frame)
  FirstSightingRun run;
  for (int i = 0; i < 30; ++i) {
    if (c.reassociate && i == 15) {
      std::vector<int64_t> landmark_ids = slam.BestMap().Keys();
      landmark_ids.erase(std::remove(landmark_ids.begin(), landmark_ids.end(), unused_id),
                         landmark_ids.end());
      EXPECT_GT(landmark_ids.size(), 2u);
      slam.Reassociate(landmark_ids.back(), landmark_ids[landmark_ids.size() / 2]);
    }
    FrameMeasurements f = sc.sim->Frame(i);
    std::vector<Feature> kept;
    for (Feature& feat : f.features) {
      const auto it =
          ids.emplace(feat.track_id, std::pair{static_cast<int64_t>(ids.size()) + 1, i}).first;
      const auto [order, first] = it->second;
      // Every 7th track hides for 6 frames after its first: deleted in view
      // as a first sighting, then seen again (and made anew).
      if (order % 7 == 0 && i > first && i <= first + 6) continue;
      // Every 5th is seen again without a right-image match (no measurement).
      if (order % 5 == 0 && i == first + 1) {
        feat.u_right = Feature::kNone;
        feat.p_c.reset();
      }
      if (c.ids_in_first_seen_order) feat.track_id = order;
      kept.push_back(feat);
    }
    f.features = std::move(kept);
    run.steps.push_back(slam.Step(f, sc.truth[i].T_w_c));
  }
  for (int i = 0; i < options.num_particles; ++i) {
    LandmarkMap map = slam.MapOf(i);
    EXPECT_TRUE(map.Erase(unused_id));
    run.maps.push_back(map);
  }
  for (const Particle& p : slam.particles())
    run.lists.push_back(p.unobserved ? *p.unobserved : std::vector<UnobservedLandmark>());
  run.first_sightings_held = slam.particles()[slam.best_particle()].num_first_sightings;
  return run;
}

TEST(FastSlam, FirstSightingsGiveTheSameBitsAsCreatingEveryLandmarkAtOnce) {
  std::vector<FirstSightingCase> cases(7);
  cases[1].fastslam2 = true;
  cases[2].kind = SensorKind::kMono;
  cases[3].active_window = 1;
  cases[4].active_window = 0;  // no unobserved list: no first sightings
  cases[5].ids_in_first_seen_order = false;
  cases[6].kind = SensorKind::kMono;
  cases[6].ids_in_first_seen_order = false;
  for (const FirstSightingCase& c : cases) {
    SCOPED_TRACE(std::string(c.kind == SensorKind::kMono ? "mono" : "stereo") +
                 (c.fastslam2 ? " fastslam2" : " odometry") + ", window " +
                 std::to_string(c.active_window) +
                 (c.ids_in_first_seen_order ? "" : ", simulator ids"));
    const FirstSightingRun lazy = RunFirstSightingCase(c, false);
    const FirstSightingRun eager = RunFirstSightingCase(c, true);
    // The comparison means something: the lazy run held first sightings,
    // the reference none, and landmarks were deleted.
    if (c.active_window > 0) {
      EXPECT_GT(lazy.first_sightings_held, 0);
    }
    EXPECT_EQ(eager.first_sightings_held, 0);
    ExpectSameBits(lazy, eager);
    int deleted = 0, resampled = 0;
    for (const StepSummary& s : lazy.steps) {
      deleted += s.deleted_landmarks;
      resampled += s.resampled;
    }
    // Deletion needs deletion_min_predicted unobserved frames in the window.
    if (c.active_window >= FastSlamOptions().deletion_min_predicted) {
      EXPECT_GT(deleted, 0);
    }
    EXPECT_GT(resampled, 0);
  }
}

// The two speed-ups that must not change results: writing the maps after
// resampling, only for the particles it keeps (defer_map_writes), and the
// per-state work shared by resampled copies (share_state_work). Each, and
// both, give the bits of neither: the steps' estimates and counts (the mean
// landmark count over all particles, counted before resampling, included),
// every map and every unobserved list.
TEST(FastSlam, DeferredWritesAndSharedStateWorkGiveTheSameBits) {
  std::vector<FirstSightingCase> cases(6);
  cases[1].fastslam2 = true;  // its proposal reads the particles' maps
  cases[2].kind = SensorKind::kMono;
  // Steps after a resampling that do not resample: a lower threshold, and a
  // proposal closer to the truth (flatter weights).
  cases[3].ess_threshold = 0.5;
  cases[3].proposal_noise = 0.03;
  cases[4].active_window = 0;  // no unobserved lists
  // Loop closure's re-association between steps (it edits every particle's
  // map and list on its own), and frames where two features share a landmark.
  cases[5].reassociate = true;
  for (FirstSightingCase c : cases) {
    SCOPED_TRACE(std::string(c.kind == SensorKind::kMono ? "mono" : "stereo") +
                 (c.fastslam2 ? " fastslam2" : " odometry") + ", window " +
                 std::to_string(c.active_window) + ", ESS threshold " +
                 std::to_string(c.ess_threshold) + (c.reassociate ? ", re-associated" : ""));
    c.defer_map_writes = c.share_state_work = false;
    const FirstSightingRun reference = RunFirstSightingCase(c, false);
    FirstSightingRun fast;
    for (const auto& [defer, share] : {std::pair{true, false}, {false, true}, {true, true}}) {
      SCOPED_TRACE(std::string(defer ? "deferred writes " : "") + (share ? "shared work" : ""));
      c.defer_map_writes = defer;
      c.share_state_work = share;
      fast = RunFirstSightingCase(c, false);
      ExpectSameBits(fast, reference, /*lists=*/true);
    }
    // Both ways of the deferred writes were taken (in the last run, both on):
    // after a resampling, steps that wrote fewer maps than particles (they
    // resampled too), and with the lower threshold steps that wrote them all
    // (they did not). The reference writes them all.
    int fewer = 0, deferred_all = 0;
    const int n = fast.steps.front().num_particles;
    for (size_t k = 1; k < fast.steps.size(); ++k) {
      EXPECT_EQ(reference.steps[k].map_writes, n) << "step " << k;
      if (!fast.steps[k - 1].resampled) {
        EXPECT_EQ(fast.steps[k].map_writes, n) << "step " << k;
      } else if (fast.steps[k].resampled) {
        // All of them when two features of one landmark made the step write
        // as it weighs.
        EXPECT_GT(fast.steps[k].map_writes, 0) << "step " << k;
        EXPECT_LE(fast.steps[k].map_writes, n) << "step " << k;
        fewer += fast.steps[k].map_writes < n;
      } else {
        EXPECT_EQ(fast.steps[k].map_writes, n) << "step " << k;
        ++deferred_all;
      }
    }
    EXPECT_GT(fewer, 0);
    if (c.ess_threshold < 0.9) {
      EXPECT_GT(deferred_all, 0);
    }
  }
}

TEST(FastSlam, RobustLikelihoodKeepsParticlesAliveWithOneHugeOutlier) {
  auto ess_after_outlier = [](double gate) {
    Scenario sc = MakeStereoScenario(12, 0.0, 40, 5);
    FastSlamOptions options;
    options.num_particles = 100;
    options.seed = 4;
    options.resampling.ess_threshold = 1.0;  // resample every frame: fresh weights each step
    options.gate_chi2_3dof = gate;
    // Jitter small against the measurement precision: weights stay even.
    auto proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, 0.0002, 0.00005);
    FastSlam slam(options, sc.sensor, proposal);
    slam.Initialize(sc.truth[0].T_w_c);
    std::vector<double> ess;
    for (int i = 0; i < 12; ++i) {
      FrameMeasurements f = sc.sim->Frame(i);
      if (i == 11) {
        // A track seen since frame 0 jumps 250 px: a gross mismatch.
        for (Feature& feat : f.features) {
          if (slam.BestMap().Contains(feat.track_id)) {
            feat.uv.x() += 250;
            feat.u_right += 250;
            break;
          }
        }
      }
      ess.push_back(slam.Step(f).ess_ratio);
    }
    return std::make_pair(ess[10], ess[11]);
  };
  const auto robust = ess_after_outlier(16.27);
  const auto fragile = ess_after_outlier(1e15);
  std::cout << "ESS/N before/after the outlier: capped " << robust.first << " / " << robust.second
            << ", uncapped " << fragile.first << " / " << fragile.second << "\n";
  EXPECT_GT(robust.second, 0.5 * robust.first);
  EXPECT_LT(fragile.second, 0.1);
  EXPECT_LT(fragile.second, 0.2 * robust.second);
}

// Stereo FastSLAM on accurate odometry after the first `frames` frames of sc.
std::unique_ptr<FastSlam> StereoSlamAfter(const Scenario& sc, int particles, int frames) {
  FastSlamOptions options;
  options.num_particles = particles;
  auto slam = std::make_unique<FastSlam>(
      options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 0.002, 0.0005));
  slam->Initialize(sc.truth[0].T_w_c);
  for (int i = 0; i < frames; ++i) slam->Step(sc.sim->Frame(i));
  return slam;
}

TEST(FastSlam, ReassociateMapsANewTrackToAnOldLandmark) {
  Scenario sc = MakeStereoScenario(6, 0.0, 60, 7);
  const auto slam = StereoSlamAfter(sc, 8, 3);
  // Frame 3: relabel one old track with a fresh id, as a tracker that lost
  // it would; first it creates a new landmark, then loop closure hands it back.
  FrameMeasurements f = sc.sim->Frame(3);
  int64_t old_id = -1;
  for (Feature& feat : f.features)
    if (slam->BestMap().Contains(feat.track_id)) {
      old_id = feat.track_id;
      feat.track_id = 1000000;
      break;
    }
  ASSERT_GE(old_id, 0);
  const int observed_before = slam->BestMap().Find(old_id)->num_observed;
  slam->Step(f);
  EXPECT_TRUE(slam->BestMap().Contains(1000000));
  slam->Reassociate(1000000, old_id);
  EXPECT_EQ(slam->LandmarkIdOf(1000000), old_id);
  for (const Particle& p : slam->particles()) EXPECT_FALSE(ParticleLandmarks(p).Contains(1000000));
  FrameMeasurements g = sc.sim->Frame(4);
  for (Feature& feat : g.features)
    if (feat.track_id == old_id) feat.track_id = 1000000;
  slam->Step(g);
  EXPECT_FALSE(slam->BestMap().Contains(1000000));
  EXPECT_GT(slam->BestMap().Find(old_id)->num_observed, observed_before);
}

// The frame's disparity_sigma is the noise of the landmark updates
// (SensorModel::Noise): a precise disparity shrinks the landmarks'
// covariances far more than the independent model's 1.4 px, and changes
// the particles' weights. The frames before are the same for both filters.
TEST(FastSlam, TheFramesDisparitySigmaIsTheStereoUpdatesNoise) {
  Scenario sc = MakeStereoScenario(6, 0.0, 60, 7);
  const auto independent = StereoSlamAfter(sc, 4, 2);
  const auto shared = StereoSlamAfter(sc, 4, 2);
  FrameMeasurements f = sc.sim->Frame(2);
  ASSERT_TRUE(std::isnan(f.disparity_sigma));  // the feature-level simulator's model
  const StepSummary a_step = independent->Step(f);
  f.disparity_sigma = 0.1;
  const StepSummary b_step = shared->Step(f);
  int compared = 0, smaller = 0, halved = 0;
  for (const Feature& feat : f.features) {
    const Landmark* a = independent->BestMap().Find(feat.track_id);
    const Landmark* b = shared->BestMap().Find(feat.track_id);
    // Updated by this frame in both (a precise disparity gates more of the
    // simulator's 1.4 px disparity errors).
    if (!a || !b || a->num_observed < 2 || a->num_observed != b->num_observed ||
        a->last_observed_frame != f.frame_index || b->last_observed_frame != f.frame_index)
      continue;
    ++compared;
    smaller += b->P.trace() < a->P.trace();
    halved += b->P.trace() < 0.5 * a->P.trace();
  }
  ASSERT_GT(compared, 10);
  EXPECT_EQ(smaller, compared);
  EXPECT_GT(halved, 0.8 * compared);
  EXPECT_NE(a_step.ess, b_step.ess);
}

// Two features updating one landmark in a frame (a loop-closure alias next to
// the old track): the second update sees the first, as one at a time.
TEST(FastSlam, TwoFeaturesOfOneLandmarkInAFrameBothUpdateIt) {
  Scenario sc = MakeStereoScenario(6, 0.0, 60, 7);
  const auto slam = StereoSlamAfter(sc, 4, 2);
  FrameMeasurements f = sc.sim->Frame(2);
  const Feature twin = f.features.front();
  ASSERT_TRUE(slam->BestMap().Contains(twin.track_id));
  const Landmark before = *slam->BestMap().Find(twin.track_id);
  f.features.push_back(twin);
  f.features.back().track_id = 2000000;
  slam->Reassociate(2000000, twin.track_id);
  slam->Step(f);
  for (const Particle& p : slam->particles()) {
    ParticleLandmarks landmarks(p);
    const Landmark* l = landmarks.Find(twin.track_id);
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->num_observed, before.num_observed + 2);
    EXPECT_EQ(l->num_predicted, before.num_predicted + 2);
  }
}

// Loop closure may hand a track a landmark that is still a first sighting:
// it enters every map then, so that two features of the next frame update
// one map entry in turn.
TEST(FastSlam, ReassociatingOntoAFirstSightingPutsItIntoEveryMap) {
  Scenario sc = MakeStereoScenario(6, 0.0, 60, 7);
  const auto slam = StereoSlamAfter(sc, 4, 2);
  // A point's track restarts at frame 2 under a new id, above every id so
  // far: a first sighting.
  FrameMeasurements f = sc.sim->Frame(2);
  Feature fresh = f.features.front();
  const int64_t point_track = fresh.track_id;
  f.features.erase(f.features.begin());
  fresh.track_id = 3000000;
  f.features.push_back(fresh);
  slam->Step(f);
  std::vector<int> held;
  for (const Particle& p : slam->particles()) {
    EXPECT_FALSE(p.map.Contains(fresh.track_id));
    EXPECT_TRUE(ParticleLandmarks(p).Contains(fresh.track_id));
    held.push_back(p.num_first_sightings);
  }
  slam->Reassociate(4000000, fresh.track_id);
  for (size_t i = 0; i < slam->particles().size(); ++i) {
    const Particle& p = slam->particles()[i];
    EXPECT_TRUE(p.map.Contains(fresh.track_id));
    EXPECT_EQ(p.num_first_sightings, held[i] - 1);
    EXPECT_EQ(ParticleLandmarks(p).size(), slam->MapOf(static_cast<int>(i)).size());
  }
  // Frame 3 sees the point twice, under both new tracks.
  FrameMeasurements g = sc.sim->Frame(3);
  const auto it = std::find_if(g.features.begin(), g.features.end(),
                               [&](const Feature& x) { return x.track_id == point_track; });
  ASSERT_NE(it, g.features.end());
  Feature seen = *it;
  g.features.erase(it);
  seen.track_id = 3000000;
  g.features.push_back(seen);
  seen.track_id = 4000000;
  g.features.push_back(seen);
  slam->Step(g);
  for (const Particle& p : slam->particles()) {
    const Landmark* l = p.map.Find(fresh.track_id);
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->num_observed, 3);
  }
}

TEST(FastSlam, LandmarksNeverObservedAgainWhileInViewAreDeleted) {
  // Mismatch outliers are gated; a landmark whose track stops while it stays
  // in view loses its observation ratio and is removed.
  Scenario sc = MakeStereoScenario(30, 0.0, 100, 11);
  FastSlamOptions options;
  options.num_particles = 4;
  options.deletion_min_predicted = 5;
  auto proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, 0.001, 0.0002);
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  slam.Step(sc.sim->Frame(0));
  const std::vector<int64_t> first = slam.BestMap().Keys();
  ASSERT_GT(first.size(), 10u);
  const int64_t dropped = first[first.size() / 2];
  int deleted = 0;
  for (int i = 1; i < 30; ++i) {
    FrameMeasurements f = sc.sim->Frame(i);
    f.features.erase(std::remove_if(f.features.begin(), f.features.end(),
                                    [&](const Feature& x) { return x.track_id == dropped; }),
                     f.features.end());
    deleted += slam.Step(f).deleted_landmarks;
  }
  EXPECT_GT(deleted, 0);
  // Whether it was predicted in view depends on the path; when it was, it is gone.
  const bool visible_in_last = [&] {
    for (int64_t id : sc.sim->VisiblePoints(29)) if (id == dropped) return true;
    return false;
  }();
  if (visible_in_last) {
    EXPECT_FALSE(slam.BestMap().Contains(dropped));
  }
}

// The observation-ratio counts of a landmark whose track pauses while in
// view: each unobserved frame inside the active window counts once, also when
// the track comes back as two features (a loop-closure alias) and when the
// pause outlasts the window.
TEST(FastSlam, FramesInViewButUnobservedCountOnceEachInsideTheWindow) {
  Scenario sc = MakeStereoScenario(12, 0.0, 400, 13);
  FastSlamOptions options;
  options.num_particles = 5;
  options.active_window = 3;
  options.deletion_min_predicted = 1000;  // count, never delete
  FastSlam slam(options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 0.001, 0.0002));
  slam.Initialize(sc.truth[0].T_w_c);
  // A track near the image centre, seen in every frame.
  int64_t id = -1;
  double best = std::numeric_limits<double>::infinity();
  const Eigen::Vector2d centre(sc.sensor.camera.cx, sc.sensor.camera.cy);
  std::vector<std::vector<int64_t>> visible;
  for (int i = 1; i < 12; ++i) {
    visible.push_back(sc.sim->VisiblePoints(i));
    std::sort(visible.back().begin(), visible.back().end());
  }
  for (const Feature& f : sc.sim->Frame(0).features) {
    bool everywhere = true;
    for (const auto& v : visible)
      everywhere = everywhere && std::binary_search(v.begin(), v.end(), f.track_id);
    const double d = (f.uv - centre).norm();
    if (everywhere && f.p_c && f.p_c->z() > 3 && f.p_c->z() < 10 && d < best) {
      best = d;
      id = f.track_id;
    }
  }
  ASSERT_GE(id, 0);
  const int64_t alias = 5000000;
  slam.Reassociate(alias, id);
  // Seen in 0, 1; paused in 2-4; seen twice in 5; paused in 6-9 (9 is past
  // the window); seen in 10 and 11.
  for (int i = 0; i < 12; ++i) {
    FrameMeasurements f = sc.sim->Frame(i);
    const auto it = std::find_if(f.features.begin(), f.features.end(),
                                 [&](const Feature& x) { return x.track_id == id; });
    ASSERT_NE(it, f.features.end()) << "frame " << i;
    if (i == 5) {
      f.features.push_back(*it);
      f.features.back().track_id = alias;
    } else if ((i >= 2 && i <= 4) || (i >= 6 && i <= 9)) {
      f.features.erase(it);
    }
    slam.Step(f);
  }
  // Predicted: 2 (frames 0, 1) + 3 (2-4) + 2 (5) + 3 (6-8) + 2 (10, 11).
  // Observed: 0, 1, twice in 5, 10, 11.
  for (const Particle& p : slam.particles()) {
    ParticleLandmarks landmarks(p);
    const Landmark* l = landmarks.Find(id);
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->num_predicted, 12);
    EXPECT_EQ(l->num_observed, 6);
  }
}

// A proposal that declares every frame degenerate, to check that the filter
// passes the proposal's word on to the step summary.
class DegenerateOdometryProposal : public NoisyOdometryProposal {
 public:
  using NoisyOdometryProposal::NoisyOdometryProposal;
  ProposalStats stats() const override {
    ProposalStats s;
    s.degeneracy = "standstill";
    return s;
  }
};

TEST(FastSlam, StepSummaryCarriesTheProposalsDegeneracy) {
  Scenario sc = MakeStereoScenario(5, 0.0, 100, 7);
  FastSlamOptions options;
  options.num_particles = 5;
  options.num_threads = 1;
  FastSlam normal(options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 0.01, 0.002));
  FastSlam degenerate(options, sc.sensor,
                      std::make_shared<DegenerateOdometryProposal>(sc.truth, 0.01, 0.002));
  normal.Initialize(sc.truth[0].T_w_c);
  degenerate.Initialize(sc.truth[0].T_w_c);
  for (int i = 0; i < 5; ++i) {
    const StepSummary a = normal.Step(sc.sim->Frame(i), sc.truth[i].T_w_c);
    const StepSummary b = degenerate.Step(sc.sim->Frame(i), sc.truth[i].T_w_c);
    if (i == 0) continue;  // the first frame defines the world: no proposal
    EXPECT_EQ(a.degeneracy, "") << i;
    EXPECT_EQ(b.degeneracy, "standstill") << i;
  }
}

// Noisy odometry that holds the frames of `held` steps (Proposal::HoldsFrame)
// and records which earlier frame each Prepare was paired with.
class HoldingOdometryProposal : public NoisyOdometryProposal {
 public:
  HoldingOdometryProposal(Trajectory truth, std::vector<int> held)
      : NoisyOdometryProposal(std::move(truth), 0.01, 0.002), held_(std::move(held)) {}
  void Prepare(const ProposalContext& context) override {
    NoisyOdometryProposal::Prepare(context);
    holds_ = std::find(held_.begin(), held_.end(), context.step) != held_.end();
    paired_with.push_back(context.previous_frame->frame_index);
    dts.push_back(context.dt);
  }
  ProposalStats stats() const override {
    ProposalStats s;
    if (holds_) s.degeneracy = "initialising";
    return s;
  }
  bool HoldsFrame() const override { return holds_; }
  std::vector<int> paired_with;  // per Prepare
  std::vector<double> dts;

 private:
  std::vector<int> held_;
  bool holds_ = false;
};

// A held frame changes nothing but the paths: every particle, weight and map
// stays, the best particle and the mean pose are the last ones again, and the
// next frame is paired with the frame before the hold (the monocular
// initialisation's reference). Resampling on every step, so that the weights
// are all equal when the hold starts.
TEST(FastSlam, AHeldFrameKeepsTheFilterAndItsPreviousFrame) {
  Scenario sc = MakeScenario(SensorKind::kMono, 6, 0.0, 100, 12);
  FastSlamOptions options;
  options.num_particles = 6;
  options.num_threads = 1;
  options.resampling.ess_threshold = 1.0;
  options.seed = 2;
  auto proposal = std::make_shared<HoldingOdometryProposal>(sc.truth, std::vector<int>{2, 3});
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  std::vector<StepSummary> steps;
  std::vector<Particle> before_hold, after_hold;
  for (int i = 0; i < 6; ++i) {
    if (i == 2) before_hold = slam.particles();
    if (i == 4) after_hold = slam.particles();
    steps.push_back(slam.Step(sc.sim->Frame(i), sc.truth[i].T_w_c));
  }
  EXPECT_EQ(proposal->paired_with, (std::vector<int>{0, 1, 1, 1, 4}));
  const double frame_dt = sc.truth[1].timestamp - sc.truth[0].timestamp;
  EXPECT_NEAR(proposal->dts[3], 3 * frame_dt, 1e-9) << "frame 4 spans the hold";
  ASSERT_TRUE(steps[1].resampled);
  // Equal weights would make particle 0 the best: the seed makes it another.
  ASSERT_NE(steps[2].best_particle, 0) << "the test needs a best particle other than the first";
  for (int i : {2, 3}) {
    EXPECT_EQ(steps[i].degeneracy, "initialising");
    EXPECT_FALSE(steps[i].resampled) << i;
    EXPECT_TRUE(SameBits(steps[i].T_w_c_mean, steps[1].T_w_c_mean)) << i;
    EXPECT_EQ(steps[i].best_particle, steps[2].best_particle) << i;  // steps[1]'s is before resampling
    EXPECT_TRUE(SameBits(steps[i].T_w_c_best, steps[1].T_w_c_best)) << i;
    EXPECT_EQ(steps[i].landmarks, steps[1].landmarks) << i;
    EXPECT_EQ(steps[i].associated, 0) << i;
  }
  EXPECT_GT(steps[4].associated, 0);
  // The particles left the hold as they entered it (their paths aside).
  ASSERT_EQ(before_hold.size(), after_hold.size());
  for (size_t i = 0; i < after_hold.size(); ++i) {
    EXPECT_TRUE(SameBits(before_hold[i].T_w_c, after_hold[i].T_w_c)) << i;
    EXPECT_TRUE(SameBits(before_hold[i].log_weight, after_hold[i].log_weight)) << i;
    EXPECT_EQ(before_hold[i].velocity, after_hold[i].velocity) << i;
    EXPECT_EQ(before_hold[i].map.root().get(), after_hold[i].map.root().get()) << i;
  }
  const Trajectory path = slam.BestTrajectory();
  ASSERT_EQ(path.size(), 6u) << "a pose for every frame";
  EXPECT_TRUE(SameBits(path[2].T_w_c, path[1].T_w_c));
  EXPECT_TRUE(SameBits(path[3].T_w_c, path[1].T_w_c));
  EXPECT_LT((path[5].T_w_c.translation() - sc.truth[5].T_w_c.translation()).norm(), 0.1);
}

// Noisy odometry with per-state work (Proposal::PrepareParticle): counts
// its calls and checks that every Sample gets the work done for its own
// particle's state.
class StateDensityProposal : public NoisyOdometryProposal {
 public:
  explicit StateDensityProposal(Trajectory truth) : NoisyOdometryProposal(std::move(truth), 0.01, 0.002) {}
  struct PoseDensity : ParticleDensity {
    SE3 T_w_c;
    Vector6d velocity;
    const void* map_root = nullptr;
    const Particle* prepared_for = nullptr;  // not read: another thread steps it
  };
  std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& view) const override {
    ++prepared;
    auto d = std::make_shared<PoseDensity>();
    d->T_w_c = view.particle->T_w_c;
    d->velocity = view.particle->velocity;
    d->map_root = view.particle->map.root().get();
    d->prepared_for = view.particle;
    return d;
  }
  PoseSample Sample(const ParticleView& view, CounterRng& rng) const override {
    const auto* d = dynamic_cast<const PoseDensity*>(view.density);
    if (!d) {
      ++without_density;
    } else {
      if (!SameBits(d->T_w_c, view.particle->T_w_c) || d->velocity != view.particle->velocity ||
          d->map_root != view.particle->map.root().get())
        ++wrong_density;
      if (d->prepared_for != view.particle) ++shared;
    }
    return NoisyOdometryProposal::Sample(view, rng);
  }
  mutable std::atomic<int> prepared{0}, without_density{0}, wrong_density{0}, shared{0};
};

// Resampled copies of one particle share their state until the next step
// moves them: the proposal's per-state work runs once for each distinct
// state, and every particle draws with its own state's.
TEST(FastSlam, ProposalWorkRunsOncePerDistinctParticleState) {
  Scenario sc = MakeStereoScenario(6, 0.0, 80, 3);
  FastSlamOptions options;
  options.num_particles = 40;
  options.num_threads = 2;
  options.resampling.ess_threshold = 1.0;  // resample on every step
  auto proposal = std::make_shared<StateDensityProposal>(sc.truth);
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  int total_distinct = 0;
  bool reassociated = false;
  for (int i = 0; i < 6; ++i) {
    if (i == 4) {
      // Loop closure's re-association edits every map on its own: copies
      // keep their path and pose but not their map root.
      const std::vector<int64_t> ids = slam.BestMap().Keys();
      ASSERT_FALSE(ids.empty());
      slam.Reassociate(ids.front(), ids.back());
      reassociated = true;
    }
    // Distinct states before the step: by pose bits, which copies share and
    // a noisy step makes unique, and map roots.
    std::vector<const Particle*> distinct;
    for (const Particle& p : slam.particles())
      if (std::none_of(distinct.begin(), distinct.end(), [&](const Particle* q) {
            return SameBits(q->T_w_c, p.T_w_c) && q->map.root() == p.map.root();
          }))
        distinct.push_back(&p);
    const int before = proposal->prepared;
    const StepSummary s = slam.Step(sc.sim->Frame(i), sc.truth[i].T_w_c);
    if (i == 0) continue;  // the first frame draws nothing
    ASSERT_TRUE(s.resampled) << i;
    EXPECT_EQ(proposal->prepared - before, static_cast<int>(distinct.size())) << i;
    total_distinct += static_cast<int>(distinct.size());
  }
  EXPECT_TRUE(reassociated);
  EXPECT_EQ(proposal->without_density, 0);
  EXPECT_EQ(proposal->wrong_density, 0);
  // Steps 2-5 start from resampled copies: fewer states than particles.
  EXPECT_LT(total_distinct, 5 * options.num_particles);
  EXPECT_EQ(proposal->shared, 5 * options.num_particles - total_distinct);
}

// With far_points_inverse_depth, stereo landmarks start in XYZ or inverse
// depth by the linearity index of their first measurement; without, in XYZ.
TEST(FastSlam, FarStereoPointsStartInInverseDepth) {
  Scenario sc = MakeStereoScenario(40, 0.0, 200, 4);
  FastSlamOptions options;
  options.num_particles = 3;
  {
    FastSlam xyz_only(options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 0.01, 0.002));
    xyz_only.Initialize(sc.truth[0].T_w_c);
    xyz_only.Step(sc.sim->Frame(0));
    ASSERT_GT(xyz_only.BestMap().size(), 0u);
    xyz_only.BestMap().ForEach([](int64_t, const Landmark& l) { EXPECT_EQ(l.kind, LandmarkKind::kXyz); });
  }
  options.far_points_inverse_depth = true;
  // Civera's 10% puts every point past ~1 m (12 cm baseline) in inverse
  // depth; at 40% points nearer than ~4 m start in XYZ: both kinds occur.
  options.linearity_threshold = 0.4;
  FastSlam slam(options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 0.01, 0.002));
  slam.Initialize(sc.truth[0].T_w_c);
  const FrameMeasurements frame = sc.sim->Frame(0);
  slam.Step(frame);
  int xyz = 0, inverse_depth = 0;
  const LandmarkMap map = slam.BestMap();  // a copy: Find's pointers live as long
  for (const Feature& f : frame.features) {
    const Landmark* l = map.Find(f.track_id);
    ASSERT_NE(l, nullptr);
    ASSERT_TRUE(f.p_c.has_value());
    const bool far = LinearityIndexOfPoint(*f.p_c, f.cov_p_c) >= options.linearity_threshold;
    EXPECT_EQ(l->kind, far ? LandmarkKind::kInverseDepth : LandmarkKind::kXyz);
    EXPECT_LT((l->PointWorld() - sc.truth[0].T_w_c * *f.p_c).norm(), 1e-9);
    (far ? inverse_depth : xyz) += 1;
  }
  std::cout << "[fastslam numbers] first frame: " << xyz << " XYZ, " << inverse_depth
            << " inverse-depth landmarks\n";
  EXPECT_GT(inverse_depth, 0);
  EXPECT_GT(xyz, 0);
}

// The depth of a monocular landmark after its second view (frames 0 and 4,
// true motion): measurement_models.h UpdateInverseDepthAtSecondView against
// one EKF step at the prior depth (iterated_first_update false).
double MedianSecondViewDepthError(bool iterated) {
  Scenario sc = MakeScenario(SensorKind::kMono, 5, 0.0, 300, 9);
  FastSlamOptions options;
  options.num_particles = 1;
  options.iterated_first_update = iterated;
  FastSlam slam(options, sc.sensor, std::make_shared<NoisyOdometryProposal>(sc.truth, 1e-6, 1e-7));
  slam.Initialize(sc.truth[0].T_w_c);
  slam.Step(sc.sim->Frame(0));
  slam.Step(sc.sim->Frame(4));
  const LandmarkMap map = slam.BestMap();
  std::vector<double> errors;
  const Eigen::Vector3d anchor = sc.truth[0].T_w_c.translation();
  map.ForEach([&](int64_t id, const Landmark& l) {
    if (l.num_observed < 2 || id >= static_cast<int64_t>(sc.sim->points_w().size())) return;
    const Eigen::Vector3d& p = sc.sim->points_w()[static_cast<size_t>(id)];
    // Points within 4 m: the 30 cm baseline gives them parallax.
    if ((p - anchor).norm() > 4.0) return;
    errors.push_back((l.PointWorld() - p).norm() / (p - anchor).norm());
  });
  EXPECT_GT(errors.size(), 20u);
  std::sort(errors.begin(), errors.end());
  return errors.empty() ? 1.0 : errors[errors.size() / 2];
}

TEST(FastSlam, MonocularSecondViewSetsNearDepths) {
  const double iterated = MedianSecondViewDepthError(true);
  const double one_step = MedianSecondViewDepthError(false);
  std::cout << "[fastslam numbers] mono, median relative depth error of points within 4 m after "
               "the second view: iterated "
            << iterated << ", one EKF step " << one_step << "\n";
  EXPECT_LT(iterated, 0.1);
  EXPECT_GT(one_step, 2 * iterated);
}

// Particle 0 steps the true motion, every other one `stretch` times the
// true translation (the same epipolar geometry) and the true rotation turned
// by `yaw_rad` about the camera's y axis (another one).
class StretchedStepProposal : public Proposal {
 public:
  StretchedStepProposal(Trajectory truth, double stretch, double yaw_rad = 0)
      : truth_(std::move(truth)), stretch_(stretch), yaw_(yaw_rad) {}
  std::string name() const override { return "stretched_step"; }
  void Prepare(const ProposalContext& context) override {
    const SE3& a = truth_.at(static_cast<size_t>(context.previous_frame->frame_index)).T_w_c;
    const SE3& b = truth_.at(static_cast<size_t>(context.frame->frame_index)).T_w_c;
    T_prev_cur_ = a.Inverse() * b;
  }
  PoseSample Sample(const ParticleView& view, CounterRng&) const override {
    PoseSample sample;
    const double s = view.index == 0 ? 1.0 : stretch_;
    const Eigen::Matrix3d yaw =
        Eigen::AngleAxisd(view.index == 0 ? 0.0 : yaw_, Eigen::Vector3d::UnitY()).toRotationMatrix();
    sample.T_w_c = view.particle->T_w_c * SE3(T_prev_cur_.rotation() * yaw, s * T_prev_cur_.translation());
    return sample;
  }

 private:
  Trajectory truth_;
  double stretch_, yaw_;
  SE3 T_prev_cur_;
};

// Monocular second views weigh a particle by the epipolar distance alone:
// a step 1.5 times too long along the true direction explains them as well
// as the true one (the points' depths are what the second view measures),
// so the two particles keep equal weights. With the iterated update's 2-dof
// statistics the prior depth (rho0 +- sigma_rho, a setting) picks one.
// A turn of 0.3 deg (2.6 px at the 500 px focal length) moves every epipolar line:
// that the epipolar weight does see.
double EssOfTwoStepLengths(bool epipolar, double yaw_rad = 0) {
  Scenario sc = MakeScenario(SensorKind::kMono, 5, 0.0, 300, 9);
  FastSlamOptions options;
  options.num_particles = 2;
  options.epipolar_second_view = epipolar;
  FastSlam slam(options, sc.sensor, std::make_shared<StretchedStepProposal>(sc.truth, 1.5, yaw_rad));
  slam.Initialize(sc.truth[0].T_w_c);
  slam.Step(sc.sim->Frame(0));
  return slam.Step(sc.sim->Frame(4)).ess;
}

TEST(FastSlam, MonocularSecondViewsDoNotWeighTheStepLength) {
  const double epipolar = EssOfTwoStepLengths(true), full = EssOfTwoStepLengths(false);
  std::cout << "[fastslam numbers] mono second views, true step against 1.5 times it: ESS of 2 "
            << epipolar << " (epipolar distance), " << full << " (2-dof with the prior depth)\n";
  EXPECT_GT(epipolar, 1.9);
  EXPECT_LT(full, 1.5);
  const double turned = EssOfTwoStepLengths(true, 0.3 * M_PI / 180.0);
  std::cout << "[fastslam numbers] the long step turned by 0.3 deg as well: ESS " << turned << "\n";
  EXPECT_LT(turned, 1.1);
}

TEST(FastSlam, WritesTheBestMapAsPly) {
  Scenario sc = MakeStereoScenario(3, 0.0, 50, 2);
  FastSlamOptions options;
  options.num_particles = 5;
  auto proposal = std::make_shared<NoisyOdometryProposal>(sc.truth, 0.002, 0.0005);
  FastSlam slam(options, sc.sensor, proposal);
  slam.Initialize(sc.truth[0].T_w_c);
  for (int i = 0; i < 3; ++i) slam.Step(sc.sim->Frame(i));
  const std::string path = ::testing::TempDir() + "/fastslam_map.ply";
  WriteLandmarksPly(slam.BestMap(), path);
  std::ifstream in(path);
  std::string line;
  size_t vertices = 0;
  while (std::getline(in, line) && line != "end_header")
    if (line.rfind("element vertex ", 0) == 0) vertices = std::stoul(line.substr(15));
  EXPECT_EQ(vertices, slam.BestMap().size());
  size_t rows = 0;
  while (std::getline(in, line)) rows += !line.empty();
  EXPECT_EQ(rows, vertices);
  EXPECT_THROW(WriteLandmarksPly(slam.BestMap(), "/nonexistent_dir/x.ply"), InputError);
}

}  // namespace
}  // namespace rsslam
