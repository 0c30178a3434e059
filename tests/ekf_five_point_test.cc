// The 5-point RANSAC alternative of the EKF SLAM
// (proposals/ekf_five_point.h): the strategy factory, the agreement of
// core's adaptive hypothesis count with the proposals' (the seed paper's
// Table I), the 5-point inlier set on a two-view fixture, and the EKF with
// 5-point against 1-point RANSAC on the simulated UAV flight.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <vector>

#include "../experiments/app/ekf_scenario.h"
#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/core/rng.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/proposals/ekf_five_point.h"
#include "rsslam/proposals/ransac_iterations.h"

namespace rsslam {
namespace {

TEST(EkfRejectionFactory, MakesEveryStrategyByNameAndChecksOptions) {
  for (EkfOutlierRejectionType t :
       {EkfOutlierRejectionType::kOnePoint, EkfOutlierRejectionType::kFivePoint, EkfOutlierRejectionType::kNone}) {
    const auto r = CreateEkfOutlierRejection(t);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->name(), ToString(t));
  }
  std::string error;
  EXPECT_TRUE(EkfRejectionOptions().IsValid(&error)) << error;
  EkfRejectionOptions bad;
  bad.five_point.confidence = 1.5;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("confidence"), std::string::npos) << error;
  EXPECT_THROW(CreateEkfOutlierRejection(EkfOutlierRejectionType::kFivePoint, bad), std::invalid_argument);
}

TEST(EkfRansacIterations, CoreFormulaIsTheProposalsFormulaAndGivesTableOne) {
  for (int s : {1, 2, 3, 5, 6, 8})
    for (double eps = 0.0; eps <= 0.95; eps += 0.05)
      EXPECT_EQ(AdaptiveRansacIterations(0.99, eps, s, 1, 100000), RansacIterations(0.99, eps, s, 1, 100000))
          << s << " " << eps;
  // Table I, rounded to nearest as the paper prints it.
  const int sizes[] = {1, 2, 5, 6}, table[] = {7, 16, 145, 292};
  for (int k = 0; k < 4; ++k) EXPECT_EQ(std::lround(RansacIterationsExact(0.99, 0.5, sizes[k])), table[k]);
}

// Two views 0.8 m apart, 80 matches with 0.5 px noise and 40 at random
// pixels, 10 of the inliers without a previous observation.
TEST(FivePointRejection, KeepsTheEpipolarInliersAndLeavesUnseenTracksToTheRescue) {
  const PinholeCamera cam{450, 450, 319.5, 239.5, 640, 480};
  CounterRng rng(21, 0, 0, RngStream::kTest);
  const SE3 T_2_1(ExpSO3(Eigen::Vector3d(0.02, -0.03, 0.01)), Eigen::Vector3d(0.8, 0.05, 0.1));
  std::vector<EkfMatch> matches;
  std::vector<bool> outlier;
  for (int k = 0; k < 120; ++k) {
    Eigen::Vector3d p1, p2;
    do {
      p1 = cam.Backproject(Eigen::Vector2d(640 * rng.Uniform(), 480 * rng.Uniform()), 5 + 15 * rng.Uniform());
      p2 = T_2_1 * p1;
    } while (!(p2.z() > 1) || !cam.InImage(cam.Project(p2)));
    EkfMatch m;
    m.feature = k;
    m.track_id = k;
    m.has_previous = k >= 10;
    m.z_previous = cam.Project(p1) + 0.5 * Eigen::Vector2d(rng.Normal(), rng.Normal());
    const bool bad = k >= 80;
    m.z = bad ? Eigen::Vector2d(640 * rng.Uniform(), 480 * rng.Uniform())
              : Eigen::Vector2d(cam.Project(p2) + 0.5 * Eigen::Vector2d(rng.Normal(), rng.Normal()));
    matches.push_back(m);
    outlier.push_back(bad);
  }
  EkfRejectionInput in;
  in.matches = &matches;
  in.camera = &cam;
  in.seed = 3;
  in.step = 1;
  const FivePointRejection five;
  const EkfRejectionResult r = five.Select(in);
  ASSERT_TRUE(r.success) << r.degeneracy;
  int kept_inliers = 0, kept_outliers = 0;
  for (int k : r.inliers) {
    EXPECT_GE(k, 10) << "a match without a previous observation cannot be judged";
    (outlier[k] ? kept_outliers : kept_inliers) += 1;
  }
  std::cout << "5-point: " << kept_inliers << "/70 inliers kept, " << kept_outliers << "/40 outliers kept, "
            << r.hypotheses << " hypotheses, " << r.models << " models\n";
  EXPECT_GE(kept_inliers, 66);
  // A random pixel lies within 1.5 px of its epipolar line now and then.
  EXPECT_LE(kept_outliers, 4);
  EXPECT_GT(r.hypotheses, 5);
  // Fewer than 5 matches seen twice: nothing to judge.
  std::vector<EkfMatch> few(matches.begin() + 10, matches.begin() + 14);
  in.matches = &few;
  EXPECT_FALSE(five.Select(in).success);
}

TEST(EkfFivePoint, TracksTheUavFlightAndCostsMoreHypothesesThanOnePoint) {
  ekf_scenario::Options so = ekf_scenario::Uav(5, 10.1);
  so.frames = 200;
  so.features.near_outlier_ratio = 0.1;
  const ekf_scenario::Scenario sc(so);
  double path = 0;
  for (size_t i = 1; i < sc.size(); ++i)
    path += (sc.truth()[i].T_w_c.translation() - sc.truth()[i - 1].T_w_c.translation()).norm();
  const auto one = ekf_scenario::Run(sc, ekf_scenario::FilterOptions(),
                                     CreateEkfOutlierRejection(EkfOutlierRejectionType::kOnePoint));
  const auto five = ekf_scenario::Run(sc, ekf_scenario::FilterOptions(),
                                      CreateEkfOutlierRejection(EkfOutlierRejectionType::kFivePoint));
  int hyp_one = 0, hyp_five = 0, models_one = 0, models_five = 0;
  for (size_t i = 1; i < sc.size(); ++i) {
    hyp_one += one[i].hypotheses;
    hyp_five += five[i].hypotheses;
    models_one += one[i].models;
    models_five += five[i].models;
    EXPECT_EQ(five[i].rejection, "five_point");
  }
  std::cout << "UAV " << path << " m: final error 1-point " << one.back().position_error << " m, 5-point "
            << five.back().position_error << " m; hypotheses " << hyp_one << " vs " << hyp_five << ", models "
            << models_one << " vs " << models_five << "\n";
  EXPECT_LT(five.back().position_error, 0.05 * path);
  EXPECT_LT(one.back().position_error, 0.05 * path);
  EXPECT_GT(hyp_five, 2 * hyp_one);
  EXPECT_GT(models_five, 2 * models_one);
}

}  // namespace
}  // namespace rsslam
