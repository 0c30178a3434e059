#include <gtest/gtest.h>

#include "rsslam/core/se3.h"

TEST(Placeholder, Builds) { EXPECT_TRUE(rsslam::IsRotation(rsslam::ExpSO3(Eigen::Vector3d(0.1, 0.2, 0.3)))); }
