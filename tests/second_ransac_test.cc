// The RS-SLAM second RANSAC: minimal samples drawn inside the best consensus
// set give alternative consensus sets; the kept hypotheses are distinct, well
// supported, near the truth, and their mixture weights are normalised.
#include <gtest/gtest.h>

#include <set>

#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/hypothesis_engine.h"
#include "synthetic_pair.h"

namespace rsslam {
namespace {

using testing::DirectionErrorDeg;
using testing::RotationErrorDeg;

// Noise comparable to the threshold: borderline inliers make several
// consensus sets plausible (the situation the second RANSAC is for).
RansacResult<RelativePose> RunEngine(const testing::SyntheticPair& pair, bool second,
                                     MixtureWeighting weighting) {
  RelativePoseEngineOptions options;
  options.ransac.threshold_px = 1.5;
  options.ransac.sigma_px = 1.0;
  options.ransac.second_ransac = second;
  options.ransac.second_iterations = 100;
  options.ransac.weighting = weighting;
  return EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
}

TEST(SecondRansac, FindsDistinctWellSupportedHypothesesNearTheTruth) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.3, 1.0, 21);
  const auto result = RunEngine(pair, true, MixtureWeighting::kInlierCount);
  ASSERT_TRUE(result.report.success);
  EXPECT_EQ(result.report.second_iterations, 100);
  ASSERT_GT(result.hypotheses.size(), 1u);
  EXPECT_EQ(result.report.hypotheses_kept, static_cast<int>(result.hypotheses.size()));
  const auto& best = result.best();
  const std::set<int> best_set(best.inliers.begin(), best.inliers.end());
  const RansacOptions defaults;
  double weight_sum = 0;
  int alternative_sets = 0;
  for (size_t k = 0; k < result.hypotheses.size(); ++k) {
    const auto& h = result.hypotheses[k];
    weight_sum += h.weight;
    if (k > 0) {
      EXPECT_GE(h.score, result.hypotheses[k - 1].score);
    }
    EXPECT_GE(h.inliers.size(), defaults.min_relative_support * best.inliers.size());
    EXPECT_LT(RotationErrorDeg(h.model.R_1_2, pair.T_1_2.rotation()), 1.0);
    EXPECT_LT(DirectionErrorDeg(h.model.t_1_2, pair.T_1_2.translation().normalized()), 5.0);
    EXPECT_EQ(h.covariance.rows(), 5);
    if (std::set<int>(h.inliers.begin(), h.inliers.end()) != best_set) ++alternative_sets;
    for (size_t j = 0; j < k; ++j) {
      const auto& o = result.hypotheses[j];
      const bool same = RotationErrorDeg(h.model.R_1_2, o.model.R_1_2) < defaults.min_rotation_diff_deg &&
                        DirectionErrorDeg(h.model.t_1_2, o.model.t_1_2) < defaults.min_translation_diff;
      EXPECT_FALSE(same) << k << " duplicates " << j;
    }
  }
  EXPECT_NEAR(weight_sum, 1.0, 1e-12);
  EXPECT_GE(alternative_sets, 1);
  // Inlier-count weights follow the consensus-set sizes.
  for (const auto& h : result.hypotheses)
    EXPECT_NEAR(h.weight / best.weight, double(h.inliers.size()) / best.inliers.size(), 1e-12);
}

TEST(SecondRansac, AddsHypothesesFromInsideTheBestConsensusSet) {
  int with_second = 0, without_second = 0, from_second = 0;
  for (uint64_t seed = 30; seed < 36; ++seed) {
    const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.3, 1.0, seed);
    const auto a = RunEngine(pair, true, MixtureWeighting::kInlierCount);
    const auto b = RunEngine(pair, false, MixtureWeighting::kInlierCount);
    with_second += a.report.hypotheses_kept;
    without_second += b.report.hypotheses_kept;
    for (const auto& h : a.hypotheses) from_second += h.from_second_ransac;
    EXPECT_EQ(b.report.second_iterations, 0);
  }
  EXPECT_GT(with_second, without_second);
  EXPECT_GT(from_second, 0);
}

TEST(SecondRansac, SoftmaxWeightsDecreaseWithTheScore) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.3, 1.0, 22);
  const auto result = RunEngine(pair, true, MixtureWeighting::kScoreSoftmax);
  ASSERT_TRUE(result.report.success);
  double sum = 0;
  for (size_t k = 0; k < result.hypotheses.size(); ++k) {
    sum += result.hypotheses[k].weight;
    if (k > 0) {
      EXPECT_LE(result.hypotheses[k].weight, result.hypotheses[k - 1].weight);
    }
    // w_k / w_0 = exp(-(C_k - C_0) / (2 sigma^2)).
    const double expected = std::exp(-(result.hypotheses[k].score - result.best().score) / 2.0);
    EXPECT_NEAR(result.hypotheses[k].weight / result.best().weight, expected, 1e-9);
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
}

}  // namespace
}  // namespace rsslam
