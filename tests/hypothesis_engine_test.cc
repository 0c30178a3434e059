// The RANSAC hypothesis engine: adaptive iteration counts against the
// formula (UAV seed paper Table I), and each minimal-solver estimator
// recovering a known motion through outliers.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <iostream>
#include <random>

#include "rsslam/core/errors.h"
#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/hypothesis_engine.h"
#include "rsslam/proposals/ransac.h"
#include "rsslam/proposals/ransac_iterations.h"
#include "synthetic_pair.h"

namespace rsslam {
namespace {

using testing::DirectionErrorDeg;
using testing::RotationErrorDeg;

// y = sum_k a_k x^k of degree S - 1: a minimal sample of any size S, so the
// loop's iteration count can be checked for s = 1, 2, 5, 6.
template <int S>
class PolynomialEstimator {
 public:
  using Model = Eigen::Matrix<double, S, 1>;
  static constexpr int kMinNumSamples = S;
  PolynomialEstimator(std::vector<double> x, std::vector<double> y) : x_(x), y_(y) {}
  int NumData() const { return static_cast<int>(x_.size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const {
    Eigen::Matrix<double, S, S> A;
    Model b;
    for (int r = 0; r < S; ++r) {
      for (int k = 0; k < S; ++k) A(r, k) = std::pow(x_[sample[r]], k);
      b[r] = y_[sample[r]];
    }
    const Model a = A.fullPivLu().solve(b);
    if (a.allFinite()) models->push_back(a);
  }
  double SquaredError(const Model& a, int i) const {
    double v = 0;
    for (int k = S - 1; k >= 0; --k) v = v * x_[i] + a[k];
    return (v - y_[i]) * (v - y_[i]);
  }
  void SquaredErrors(const Model& a, double, int begin, int end, double* e) const {
    for (int i = begin; i < end; ++i) e[i - begin] = SquaredError(a, i);
  }
  bool Refine(const std::vector<int>& inliers, double, int, Model* a, Eigen::MatrixXd*) const {
    Eigen::MatrixXd A(inliers.size(), S);
    Eigen::VectorXd b(inliers.size());
    for (size_t r = 0; r < inliers.size(); ++r) {
      for (int k = 0; k < S; ++k) A(r, k) = std::pow(x_[inliers[r]], k);
      b[r] = y_[inliers[r]];
    }
    *a = A.colPivHouseholderQr().solve(b);
    return a->allFinite();
  }
  void Distance(const Model& a, const Model& b, double* rot, double* trans) const {
    *rot = 0;
    *trans = (a - b).cwiseAbs().maxCoeff();
  }

 private:
  std::vector<double> x_, y_;
};

template <int S>
double MeanIterationsPolynomial(int trials) {
  RansacOptions options;
  options.threshold_px = 0.05;
  options.confidence = 0.99;
  options.max_iterations = 100000;
  options.second_ransac = false;
  double sum = 0;
  for (int trial = 0; trial < trials; ++trial) {
    std::mt19937_64 rng(1000 + trial);
    std::uniform_real_distribution<double> ux(-1, 1), uy(-50, 50);
    std::vector<double> x, y;
    Eigen::Matrix<double, S, 1> a = Eigen::Matrix<double, S, 1>::Ones();
    for (int i = 0; i < 200; ++i) {  // eps = 0.5 exactly
      x.push_back(ux(rng));
      double v = 0;
      for (int k = S - 1; k >= 0; --k) v = v * x.back() + a[k];
      y.push_back(i % 2 == 0 ? v + 0.001 * ux(rng) : uy(rng));
    }
    options.seed = trial + 1;
    const PolynomialEstimator<S> est(x, y);
    const auto result = RunRansac(est, options);
    EXPECT_TRUE(result.report.success);
    sum += result.report.iterations;
  }
  return sum / trials;
}

TEST(HypothesisEngine, DefaultOptionsAreValid) {
  std::string error;
  EXPECT_TRUE(RansacOptions().IsValid(&error)) << error;
  EXPECT_TRUE(RelativePoseEngineOptions().IsValid(&error)) << error;
  RansacOptions bad;
  bad.confidence = 1.0;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("confidence"), std::string::npos);
}

TEST(HypothesisEngine, NamesRoundTripAndUnknownNamesListTheKnownOnes) {
  for (auto w : {MixtureWeighting::kInlierCount, MixtureWeighting::kScoreSoftmax})
    EXPECT_EQ(MixtureWeightingFromString(ToString(w)), w);
  for (auto s : {FivePointSolver::kStewenius, FivePointSolver::kNister,
                 FivePointSolver::kNisterSturm})
    EXPECT_EQ(FivePointSolverFromString(ToString(s)), s);
  try {
    MixtureWeightingFromString("votes");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("score_softmax"), std::string::npos);
  }
}

// UAV seed paper Table I: eps = 0.5, p = 0.99 needs 7, 16, 145, 292 iterations
// for s = 1, 2, 5, 6; the adaptive loop's mean must match within 15%.
TEST(HypothesisEngine, MeanIterationsFollowTheFormulaForSampleSizes1256) {
  const double mean1 = MeanIterationsPolynomial<1>(200);
  const double mean2 = MeanIterationsPolynomial<2>(200);
  const double mean5 = MeanIterationsPolynomial<5>(200);
  const double mean6 = MeanIterationsPolynomial<6>(200);
  EXPECT_NEAR(mean1, 7, 0.15 * 7);
  EXPECT_NEAR(mean2, 16, 0.15 * 16);
  EXPECT_NEAR(mean5, 145, 0.15 * 145);
  EXPECT_NEAR(mean6, 292, 0.15 * 292);
  RecordProperty("mean_iterations", std::to_string(mean1) + " " + std::to_string(mean2) + " " +
                                        std::to_string(mean5) + " " + std::to_string(mean6));
}

TEST(HypothesisEngine, FivePointNeedsAbout145IterationsAtHalfOutliers) {
  RansacOptions options;
  options.threshold_px = 1.5;
  options.max_iterations = 100000;
  options.second_ransac = false;
  double sum = 0;
  const int trials = 60;
  int good = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 200, 0.5, 0.3, 50 + trial);
    options.seed = trial + 7;
    const FivePointEstimator est(&pair.f_1, &pair.f_2, 500.0);
    const auto result = RunRansac(est, options);
    ASSERT_TRUE(result.report.success);
    sum += result.report.iterations;
    const double err = RotationErrorDeg(result.best().model.R_1_2, pair.T_1_2.rotation());
    good += err < 0.5;
    EXPECT_LT(err, 0.5) << "trial " << trial;
  }
  EXPECT_NEAR(sum / trials, 145, 0.15 * 145);
  EXPECT_EQ(good, trials);
}

// The RANSAC loop stops scoring a model once its partial MSAC cost reaches the
// worst kept score; that is exact only if the bounded score is the full one
// below the bound and +inf at or above it, for every chunk boundary.
TEST(HypothesisEngine, BoundedScoreIsTheFullScoreOrInfinity) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.4, 0.5, 3);
  const FivePointEstimator est(&pair.f_1, &pair.f_2, 500.0);
  RansacOptions options;
  options.threshold_px = 2.0;
  const Ransac<FivePointEstimator> ransac(&est, options);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  int bounded = 0;
  for (int trial = 0; trial < 200; ++trial) {
    RelativePose m;
    m.R_1_2 = pair.T_1_2.rotation() * ExpSO3(0.01 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
    m.t_1_2 = (pair.T_1_2.translation().normalized() +
               0.1 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)))
                  .normalized();
    std::vector<int> all, some;
    const double full = ransac.Score(m, &all);
    for (double bound : {0.0, 0.3 * full, full, std::nextafter(full, 1e300), 2 * full}) {
      const double s = ransac.Score(m, &some, bound);
      if (full >= bound) {
        EXPECT_EQ(s, std::numeric_limits<double>::infinity()) << trial << " " << bound;
        ++bounded;
      } else {
        EXPECT_EQ(s, full);  // the same bits
        EXPECT_EQ(some, all);
      }
    }
  }
  EXPECT_EQ(bounded, 3 * 200);
}

// The whole loop, bounded scoring on and off: every hypothesis, score,
// inlier set, weight and count the same, for the 5-point (mixture and
// screened) and the stereo 3-point estimators.
template <class Estimator>
void ExpectSameRuns(const Estimator& est, RansacOptions options) {
  options.bounded_scoring = false;
  const auto reference = RunRansac(est, options);
  options.bounded_scoring = true;
  const auto bounded = RunRansac(est, options);
  ASSERT_TRUE(reference.report.success);
  EXPECT_EQ(bounded.report.iterations, reference.report.iterations);
  EXPECT_EQ(bounded.report.second_iterations, reference.report.second_iterations);
  EXPECT_EQ(bounded.report.models_evaluated, reference.report.models_evaluated);
  EXPECT_EQ(bounded.report.num_inliers, reference.report.num_inliers);
  ASSERT_EQ(bounded.hypotheses.size(), reference.hypotheses.size());
  for (size_t k = 0; k < reference.hypotheses.size(); ++k) {
    const auto &a = bounded.hypotheses[k], &b = reference.hypotheses[k];
    EXPECT_EQ(a.score, b.score) << k;
    EXPECT_EQ(a.weight, b.weight) << k;
    EXPECT_EQ(a.inliers, b.inliers) << k;
    EXPECT_EQ(a.from_second_ransac, b.from_second_ransac) << k;
    EXPECT_EQ(a.covariance, b.covariance) << k;
  }
}

TEST(HypothesisEngine, BoundedScoringChangesNoResult) {
  for (uint64_t seed : {3, 4, 5}) {
    const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.5, 0.5, seed);
    const FivePointEstimator five(&pair.f_1, &pair.f_2, 500.0);
    RansacOptions options;
    options.threshold_px = 2.0;
    options.seed = seed;
    ExpectSameRuns(five, options);  // the proposals' mixture, second RANSAC on
    options.second_ransac = false;
    options.refine_top = 3;
    ExpectSameRuns(five, options);  // one pose: screened, the best 3 refined
  }
}

TEST(HypothesisEngine, FivePointRecoversTheMotionThroughOutliers) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.4, 0.5, 3);
  RelativePoseEngineOptions options;
  options.ransac.threshold_px = 2.0;
  for (auto solver : {FivePointSolver::kStewenius, FivePointSolver::kNister,
                      FivePointSolver::kNisterSturm}) {
    options.solver = solver;
    const auto result = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
    ASSERT_TRUE(result.report.success) << ToString(solver);
    EXPECT_EQ(result.report.degeneracy, RansacDegeneracy::kNone);
    const RelativePose& m = result.best().model;
    EXPECT_LT(RotationErrorDeg(m.R_1_2, pair.T_1_2.rotation()), 0.1);
    EXPECT_LT(DirectionErrorDeg(m.t_1_2, pair.T_1_2.translation().normalized()), 1.0);
    // The consensus set is (nearly) the true inliers and excludes most outliers.
    int true_in = 0, false_in = 0;
    for (int i : result.best().inliers) (pair.outlier[i] ? false_in : true_in)++;
    EXPECT_GT(true_in, 0.95 * 180);
    EXPECT_LT(false_in, 0.05 * 120);
    EXPECT_NEAR(result.report.inlier_ratio, 0.6, 0.05);
    EXPECT_GT(result.report.iterations, 0);
    EXPECT_GE(result.report.time_ms, 0.0);
  }
}

// FivePointEstimator, recording the size and step budget of each refinement.
class RecordingFivePoint : public FivePointEstimator {
 public:
  using FivePointEstimator::FivePointEstimator;
  struct Call {
    int inliers, max_iterations;
  };
  bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations, Model* m,
              Eigen::MatrixXd* covariance) const {
    calls.push_back({static_cast<int>(inliers.size()), max_iterations});
    return FivePointEstimator::Refine(inliers, sigma_px, max_iterations, m, covariance);
  }
  mutable std::vector<Call> calls;
};

TEST(HypothesisEngine, RefineTopScreensOnASubsetAndRefinesOnlyTheBestFully) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 300, 0.3, 1.0, 8);
  RansacOptions options;
  options.threshold_px = 2.0;
  options.second_ransac = false;
  // No Refine calls but the screening's, the full ones and the covariance's.
  options.local_optimization = false;
  options.min_iterations = 40;         // enough models to fill the 8 kept
  options.refine_iterations = 20;
  options.screen_inliers = 50;
  options.screen_iterations = 3;
  auto run = [&](int refine_top, std::vector<RecordingFivePoint::Call>* calls) {
    options.refine_top = refine_top;
    const RecordingFivePoint est(&pair.f_1, &pair.f_2, 500.0, FivePointSolver::kStewenius, true);
    auto result = RunRansac(est, options);
    *calls = est.calls;
    return result;
  };
  std::vector<RecordingFivePoint::Call> all_calls, top_calls;
  const auto all = run(0, &all_calls);
  const auto top = run(2, &top_calls);
  ASSERT_TRUE(all.report.success);
  ASSERT_TRUE(top.report.success);

  auto count = [](const std::vector<RecordingFivePoint::Call>& calls, int max_iterations) {
    int n = 0;
    for (const auto& c : calls) n += c.max_iterations == max_iterations;
    return n;
  };
  // Screening: one short refinement a kept hypothesis, on at most 50 inliers.
  const int screened = count(top_calls, 3);
  EXPECT_EQ(screened, options.max_hypotheses);
  for (const auto& c : top_calls) {
    if (c.max_iterations == 3) {
      EXPECT_LE(c.inliers, 50);
    }
  }
  EXPECT_EQ(count(all_calls, 3), 0);
  // Full refinement (up to 3 rounds each) of the 2 best only, against all 8.
  EXPECT_LE(count(top_calls, 20), 2 * 3);
  EXPECT_GE(count(all_calls, 20), options.max_hypotheses);
  for (const auto& c : top_calls) {
    if (c.max_iterations == 20) {
      EXPECT_GT(c.inliers, 150);
    }
  }

  ASSERT_LE(top.hypotheses.size(), 2u);
  for (const auto& h : top.hypotheses) EXPECT_TRUE(h.refined);
  // The same optimum as refining everything.
  EXPECT_LT(RotationErrorDeg(top.best().model.R_1_2, all.best().model.R_1_2), 1e-3);
  EXPECT_LT(DirectionErrorDeg(top.best().model.t_1_2, all.best().model.t_1_2), 1e-2);
  EXPECT_EQ(top.best().inliers, all.best().inliers);
  EXPECT_LT(RotationErrorDeg(top.best().model.R_1_2, pair.T_1_2.rotation()), 0.2);

  std::string error;
  EXPECT_TRUE(options.IsValid(&error)) << error;
  options.refine_top = -1;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("refine_top"), std::string::npos) << error;
  options.refine_top = 2;
  options.second_ransac = true;  // a mixture: every hypothesis must be refined
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("second_ransac"), std::string::npos) << error;
}

TEST(HypothesisEngine, SameSeedSameResultOtherSeedStillCorrect) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 200, 0.3, 0.5, 4);
  RelativePoseEngineOptions options;
  options.ransac.threshold_px = 2.0;
  const auto a = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
  const auto b = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
  ASSERT_EQ(a.hypotheses.size(), b.hypotheses.size());
  EXPECT_EQ(a.report.iterations, b.report.iterations);
  for (size_t k = 0; k < a.hypotheses.size(); ++k) {
    EXPECT_EQ(a.hypotheses[k].model.R_1_2, b.hypotheses[k].model.R_1_2);
    EXPECT_EQ(a.hypotheses[k].inliers, b.hypotheses[k].inliers);
  }
  options.ransac.seed = 99;
  const auto c = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
  EXPECT_LT(RotationErrorDeg(c.best().model.R_1_2, pair.T_1_2.rotation()), 0.3);
}

TEST(HypothesisEngine, PureRotationIsDetectedAndGivesRotationOnlyHypotheses) {
  const SE3 T_1_2(ExpSO3(Eigen::Vector3d(0.01, 0.05, -0.02)), Eigen::Vector3d::Zero());
  const auto pair = testing::MakeSyntheticPair(T_1_2, 200, 0.3, 0.5, 5);
  RelativePoseEngineOptions options;
  options.ransac.threshold_px = 2.0;
  const auto result = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, options);
  ASSERT_TRUE(result.report.success);
  EXPECT_EQ(result.report.degeneracy, RansacDegeneracy::kLowParallax);
  EXPECT_FALSE(result.report.degeneracy_reason.empty());
  EXPECT_EQ(result.best().model.t_1_2, Eigen::Vector3d::Zero());
  EXPECT_LT(RotationErrorDeg(result.best().model.R_1_2, T_1_2.rotation()), 0.1);
  EXPECT_EQ(result.best().covariance.rows(), 3);
}

// The image noise from the Sampson distances of the inliers: 1.4826 x their
// median absolute value recovers the pixel sigma of the synthetic pair.
TEST(HypothesisEngine, MeasureNoisePxRecoversThePixelSigma) {
  for (const double sigma : {0.3, 1.0}) {
    const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 400, 0.0, sigma, 31);
    const FivePointEstimator five(&pair.f_1, &pair.f_2, 500.0);
    RelativePose truth;
    truth.R_1_2 = pair.T_1_2.rotation();
    truth.t_1_2 = pair.T_1_2.translation().normalized();
    std::vector<int> all(pair.f_1.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    EXPECT_NEAR(MeasureNoisePx(five, truth.Essential(), all), sigma, 0.1 * sigma) << sigma;
    const std::vector<int> few(all.begin(), all.begin() + kMinNoiseInliers - 1);
    EXPECT_EQ(MeasureNoisePx(five, truth.Essential(), few), 0.0) << "too few to measure";
  }
}

// Slow sideways motion (3 cm among points 4-12 m away: a median parallax of
// about 0.2 deg) with 0.3 px noise. Thresholds of 2.5 and 4.5 sigma at a
// configured 1 px call it a rotation; measured on the pair, the noise is
// 0.3 px and the motion is kept. A pure rotation at the same noise is still
// found, by the parallax and by the support of a rotation alone. The
// thresholds in degrees are 0, so only the ones in sigmas act.
TEST(HypothesisEngine, MeasuredNoiseTellsSlowMotionFromPureRotation) {
  RelativePoseEngineOptions options;
  options.ransac.threshold_px = 2.0;
  options.ransac.sigma_px = 1.0;
  options.min_parallax_deg = 0;
  options.min_parallax_p90_deg = 0;
  options.min_parallax_sigmas = 2.5;
  options.min_parallax_p90_sigmas = 4.5;
  const SE3 sideways(ExpSO3(Eigen::Vector3d(0.01, -0.02, 0.005)), Eigen::Vector3d(0.03, 0, 0));
  const auto slow = testing::MakeSyntheticPair(sideways, 300, 0.1, 0.3, 41);
  options.measure_noise = false;
  const auto configured = EstimateRelativePose(slow.f_1, slow.f_2, 500.0, options);
  ASSERT_TRUE(configured.report.success);
  EXPECT_EQ(configured.report.degeneracy, RansacDegeneracy::kLowParallax)
      << "the pair no longer tests the rule";
  EXPECT_EQ(configured.report.noise_px, 1.0);

  options.measure_noise = true;
  const auto measured = EstimateRelativePose(slow.f_1, slow.f_2, 500.0, options);
  ASSERT_TRUE(measured.report.success);
  EXPECT_EQ(measured.report.degeneracy, RansacDegeneracy::kNone)
      << measured.report.degeneracy_reason;
  EXPECT_NEAR(measured.report.noise_px, 0.3, 0.06);
  EXPECT_LT(DirectionErrorDeg(measured.best().model.t_1_2, sideways.translation()), 10.0);

  const SE3 rotation(ExpSO3(Eigen::Vector3d(0.01, 0.05, -0.02)), Eigen::Vector3d::Zero());
  const auto turn = testing::MakeSyntheticPair(rotation, 300, 0.1, 0.3, 42);
  const auto still = EstimateRelativePose(turn.f_1, turn.f_2, 500.0, options);
  ASSERT_TRUE(still.report.success);
  EXPECT_EQ(still.report.degeneracy, RansacDegeneracy::kLowParallax);
  EXPECT_NEAR(still.report.noise_px, 0.3, 0.06);
  EXPECT_LT(RotationErrorDeg(still.best().model.R_1_2, rotation.rotation()), 0.1);

  // The support rule alone (no parallax thresholds) at the measured noise: at
  // 2 px a rotation would keep 0.99 of the slow motion's inliers (over the
  // 0.95 of rotation_support_ratio), at the scaled threshold far fewer.
  options.min_parallax_sigmas = 0;
  options.min_parallax_p90_sigmas = 0;
  EXPECT_EQ(EstimateRelativePose(slow.f_1, slow.f_2, 500.0, options).report.degeneracy,
            RansacDegeneracy::kNone);
  options.measure_noise = false;
  EXPECT_EQ(EstimateRelativePose(slow.f_1, slow.f_2, 500.0, options).report.degeneracy,
            RansacDegeneracy::kLowParallax)
      << "the support rule at 2 px no longer calls the slow motion a rotation";
}

// GRIC (EssentialAgainstRotationGric) tells a slow sideways motion from a
// pure rotation where the rotation-compensated parallax cannot: 7.5 cm among
// points 4-12 m away at 1 px (the simulator's 1.5 m/s at 20 Hz). A rotation
// fitted to all the points absorbs most of the translation's flow and leaves
// a parallax under the no-parallax thresholds (2.5 and 4.5 sigma), but
// explains the points worse than the essential matrix does, by more than
// the essential matrix's extra ln 4 a point. Under a pure rotation GRIC
// prefers the rotation.
TEST(HypothesisEngine, GricPrefersTheEssentialMatrixForSlowSidewaysMotionOnly) {
  constexpr double kFocal = 500.0, kSigma = 1.0;
  RelativePoseEngineOptions thresholds_at;
  thresholds_at.min_parallax_deg = 0;
  thresholds_at.min_parallax_p90_deg = 0;
  thresholds_at.min_parallax_sigmas = 2.5;
  thresholds_at.min_parallax_p90_sigmas = 4.5;
  const ParallaxQuantiles thresholds = NoParallaxThresholds(thresholds_at, kSigma, kFocal);
  struct Case {
    const char* name;
    SE3 T_1_2;
    bool rotation_preferred;
  };
  const Eigen::Matrix3d R = ExpSO3(Eigen::Vector3d(0.01, -0.02, 0.005));
  for (const Case& c : {Case{"sideways", SE3(R, Eigen::Vector3d(0.075, 0, 0)), false},
                        Case{"rotation", SE3(R, Eigen::Vector3d::Zero()), true}}) {
    const auto pair = testing::MakeSyntheticPair(c.T_1_2, 150, 0.0, kSigma, 43);
    const FivePointEstimator five(&pair.f_1, &pair.f_2, kFocal);
    const RotationOnlyEstimator rotation(&pair.f_1, &pair.f_2, kFocal);
    std::vector<int> all(pair.f_1.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    Eigen::Matrix3d R_fit = Eigen::Matrix3d::Identity();
    ASSERT_TRUE(rotation.Refine(all, kSigma, 20, &R_fit, nullptr)) << c.name;
    const ParallaxQuantiles parallax = MeasureParallax(pair.f_1, pair.f_2, R_fit, all);
    EXPECT_TRUE(NoParallax(parallax, thresholds))
        << c.name << ": the pair no longer tests GRIC, median " << parallax.median_deg
        << " deg, 90th percentile " << parallax.p90_deg;
    RelativePose truth;
    truth.R_1_2 = c.T_1_2.rotation();
    truth.t_1_2 = c.T_1_2.translation().norm() > 0 ? c.T_1_2.translation().normalized()
                                                   : Eigen::Vector3d::UnitX();
    const MotionModelGric gric =
        EssentialAgainstRotationGric(five, truth.Essential(), rotation, R_fit, all, kSigma);
    std::cout << c.name << ": GRIC rotation " << gric.rotation << ", essential " << gric.essential
              << "; rotation-compensated parallax median " << parallax.median_deg << " deg\n";
    EXPECT_EQ(gric.rotation < gric.essential, c.rotation_preferred) << c.name;
  }
  // The criterion's terms: n d ln r + k ln(r n) when every residual is zero,
  // and each residual capped at 2 (r - d).
  const std::vector<int> none;
  const auto pair = testing::MakeSyntheticPair(SE3(R, Eigen::Vector3d::Zero()), 10, 0.0, 0.0, 44);
  const FivePointEstimator five(&pair.f_1, &pair.f_2, kFocal);
  const RotationOnlyEstimator rotation(&pair.f_1, &pair.f_2, kFocal);
  std::vector<int> all(10);
  for (int i = 0; i < 10; ++i) all[i] = i;
  RelativePose far;  // a translation no point fits: every residual capped
  far.R_1_2 = R.transpose();
  far.t_1_2 = Eigen::Vector3d::UnitY();
  const MotionModelGric exact = EssentialAgainstRotationGric(five, far.Essential(), rotation, R, all, 1.0);
  EXPECT_NEAR(exact.rotation, 2 * 10 * std::log(4.0) + 3 * std::log(40.0), 1e-6);
  const MotionModelGric capped =
      EssentialAgainstRotationGric(five, far.Essential(), rotation, R.transpose(), all, 1e-3);
  EXPECT_NEAR(capped.essential, 10 * 2.0 + 3 * 10 * std::log(4.0) + 5 * std::log(40.0), 1e-6);
  EXPECT_NEAR(capped.rotation, 10 * 4.0 + 2 * 10 * std::log(4.0) + 3 * std::log(40.0), 1e-6);
  const MotionModelGric empty = EssentialAgainstRotationGric(five, far.Essential(), rotation, R, none, 1.0);
  EXPECT_EQ(empty.essential, 0.0);
  EXPECT_EQ(empty.rotation, 0.0);
}

// The no-parallax rule's statistic: bearings 0.1 to 1.0 deg apart, every
// 0.1 deg; the quantile is the element at floor(q n), clamped to the set.
TEST(HypothesisEngine, ParallaxQuantileOfKnownAngles) {
  std::vector<Eigen::Vector3d> f1, f2;
  std::vector<int> all;
  for (int k = 1; k <= 10; ++k) {
    f1.push_back(Eigen::Vector3d::UnitZ());
    f2.push_back(ExpSO3(Eigen::Vector3d(0.1 * k * M_PI / 180.0, 0, 0)) * Eigen::Vector3d::UnitZ());
    all.push_back(k - 1);
  }
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, I, all), 0.6, 1e-9);
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, I, all, 0.9), 1.0, 1e-9);
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, I, all, 0.0), 0.1, 1e-9);
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, I, all, 2.0), 1.0, 1e-9);
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, I, {0, 1, 2}), 0.2, 1e-9);
  EXPECT_EQ(ParallaxQuantileDeg(f1, f2, I, {}), 0.0);
  // Both quantiles of the no-parallax rule from one pass, and the rule.
  const ParallaxQuantiles q = MeasureParallax(f1, f2, I, all);
  EXPECT_NEAR(q.median_deg, 0.6, 1e-9);
  EXPECT_NEAR(q.p90_deg, 1.0, 1e-9);
  RelativePoseEngineOptions o;
  o.min_parallax_deg = 0.65;
  o.min_parallax_p90_deg = 1.05;
  EXPECT_TRUE(NoParallax(q, NoParallaxThresholds(o, 1.0, 500.0)));
  o.min_parallax_p90_deg = 0.95;  // a low median alone is not enough
  EXPECT_FALSE(NoParallax(q, NoParallaxThresholds(o, 1.0, 500.0)));
  // Thresholds in noise sigmas: 10 sigma of 1 px at f = 500 is 1.146 deg.
  o.min_parallax_p90_sigmas = 10;
  EXPECT_NEAR(NoParallaxThresholds(o, 1.0, 500.0).p90_deg, 1.1459, 1e-4);
  EXPECT_NEAR(NoParallaxThresholds(o, 0.5, 500.0).p90_deg, 0.95, 1e-12) << "the floor";
  EXPECT_TRUE(NoParallax(q, NoParallaxThresholds(o, 1.0, 500.0)));
  // The rotation is compensated: R_1_2 = the rotation of pair 4 leaves it 0.
  const Eigen::Matrix3d R4 = ExpSO3(Eigen::Vector3d(0.4 * M_PI / 180.0, 0, 0)).transpose();
  EXPECT_NEAR(ParallaxQuantileDeg(f1, f2, R4, {3}), 0.0, 1e-6);
}

TEST(HypothesisEngine, TooFewCorrespondencesIsReportedNotCrashed) {
  const auto pair = testing::MakeSyntheticPair(testing::TestMotion(), 4, 0.0, 0.5, 6);
  const auto result = EstimateRelativePose(pair.f_1, pair.f_2, 500.0, {});
  EXPECT_FALSE(result.report.success);
  EXPECT_EQ(result.report.degeneracy, RansacDegeneracy::kTooFewCorrespondences);
  EXPECT_TRUE(result.hypotheses.empty());
}

// Stereo: far points make metric errors small and near ones large; the test
// here is that the image-space 3-point RANSAC recovers T_1_2 through outliers.
TEST(HypothesisEngine, StereoThreePointRecoversTheMotion) {
  StereoRig rig;
  rig.left = testing::TestCamera();
  rig.baseline = 0.3;
  const SE3 T_1_2 = testing::TestMotion();
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0, 0.5);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<Eigen::Vector3d> p1, p2, z2;
  std::vector<bool> outlier;
  for (const Eigen::Vector3d& p : testing::MakeSyntheticPair(T_1_2, 200, 0, 0, 9).p_1) {
    const bool out = p1.size() % 3 == 0;
    const Eigen::Vector3d p_2 = T_1_2.Inverse() * p;
    Eigen::Vector3d z = rig.Project(p_2) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    Eigen::Vector3d z1 = rig.Project(p) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    if (out) z.x() += 20 + 30 * u01(rng), z.y() = z.x() - 5 - 20 * u01(rng);
    if (z.x() - z.y() < 1 || z1.x() - z1.y() < 1) continue;
    p1.push_back(rig.Triangulate(z1));
    p2.push_back(rig.Triangulate(z));
    z2.push_back(z);
    outlier.push_back(out);
  }
  const StereoThreePointEstimator est(&p1, &p2, &z2, rig);
  RansacOptions options;
  options.threshold_px = 3.0;
  const auto result = RunRansac(est, options);
  ASSERT_TRUE(result.report.success);
  const SE3& T = result.best().model;
  EXPECT_LT(RotationErrorDeg(T.rotation(), T_1_2.rotation()), 0.3);
  EXPECT_LT((T.translation() - T_1_2.translation()).norm(), 0.03);
  int false_in = 0;
  for (int i : result.best().inliers) false_in += outlier[i];
  EXPECT_LT(false_in, 5);
  EXPECT_EQ(result.best().covariance.rows(), 6);
  ExpectSameRuns(est, options);  // bounded scoring changes nothing here either
}

TEST(HypothesisEngine, P3PRecoversTheCameraPoseAgainstMapPoints) {
  const PinholeCamera cam = testing::TestCamera();
  const SE3 T_w_c(ExpSO3(Eigen::Vector3d(0.3, -0.2, 0.1)), Eigen::Vector3d(1, 2, -0.5));
  const auto pair = testing::MakeSyntheticPair(SE3(), 150, 0.0, 0.0, 10);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0, 0.5);
  std::vector<Eigen::Vector3d> p_w;
  std::vector<Eigen::Vector2d> uv;
  for (size_t i = 0; i < pair.p_1.size(); ++i) {
    p_w.push_back(T_w_c * pair.p_1[i]);
    Eigen::Vector2d x = cam.Project(pair.p_1[i]) + Eigen::Vector2d(noise(rng), noise(rng));
    if (i % 4 == 0) x = Eigen::Vector2d(640 * (noise(rng) + 3) / 6, 480 * (noise(rng) + 3) / 6);
    uv.push_back(x);
  }
  const P3PEstimator est(&p_w, &uv, cam);
  RansacOptions options;
  options.threshold_px = 2.0;
  const auto result = RunRansac(est, options);
  ASSERT_TRUE(result.report.success);
  EXPECT_LT(RotationErrorDeg(result.best().model.rotation(), T_w_c.rotation()), 0.1);
  EXPECT_LT((result.best().model.translation() - T_w_c.translation()).norm(), 0.01);
  EXPECT_NEAR(result.report.inlier_ratio, 0.75, 0.03);
}

}  // namespace
}  // namespace rsslam
