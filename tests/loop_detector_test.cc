// Loop detector on real images: no loop where the camera never revisits
// (KITTI 01, 06), and the right loops when a sequence is driven again
// (KITTI 06 shown a second time with fresh image noise). The vocabulary is
// trained on other data (EuRoC, TUM, ScanNet), never on the test images.
#include <gtest/gtest.h>

#include <random>

#include <opencv2/imgproc.hpp>

#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/features.h"
#include "rsslam/frontends/image_io.h"
#include "rsslam/vocab/loop_detector.h"
#include "test_data.h"

namespace rsslam {
namespace {

DescriptorSet ToSet(const FeatureSet& f) {
  return DescriptorSet::FromRows(DescriptorType::kBinary256, f.descriptors.rows, f.descriptors.data,
                                 f.descriptors.step[0]);
}

FeatureOptions Orb() {
  FeatureOptions fo;
  fo.num_features = 1000;
  return fo;
}

class LoopDetectorRealData : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto euroc = testing::SharedDataPath("euroc/V1_01_easy_head95/mav0/cam0/data");
    const auto scannet = testing::SharedDataPath("scannet_pairs/images");
    const auto tum = testing::SharedDataPath("tum_rgbd/rgbd_dataset_freiburg1_desk_head9/rgb");
    if (euroc.empty() || scannet.empty() || tum.empty()) return;
    const auto orb = FeatureExtractor::Create(Orb());
    std::vector<DescriptorSet> train;
    for (const auto& dir : {euroc, scannet, tum}) {
      std::vector<std::filesystem::path> files;
      for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (size_t i = 0; i < files.size(); i += (dir == euroc ? 2 : 1))
        train.push_back(ToSet(orb->Extract(LoadImage(files[i].string(), ImageKind::kGray8))));
    }
    VocabularyOptions o;
    o.k = 10;
    o.L = 4;
    vocabulary_ = new std::shared_ptr<const Vocabulary>(std::make_shared<const Vocabulary>(Vocabulary::Train(train, o)));
  }
  static void TearDownTestSuite() {
    delete vocabulary_;
    vocabulary_ = nullptr;
  }

  // The frames of a KITTI sequence (left images), optionally with Gaussian
  // noise and a gain change (a second drive is never the same image).
  static std::vector<LoopFrame> KittiFrames(const std::string& sequence, PinholeCamera* camera, double noise,
                                            uint64_t seed, int64_t first_id) {
    DatasetOptions o;
    o.kind = DatasetKind::kKitti;
    o.path = testing::SharedDataPath("kitti_odometry").string();
    o.sequence = sequence;
    o.sensor = SensorKind::kMono;
    const auto dataset = OpenDataset(o);
    *camera = dataset->calibration().camera;
    const auto orb = FeatureExtractor::Create(Orb());
    std::vector<LoopFrame> frames;
    cv::RNG rng(seed);
    for (size_t i = 0; i < dataset->size(); ++i) {
      cv::Mat img = dataset->Load(i).left;
      if (noise > 0) {
        cv::Mat n(img.size(), CV_32F);
        rng.fill(n, cv::RNG::NORMAL, 0, noise);
        cv::Mat f;
        img.convertTo(f, CV_32F, 0.9, 8);
        f += n;
        f.convertTo(img, CV_8U);
      }
      const FeatureSet fs = orb->Extract(img);
      LoopFrame frame;
      frame.frame_id = first_id + static_cast<int64_t>(i);
      frame.descriptors = ToSet(fs);
      for (const auto& kp : fs.keypoints) frame.bearings.push_back(camera->Bearing({kp.pt.x, kp.pt.y}));
      frames.push_back(std::move(frame));
    }
    return frames;
  }

  static LoopDetectorOptions Options() {
    LoopDetectorOptions o;
    // 51-frame excerpts: frames 30 back are 27 m (01) to 35 m (06) behind. At
    // 20 frames a forward camera on the KITTI 01 highway still sees the same
    // road ahead, and verification (correctly) accepts that overlap.
    o.exclude_recent = 30;
    return o;
  }

  static std::shared_ptr<const Vocabulary>* vocabulary_;
};
std::shared_ptr<const Vocabulary>* LoopDetectorRealData::vocabulary_ = nullptr;

#define REQUIRE_VOCABULARY()                                                                  \
  RSSLAM_REQUIRE_SHARED_DATA(kitti_dir, "kitti_odometry/sequences/06");                       \
  if (!vocabulary_) GTEST_SKIP() << "training images (EuRoC, ScanNet, TUM) not found"

TEST(LoopDetectorOptions, DefaultsValidAndBadValuesRejected) {
  std::string error;
  EXPECT_TRUE(LoopDetectorOptions().IsValid(&error)) << error;
  LoopDetectorOptions o;
  o.min_inliers = 2;
  EXPECT_FALSE(o.IsValid(&error));
  o = LoopDetectorOptions();
  o.ratio = 1.5;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_STREQ(ToString(LoopStatus::kGeometryFailed), "geometry_failed");
}

TEST_F(LoopDetectorRealData, NoFalseLoopWithoutRevisitOnKitti01And06) {
  REQUIRE_VOCABULARY();
  for (const char* seq : {"01", "06"}) {
    PinholeCamera camera;
    const auto frames = KittiFrames(seq, &camera, 0, 1, 0);
    LoopDetector detector(*vocabulary_, StereoRig{camera, 0}, Options());
    int candidates = 0;
    for (const auto& f : frames) {
      const LoopResult r = detector.Process(f);
      EXPECT_FALSE(r.detected()) << "KITTI " << seq << " frame " << f.frame_id << " matched " << r.match_frame
                                 << " (inliers " << r.inliers << ")";
      candidates += r.status == LoopStatus::kGeometryFailed || r.status == LoopStatus::kNotConsistent;
    }
    std::printf("KITTI %s: %zu frames, %d rejected candidates, no loop\n", seq, frames.size(), candidates);
  }
}

TEST_F(LoopDetectorRealData, SecondDriveOfKitti06ClosesLoopsToTheSameFrames) {
  REQUIRE_VOCABULARY();
  PinholeCamera camera;
  const auto first = KittiFrames("06", &camera, 0, 1, 0);
  const auto second = KittiFrames("06", &camera, 4.0, 2, 1000);
  LoopDetector detector(*vocabulary_, StereoRig{camera, 0}, Options());
  for (const auto& f : first) EXPECT_FALSE(detector.Process(f).detected());
  int detected = 0, correct = 0;
  for (const auto& f : second) {
    const LoopResult r = detector.Process(f);
    if (!r.detected()) continue;
    ++detected;
    // The match is the same place of the first drive (ids 0..50), not a
    // recent frame of the second.
    const int64_t expected = f.frame_id - 1000;
    EXPECT_LE(std::abs(r.match_frame - expected), 2) << "frame " << f.frame_id << " matched " << r.match_frame;
    correct += std::abs(r.match_frame - expected) <= 2;
    EXPECT_GE(r.inliers, 30);
    EXPECT_EQ(r.inlier_pairs.size(), size_t(r.inliers));
    // The same viewpoint: the relative rotation is small.
    const double angle = std::acos(std::clamp((r.R_match_query.trace() - 1) / 2, -1.0, 1.0));
    EXPECT_LT(angle, 0.1) << "frame " << f.frame_id;
  }
  const double recall = double(detected) / second.size();
  std::printf("second drive: %d of %zu frames closed a loop (recall %.2f), %d correct\n", detected, second.size(),
              recall, correct);
  EXPECT_EQ(correct, detected);  // precision 100%
  // Frames before the consistency window fills (and the recent-window
  // exclusion) cannot close loops; most others must.
  EXPECT_GT(recall, 0.6);
}

TEST_F(LoopDetectorRealData, MatchByNodeOfAnImageWithItselfIsTheIdentity) {
  REQUIRE_VOCABULARY();
  PinholeCamera camera;
  const auto frames = KittiFrames("06", &camera, 0, 1, 0);
  const Vocabulary& voc = **vocabulary_;
  BowVector bow;
  DirectIndex direct;
  voc.Transform(frames[10].descriptors, &bow, &direct, 2);
  const auto matches = MatchByNode(frames[10].descriptors, direct, frames[10].descriptors, direct, 50, 1.0);
  // Identical rows match themselves (duplicates of a row may tie).
  ASSERT_GT(matches.size(), frames[10].descriptors.size() * 9 / 10);
  int identity = 0;
  for (const auto& m : matches) identity += m.first == m.second;
  EXPECT_GT(identity, int(matches.size()) * 95 / 100);
}

}  // namespace
}  // namespace rsslam
