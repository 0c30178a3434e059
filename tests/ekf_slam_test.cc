// The 1-point RANSAC EKF SLAM (core/ekf_slam.h) on the feature-level
// simulator (experiments/app/ekf_scenario.h, the flights of
// `rsslam bench ekf` and `rsslam ekf-compare`): options and names, map
// management, the adaptive hypothesis count, outlier rejection, the
// IMU-driven prediction on erratic flight against constant velocity, the
// covariance's symmetry and definiteness, and the NEES consistency.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <iostream>
#include <memory>
#include <unordered_map>
#include <vector>

#include "../experiments/app/ekf_scenario.h"
#include "rsslam/core/ekf_ransac.h"
#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {
namespace {

TEST(EkfSlamOptions, DefaultsAreValidAndBadValuesAreNamed) {
  std::string error;
  EXPECT_TRUE(EkfSlamOptions().IsValid(&error)) << error;
  EXPECT_TRUE(OnePointRansacOptions().IsValid(&error)) << error;
  EXPECT_TRUE(ekf_scenario::FilterOptions().IsValid(&error)) << error;
  struct Case {
    std::function<void(EkfSlamOptions*)> change;
    std::string key;
  };
  const std::vector<Case> cases = {
      {[](EkfSlamOptions* o) { o->sigma_linear_acceleration = -1; }, "sigma_linear_acceleration"},
      {[](EkfSlamOptions* o) { o->accel_noise_density = NAN; }, "accel_noise_density"},
      {[](EkfSlamOptions* o) { o->R_c_b = 2 * Eigen::Matrix3d::Identity(); }, "R_c_b"},
      {[](EkfSlamOptions* o) { o->search_probability = 1.0; }, "search_probability"},
      {[](EkfSlamOptions* o) { o->rescue_probability = 0.0; }, "rescue_probability"},
      {[](EkfSlamOptions* o) { o->target_visible_features = 0; }, "target_visible_features"},
      {[](EkfSlamOptions* o) { o->inverse_depth_sigma = 0; }, "inverse_depth_sigma"},
      {[](EkfSlamOptions* o) { o->deletion_min_ratio = 1.5; }, "deletion_min_ratio"},
      {[](EkfSlamOptions* o) { o->mature_sigma_rho_ratio = 0; }, "mature_sigma_rho_ratio"},
  };
  for (const Case& c : cases) {
    EkfSlamOptions o;
    c.change(&o);
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << c.key;
    EXPECT_NE(error.find(c.key), std::string::npos) << error;
    EXPECT_THROW(EkfSlam(o, PinholeCamera{450, 450, 320, 240, 640, 480}), std::invalid_argument);
  }
  OnePointRansacOptions r;
  r.threshold_px = 0;
  EXPECT_FALSE(r.IsValid(&error));
  EXPECT_THROW(OnePointRansac{r}, std::invalid_argument);
}

TEST(EkfSlamNames, RoundTripAndUnknownNamesListTheKnownOnes) {
  for (EkfMotionModel m : {EkfMotionModel::kConstantVelocity, EkfMotionModel::kImu})
    EXPECT_EQ(EkfMotionModelFromString(ToString(m)), m);
  for (EkfOutlierRejectionType t :
       {EkfOutlierRejectionType::kOnePoint, EkfOutlierRejectionType::kFivePoint, EkfOutlierRejectionType::kNone})
    EXPECT_EQ(EkfOutlierRejectionTypeFromString(ToString(t)), t);
  try {
    EkfOutlierRejectionTypeFromString("seven_point");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("one_point, five_point, none"), std::string::npos) << e.what();
  }
  EXPECT_THROW(EkfMotionModelFromString("cv"), std::invalid_argument);
}

// A hypothesis generator over n matches whose first n_inliers agree: a
// hypothesis from an inlier predicts every inlier exactly and every outlier
// 10 px off; one from an outlier supports only itself.
class FakeGenerator : public EkfHypothesisGenerator {
 public:
  FakeGenerator(const std::vector<EkfMatch>* matches, int n_inliers) : matches_(*matches), n_in_(n_inliers) {}
  bool PredictAfterSingleUpdate(int i, std::vector<Eigen::Vector2d>* h) const override {
    h->resize(matches_.size());
    for (size_t k = 0; k < matches_.size(); ++k) {
      const bool agree = (i < n_in_) ? (static_cast<int>(k) < n_in_) : (static_cast<int>(k) == i);
      (*h)[k] = matches_[k].z + (agree ? Eigen::Vector2d(0.3, 0) : Eigen::Vector2d(10, 0));
    }
    return true;
  }

 private:
  const std::vector<EkfMatch>& matches_;
  int n_in_;
};

TEST(OnePointRansac, HypothesisCountFollowsTheAdaptiveFormulaWithSampleSizeOne) {
  std::vector<EkfMatch> matches(100);
  for (size_t k = 0; k < matches.size(); ++k) matches[k].z = Eigen::Vector2d(3.0 * k, 100);
  const PinholeCamera cam{450, 450, 320, 240, 640, 480};
  const OnePointRansac ransac;
  for (int n_in : {50, 100}) {
    const FakeGenerator gen(&matches, n_in);
    const double eps = 1.0 - n_in / 100.0;
    const int formula = AdaptiveRansacIterations(0.99, eps, 1, 1, 1000);
    double mean = 0;
    const int trials = 2000;
    for (int t = 0; t < trials; ++t) {
      EkfRejectionInput in;
      in.matches = &matches;
      in.generator = &gen;
      in.camera = &cam;
      in.seed = 5;
      in.step = t;
      const EkfRejectionResult r = ransac.Select(in);
      ASSERT_TRUE(r.success);
      ASSERT_EQ(static_cast<int>(r.inliers.size()), n_in);
      for (int k = 0; k < n_in; ++k) ASSERT_EQ(r.inliers[k], k);
      mean += r.hypotheses;
    }
    mean /= trials;
    // eps = 0.5: the seed paper's Table I, 7 hypotheses; the loop runs on
    // past 7 only when the first 7 draws all hit outliers (p = 1/128).
    std::cout << "1-point RANSAC, eps " << eps << ": formula " << formula << ", measured mean " << mean << "\n";
    EXPECT_GE(mean, formula);
    EXPECT_LT(mean, formula + 0.1);
  }
  EXPECT_EQ(AdaptiveRansacIterations(0.99, 0.5, 1, 1, 1000), 7);
  // No match: nothing to judge.
  const std::vector<EkfMatch> none;
  const FakeGenerator gen(&none, 0);
  EkfRejectionInput in;
  in.matches = &none;
  in.generator = &gen;
  in.camera = &cam;
  EXPECT_FALSE(ransac.Select(in).success);
}

// A static camera over points 10 m ahead; frames list each point's exact pixel.
struct StaticScene {
  PinholeCamera cam{450, 450, 319.5, 239.5, 640, 480};
  std::vector<Eigen::Vector3d> points;
  StaticScene() {
    CounterRng rng(3, 0, 0, RngStream::kTest);
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector2d uv(20 + 600 * rng.Uniform(), 20 + 440 * rng.Uniform());
      points.push_back(cam.Backproject(uv, 10.0 + 2.0 * rng.Uniform()));
    }
  }
  FrameMeasurements Frame(int i, const std::vector<int>& ids) const {
    FrameMeasurements f;
    f.frame_index = i;
    f.timestamp = 0.05 * i;
    f.pixel_sigma = 0.5;
    for (int id : ids) {
      Feature feat;
      feat.track_id = id;
      feat.uv = cam.Project(points[id]);
      f.features.push_back(feat);
    }
    return f;
  }
};

TEST(EkfSlam, FirstFrameFillsTheTargetAcrossTheImage) {
  const StaticScene scene;
  EkfSlamOptions o;
  o.target_visible_features = 48;
  o.init_grid_cols = 8;
  o.init_grid_rows = 6;
  EkfSlam slam(o, scene.cam);
  std::vector<int> ids(300);
  for (int k = 0; k < 300; ++k) ids[k] = k;
  const EkfStepSummary s = slam.Step(scene.Frame(0, ids));
  EXPECT_TRUE(s.first_frame);
  EXPECT_EQ(s.new_features, 48);
  EXPECT_EQ(s.features_in_state, 48);
  EXPECT_EQ(s.state_size, 13 + 6 * 48);
  // One feature per cell of the 8 x 6 grid: the emptiest cell goes first.
  std::vector<int> per_cell(48, 0);
  for (int i = 0; i < slam.state().num_features(); ++i) {
    const Eigen::Vector2d uv = scene.cam.Project(scene.points[slam.state().features()[i].id]);
    ++per_cell[static_cast<int>(uv.y() * 6 / 480) * 8 + static_cast<int>(uv.x() * 8 / 640)];
  }
  for (int c = 0; c < 48; ++c) EXPECT_EQ(per_cell[c], 1) << "cell " << c;
}

TEST(EkfSlam, DeletesFeaturesMeasuredInFewerThanHalfTheFramesTheyWerePredictedIn) {
  const StaticScene scene;
  EkfSlamOptions o;
  o.target_visible_features = 40;
  o.deletion_min_predicted = 6;
  o.initial_sigma_velocity = 0.01;
  o.initial_sigma_angular_velocity = 0.01;
  EkfSlam slam(o, scene.cam);
  std::vector<int> all(40);
  for (int k = 0; k < 40; ++k) all[k] = k;
  slam.Step(scene.Frame(0, all));
  ASSERT_EQ(slam.state().num_features(), 40);
  // Tracks 0-9 vanish from the frontend; tracks 10-14 appear in every
  // third frame only (1/3 < 1/2); the rest every frame.
  int deleted = 0;
  for (int i = 1; i <= 12; ++i) {
    std::vector<int> ids;
    for (int k = 10; k < 40; ++k)
      if (k >= 15 || i % 3 == 0) ids.push_back(k);
    // No new candidates: the frame has only tracks already in the state.
    const EkfStepSummary s = slam.Step(scene.Frame(i, ids));
    deleted += s.deleted_features;
  }
  // All fifteen go at frame 6 (6 predictions, at most 2 measurements); tracks
  // 10-14 come back at frame 9 as new features.
  EXPECT_EQ(deleted, 15);
  int kept = 0, reborn = 0;
  for (const EkfFeature& f : slam.state().features()) {
    EXPECT_GE(f.id, 10);
    if (f.id >= 15) {
      ++kept;
      EXPECT_EQ(f.num_measured, f.num_predicted);
    } else {
      ++reborn;
      EXPECT_EQ(f.first_frame, 9);
    }
  }
  EXPECT_EQ(kept, 25);
  EXPECT_EQ(reborn, 5);
}

// The UAV flight with the near and far mismatches, run with one strategy.
struct UavRun {
  std::vector<EkfStepSummary> steps;
  double path = 0;
  int accepted = 0, accepted_outliers = 0;
};

UavRun RunUav(uint64_t seed, int frames, std::shared_ptr<const EkfOutlierRejection> rejection,
              double near_outliers = 0.1, bool check_covariance = false,
              TrajectoryProfile profile = TrajectoryProfile::kUav,
              EkfMotionModel motion = EkfMotionModel::kImu) {
  ekf_scenario::Options so = ekf_scenario::Uav(seed, frames / 20.0 + 0.1);
  so.trajectory.profile = profile;
  so.frames = frames;
  so.features.near_outlier_ratio = near_outliers;
  const ekf_scenario::Scenario sc(so);
  EkfSlam slam(ekf_scenario::FilterOptions(motion), sc.camera(), std::move(rejection));
  const TrajectoryState s0 = sc.State(0);
  slam.Initialize(s0.T_w_c, s0.v_w, s0.omega_c);
  UavRun run;
  for (size_t i = 0; i < sc.size(); ++i) {
    const FrameMeasurements f = sc.Frame(i);
    run.steps.push_back(slam.Step(f, sc.truth()[i].T_w_c));
    if (i > 0) run.path += (sc.truth()[i].T_w_c.translation() - sc.truth()[i - 1].T_w_c.translation()).norm();
    std::unordered_map<int64_t, int64_t> truth_of;
    for (const Feature& ft : f.features) truth_of[ft.track_id] = ft.true_point_id;
    for (int64_t t : run.steps.back().used_tracks) {
      ++run.accepted;
      run.accepted_outliers += truth_of[t] < 0;
    }
    if (check_covariance) {
      const Eigen::MatrixXd& P = slam.state().P();
      EXPECT_EQ((P - P.transpose()).cwiseAbs().maxCoeff(), 0.0) << "frame " << i;
      if (i > 0) {
        EXPECT_EQ(Eigen::LLT<Matrix6d>(slam.state().PoseErrorCovariance()).info(), Eigen::Success);
      }
      for (const EkfFeature& feat : slam.state().features()) {
        // The (theta, phi, rho) or XYZ block of every feature is positive definite.
        const int o = feat.offset + (feat.inverse_depth() ? 3 : 0);
        EXPECT_EQ(Eigen::LLT<Eigen::Matrix3d>(P.block<3, 3>(o, o)).info(), Eigen::Success) << "frame " << i;
      }
      if (i % 50 == 0 || i + 1 == sc.size()) {
        const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(P, Eigen::EigenvaluesOnly);
        EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-9 * eig.eigenvalues().maxCoeff()) << "frame " << i;
      }
    }
  }
  return run;
}

TEST(EkfUav, TracksTheFlightAndKeepsTheCovarianceSymmetricAndDefinite) {
  const UavRun run = RunUav(1, 300, std::make_shared<OnePointRansac>(), 0.1, /*check_covariance=*/true);
  const EkfStepSummary& last = run.steps.back();
  std::cout << "UAV 15 s: path " << run.path << " m, final position error " << last.position_error
            << " m, orientation error " << last.orientation_error * 180 / M_PI << " deg\n";
  EXPECT_LT(last.position_error, 0.03 * run.path);
  EXPECT_LT(last.orientation_error, 0.5 * M_PI / 180);
  for (const EkfStepSummary& s : run.steps) {
    EXPECT_FALSE(s.update_failed) << s.step;
    if (s.step > 0) {
      EXPECT_GT(s.low_innovation_inliers, 20) << s.step;
    }
  }
}

TEST(EkfUav, OnePointRansacRejectsTheMismatchesInsideTheSearchEllipse) {
  // 20% of the features moved by 3-8 px. With IMU prediction the 95%
  // ellipses are about a pixel wide and the search alone rejects them; with
  // constant-velocity prediction they are several pixels wide, as in Civera
  // et al.'s hand-held sequences, and many mismatches fall inside.
  const UavRun one = RunUav(2, 200, std::make_shared<OnePointRansac>(), 0.2, false,
                            TrajectoryProfile::kSmooth, EkfMotionModel::kConstantVelocity);
  const UavRun all = RunUav(2, 200, std::make_shared<AcceptAllMatches>(), 0.2, false,
                            TrajectoryProfile::kSmooth, EkfMotionModel::kConstantVelocity);
  const double rate_one = double(one.accepted_outliers) / one.accepted;
  const double rate_all = double(all.accepted_outliers) / all.accepted;
  int rescued = 0, hypotheses = 0;
  for (const EkfStepSummary& s : one.steps) {
    rescued += s.rescued;
    hypotheses += s.hypotheses;
  }
  std::cout << "accepted mismatches: 1-point " << 100 * rate_one << "%, without RANSAC " << 100 * rate_all
            << "%; rescued " << rescued << ", hypotheses " << hypotheses << " over " << one.steps.size()
            << " frames; final errors " << one.steps.back().position_error << " m vs "
            << all.steps.back().position_error << " m\n";
  EXPECT_GT(all.accepted_outliers, 50);
  EXPECT_LT(rate_one, 0.5 * rate_all);
  EXPECT_GT(rescued, 0);  // the rescue does work: high-innovation inliers come back
}

TEST(EkfSlam, SameSeedSameResult) {
  const UavRun a = RunUav(3, 40, std::make_shared<OnePointRansac>());
  const UavRun b = RunUav(3, 40, std::make_shared<OnePointRansac>());
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t i = 0; i < a.steps.size(); ++i) {
    EXPECT_EQ(a.steps[i].T_w_c.Matrix(), b.steps[i].T_w_c.Matrix());
    EXPECT_EQ(a.steps[i].hypotheses, b.steps[i].hypotheses);
    EXPECT_EQ(a.steps[i].used_tracks, b.steps[i].used_tracks);
  }
}

TEST(EkfSlam, InverseDepthFeaturesBecomeXyzOnceTheirDepthIsLinear) {
  const UavRun run = RunUav(4, 120, std::make_shared<OnePointRansac>());
  EXPECT_EQ(run.steps.front().xyz_features, 0);
  int converted = 0;
  for (const EkfStepSummary& s : run.steps) converted += s.converted_features;
  // The hover of the first 1.5 s gives no parallax; the flight after it does.
  EXPECT_EQ(run.steps[20].xyz_features, 0);
  EXPECT_GT(run.steps.back().xyz_features, run.steps.back().inverse_depth_features);
  EXPECT_GT(converted, 50);
}

TEST(EkfErratic, ImuPredictionSurvivesWhereConstantVelocityFails) {
  // Sudden stops, accelerations and 30-60 deg turns within 0.4 s.
  const ekf_scenario::Scenario sc(ekf_scenario::Erratic(1));
  double path = 0;
  for (size_t i = 1; i < sc.size(); ++i)
    path += (sc.truth()[i].T_w_c.translation() - sc.truth()[i - 1].T_w_c.translation()).norm();
  const auto cv = ekf_scenario::Run(sc, ekf_scenario::FilterOptions(EkfMotionModel::kConstantVelocity),
                                    std::make_shared<OnePointRansac>());
  const auto imu = ekf_scenario::Run(sc, ekf_scenario::FilterOptions(EkfMotionModel::kImu),
                                     std::make_shared<OnePointRansac>());
  ASSERT_EQ(cv.size(), sc.size());
  ASSERT_EQ(imu.size(), sc.size());
  auto worst = [](const std::vector<EkfStepSummary>& steps, double EkfStepSummary::*field) {
    double w = 0;
    for (const EkfStepSummary& s : steps) w = std::max(w, s.*field);
    return w;
  };
  int cv_lost = 0, imu_lost = 0;  // frames where the search found under 10 compatible matches
  for (size_t i = 1; i < sc.size(); ++i) {
    cv_lost += cv[i].compatible < 10;
    imu_lost += imu[i].compatible < 10;
  }
  std::cout << "erratic, " << path << " m: constant velocity worst position error "
            << worst(cv, &EkfStepSummary::position_error) << " m, orientation "
            << worst(cv, &EkfStepSummary::orientation_error) * 180 / M_PI << " deg, " << cv_lost
            << " frames lost; IMU " << worst(imu, &EkfStepSummary::position_error) << " m, "
            << worst(imu, &EkfStepSummary::orientation_error) * 180 / M_PI << " deg, " << imu_lost << " lost\n";
  EXPECT_LT(worst(imu, &EkfStepSummary::position_error), 0.01 * path);
  EXPECT_LT(worst(imu, &EkfStepSummary::orientation_error), 1.0 * M_PI / 180);
  EXPECT_EQ(imu_lost, 0);
  EXPECT_GT(worst(cv, &EkfStepSummary::position_error), 0.1 * path);
  EXPECT_GT(worst(cv, &EkfStepSummary::orientation_error), 10.0 * M_PI / 180);
  EXPECT_GT(cv_lost, 5);
}

// Mean over frames of the average NEES over runs (ANEES, Bar-Shalom et al.
// 2001, sec. 5.4.2), and the two-sided 95% band of an ANEES of M runs of
// the 6-dof pose: chi2(0.025 / 0.975, 6 M) / M.
struct NeesResult {
  double mean = 0, lo = 0, hi = 0, in_band = 0;  // in_band: fraction of frames
};
NeesResult Anees(const std::vector<std::vector<EkfStepSummary>>& runs) {
  const int M = static_cast<int>(runs.size());
  NeesResult r;
  r.lo = ChiSquareQuantile(0.025, 6 * M) / M;
  r.hi = ChiSquareQuantile(0.975, 6 * M) / M;
  const size_t frames = runs.front().size();
  int n = 0;
  for (size_t k = 1; k < frames; ++k) {
    double a = 0;
    for (const auto& run : runs) a += run[k].nees;
    a /= M;
    r.mean += a;
    r.in_band += (a >= r.lo && a <= r.hi);
    ++n;
  }
  r.mean /= n;
  r.in_band /= n;
  return r;
}

TEST(EkfConsistency, NeesInTheBandWhenFeatureDepthsAreKnownAtInitialisation) {
  // The whole filter but the monocular depth initialisation: features start
  // from their true depth with a 1% std (Feature::depth), on the UAV flight
  // with its hover and the 0.5 px noise. Isolates prediction, search,
  // RANSAC, update, rescue, conversion and deletion.
  std::vector<std::vector<EkfStepSummary>> runs;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    ekf_scenario::Options so = ekf_scenario::Uav(seed, 10.1);
    so.frames = 200;
    so.features.outlier_ratio = 0;
    const ekf_scenario::Scenario sc(so);
    EkfSlamOptions o = ekf_scenario::FilterOptions();
    o.feature_depth_sigma_ratio = 0.01;
    EkfSlam slam(o, sc.camera());
    const TrajectoryState s0 = sc.State(0);
    slam.Initialize(s0.T_w_c, s0.v_w, s0.omega_c);
    std::vector<EkfStepSummary> steps;
    for (size_t i = 0; i < sc.size(); ++i) {
      FrameMeasurements f = sc.Frame(i);
      const SE3 T_c_w = sc.truth()[i].T_w_c.Inverse();
      for (Feature& ft : f.features) ft.depth = (T_c_w * sc.features().points_w()[ft.true_point_id]).z();
      steps.push_back(slam.Step(f, sc.truth()[i].T_w_c));
    }
    runs.push_back(std::move(steps));
  }
  const NeesResult r = Anees(runs);
  std::cout << "known depths: mean ANEES " << r.mean << " (band " << r.lo << " - " << r.hi << "), "
            << 100 * r.in_band << "% of frames in the band\n";
  EXPECT_GT(r.mean, r.lo);
  EXPECT_LT(r.mean, r.hi);
}

TEST(EkfConsistency, NeesInTheBandOnASmoothFlightWithMonocularInitialisation) {
  // Monocular features (inverse depth from the scene prior), a smooth flight
  // (no hover: every feature gets parallax soon after it is born).
  std::vector<std::vector<EkfStepSummary>> runs;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    ekf_scenario::Options so = ekf_scenario::Uav(seed, 10.1);
    so.trajectory.profile = TrajectoryProfile::kSmooth;
    so.frames = 200;
    so.features.outlier_ratio = 0;
    const ekf_scenario::Scenario sc(so);
    runs.push_back(ekf_scenario::Run(sc, ekf_scenario::FilterOptions(), std::make_shared<OnePointRansac>()));
  }
  const NeesResult r = Anees(runs);
  std::cout << "smooth flight: mean ANEES " << r.mean << " (band " << r.lo << " - " << r.hi << "), "
            << 100 * r.in_band << "% of frames in the band\n";
  EXPECT_GT(r.mean, r.lo);
  EXPECT_LT(r.mean, r.hi);
}

}  // namespace
}  // namespace rsslam
