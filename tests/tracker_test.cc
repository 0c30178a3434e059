// Tracking on images shifted by known offsets: ids persist along the true
// motion, new content gets new ids, lost tracks are re-associated.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "rsslam/frontends/features.h"
#include "rsslam/frontends/tracker.h"

namespace rsslam {
namespace {

// Multi-scale noise: like natural texture, its patches are distinct (unlike
// repeated shapes, whose descriptors are ambiguous by construction).
cv::Mat Texture(int w, int h, uint32_t seed) {
  cv::RNG rng(seed);
  cv::Mat acc(h, w, CV_32F, cv::Scalar(0));
  for (int s : {2, 4, 8, 16, 32}) {
    cv::Mat small(h / s + 2, w / s + 2, CV_32F), up;
    rng.fill(small, cv::RNG::NORMAL, 0, std::sqrt(static_cast<double>(s)));
    cv::resize(small, up, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
    acc += up;
  }
  cv::Mat img;
  cv::normalize(acc, acc, 0, 255, cv::NORM_MINMAX);
  acc.convertTo(img, CV_8U);
  return img;
}

// The 640x480 view at integer offset (dx, dy) of a larger texture.
cv::Mat View(const cv::Mat& big, int dx, int dy) { return big(cv::Rect(100 + dx, 100 + dy, 640, 480)).clone(); }

struct Observed {
  std::map<int64_t, cv::Point2f> uv;  // track id -> pixel
};

TEST(Tracker, OptionsDefaultsValid) {
  std::string error;
  EXPECT_TRUE(TrackerOptions{}.IsValid(&error)) << error;
  TrackerOptions o;
  o.max_missed_frames = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(Tracker(o, DescriptorKind::kBinary), std::invalid_argument);
}

TEST(Tracker, IdsFollowTheTrueMotionOverFrames) {
  const cv::Mat big = Texture(900, 700, 11);
  FeatureOptions fo;
  fo.num_features = 800;
  const auto extractor = FeatureExtractor::Create(fo);
  Tracker tracker(TrackerOptions{}, DescriptorKind::kBinary);
  Observed prev;
  int checked = 0, wrong = 0, matched = 0, total = 0;
  for (int k = 0; k < 8; ++k) {
    const int dx = 6 * k, dy = 2 * k;  // the content moves by (-6, -2) px a frame
    const FeatureSet set = extractor->Extract(View(big, dx, dy));
    const TrackingResult r = tracker.Track(set.keypoints, set.descriptors, cv::Size(640, 480));
    ASSERT_EQ(r.track_ids.size(), set.size());
    EXPECT_EQ(r.matched + r.new_tracks, static_cast<int>(set.size()));
    Observed now;
    for (size_t i = 0; i < set.size(); ++i) {
      now.uv[r.track_ids[i]] = set.keypoints[i].pt;
      if (k == 0) {
        EXPECT_TRUE(r.is_new[i]);
      }
      if (r.is_new[i]) continue;
      auto it = prev.uv.find(r.track_ids[i]);
      if (it == prev.uv.end()) continue;  // continued from a frame before
      ++checked;
      const cv::Point2f expect = it->second + cv::Point2f(-6, -2);
      const cv::Point2f e = set.keypoints[i].pt - expect;
      // ORB keypoints of coarse octaves are localised to a few px.
      if (std::hypot(e.x, e.y) > 4) ++wrong;
    }
    if (k > 0) {
      matched += r.matched;
      total += static_cast<int>(set.size());
      EXPECT_NE(r.filters.Find("ratio"), nullptr);
      EXPECT_NE(r.filters.Find("bijective"), nullptr);
      EXPECT_EQ(r.filters.Find("dispersion"), nullptr);  // off by default in the tracker
    }
    // No two features of a frame share a track.
    EXPECT_EQ(now.uv.size(), set.size());
    prev = now;
  }
  EXPECT_GT(checked, 1000);
  EXPECT_LT(wrong, 0.01 * checked) << wrong << " of " << checked;
  EXPECT_GT(matched, 0.5 * total);
  const TrackLengthStats stats = tracker.LengthStats();
  EXPECT_GT(stats.mean_length_matched, 3.0);
  EXPECT_GE(stats.max_length, 8);
  EXPECT_EQ(tracker.frames(), 8);
}

TEST(Tracker, NewContentGetsNewIdsAndLostTracksAreReassociated) {
  const cv::Mat a = Texture(900, 700, 21), b = Texture(900, 700, 22);
  FeatureOptions fo;
  fo.num_features = 500;
  const auto extractor = FeatureExtractor::Create(fo);
  TrackerOptions to;
  to.max_missed_frames = 0;  // so that only Reassociate can bring tracks back
  to.max_flow_px = 40;       // the motion prior a caller knows (here 4 px a frame)
  Tracker tracker(to, DescriptorKind::kBinary);

  const FeatureSet f0 = extractor->Extract(View(a, 0, 0));
  const TrackingResult r0 = tracker.Track(f0.keypoints, f0.descriptors, cv::Size(640, 480));
  const FeatureSet f1 = extractor->Extract(View(b, 0, 0));
  const TrackingResult r1 = tracker.Track(f1.keypoints, f1.descriptors, cv::Size(640, 480));
  EXPECT_LT(r1.matched, 0.02 * f1.size());  // another scene: (almost) all new
  const FeatureSet f2 = extractor->Extract(View(a, 4, 0));
  const TrackingResult r2 = tracker.Track(f2.keypoints, f2.descriptors, cv::Size(640, 480));
  EXPECT_LT(r2.matched, 0.02 * f2.size());  // frame 0's tracks are no longer matchable

  // The estimator predicts frame 0's landmarks 4 px to the left.
  std::vector<LostLandmark> lost;
  for (size_t i = 0; i < f0.size(); ++i) {
    LostLandmark l;
    l.track_id = r0.track_ids[i];
    l.predicted_uv = Eigen::Vector2d(f0.keypoints[i].pt.x - 4, f0.keypoints[i].pt.y);
    lost.push_back(l);
  }
  const auto re = tracker.Reassociate(lost);
  EXPECT_GT(re.size(), 0.5 * f0.size());
  std::map<int64_t, cv::Point2f> first;
  for (size_t i = 0; i < f0.size(); ++i) first[r0.track_ids[i]] = f0.keypoints[i].pt;
  int wrong = 0;
  std::set<int> features;
  for (const auto& x : re) {
    const cv::Point2f e = f2.keypoints[x.feature_index].pt - (first.at(x.track_id) + cv::Point2f(-4, 0));
    if (std::hypot(e.x, e.y) > 4) ++wrong;
    EXPECT_TRUE(features.insert(x.feature_index).second) << "feature used twice";
    EXPECT_EQ(x.replaced_track_id, r2.track_ids[x.feature_index]);
  }
  EXPECT_LT(wrong, 0.01 * re.size() + 1);
  // The re-associated tracks continue: the next frame matches them by id.
  const FeatureSet f3 = extractor->Extract(View(a, 8, 0));
  const TrackingResult r3 = tracker.Track(f3.keypoints, f3.descriptors, cv::Size(640, 480));
  int continued_landmarks = 0;
  for (size_t i = 0; i < f3.size(); ++i)
    continued_landmarks += first.count(r3.track_ids[i]) ? 1 : 0;
  EXPECT_GT(continued_landmarks, 0.4 * f0.size());
  // A second call finds nothing more to do for tracks already seen.
  EXPECT_TRUE(tracker.Reassociate({}).empty());
}

TEST(Tracker, EmptyFramesLoseNothingButTheirOwnFeatures) {
  Tracker tracker(TrackerOptions{}, DescriptorKind::kBinary);
  const TrackingResult r = tracker.Track({}, cv::Mat(0, 32, CV_8U), cv::Size(640, 480));
  EXPECT_EQ(r.matched, 0);
  EXPECT_TRUE(r.track_ids.empty());
  EXPECT_EQ(tracker.LengthStats().tracks, 0);
  EXPECT_THROW(tracker.Track({cv::KeyPoint(1, 1, 7)}, cv::Mat(0, 32, CV_8U), cv::Size(640, 480)),
               std::invalid_argument);
}

}  // namespace
}  // namespace rsslam
