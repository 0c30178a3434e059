// Stereo matching and triangulation: a synthetic pair of known disparity,
// KITTI 01/06 (depth range, consistency with the ground-truth motion), and
// rendered simulator sequences (3D error against the true depth, track ids
// against the true points).
#include <gtest/gtest.h>

#include <algorithm>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <random>
#include <Eigen/Eigenvalues>

#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/frontends/stereo_matcher.h"
#include "test_data.h"

namespace rsslam {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

cv::Mat Texture(int w, int h, uint32_t seed) {
  cv::Mat img(h, w, CV_8U, cv::Scalar(128));
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> x(0, w - 1), y(0, h - 1), r(3, 14), g(0, 255);
  for (int i = 0; i < w * h / 120; ++i)
    cv::circle(img, {x(rng), y(rng)}, r(rng), cv::Scalar(g(rng)), cv::FILLED);
  cv::GaussianBlur(img, img, cv::Size(5, 5), 1.2);
  return img;
}

TEST(StereoMatcher, OptionsDefaultsValid) {
  std::string error;
  EXPECT_TRUE(StereoMatcherOptions{}.IsValid(&error)) << error;
  StereoMatcherOptions o;
  o.max_disparity_px = 0.5;
  EXPECT_FALSE(o.IsValid(&error));
  StereoRig bad_rig{{500, 500, 320, 240, 640, 480}, 0};
  EXPECT_THROW(StereoMatcher(StereoMatcherOptions{}, bad_rig), std::invalid_argument);
}

// A textured 640x480 left image and its right image shifted by a constant
// image disparity, right(x, y) = left(x + d, y), with their ORB features.
struct ShiftedPair {
  cv::Mat left, right;
  FeatureSet fl, fr;
};
ShiftedPair MakeShiftedPair(double image_disparity) {
  ShiftedPair p;
  p.left = Texture(640, 480, 5);
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, image_disparity, 0, 1, 0);
  cv::warpAffine(p.left, p.right, M, p.left.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REFLECT);
  FeatureOptions fo;
  fo.num_features = 800;
  const auto extractor = FeatureExtractor::Create(fo);
  p.fl = extractor->Extract(p.left);
  p.fr = extractor->Extract(p.right);
  return p;
}

TEST(StereoMatcher, RecoversAKnownSubpixelDisparityAndItsDepth) {
  const StereoRig rig{{500, 500, 320, 240, 640, 480}, 0.5};
  const double disparity = 12.3;  // px: depth 500 * 0.5 / 12.3 = 20.3 m
  const ShiftedPair pair = MakeShiftedPair(disparity);
  const cv::Mat &left = pair.left, &right = pair.right;
  const FeatureSet &fl = pair.fl, &fr = pair.fr;
  StereoMatcher matcher(StereoMatcherOptions{}, rig);
  StereoReport report;
  const auto matches = matcher.Match(left, fl, right, fr, &report);
  EXPECT_GT(matches.size(), 0.5 * fl.size());
  EXPECT_EQ(report.refined, static_cast<int>(matches.size()));
  std::vector<double> err;
  for (const auto& m : matches) err.push_back(std::abs(fl.keypoints[m.left].pt.x - m.u_right - disparity));
  EXPECT_LT(Median(err), 0.1);
  std::sort(err.begin(), err.end());
  EXPECT_LT(err[err.size() * 95 / 100], 0.5);

  std::vector<Feature> features(fl.size());
  EXPECT_EQ(matcher.Triangulate(matches, fl, &features), static_cast<int>(matches.size()));
  std::vector<double> depth_err;
  for (const auto& m : matches) {
    const Feature& f = features[m.left];
    ASSERT_TRUE(f.p_c.has_value());
    ASSERT_TRUE(f.HasStereo());
    depth_err.push_back(std::abs(f.p_c->z() - 500 * 0.5 / disparity) / (500 * 0.5 / disparity));
    // Covariance: symmetric positive definite, depth the most uncertain
    // axis, and equal to J Sigma J^T of the rig's Triangulate, Sigma the
    // shared-keypoint covariance: the keypoint's sigma (octave-scaled) on
    // uL, uR and v together, disparity_sigma_px on the disparity alone.
    const Eigen::Matrix3d& C = f.cov_p_c;
    EXPECT_LT((C - C.transpose()).norm(), 1e-12);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvalues().minCoeff(), 0);
    EXPECT_GT(C(2, 2), C(0, 0));
    Eigen::Matrix3d J;
    rig.Triangulate(Eigen::Vector3d(fl.keypoints[m.left].pt.x, f.u_right, fl.keypoints[m.left].pt.y), &J);
    const double s = std::pow(1.2, std::max(fl.keypoints[m.left].octave, 0));
    const double sd = StereoMatcherOptions{}.disparity_sigma_px;
    Eigen::Matrix3d Sigma;
    Sigma << s * s, s * s, 0, s * s, s * s + sd * sd, 0, 0, 0, s * s;
    EXPECT_LT((C - J * Sigma * J.transpose()).norm(), 1e-9 * C.norm());
    // The depth's variance is the disparity's alone, scaled by (dZ/dd)^2:
    // the keypoint's error moves the point across the ray, not along it.
    const double Z = f.p_c->z(), d = fl.keypoints[m.left].pt.x - f.u_right;
    EXPECT_NEAR(C(2, 2), (Z / d) * (Z / d) * sd * sd, 1e-9 * C(2, 2));
  }
  EXPECT_LT(Median(depth_err), 0.01);
  // Wrongly sized pair: an error, not a guess.
  EXPECT_THROW(matcher.Match(left, fl, right(cv::Rect(0, 0, 600, 480)), fr), std::invalid_argument);
}

// Sub-pixel disparities a quarter pixel from the integer: the refinement's
// signed error stays small there, where a parabola through SAD costs pulls
// the estimate toward the integer (pixel locking: KITTI 06's disparities
// piled up within 0.1 px of integers, 26% of them against 20% uniform).
// The right image is shifted by linear interpolation, so its SAD cost is
// near the V fit's ideal; the V fit's slight overcorrection on KITTI
// (24% within 0.1 px of a half) does not show here.
TEST(StereoMatcher, SubpixelDisparityIsNotPulledToTheInteger) {
  const StereoRig rig{{500, 500, 320, 240, 640, 480}, 0.5};
  StereoMatcher matcher(StereoMatcherOptions{}, rig);
  for (const double disparity : {12.25, 12.5, 12.75}) {
    const ShiftedPair pair = MakeShiftedPair(disparity);
    const auto matches = matcher.Match(pair.left, pair.fl, pair.right, pair.fr);
    ASSERT_GT(matches.size(), 0.5 * pair.fl.size());
    std::vector<double> signed_err;
    for (const auto& m : matches)
      signed_err.push_back(pair.fl.keypoints[m.left].pt.x - m.u_right - disparity);
    const double bias = Median(signed_err);
    std::cout << "disparity " << disparity << ": median signed error " << bias << " px over "
              << matches.size() << " matches\n";
    EXPECT_LT(std::abs(bias), 0.04) << "disparity " << disparity;
  }
}

// A rig whose right principal point is 0.8 px right of the calibration's:
// the images show d - 0.8 px; with disparity_offset_px = 0.8 the features
// carry the corrected right column and the true depth.
TEST(StereoMatcher, DisparityOffsetCorrectsTheRightColumnAndTheDepth) {
  const StereoRig rig{{500, 500, 320, 240, 640, 480}, 0.5};
  const double true_disparity = 12.3, offset = 0.8;
  const ShiftedPair pair = MakeShiftedPair(true_disparity - offset);
  const FeatureSet& fl = pair.fl;
  StereoMatcherOptions plain_options, corrected_options;
  corrected_options.disparity_offset_px = offset;
  const StereoMatcher plain(plain_options, rig), corrected(corrected_options, rig);
  const auto matches = corrected.Match(pair.left, fl, pair.right, pair.fr);
  ASSERT_GT(matches.size(), 0.5 * fl.size());
  std::vector<Feature> a(fl.size()), b(fl.size());
  plain.Triangulate(matches, fl, &a);
  corrected.Triangulate(matches, fl, &b);
  std::vector<double> plain_err, corrected_err;
  const double depth = 500 * 0.5 / true_disparity;
  for (const auto& m : matches) {
    ASSERT_TRUE(a[m.left].p_c && b[m.left].p_c);
    EXPECT_NEAR(b[m.left].u_right, a[m.left].u_right - offset, 1e-12);
    EXPECT_NEAR(m.u_right, a[m.left].u_right, 1e-12);  // the match keeps the measured column
    plain_err.push_back((a[m.left].p_c->z() - depth) / depth);
    corrected_err.push_back((b[m.left].p_c->z() - depth) / depth);
  }
  EXPECT_NEAR(Median(plain_err), offset / (true_disparity - offset), 0.01);  // +7%
  EXPECT_LT(std::abs(Median(corrected_err)), 0.01);
  StereoMatcherOptions bad;
  bad.disparity_offset_px = std::numeric_limits<double>::quiet_NaN();
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
}

TEST(StereoMatcher, NoFeaturesNoMatches) {
  const StereoRig rig{{500, 500, 320, 240, 640, 480}, 0.5};
  StereoMatcher matcher(StereoMatcherOptions{}, rig);
  const cv::Mat black = cv::Mat::zeros(480, 640, CV_8U);
  FeatureSet empty;
  EXPECT_TRUE(matcher.Match(black, empty, black, empty).empty());
}

DatasetOptions Kitti(const std::filesystem::path& root, const std::string& seq) {
  DatasetOptions o;
  o.kind = DatasetKind::kKitti;
  o.path = root.string();
  o.sequence = seq;
  o.sensor = SensorKind::kStereo;
  return o;
}

TEST(StereoFrontendKitti, DepthsArePositiveAndAgreeWithTheGroundTruthMotion) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  for (const std::string seq : {"01", "06"}) {
    const auto ds = OpenDataset(Kitti(root, seq));
    FrontendOptions o;
    o.features.num_features = 2000;
    auto frontend = Frontend::Create(o, ds->calibration());
    long long points = 0, in_range = 0;
    std::vector<double> motion_err;
    std::map<int64_t, Eigen::Vector3d> prev_points;
    SE3 T_w_prev;
    for (size_t i = 0; i < std::min<size_t>(ds->size(), 20); ++i) {
      const Frame frame = ds->Load(i);
      const FrameMeasurements m = frontend->Process(frame);
      std::map<int64_t, Eigen::Vector3d> points_now;
      const SE3 T_now_prev = frame.T_w_c->Inverse() * T_w_prev;
      for (const auto& f : m.features) {
        if (!f.p_c) continue;
        ++points;
        EXPECT_GT(f.p_c->z(), 0);
        in_range += f.p_c->z() >= 2 && f.p_c->z() <= 80 ? 1 : 0;
        points_now[f.track_id] = *f.p_c;
        auto it = prev_points.find(f.track_id);
        if (i > 0 && it != prev_points.end() && f.p_c->z() < 20)
          motion_err.push_back((T_now_prev * it->second - *f.p_c).norm() / f.p_c->z());
      }
      prev_points = std::move(points_now);
      T_w_prev = *frame.T_w_c;
    }
    const double frac = double(in_range) / points;
    const double med = Median(motion_err);
    std::cout << "[frontend numbers] kitti_" << seq << " stereo: points " << points
              << " in 2..80 m " << std::fixed << std::setprecision(3) << frac
              << " median |T p1 - p2| / z (z < 20 m, tracked) " << med << " over "
              << motion_err.size() << "\n";
    EXPECT_GT(points, 20 * 800);
    // KITTI 01 is a highway: much of the scene (hills, sky line) lies beyond 80 m.
    EXPECT_GT(frac, seq == "06" ? 0.9 : 0.6) << seq;
    // Stereo points of one track in two frames, moved by the true motion,
    // agree to a few percent of their depth.
    EXPECT_LT(med, 0.03) << seq;
  }
}

// A rendered stereo street (KITTI-like baseline) moving, or standing still.
SimulationOptions StreetStereo(const std::string& profile, int frames) {
  return ParseSimulationOptions(
      "seed: 5\n"
      "camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}\n"
      "stereo: {baseline: 0.54}\n"
      "image_noise: {sigma: 1.0, seed: 21}\n"
      "preset: {name: street_canyon, size: [160, 16, 12], texture: {kind: mixed, scale: 0.8, texel_size: 0.03}}\n"
      "trajectory: {profile: " + profile + ", duration: 10, speed: 4.0, start: [-70, 0, 1.6], seed: 22}\n"
      "frames: " + std::to_string(frames) + "\n",
      "street_stereo.yaml");
}

DatasetCalibration StereoCalibration(const Simulation& sim) {
  DatasetCalibration calib;
  calib.camera = sim.options().camera;
  calib.stereo = sim.options().Rig();
  return calib;
}

// True depth at uv when the 3x3 neighbourhood is smooth (not on a depth edge).
std::optional<double> TrueDepth(const cv::Mat& true_depth, const Eigen::Vector2d& uv) {
  const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
  if (u < 1 || v < 1 || u >= true_depth.cols - 1 || v >= true_depth.rows - 1) return std::nullopt;
  double lo = 1e9, hi = 0;
  for (int y = v - 1; y <= v + 1; ++y)
    for (int x = u - 1; x <= u + 1; ++x) {
      const double z = true_depth.at<float>(y, x);
      lo = std::min(lo, z);
      hi = std::max(hi, z);
    }
  const double z = true_depth.at<float>(v, u);
  if (!(lo > 0) || hi - lo > 0.02 * z) return std::nullopt;
  return z;
}

TEST(StereoFrontendSim, PointsMatchTheTruthAndTrackIdsDoNotJump) {
  const Simulation sim(StreetStereo("smooth", 30));
  const DatasetCalibration calib = StereoCalibration(sim);
  FrontendOptions o;
  o.features.num_features = 1500;
  auto frontend = Frontend::Create(o, calib);
  std::vector<double> rel_err;
  std::map<int64_t, Eigen::Vector3d> last_p_w;  // track -> true world point last seen
  std::map<int64_t, bool> jumped;
  int skipped = 0;
  for (size_t i = 0; i < sim.size(); ++i) {
    const SimFrame s = sim.Render(i);
    const FrameMeasurements m = frontend->Process(ToDatasetFrame(s));
    skipped += m.skipped ? 1 : 0;
    const PinholeCamera& cam = calib.camera;
    for (const auto& f : m.features) {
      const auto z = TrueDepth(s.true_depth, f.uv);
      if (!z) continue;
      const Eigen::Vector3d p_true = cam.Backproject(f.uv, *z);
      if (f.p_c && *z < 20) rel_err.push_back((*f.p_c - p_true).norm() / *z);
      const Eigen::Vector3d p_w = s.T_w_c * p_true;
      auto it = last_p_w.find(f.track_id);
      if (it != last_p_w.end()) {
        // Another physical point: further than the keypoint's localisation
        // error allows (a few px at depth z, plus slant).
        if ((p_w - it->second).norm() > 0.1 + 0.03 * *z) jumped[f.track_id] = true;
        else jumped.emplace(f.track_id, false);
      }
      last_p_w[f.track_id] = p_w;
    }
  }
  int jumps = 0;
  for (const auto& [id, j] : jumped) jumps += j ? 1 : 0;
  const double jump_fraction = jumped.empty() ? 1 : double(jumps) / jumped.size();
  const double med = Median(rel_err);
  std::cout << "[frontend numbers] sim street stereo: points (z < 20 m) " << rel_err.size()
            << " median |p - p_true| / z " << std::setprecision(4) << med << ", tracks checked "
            << jumped.size() << " jumped " << jumps << " (" << jump_fraction << ")\n";
  EXPECT_EQ(skipped, 0);
  EXPECT_GT(rel_err.size(), 5000u);
  EXPECT_LT(med, 0.01);
  EXPECT_GT(jumped.size(), 500u);
  // Issue 6: under 1%. With the exact (linear) descriptor index 24 of 7156
  // tracks jump (0.34%); FLANN's approximate LSH gave 1.2%.
  EXPECT_LT(jump_fraction, 0.01);
}

// 1.4826 times the median absolute deviation: the std of the Gaussian
// core, not of the few mismatches in the tails.
double RobustStd(std::vector<double> v) {
  const double m = Median(v);
  for (double& x : v) x = std::abs(x - m);
  return 1.4826 * Median(v);
}

// Residuals of the stereo measurements (uL, uR, v) of tracked points, each
// predicted from the point triangulated in the previous frame and moved by
// the true motion: the keypoint's error (v; uL also carries the depth's)
// and the disparity's, each summed over two frames. Fed one frame at a
// time, in order; pairs off by more than 5 px (mismatches) are left out.
class PairResiduals {
 public:
  PairResiduals(const StereoRig& rig, double max_depth) : rig_(rig), max_depth_(max_depth) {}
  void Add(const FrameMeasurements& m, const SE3& T_w_c) {
    std::map<int64_t, Eigen::Vector3d> points_now;
    const SE3 T_now_prev = T_w_c.Inverse() * T_w_prev_;
    for (const auto& f : m.features) {
      if (!f.p_c) continue;
      points_now[f.track_id] = *f.p_c;
      const auto it = prev_points_.find(f.track_id);
      if (it == prev_points_.end() || f.p_c->z() > max_depth_) continue;
      const Eigen::Vector3d e =
          Eigen::Vector3d(f.uv.x(), f.u_right, f.uv.y()) - rig_.Project(T_now_prev * it->second);
      if (e.norm() > 5) continue;
      v.push_back(e.z());
      disparity.push_back(e.x() - e.y());
    }
    prev_points_ = std::move(points_now);
    T_w_prev_ = T_w_c;
  }
  std::vector<double> v, disparity;

 private:
  StereoRig rig_;
  double max_depth_;
  std::map<int64_t, Eigen::Vector3d> prev_points_;  // empty before the first frame
  SE3 T_w_prev_;
};

// Why the stereo noise model is shared_keypoint (camera.h
// StereoMeasurementCovariance): the sub-pixel search measures the
// disparity far more precisely than a keypoint's position. On the rendered
// street, against the true depth, the disparity is unbiased to 0.005 px
// with a 0.10 px std (the independent model assumed 1.4 px); between
// frames, the disparity's residual (0.07 px) is an eighth of the
// keypoint's row (0.56 px).
TEST(StereoFrontendSim, DisparityErrorIsAFractionOfTheKeypointError) {
  const Simulation sim(StreetStereo("smooth", 20));
  const DatasetCalibration calib = StereoCalibration(sim);
  FrontendOptions o;
  o.features.num_features = 1000;
  auto frontend = Frontend::Create(o, calib);
  const double fb = calib.camera.fx * calib.stereo->baseline;
  std::vector<double> err;
  PairResiduals pairs(*calib.stereo, 30);
  for (size_t i = 0; i < sim.size(); ++i) {
    const SimFrame s = sim.Render(i);
    const FrameMeasurements m = frontend->Process(ToDatasetFrame(s));
    EXPECT_DOUBLE_EQ(m.disparity_sigma, o.stereo.disparity_sigma_px);
    pairs.Add(m, s.T_w_c);
    for (const auto& f : m.features) {
      if (!f.HasStereo() || !TrueDepth(s.true_depth, f.uv)) continue;
      // 1/z is affine in the pixel on a face: interpolate it at the keypoint.
      const int u0 = static_cast<int>(std::floor(f.uv.x())), v0 = static_cast<int>(std::floor(f.uv.y()));
      const double a = f.uv.x() - u0, b = f.uv.y() - v0;
      auto inv_z = [&](int x, int y) { return 1.0 / s.true_depth.at<float>(y, x); };
      const double true_disparity =
          fb * ((1 - a) * (1 - b) * inv_z(u0, v0) + a * (1 - b) * inv_z(u0 + 1, v0) +
                (1 - a) * b * inv_z(u0, v0 + 1) + a * b * inv_z(u0 + 1, v0 + 1));
      const double e = f.uv.x() - f.u_right - true_disparity;
      if (std::abs(e) < 2) err.push_back(e);  // not a mismatch
    }
  }
  const double sd_pairs = RobustStd(pairs.disparity), sv_pairs = RobustStd(pairs.v);
  std::cout << "[frontend numbers] sim street stereo: disparity error against the truth, median "
            << Median(err) << " px, robust std " << RobustStd(err) << " px over " << err.size()
            << "; between frames, robust std of v " << sv_pairs << " px, of the disparity "
            << sd_pairs << " px over " << pairs.v.size() << "\n";
  ASSERT_GT(err.size(), 3000u);
  EXPECT_LT(std::abs(Median(err)), 0.03);
  EXPECT_LT(RobustStd(err), 0.15);
  ASSERT_GT(pairs.v.size(), 3000u);
  EXPECT_LT(sd_pairs, 0.5 * sv_pairs);
  // The independent model's frames carry no disparity sigma.
  o.stereo.noise_model = StereoNoiseModel::kIndependent;
  EXPECT_TRUE(std::isnan(Frontend::Create(o, calib)->Process(ToDatasetFrame(sim.Render(0))).disparity_sigma));
}

// The same between-frames check on KITTI, with the ground-truth motion
// (whose own error adds to both residuals): 01 and 06 give 0.21 and 0.19 px
// for the disparity against 0.67 and 0.78 px for v, two frames' errors each:
// 0.15 and 0.14 px a frame for the disparity
// (StereoMatcherOptions::disparity_sigma_px).
TEST(StereoFrontendKitti, DisparityErrorIsAFractionOfTheKeypointError) {
  RSSLAM_REQUIRE_SHARED_DATA(root, "kitti_odometry");
  for (const std::string seq : {"01", "06"}) {
    const auto ds = OpenDataset(Kitti(root, seq));
    FrontendOptions o;
    o.features.num_features = 2000;
    auto frontend = Frontend::Create(o, ds->calibration());
    PairResiduals pairs(*ds->calibration().stereo, 30);
    for (size_t i = 0; i < ds->size(); ++i) {
      const Frame frame = ds->Load(i);
      pairs.Add(frontend->Process(frame), *frame.T_w_c);
    }
    const double sd = RobustStd(pairs.disparity), sv = RobustStd(pairs.v);
    std::cout << "[frontend numbers] kitti_" << seq << " between frames: robust std of v " << sv
              << " px, of the disparity " << sd << " px over " << pairs.v.size() << "\n";
    ASSERT_GT(pairs.v.size(), 800u) << seq;
    EXPECT_LT(sd, 0.4 * sv) << seq;
  }
}

// The right image's features on a second thread (the default) or inline:
// the same measurements, feature for feature, frame after frame.
TEST(StereoFrontendSim, RightImageOnASecondThreadGivesTheSameMeasurements) {
  const Simulation sim(StreetStereo("smooth", 6));
  const DatasetCalibration calib = StereoCalibration(sim);
  FrontendOptions parallel;
  parallel.features.num_features = 800;
  ASSERT_TRUE(parallel.parallel_right_image);
  FrontendOptions inline_options = parallel;
  inline_options.parallel_right_image = false;
  auto a = Frontend::Create(parallel, calib);
  auto b = Frontend::Create(inline_options, calib);
  int with_3d = 0;
  for (size_t i = 0; i < sim.size(); ++i) {
    const Frame frame = ToDatasetFrame(sim.Render(i));
    const FrameMeasurements ma = a->Process(frame), mb = b->Process(frame);
    ASSERT_EQ(ma.features.size(), mb.features.size()) << "frame " << i;
    for (size_t k = 0; k < ma.features.size(); ++k) {
      const Feature& fa = ma.features[k];
      const Feature& fb = mb.features[k];
      EXPECT_EQ(fa.track_id, fb.track_id);
      EXPECT_EQ(fa.uv, fb.uv);
      ASSERT_EQ(fa.HasStereo(), fb.HasStereo()) << "frame " << i << " feature " << k;
      if (!fa.HasStereo()) continue;
      ++with_3d;
      EXPECT_EQ(fa.u_right, fb.u_right);
      EXPECT_EQ(*fa.p_c, *fb.p_c);
      EXPECT_EQ(fa.cov_p_c, fb.cov_p_c);
    }
    EXPECT_EQ(a->last_report().stereo.refined, b->last_report().stereo.refined);
  }
  EXPECT_GT(with_3d, 1000);
}

TEST(StereoFrontendSim, GateSkipsAStaticSegmentAndNoneOfAMovingOne) {
  for (const std::string profile : {"static", "smooth"}) {
    const Simulation sim(StreetStereo(profile, 15));
    const DatasetCalibration calib = StereoCalibration(sim);
    FrontendOptions options;
    options.gate.enabled = true;
    auto frontend = Frontend::Create(options, calib);
    for (size_t i = 0; i < sim.size(); ++i) frontend->Process(ToDatasetFrame(sim.Render(i)));
    const FrontendStats stats = frontend->Stats();
    std::cout << "[frontend numbers] sim street " << profile << ": frames " << stats.frames
              << " skipped " << stats.skipped << "\n";
    if (profile == "static") {
      EXPECT_EQ(stats.skipped, stats.frames - 1);
    } else {
      EXPECT_EQ(stats.skipped, 0);
    }
  }
}

}  // namespace
}  // namespace rsslam
