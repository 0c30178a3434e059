// Feature extraction: options, names, bucketing, each detector on a
// textured image, and degenerate images.
#include <gtest/gtest.h>

#include <algorithm>

#include <opencv2/imgproc.hpp>
#include <random>

#include "rsslam/frontends/features.h"

namespace rsslam {
namespace {

cv::Mat TexturedImage(int w, int h, uint32_t seed) {
  cv::Mat img(h, w, CV_8U, cv::Scalar(128));
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> x(0, w - 1), y(0, h - 1), r(3, 12), g(0, 255);
  for (int i = 0; i < w * h / 150; ++i)
    cv::circle(img, {x(rng), y(rng)}, r(rng), cv::Scalar(g(rng)), cv::FILLED);
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  return img;
}

TEST(FeatureOptions, DefaultsAreValidAndBadValuesAreNamed) {
  std::string error;
  EXPECT_TRUE(FeatureOptions{}.IsValid(&error)) << error;
  FeatureOptions o;
  o.num_features = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("num_features"), std::string::npos);
  o = {};
  o.grid_cols = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(FeatureExtractor::Create(o), std::invalid_argument);
}

TEST(FeatureType, NamesRoundTripAndUnknownListsKnown) {
  for (FeatureType t : {FeatureType::kOrb, FeatureType::kSift, FeatureType::kShiTomasi})
    EXPECT_EQ(FeatureTypeFromString(ToString(t)), t);
  try {
    FeatureTypeFromString("surf");
    FAIL() << "surf accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("shi_tomasi"), std::string::npos);
  }
  EXPECT_EQ(DescriptorKindOf(FeatureType::kSift), DescriptorKind::kFloat);
  EXPECT_EQ(DescriptorKindOf(FeatureType::kShiTomasi), DescriptorKind::kBinary);
}

TEST(BucketKeypoints, CapsEachCellAndFillsFromTheStrongestLeftovers) {
  // 100 strong keypoints crowded in the top-left cell, 1 weak one in each
  // other cell of a 4x2 grid: with 16 wanted, the crowded cell keeps its
  // share (2) and the leftovers fill up from its strongest.
  std::vector<cv::KeyPoint> kps;
  for (int i = 0; i < 100; ++i) kps.emplace_back(cv::Point2f(5 + i % 10, 5 + i / 10), 7, -1, 100.f + i);
  for (int c = 1; c < 8; ++c)
    kps.emplace_back(cv::Point2f(50 + 100 * (c % 4), 50 + 100 * (c / 4)), 7, -1, 1.f);
  const auto kept = BucketKeypoints(kps, cv::Size(400, 200), 4, 2, 16);
  ASSERT_EQ(kept.size(), 16u);
  int weak = 0;
  float min_strong = 1e9;
  for (const auto& k : kept) {
    if (k.response == 1.f) ++weak;
    else min_strong = std::min(min_strong, k.response);
  }
  EXPECT_EQ(weak, 7);  // every other cell keeps its only keypoint
  EXPECT_EQ(min_strong, 191.f);  // the 9 strongest of the crowded cell (199..191)
  EXPECT_EQ(BucketKeypoints(kps, cv::Size(400, 200), 4, 2, 5).size(), 5u);
  EXPECT_TRUE(BucketKeypoints({}, cv::Size(400, 200), 4, 2, 5).empty());
}

class ExtractorTest : public ::testing::TestWithParam<FeatureType> {};

TEST_P(ExtractorTest, CoversTheImageEvenlyAndDescribesEveryKeypoint) {
  const cv::Mat img = TexturedImage(640, 480, 3);
  FeatureOptions o;
  o.type = GetParam();
  o.num_features = 500;
  o.grid_cols = 4;
  o.grid_rows = 4;
  const auto extractor = FeatureExtractor::Create(o);
  const FeatureSet set = extractor->Extract(img);
  EXPECT_GT(set.size(), 300u);
  EXPECT_LE(set.size(), 500u);
  ASSERT_EQ(static_cast<size_t>(set.descriptors.rows), set.size());
  EXPECT_EQ(set.descriptors.type(), o.type == FeatureType::kSift ? CV_32F : CV_8U);
  EXPECT_EQ(set.kind, DescriptorKindOf(o.type));
  // Every cell of the 4x4 grid holds features (even coverage).
  std::vector<int> cells(16, 0);
  for (const auto& k : set.keypoints) {
    ++cells[std::min(3, static_cast<int>(k.pt.y / 120)) * 4 + std::min(3, static_cast<int>(k.pt.x / 160))];
  }
  for (int c = 0; c < 16; ++c) EXPECT_GT(cells[c], 5) << "cell " << c;
  EXPECT_GE(set.detect_ms, 0);
  EXPECT_GE(set.describe_ms, 0);
}

TEST_P(ExtractorTest, BlackAndEmptyImagesGiveNoFeatures) {
  FeatureOptions o;
  o.type = GetParam();
  const auto extractor = FeatureExtractor::Create(o);
  const FeatureSet black = extractor->Extract(cv::Mat::zeros(480, 640, CV_8U));
  EXPECT_EQ(black.size(), 0u);
  EXPECT_EQ(black.descriptors.rows, 0);
  EXPECT_EQ(extractor->Extract(cv::Mat()).size(), 0u);
  EXPECT_THROW(extractor->Extract(cv::Mat::zeros(10, 10, CV_8UC3)), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(AllTypes, ExtractorTest,
                         ::testing::Values(FeatureType::kOrb, FeatureType::kSift,
                                           FeatureType::kShiTomasi),
                         [](const auto& info) { return std::string(ToString(info.param)); });

}  // namespace
}  // namespace rsslam
