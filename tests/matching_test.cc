// FLANN matching and the five match filters of Munoz et al. Each filter gets
// a hand-built match set in which exactly the planted bad matches must go.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "rsslam/frontends/match_filters.h"
#include "rsslam/frontends/matching.h"

namespace rsslam {
namespace {

cv::Mat RandomBinary(int rows, std::mt19937* rng) {
  cv::Mat m(rows, 32, CV_8U);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < 32; ++c) m.at<uchar>(r, c) = static_cast<uchar>(byte(*rng));
  return m;
}

// Flips `bits` random bits of each row.
cv::Mat Perturb(const cv::Mat& m, int bits, std::mt19937* rng) {
  cv::Mat out = m.clone();
  std::uniform_int_distribution<int> bit(0, 255);
  for (int r = 0; r < out.rows; ++r)
    for (int k = 0; k < bits; ++k) {
      const int b = bit(*rng);
      out.at<uchar>(r, b / 8) ^= static_cast<uchar>(1 << (b % 8));
    }
  return out;
}

std::set<int> Queries(const std::vector<Match>& ms) {
  std::set<int> q;
  for (const auto& m : ms) q.insert(m.query);
  return q;
}

TEST(Matching, OptionsDefaultsValidAndNamesRoundTrip) {
  std::string error;
  EXPECT_TRUE(MatcherOptions{}.IsValid(&error)) << error;
  EXPECT_TRUE(MatchFilterOptions{}.IsValid(&error)) << error;
  for (IndexType t : {IndexType::kAuto, IndexType::kLsh, IndexType::kKdTree, IndexType::kLinear})
    EXPECT_EQ(IndexTypeFromString(ToString(t)), t);
  EXPECT_THROW(IndexTypeFromString("hnsw"), std::invalid_argument);
  MatcherOptions o;
  o.ratio = 0;
  EXPECT_FALSE(o.IsValid(&error));
}

TEST(Matching, LshFindsPerturbedCopiesOfBinaryDescriptors) {
  std::mt19937 rng(1);
  const cv::Mat train = RandomBinary(2000, &rng);
  const cv::Mat query = Perturb(train.rowRange(0, 500), 12, &rng);
  MatcherOptions o;
  for (IndexType type : {IndexType::kLsh, IndexType::kLinear}) {
    o.index.type = type;
    const auto matches = MatchDescriptors(query, train, DescriptorKind::kBinary, o);
    int right = 0;
    for (const auto& m : matches) right += m.train == m.query ? 1 : 0;
    // Random 256-bit descriptors are ~128 bits apart; 12 flipped bits are
    // found by LSH nearly always and by the linear scan always.
    EXPECT_GT(right, type == IndexType::kLinear ? 499 : 450) << ToString(type);
    EXPECT_EQ(right, static_cast<int>(matches.size())) << ToString(type);
    for (const auto& m : matches) EXPECT_EQ(m.distance, DescriptorDistance(query.row(m.query), train.row(m.train), DescriptorKind::kBinary));
  }
}

// The linear binary index (core/hamming.h kernels) against OpenCV's brute-force
// Hamming distances: the k nearest by distance, ties to the lower index, also
// for a width that is not a whole number of 64-bit words (AKAZE: 61 bytes).
TEST(Matching, LinearBinaryIndexGivesTheExactKNearest) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int width : {32, 61}) {
    cv::Mat train(300, width, CV_8U), query(40, width, CV_8U);
    for (cv::Mat* m : {&train, &query})
      for (int r = 0; r < m->rows; ++r)
        for (int c = 0; c < width; ++c) m->at<uchar>(r, c) = static_cast<uchar>(byte(rng));
    // Exact copies (distance 0) and rows near one another create ties.
    train.row(5).copyTo(train.row(17));
    train.row(5).copyTo(query.row(0));
    IndexOptions linear;
    linear.type = IndexType::kLinear;
    const auto index = DescriptorIndex::Create(train, DescriptorKind::kBinary, linear);
    const int k = 4;
    const auto knn = index->KnnSearch(query, k);
    ASSERT_EQ(static_cast<int>(knn.size()), query.rows);
    for (int q = 0; q < query.rows; ++q) {
      std::vector<std::pair<float, int>> all;
      for (int t = 0; t < train.rows; ++t)
        all.push_back({static_cast<float>(cv::norm(query.row(q), train.row(t), cv::NORM_HAMMING)), t});
      std::stable_sort(all.begin(), all.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
      ASSERT_EQ(static_cast<int>(knn[q].size()), k);
      for (int j = 0; j < k; ++j) {
        EXPECT_EQ(knn[q][j].index, all[j].second) << "width " << width << " query " << q;
        EXPECT_EQ(knn[q][j].distance, all[j].first) << "width " << width << " query " << q;
      }
    }
    EXPECT_EQ(knn[0][0].index, 5);  // the tie at distance 0 goes to the lower index
    EXPECT_EQ(knn[0][1].index, 17);
    EXPECT_EQ(knn[0][1].distance, 0.0f);
  }
}

// The tracker's one-pass search gives what its two searches gave: the
// forward k nearest and, per train row, the nearest query (ties: lower
// index); binary rows by the one-pass scan, float rows by two indexes.
TEST(Matching, KnnWithReverseBestEqualsTheTwoSearches) {
  std::mt19937 rng(4);
  cv::Mat train = RandomBinary(250, &rng);
  cv::Mat query = Perturb(train.rowRange(0, 120), 30, &rng);
  // Ties both ways: two equal queries (the lower index must win the train
  // row) and two equal train rows.
  query.row(3).copyTo(query.row(50));
  train.row(7).copyTo(train.row(90));
  IndexOptions linear;
  linear.type = IndexType::kLinear;
  std::vector<int> reverse;
  const auto knn =
      KnnSearchWithReverseBest(train, query, DescriptorKind::kBinary, linear, 4, &reverse);
  const auto expected_knn =
      DescriptorIndex::Create(train, DescriptorKind::kBinary, linear)->KnnSearch(query, 4);
  const auto expected_reverse = ReverseBestMatches(
      train, *DescriptorIndex::Create(query, DescriptorKind::kBinary, linear));
  ASSERT_EQ(knn.size(), expected_knn.size());
  for (size_t q = 0; q < knn.size(); ++q) {
    ASSERT_EQ(knn[q].size(), expected_knn[q].size());
    for (size_t j = 0; j < knn[q].size(); ++j) {
      EXPECT_EQ(knn[q][j].index, expected_knn[q][j].index);
      EXPECT_EQ(knn[q][j].distance, expected_knn[q][j].distance);
    }
  }
  EXPECT_EQ(reverse, expected_reverse);
  EXPECT_EQ(reverse[3], 3);  // query 50 equals query 3: the lower index keeps train row 3
  // Train rows nobody is near still get their nearest query.
  EXPECT_EQ(std::count(reverse.begin(), reverse.end(), -1), 0);

  std::normal_distribution<float> n(0, 1);
  cv::Mat ftrain(80, 16, CV_32F), fquery(30, 16, CV_32F);
  for (cv::Mat* m : {&ftrain, &fquery})
    for (int r = 0; r < m->rows; ++r)
      for (int c = 0; c < 16; ++c) m->at<float>(r, c) = n(rng);
  const auto fknn = KnnSearchWithReverseBest(ftrain, fquery, DescriptorKind::kFloat, linear, 2,
                                             &reverse);
  const auto fexpected = ReverseBestMatches(
      ftrain, *DescriptorIndex::Create(fquery, DescriptorKind::kFloat, linear));
  EXPECT_EQ(reverse, fexpected);
  ASSERT_EQ(fknn.size(), 30u);
  EXPECT_EQ(fknn[0][0].index,
            DescriptorIndex::Create(ftrain, DescriptorKind::kFloat, linear)->KnnSearch(fquery, 2)[0][0].index);
}

TEST(Matching, KdTreeMatchesFloatDescriptorsAndRatioTestDropsAmbiguousOnes) {
  std::mt19937 rng(2);
  std::normal_distribution<float> n(0, 1);
  cv::Mat train(400, 64, CV_32F);
  for (int r = 0; r < train.rows; ++r)
    for (int c = 0; c < 64; ++c) train.at<float>(r, c) = n(rng);
  // Rows 200..209 duplicate rows 0..9: queries near them are ambiguous.
  for (int r = 0; r < 10; ++r) train.row(r).copyTo(train.row(200 + r));
  cv::Mat query = train.rowRange(0, 100).clone();
  for (int r = 0; r < query.rows; ++r)
    for (int c = 0; c < 64; ++c) query.at<float>(r, c) += 0.05f * n(rng);
  MatcherOptions o;
  const auto matches = MatchDescriptors(query, train, DescriptorKind::kFloat, o);
  const auto q = Queries(matches);
  for (int r = 0; r < 10; ++r) EXPECT_EQ(q.count(r), 0u) << "ambiguous query " << r << " kept";
  EXPECT_GE(matches.size(), 85u);
  for (const auto& m : matches) EXPECT_EQ(m.train, m.query);
  EXPECT_THROW(DescriptorIndex::Create(train, DescriptorKind::kBinary), std::invalid_argument);
  IndexOptions lsh;
  lsh.type = IndexType::kLsh;
  EXPECT_THROW(DescriptorIndex::Create(train, DescriptorKind::kFloat, lsh), std::invalid_argument);
}

TEST(Matching, EmptySidesGiveNoMatches) {
  std::mt19937 rng(3);
  const cv::Mat some = RandomBinary(10, &rng);
  EXPECT_TRUE(MatchDescriptors(cv::Mat(0, 32, CV_8U), some, DescriptorKind::kBinary, {}).empty());
  EXPECT_TRUE(MatchDescriptors(some, cv::Mat(0, 32, CV_8U), DescriptorKind::kBinary, {}).empty());
}

// A regular grid of points moved by a common flow, one match per point.
struct Scene {
  std::vector<cv::Point2f> q, t;
  std::vector<Match> matches;
  MatchGeometry Geometry() const { return {&q, &t, cv::Size(640, 480), cv::Size(640, 480)}; }
  int Add(cv::Point2f pq, cv::Point2f pt, float distance) {
    q.push_back(pq);
    t.push_back(pt);
    const int i = static_cast<int>(q.size()) - 1;
    matches.push_back({i, i, distance, -1});
    return i;
  }
};

Scene GridScene(cv::Point2f flow, double angle_noise_deg, uint32_t seed) {
  Scene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> noise(-angle_noise_deg, angle_noise_deg);
  const double len = std::hypot(flow.x, flow.y), base = std::atan2(flow.y, flow.x);
  for (int y = 60; y < 420; y += 40)
    for (int x = 100; x < 540; x += 40) {
      const double a = base + noise(rng) * M_PI / 180;
      s.Add({float(x), float(y)}, {float(x + len * std::cos(a)), float(y + len * std::sin(a))}, 20);
    }
  return s;
}

TEST(MatchFilters, IntersectionDropsMatchesOutsideTheCommonFieldOfView) {
  Scene s = GridScene({60, 0}, 0, 1);  // the view moved: content shifts 60 px right
  // Planted: query points near the right border, whose content would have
  // left the train image, matched to points inside it.
  std::set<int> bad;
  bad.insert(s.Add({630, 100}, {300, 100}, 10));
  bad.insert(s.Add({620, 300}, {200, 310}, 10));
  // and a train point near the left border, not visible in the query image.
  bad.insert(s.Add({320, 240}, {5, 240}, 10));
  const auto kept = FilterIntersection(s.matches, s.Geometry(), 10);
  const auto q = Queries(kept);
  EXPECT_EQ(kept.size(), s.matches.size() - bad.size());
  for (int b : bad) EXPECT_EQ(q.count(b), 0u);
}

TEST(MatchFilters, UnicityKeepsTheBestOfSeveralQueriesOnOneTrain) {
  std::vector<Match> ms = {{0, 5, 30}, {1, 5, 10}, {2, 5, 20}, {3, 6, 15}, {4, 7, 15}};
  const auto kept = FilterUnicity(ms);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(Queries(kept), (std::set<int>{1, 3, 4}));
}

TEST(MatchFilters, BijectiveKeepsOnlyCrossCheckedMatches) {
  std::vector<Match> ms = {{0, 0, 1}, {1, 1, 1}, {2, 2, 1}, {3, 3, 1}};
  // Train 1's best query is 2 and train 3 has none: matches 1 and 3 go.
  const std::vector<int> reverse = {0, 2, 2, -1};
  EXPECT_EQ(Queries(FilterBijective(ms, reverse)), (std::set<int>{0, 2}));
}

TEST(MatchFilters, BijectiveOnDescriptorsWithFlann) {
  std::mt19937 rng(4);
  const cv::Mat train = RandomBinary(300, &rng);
  cv::Mat query = Perturb(train.rowRange(0, 100), 8, &rng);
  // Query 100 is a near copy of train 7 as well, but further than query 7.
  cv::vconcat(query, Perturb(train.row(7), 30, &rng), query);
  IndexOptions linear;
  linear.type = IndexType::kLinear;
  MatcherOptions o;
  o.index = linear;
  o.ratio = 1.0;
  auto ms = MatchDescriptors(query, train, DescriptorKind::kBinary, o);
  const auto qindex = DescriptorIndex::Create(query, DescriptorKind::kBinary, linear);
  const auto reverse = ReverseBestMatches(train, *qindex);
  const auto kept = FilterBijective(ms, reverse);
  const auto q = Queries(kept);
  EXPECT_EQ(q.count(100), 0u);
  EXPECT_EQ(q.count(7), 1u);
  EXPECT_EQ(kept.size(), 100u);
}

TEST(MatchFilters, DirectionalityDropsMatchesAgainstTheDominantFlow) {
  Scene s = GridScene({20, 5}, 3, 5);
  std::set<int> bad;
  bad.insert(s.Add({300, 200}, {300, 230}, 10));   // 90 deg
  bad.insert(s.Add({310, 210}, {280, 210}, 10));   // 180 deg
  bad.insert(s.Add({320, 220}, {310, 200}, 10));   // -117 deg
  bad.insert(s.Add({330, 230}, {340, 250}, 10));   // 63 deg: caught on a later iteration
  // A match that barely moves has no reliable direction and stays.
  const int still = s.Add({200, 200}, {200.5f, 200}, 10);
  MatchFilterOptions o;
  const auto kept = FilterDirectionality(s.matches, s.Geometry(), o);
  const auto q = Queries(kept);
  EXPECT_EQ(kept.size(), s.matches.size() - bad.size());
  for (int b : bad) EXPECT_EQ(q.count(b), 0u) << "planted " << b << " kept";
  EXPECT_EQ(q.count(still), 1u);
  // Flows spread evenly over all directions (forward motion): nothing goes.
  Scene radial;
  for (int k = 0; k < 36; ++k) {
    const double a = k * 10 * M_PI / 180;
    radial.Add({320, 240}, {float(320 + 30 * std::cos(a)), float(240 + 30 * std::sin(a))}, 10);
  }
  EXPECT_EQ(FilterDirectionality(radial.matches, radial.Geometry(), o).size(), 36u);
}

TEST(MatchFilters, DispersionDropsTheWorseOfTwoCloseMatches) {
  Scene s = GridScene({10, 0}, 0, 6);
  std::set<int> bad;
  // Close to grid point (100, 60) in the query image, worse distance.
  bad.insert(s.Add({101, 61}, {400, 400}, 40));
  // Close to grid point (140, 60)'s partner (150, 60) in the train image only.
  bad.insert(s.Add({600, 20}, {151.5f, 60}, 40));
  // Close to each other, far from the grid: the better (distance 5) stays.
  s.Add({20, 450}, {30, 450}, 5);
  bad.insert(s.Add({21, 451}, {31, 451}, 6));
  const auto kept = FilterDispersion(s.matches, s.Geometry(), 3.0);
  const auto q = Queries(kept);
  EXPECT_EQ(kept.size(), s.matches.size() - bad.size());
  for (int b : bad) EXPECT_EQ(q.count(b), 0u);
}

TEST(MatchFilters, ReportCountsEveryEnabledStageInOrder) {
  Scene s = GridScene({20, 0}, 2, 7);
  s.Add({635, 100}, {300, 100}, 10);  // intersection
  s.Add({300, 200}, {300, 230}, 10);  // directionality
  const std::vector<int> reverse(s.t.size(), -2);  // never used: bijective off
  MatchFilterOptions o;
  o.bijective = false;
  auto ms = s.matches;
  const auto report = ApplyMatchFilters(o, s.Geometry(), nullptr, &ms);
  ASSERT_EQ(report.stages.size(), 4u);
  EXPECT_EQ(report.stages[0].name, "intersection");
  EXPECT_EQ(report.stages[0].input, static_cast<int>(s.matches.size()));
  for (size_t i = 1; i < report.stages.size(); ++i)
    EXPECT_EQ(report.stages[i].input, report.stages[i - 1].output);
  EXPECT_EQ(report.Output(), static_cast<int>(ms.size()));
  EXPECT_EQ(report.Output(), static_cast<int>(s.matches.size()) - 2);
  EXPECT_EQ(report.Find("bijective"), nullptr);
  o.bijective = true;
  EXPECT_THROW(ApplyMatchFilters(o, s.Geometry(), nullptr, &ms), std::invalid_argument);
}

}  // namespace
}  // namespace rsslam
