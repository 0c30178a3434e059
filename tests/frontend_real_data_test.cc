// The frontend end to end on the real excerpts (KITTI 01 and 06 stereo, TUM
// fr1/desk RGB-D, EuRoC V1_01 stereo), through the dataset readers. Checks
// properties (inlier ratio against the ground-truth epipolar geometry, track
// lengths, gating) and prints the per-sequence numbers for the note.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <iomanip>
#include <iostream>
#include <set>
#include <opencv2/imgproc.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/core/se3.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/image_io.h"
#include "test_data.h"

namespace rsslam {
namespace {

DatasetOptions Kitti(const std::filesystem::path& root, const std::string& seq) {
  DatasetOptions o;
  o.kind = DatasetKind::kKitti;
  o.path = root.string();
  o.sequence = seq;
  o.sensor = SensorKind::kStereo;
  return o;
}

DatasetOptions Tum(const std::filesystem::path& root) {
  DatasetOptions o;
  o.kind = DatasetKind::kTumRgbd;
  o.path = root.string();
  o.sensor = SensorKind::kRgbd;
  return o;
}

DatasetOptions Euroc(const std::filesystem::path& root) {
  DatasetOptions o;
  o.kind = DatasetKind::kEuroc;
  o.path = root.string();
  o.sensor = SensorKind::kStereo;
  return o;
}

FrontendOptions KittiFrontend() {
  FrontendOptions o;
  o.sensor = SensorKind::kStereo;
  o.features.num_features = 2000;
  return o;
}

// Sampson distance (px) of a match to the epipolar geometry of T_c1_c2
// (p_c1 = R p_c2 + t, E = [t]x R, x1^T E x2 = 0; Hartley & Zisserman eq. 11.9).
double SampsonPx(const SE3& T_c1_c2, const PinholeCamera& cam, const cv::Point2f& a,
                 const cv::Point2f& b) {
  const Eigen::Matrix3d E = Hat(T_c1_c2.translation().normalized()) * T_c1_c2.rotation();
  const Eigen::Vector3d x1((a.x - cam.cx) / cam.fx, (a.y - cam.cy) / cam.fy, 1);
  const Eigen::Vector3d x2((b.x - cam.cx) / cam.fx, (b.y - cam.cy) / cam.fy, 1);
  const Eigen::Vector3d Ex2 = E * x2, Etx1 = E.transpose() * x1;
  const double num = x1.dot(Ex2);
  const double den = Ex2.head<2>().squaredNorm() + Etx1.head<2>().squaredNorm();
  return std::sqrt(num * num / den) * cam.fx;
}

struct StageStats {
  std::string name;
  long long matches = 0, inliers = 0;
  double Ratio() const { return matches ? double(inliers) / matches : 0; }
};

// Matches consecutive frames (query: frame k+1, train: frame k) and
// measures the inlier ratio after the ratio test and after each filter.
std::vector<StageStats> FilterInlierRatios(const Dataset& ds, const FeatureOptions& fo,
                                           double threshold_px, size_t frames) {
  const auto extractor = FeatureExtractor::Create(fo);
  const MatcherOptions mo;
  const MatchFilterOptions filters;
  std::vector<StageStats> stats;
  const PinholeCamera& cam = ds.calibration().camera;
  Frame prev = ds.Load(0);
  FeatureSet fprev = extractor->Extract(prev.left);
  for (size_t k = 1; k < std::min(frames, ds.size()); ++k) {
    Frame cur = ds.Load(k);
    FeatureSet fcur = extractor->Extract(cur.left);
    if (!prev.T_w_c || !cur.T_w_c) continue;
    const SE3 T_p_c = prev.T_w_c->Inverse() * *cur.T_w_c;
    std::vector<cv::Point2f> q, t;
    for (const auto& kp : fcur.keypoints) q.push_back(kp.pt);
    for (const auto& kp : fprev.keypoints) t.push_back(kp.pt);
    const auto train = DescriptorIndex::Create(fprev.descriptors, fprev.kind);
    const auto query = DescriptorIndex::Create(fcur.descriptors, fcur.kind);
    const auto reverse = ReverseBestMatches(fprev.descriptors, *query);
    const MatchGeometry g{&q, &t, cur.left.size(), prev.left.size()};
    std::vector<Match> ms = MatchDescriptors(fcur.descriptors, *train, mo);
    size_t s = 0;
    auto record = [&](const std::string& name) {
      if (stats.size() <= s) stats.push_back({name});
      for (const auto& m : ms)
        stats[s].inliers += SampsonPx(T_p_c, cam, t[m.train], q[m.query]) < threshold_px ? 1 : 0;
      stats[s].matches += static_cast<long long>(ms.size());
      ++s;
    };
    record("ratio");
    ms = FilterIntersection(ms, g, filters.intersection_margin_px);
    record("intersection");
    ms = FilterUnicity(ms);
    record("unicity");
    ms = FilterBijective(ms, reverse);
    record("bijective");
    ms = FilterDirectionality(ms, g, filters);
    record("directionality");
    ms = FilterDispersion(ms, g, filters.dispersion_min_px);
    record("dispersion");
    prev = std::move(cur);
    fprev = std::move(fcur);
  }
  return stats;
}

void PrintStages(const std::string& seq, const std::vector<StageStats>& stats) {
  std::cout << "[frontend numbers] " << seq << " matches (inlier ratio) after each stage:";
  for (const auto& s : stats)
    std::cout << " " << s.name << " " << s.matches << " (" << std::fixed << std::setprecision(3)
              << s.Ratio() << ")";
  std::cout << "\n";
}

TEST(FrontendRealData, FiltersRaiseTheEpipolarInlierRatioOnKitti) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  for (const std::string seq : {"01", "06"}) {
    const auto ds = OpenDataset(Kitti(root, seq));
    FeatureOptions fo;
    fo.num_features = 2000;
    const auto stats = FilterInlierRatios(*ds, fo, 2.0, 51);
    PrintStages("kitti_" + seq, stats);
    ASSERT_EQ(stats.size(), 6u);
    EXPECT_GT(stats.back().Ratio(), 0.9) << seq;
    EXPECT_GE(stats.back().Ratio(), stats.front().Ratio()) << seq;
    EXPECT_GT(stats.back().matches, 50 * 200) << seq;  // > 200 matches a pair
  }
}

TEST(FrontendRealData, FiltersOnTumRgbd) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "tum_rgbd/rgbd_dataset_freiburg1_desk_head9");
  const auto ds = OpenDataset(Tum(root));
  const FrontendOptions munoz = MunozRgbdOptions();
  const auto stats = FilterInlierRatios(*ds, munoz.features, 3.0, 9);
  PrintStages(ds->name() + " (shi_tomasi+orb)", stats);
  ASSERT_EQ(stats.size(), 6u);
  // fr1/desk moves fast (motion blur); ground truth at 100 Hz is interpolated.
  EXPECT_GT(stats.back().Ratio(), 0.8);
  EXPECT_GE(stats.back().Ratio(), stats.front().Ratio());
}

struct RunSummary {
  FrontendStats stats;
  std::vector<FrameMeasurements> frames;
  double mean_features = 0, mean_matched = 0, mean_3d = 0;
};

RunSummary RunFrontend(const Dataset& ds, const FrontendOptions& o, const std::string& label) {
  auto frontend = Frontend::Create(o, ds.calibration());
  RunSummary r;
  long long matched = 0, with3d = 0, feats = 0;
  int processed = 0;
  for (size_t i = 0; i < ds.size(); ++i) {
    FrameMeasurements m = frontend->Process(ds.Load(i));
    const FrameReport rep = frontend->last_report();
    if (!m.skipped) {
      ++processed;
      feats += static_cast<long long>(m.features.size());
      matched += rep.tracking.matched;
      with3d += rep.with_3d;
    }
    r.frames.push_back(std::move(m));
  }
  r.stats = frontend->Stats();
  if (processed) {
    r.mean_features = double(feats) / processed;
    r.mean_matched = double(matched) / processed;
    r.mean_3d = double(with3d) / processed;
  }
  const auto& t = r.stats.tracks;
  std::cout << "[frontend numbers] " << label << ": frames " << r.stats.frames << " skipped "
            << r.stats.skipped << " features/frame " << std::fixed << std::setprecision(1)
            << r.mean_features << " matched-to-previous/frame " << r.mean_matched
            << " with-3d/frame " << r.mean_3d << " tracks " << t.tracks << " mean length "
            << std::setprecision(2) << t.mean_length << " (matched tracks " << t.mean_length_matched
            << ") median " << t.median_length << " max " << t.max_length << "\n";
  return r;
}

void CheckTimings(const FrameMeasurements& m, const char* depth_stage) {
  for (const char* stage : {"gate", "detect", "describe", "match", "filter", "total"}) {
    bool found = false;
    for (const auto& [name, ms] : m.timings.ms) found |= name == stage;
    EXPECT_TRUE(found) << stage;
  }
  EXPECT_GT(m.timings.Get(depth_stage), 0.0);
  EXPECT_GE(m.timings.Get("total"), m.timings.Get("detect") + m.timings.Get(depth_stage));
}

TEST(FrontendRealData, KittiEndToEndTracksPersistAndNothingIsGated) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  for (const std::string seq : {"01", "06"}) {
    const auto ds = OpenDataset(Kitti(root, seq));
    const RunSummary r = RunFrontend(*ds, KittiFrontend(), "kitti_" + seq);
    EXPECT_EQ(r.stats.skipped, 0) << "a moving car must not be gated";
    EXPECT_EQ(r.stats.frames, static_cast<int>(ds->size()));
    EXPECT_GT(r.mean_features, 1500);
    EXPECT_GT(r.mean_3d, 0.3 * r.mean_features);
    for (const auto& m : r.frames) {
      CheckTimings(m, "stereo");
      EXPECT_EQ(m.sensor, SensorKind::kStereo);
    }
    if (seq == "06") {
      EXPECT_GT(r.stats.tracks.mean_length_matched, 3.0);
    }
    // Ids of one frame are distinct.
    for (const auto& m : r.frames) {
      std::set<int64_t> ids;
      for (const auto& f : m.features) ids.insert(f.track_id);
      EXPECT_EQ(ids.size(), m.features.size());
    }
  }
}

TEST(FrontendRealData, TumEndToEnd) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "tum_rgbd/rgbd_dataset_freiburg1_desk_head9");
  const auto ds = OpenDataset(Tum(root));
  for (FeatureType type : {FeatureType::kShiTomasi, FeatureType::kOrb}) {
    FrontendOptions o = MunozRgbdOptions();
    o.features.type = type;
    const RunSummary r = RunFrontend(*ds, o, ds->name() + " " + ToString(type));
    EXPECT_EQ(r.stats.skipped, 0);  // fr1/desk moves several px a frame
    EXPECT_GT(r.mean_3d, 0.5 * r.mean_features);
    // Exact matching (the default index): 0.349 of the features matched with
    // Shi-Tomasi, measured; the true second neighbour makes the ratio test
    // stricter than LSH's approximate one did.
    EXPECT_GT(r.mean_matched, 0.33 * r.mean_features);
    for (const auto& m : r.frames) CheckTimings(m, "depth");
  }
}

TEST(FrontendRealData, EurocStandingStillIsGated) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "euroc/V1_01_easy_head95");
  const auto ds = OpenDataset(Euroc(root));
  FrontendOptions o;
  o.sensor = SensorKind::kStereo;
  o.gate.enabled = true;
  const RunSummary gated = RunFrontend(*ds, o, ds->name() + " gate on");
  // The MAV stands still (1.7 cm over the clip): nearly every frame is gated.
  EXPECT_GT(gated.stats.skipped, 0.8 * ds->size());
  EXPECT_FALSE(gated.frames.front().skipped);
  for (const auto& m : gated.frames) {
    if (m.skipped) {
      EXPECT_TRUE(m.features.empty());
    }
  }
  o.gate.enabled = false;
  const RunSummary all = RunFrontend(*ds, o, ds->name() + " gate off");
  EXPECT_EQ(all.stats.skipped, 0);
  EXPECT_GT(all.mean_3d, 0.3 * all.mean_features);
  // Standing still, tracks last: most features continue their track.
  EXPECT_GT(all.mean_matched, 0.6 * all.mean_features);
  EXPECT_GT(all.stats.tracks.mean_length_matched, 4);
}

// With ORB the gate finds its own corners; with Shi-Tomasi it tracks the
// features' corners (one detection a frame, frontend.cc).
TEST(FrontendRealData, RepeatedImageIsGated) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  const auto ds = OpenDataset(Kitti(root, "06"));
  for (FeatureType type : {FeatureType::kOrb, FeatureType::kShiTomasi}) {
    SCOPED_TRACE(ToString(type));
    FrontendOptions options = KittiFrontend();
    options.features.type = type;
    options.gate.enabled = true;
    auto frontend = Frontend::Create(options, ds->calibration());
    Frame f = ds->Load(10);
    int skipped = 0;
    for (int i = 0; i < 5; ++i) {
      f.index = i;
      const FrameMeasurements m = frontend->Process(f);
      skipped += m.skipped ? 1 : 0;
      if (i > 0) {
        EXPECT_GE(frontend->last_report().gate.tracked, options.gate.min_tracked);
      }
    }
    EXPECT_EQ(skipped, 4);
    EXPECT_EQ(frontend->Stats().skipped, 4);
    EXPECT_FALSE(frontend->Process(ds->Load(12)).skipped);  // the car moved on
  }
}

TEST(FrontendRealData, BadInput) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  const auto ds = OpenDataset(Kitti(root, "01"));
  ::rsslam::testing::TempDir tmp;
  // Missing and truncated images raise at load time, naming the file.
  const std::string missing = (tmp.path() / "missing.png").string();
  try {
    LoadImage(missing, ImageKind::kGray8);
    FAIL() << "missing image accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos);
  }
  const std::string src = (root / "sequences/01/image_0/000000.png").string();
  std::ifstream in(src, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string truncated = (tmp.path() / "truncated.png").string();
  std::ofstream(truncated, std::ios::binary).write(bytes.data(), bytes.size() / 2);
  EXPECT_THROW(LoadImage(truncated, ImageKind::kGray8), InputError);

  auto frontend = Frontend::Create(KittiFrontend(), ds->calibration());
  Frame good = ds->Load(0);
  EXPECT_GT(frontend->Process(good).features.size(), 1000u);
  // An all-black frame: an empty measurement, recorded, no crash.
  Frame black = good;
  black.index = 1;
  black.left = cv::Mat::zeros(good.left.size(), CV_8U);
  black.right = cv::Mat::zeros(good.right.size(), CV_8U);
  const FrameMeasurements m = frontend->Process(black);
  EXPECT_FALSE(m.skipped);
  EXPECT_TRUE(m.features.empty());
  EXPECT_EQ(m.frame_index, 1);
  EXPECT_EQ(frontend->Stats().empty, 1);
  // The next real frame is processed normally (its tracks are new).
  Frame next = ds->Load(1);
  EXPECT_GT(frontend->Process(next).features.size(), 1000u);
  // A right image of another size: a clear error naming both sizes.
  Frame bad = ds->Load(2);
  cv::resize(bad.right, bad.right, cv::Size(640, 480));
  try {
    frontend->Process(bad);
    FAIL() << "right image of another size accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("640x480"), std::string::npos) << what;
    EXPECT_NE(what.find("1241x376"), std::string::npos) << what;
  }
  Frame no_right = ds->Load(3);
  no_right.right.release();
  EXPECT_THROW(frontend->Process(no_right), InputError);
  Frame empty = ds->Load(3);
  empty.left.release();
  EXPECT_THROW(frontend->Process(empty), InputError);
}

}  // namespace
}  // namespace rsslam
