// The RANSAC iteration formula against the UAV seed paper's Table I.
#include <gtest/gtest.h>

#include <cmath>

#include "rsslam/proposals/ransac_iterations.h"

namespace rsslam {
namespace {

TEST(RansacIterations, ReproducesSeedPaperTableOne) {
  // Table I (p = 0.99, eps = 0.5) lists 7, 16, 145, 292: the formula rounded
  // to the nearest integer.
  const int sizes[] = {1, 2, 5, 6};
  const int table[] = {7, 16, 145, 292};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(std::lround(RansacIterationsExact(0.99, 0.5, sizes[i])), table[i]) << sizes[i];
  }
  // The loop itself never stops short of the formula: ceil.
  EXPECT_EQ(RansacIterations(0.99, 0.5, 5, 1, 100000), 146);
}

TEST(RansacIterations, LimitsAndClamping) {
  EXPECT_EQ(RansacIterationsExact(0.99, 0.0, 5), 0.0);
  EXPECT_TRUE(std::isinf(RansacIterationsExact(0.99, 1.0, 5)));
  EXPECT_EQ(RansacIterations(0.99, 1.0, 5, 10, 500), 500);
  EXPECT_EQ(RansacIterations(0.99, 0.0, 5, 10, 500), 10);
  // More outliers or a larger sample never need fewer iterations.
  EXPECT_LT(RansacIterationsExact(0.99, 0.3, 5), RansacIterationsExact(0.99, 0.5, 5));
  EXPECT_LT(RansacIterationsExact(0.99, 0.5, 3), RansacIterationsExact(0.99, 0.5, 5));
}

}  // namespace
}  // namespace rsslam
