#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <stdexcept>

#include "rsslam/core/resampling.h"

namespace rsslam {
namespace {

std::vector<double> TestWeights() {
  // Uneven weights, some tiny, one zero.
  std::vector<double> w = {0.30, 0.001, 0.12, 0.0, 0.05, 0.2, 0.009, 0.07, 0.15, 0.1};
  const double s = std::accumulate(w.begin(), w.end(), 0.0);
  for (double& x : w) x /= s;
  return w;
}

struct CopyStats {
  std::vector<double> mean, var;
};

CopyStats RunTrials(ResamplingScheme scheme, const std::vector<double>& w, int n, int trials) {
  const size_t m = w.size();
  std::vector<double> sum(m, 0), sum2(m, 0);
  for (int t = 0; t < trials; ++t) {
    CounterRng rng(11, static_cast<uint64_t>(t), 0, RngStream::kResampling);
    const std::vector<int> a = Resample(scheme, w, n, &rng);
    EXPECT_EQ(static_cast<int>(a.size()), n);
    EXPECT_TRUE(std::is_sorted(a.begin(), a.end()));
    std::vector<int> copies(m, 0);
    for (int i : a) copies[i]++;
    for (size_t i = 0; i < m; ++i) {
      sum[i] += copies[i];
      sum2[i] += double(copies[i]) * copies[i];
    }
  }
  CopyStats s;
  for (size_t i = 0; i < m; ++i) {
    const double mean = sum[i] / trials;
    s.mean.push_back(mean);
    s.var.push_back(sum2[i] / trials - mean * mean);
  }
  return s;
}

class ResamplingSchemes : public ::testing::TestWithParam<ResamplingScheme> {};

TEST_P(ResamplingSchemes, IsUnbiased) {
  const std::vector<double> w = TestWeights();
  const int n = 20, trials = 20000;
  const CopyStats s = RunTrials(GetParam(), w, n, trials);
  for (size_t i = 0; i < w.size(); ++i) {
    const double expected = n * w[i];
    // z-score of the mean copy count against N w_i, with the multinomial
    // variance N w (1 - w) as an upper bound for every scheme, plus a tiny
    // floor for deterministic counts. |z| < 4.5 for 10 particles: a false
    // alarm has probability < 1e-4.
    const double se = std::sqrt(std::max(n * w[i] * (1 - w[i]), 1e-6) / trials);
    EXPECT_LT(std::abs(s.mean[i] - expected) / se, 4.5)
        << ToString(GetParam()) << " particle " << i << " mean " << s.mean[i] << " expected " << expected;
  }
  EXPECT_EQ(s.mean[3], 0.0);  // zero weight never survives
}

TEST_P(ResamplingSchemes, VarianceIsAtMostMultinomial) {
  const std::vector<double> w = TestWeights();
  const int n = 20, trials = 20000;
  const CopyStats s = RunTrials(GetParam(), w, n, trials);
  const CopyStats multi = RunTrials(ResamplingScheme::kMultinomial, w, n, trials);
  double total = 0, total_multi = 0;
  for (size_t i = 0; i < w.size(); ++i) {
    total += s.var[i];
    total_multi += multi.var[i];
    // Multinomial's variance is N w (1 - w): check that estimate too.
    if (GetParam() == ResamplingScheme::kMultinomial) {
      EXPECT_NEAR(multi.var[i], n * w[i] * (1 - w[i]), 0.06 * n * w[i] + 1e-9);
    }
  }
  if (GetParam() != ResamplingScheme::kMultinomial) {
    EXPECT_LT(total, 0.5 * total_multi) << ToString(GetParam());
  }
}

TEST_P(ResamplingSchemes, UniformWeightsKeepEveryParticleForLowVarianceSchemes) {
  const int n = 50;
  std::vector<double> w(n, 1.0 / n);
  CounterRng rng(5, 0, 0, RngStream::kResampling);
  const std::vector<int> a = Resample(GetParam(), w, n, &rng);
  ASSERT_EQ(static_cast<int>(a.size()), n);
  if (GetParam() == ResamplingScheme::kSystematic || GetParam() == ResamplingScheme::kResidual) {
    for (int i = 0; i < n; ++i) EXPECT_EQ(a[i], i);
  }
}

INSTANTIATE_TEST_SUITE_P(All, ResamplingSchemes, ::testing::ValuesIn(AllResamplingSchemes()),
                         [](const ::testing::TestParamInfo<ResamplingScheme>& info) {
                           return ToString(info.param);
                         });

TEST(Resampling, NamesRoundTripAndUnknownListsTheKnown) {
  for (ResamplingScheme s : AllResamplingSchemes()) EXPECT_EQ(ResamplingSchemeFromString(ToString(s)), s);
  try {
    ResamplingSchemeFromString("bogus");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("systematic"), std::string::npos);
  }
}

TEST(Resampling, LogSumExpNormalisesHugeLogWeights) {
  std::vector<double> lw = {-1e5, -1e5 + std::log(3.0), -1e9};
  NormalizeLogWeights(&lw);
  EXPECT_NEAR(std::exp(lw[0]), 0.25, 1e-9);
  EXPECT_NEAR(std::exp(lw[1]), 0.75, 1e-9);
  EXPECT_EQ(std::exp(lw[2]), 0.0);
  std::vector<double> all_inf(4, -INFINITY);
  NormalizeLogWeights(&all_inf);
  for (double x : all_inf) EXPECT_NEAR(std::exp(x), 0.25, 1e-15);
}

TEST(Resampling, EffectiveSampleSize) {
  EXPECT_NEAR(EffectiveSampleSize(std::vector<double>(10, 0.1)), 10.0, 1e-12);
  EXPECT_NEAR(EffectiveSampleSize({1.0, 0, 0, 0}), 1.0, 1e-12);
  EXPECT_NEAR(EffectiveSampleSize({0.5, 0.5, 0, 0}), 2.0, 1e-12);
}

TEST(Resampling, OptionsDefaultsAreValid) {
  ResamplingOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.ess_threshold = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o.ess_threshold = 1.5;
  EXPECT_FALSE(o.IsValid(&error));
}

TEST(CounterRng, StreamsAreReproducibleAndIndependentOfOrder) {
  CounterRng a(1, 5, 7, RngStream::kProposal), b(1, 5, 7, RngStream::kProposal);
  CounterRng other(1, 5, 8, RngStream::kProposal);
  for (int k = 0; k < 100; ++k) {
    const uint64_t x = a.NextU64();
    EXPECT_EQ(x, b.NextU64());
    EXPECT_NE(x, other.NextU64());
  }
  // Normal moments.
  CounterRng g(2, 0, 0, RngStream::kTest);
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double x = g.Normal();
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(s2 / n, 1.0, 5.0 * std::sqrt(2.0 / n));
}

}  // namespace
}  // namespace rsslam
