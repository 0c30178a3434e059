#include "rsslam/frontends/stereo_matcher.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/hamming.h"

namespace rsslam {

const char* ToString(StereoNoiseModel model) {
  switch (model) {
    case StereoNoiseModel::kSharedKeypoint: return "shared_keypoint";
    case StereoNoiseModel::kIndependent: return "independent";
  }
  return "?";
}

StereoNoiseModel StereoNoiseModelFromString(const std::string& name) {
  for (StereoNoiseModel m : {StereoNoiseModel::kSharedKeypoint, StereoNoiseModel::kIndependent})
    if (name == ToString(m)) return m;
  throw std::invalid_argument("unknown stereo noise model '" + name +
                              "' (known: shared_keypoint, independent)");
}

bool StereoMatcherOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(max_row_offset_px >= 0)) return fail("stereo.max_row_offset_px must be >= 0");
  if (!(min_disparity_px > 0)) return fail("stereo.min_disparity_px must be > 0");
  if (!(max_disparity_px > min_disparity_px))
    return fail("stereo.max_disparity_px must exceed min_disparity_px");
  if (!(max_binary_distance > 0) || !(max_float_distance > 0))
    return fail("stereo.max_*_distance must be > 0");
  if (!(ratio > 0 && ratio <= 1)) return fail("stereo.ratio must be in (0, 1]");
  if (patch_radius_px < 1) return fail("stereo.patch_radius_px must be >= 1");
  if (search_radius_px < 1) return fail("stereo.search_radius_px must be >= 1");
  if (!(pixel_sigma_px > 0)) return fail("stereo.pixel_sigma_px must be > 0");
  if (!(octave_scale_factor >= 1)) return fail("stereo.octave_scale_factor must be >= 1");
  if (!std::isfinite(disparity_offset_px)) return fail("stereo.disparity_offset_px must be finite");
  if (!(disparity_sigma_px > 0) || !std::isfinite(disparity_sigma_px))
    return fail("stereo.disparity_sigma_px must be > 0");
  if (noise_model == StereoNoiseModel::kSharedKeypoint && !subpixel)
    return fail("stereo.noise_model shared_keypoint needs stereo.subpixel (without the sub-pixel "
                "search the right column is the right keypoint's own: use independent)");
  return true;
}

double StereoMatcherOptions::DisparitySigma() const {
  return noise_model == StereoNoiseModel::kSharedKeypoint ? disparity_sigma_px : Feature::kNone;
}

double StereoMatcher::OctaveScale(const cv::KeyPoint& kp, bool binary) const {
  return binary && kp.octave > 0 ? std::pow(options_.octave_scale_factor, kp.octave) : 1.0;
}

StereoMatcher::StereoMatcher(const StereoMatcherOptions& options, const StereoRig& rig)
    : options_(options), rig_(rig) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  if (!rig.IsValid(&error)) throw std::invalid_argument("stereo rig: " + error);
}

std::vector<StereoMatch> StereoMatcher::Match(const cv::Mat& left_image, const FeatureSet& left,
                                              const cv::Mat& right_image, const FeatureSet& right,
                                              StereoReport* report) const {
  if (left_image.size() != right_image.size())
    throw std::invalid_argument("stereo images differ in size");
  if (left_image.type() != CV_8UC1 || right_image.type() != CV_8UC1)
    throw std::invalid_argument("stereo matching needs 8-bit grey images");
  if (left.size() > 0 && right.size() > 0 && left.descriptors.type() != right.descriptors.type())
    throw std::invalid_argument("stereo descriptor types differ");
  StereoReport rep;
  rep.left_features = static_cast<int>(left.size());
  rep.right_features = static_cast<int>(right.size());
  std::vector<StereoMatch> out;
  const int rows = left_image.rows;
  if (left.size() == 0 || right.size() == 0 || rows == 0) {
    if (report) *report = rep;
    return out;
  }
  const bool binary = left.kind == DescriptorKind::kBinary;
  const double max_d = binary ? options_.max_binary_distance : options_.max_float_distance;
  // Right features by row, so a left feature visits only its band of rows.
  std::vector<std::vector<int>> by_row(rows);
  for (int j = 0; j < static_cast<int>(right.size()); ++j) {
    const int r = std::clamp(static_cast<int>(std::lround(right.keypoints[j].pt.y)), 0, rows - 1);
    by_row[r].push_back(j);
  }
  // ORB rows (256 bits) as words for the popcnt kernel; cv::norm costs more
  // in its checks than in the 32 bytes it compares.
  const bool words256 = binary && left.descriptors.cols == 32 && right.descriptors.cols == 32;
  std::vector<uint64_t> right_words, left_words(4);
  if (words256) {
    right_words.resize(4 * right.size());
    for (int j = 0; j < static_cast<int>(right.size()); ++j)
      std::memcpy(&right_words[4 * j], right.descriptors.ptr(j), 32);
  }
  std::vector<StereoMatch> candidates;
  for (int i = 0; i < static_cast<int>(left.size()); ++i) {
    const cv::Point2f pl = left.keypoints[i].pt;
    const int r0 = static_cast<int>(std::lround(pl.y));
    // A keypoint of a coarser ORB octave is localised less precisely, so its
    // row band widens with the octave's scale (as in ORB-SLAM2).
    const double row_tol = options_.max_row_offset_px * OctaveScale(left.keypoints[i], binary);
    const int band = static_cast<int>(std::ceil(row_tol));
    float best = std::numeric_limits<float>::max(), second = best;
    int best_j = -1;
    const cv::Mat dl = left.descriptors.row(i);
    if (words256) std::memcpy(left_words.data(), dl.ptr(), 32);
    for (int r = std::max(0, r0 - band); r <= std::min(rows - 1, r0 + band); ++r) {
      for (int j : by_row[r]) {
        const cv::Point2f pr = right.keypoints[j].pt;
        if (std::abs(pr.y - pl.y) > row_tol) continue;
        const double disparity = pl.x - pr.x;
        if (disparity < options_.min_disparity_px || disparity > options_.max_disparity_px) continue;
        // Features of very different scales are not the same point (ORB
        // octaves; SIFT packs its octave differently and is not checked).
        if (binary && std::abs(left.keypoints[i].octave - right.keypoints[j].octave) > 1) continue;
        const float d =
            words256 ? static_cast<float>(HammingDistance256(left_words.data(), &right_words[4 * j]))
                     : static_cast<float>(cv::norm(dl, right.descriptors.row(j),
                                                   binary ? cv::NORM_HAMMING : cv::NORM_L2));
        if (d < best) {
          second = best;
          best = d;
          best_j = j;
        } else if (d < second) {
          second = d;
        }
      }
    }
    if (best_j < 0 || best > max_d) continue;
    if (second < std::numeric_limits<float>::max() && !(best < options_.ratio * second)) continue;
    candidates.push_back({i, best_j, right.keypoints[best_j].pt.x, best});
  }
  rep.descriptor_matches = static_cast<int>(candidates.size());
  // One-to-one on the right side: the best descriptor distance keeps it.
  std::vector<int> owner(right.size(), -1);
  for (int c = 0; c < static_cast<int>(candidates.size()); ++c) {
    int& o = owner[candidates[c].right];
    if (o < 0 || candidates[c].distance < candidates[o].distance) o = c;
  }
  for (int c = 0; c < static_cast<int>(candidates.size()); ++c) {
    if (owner[candidates[c].right] != c) continue;
    ++rep.unique_matches;
    StereoMatch m = candidates[c];
    if (options_.subpixel) {
      double refined = 0;
      const int radius = static_cast<int>(
          std::ceil(options_.search_radius_px * OctaveScale(left.keypoints[m.left], binary)));
      if (!Refine(left_image, right_image, left.keypoints[m.left].pt, m.u_right, radius, &refined))
        continue;
      m.u_right = refined;
    } else {
      // The disparity is measured at the left row; the right keypoint's own
      // row only served to find it.
      m.u_right = right.keypoints[m.right].pt.x;
    }
    // The range holds for the corrected disparity, so that the estimator's
    // depth range (fb / max_disparity_px .. fb / min_disparity_px) is the points'.
    const double disparity =
        left.keypoints[m.left].pt.x - (m.u_right - options_.disparity_offset_px);
    if (disparity < options_.min_disparity_px || disparity > options_.max_disparity_px) continue;
    ++rep.refined;
    out.push_back(m);
  }
  if (report) *report = rep;
  return out;
}

bool StereoMatcher::Refine(const cv::Mat& left_image, const cv::Mat& right_image,
                           const cv::Point2f& left_pt, double u_right, int search_radius,
                           double* refined) const {
  const int w = options_.patch_radius_px, s = search_radius;
  const int ul = static_cast<int>(std::lround(left_pt.x));
  const int v = static_cast<int>(std::lround(left_pt.y));
  // Integer column in the right image that corresponds to column ul: keep
  // the fractional offset between left_pt.x and ul.
  const int ur0 = static_cast<int>(std::lround(u_right - (left_pt.x - ul)));
  if (v - w < 0 || v + w >= left_image.rows || ul - w < 0 || ul + w >= left_image.cols) return false;
  if (ur0 - s - w < 0 || ur0 + s + w >= right_image.cols) return false;
  const int side = 2 * w + 1;
  // The patches by pointer: cv::Mat headers and cv::mean cost more than the
  // SAD itself. The mean is cv::mean's, the integer sum times 1 / count.
  const size_t left_step = left_image.step[0], right_step = right_image.step[0];
  const uchar* const lp = left_image.ptr<uchar>(v - w) + (ul - w);
  auto mean = [&](const uchar* p, size_t step) {
    int sum = 0;
    for (int y = 0; y < side; ++y, p += step)
      for (int x = 0; x < side; ++x) sum += p[x];
    return static_cast<double>(sum) * (1. / (side * side));
  };
  const double left_mean = mean(lp, left_step);
  std::vector<double> sad(2 * s + 1);
  for (int k = -s; k <= s; ++k) {
    const uchar* const rp = right_image.ptr<uchar>(v - w) + (ur0 + k - w);
    // Zero-mean SAD: the two KITTI / EuRoC cameras differ in gain.
    const double offset = mean(rp, right_step) - left_mean;
    double sum = 0;
    for (int y = 0; y < side; ++y) {
      const uchar* a = lp + y * left_step;
      const uchar* b = rp + y * right_step;
      for (int x = 0; x < side; ++x) sum += std::abs(static_cast<double>(a[x]) - b[x] + offset);
    }
    sad[k + s] = sum;
  }
  const int best = static_cast<int>(std::min_element(sad.begin(), sad.end()) - sad.begin());
  if (best == 0 || best == 2 * s) return false;  // minimum not bracketed
  const double a = sad[best - 1], b = sad[best], c = sad[best + 1];
  // Equiangular (V) fit, the interpolant for a SAD cost (Shimizu and Okutomi,
  // ICCV 2001): a parabola through SAD pulls the vertex toward the integer
  // shift (pixel locking). On KITTI 06 the parabola puts 26% of the
  // disparities within 0.1 px of an integer and 14% within 0.1 px of a half
  // (20% each if unbiased); the V fit 15% and 24%, a smaller bias the other way.
  const double slope = std::max(a, c) - b;
  const double delta = slope > 0 ? 0.5 * (a - c) / slope : 0.0;  // |delta| <= 0.5
  if (std::abs(delta) > 1) return false;
  const double ur_at_ul = ur0 + (best - s) + delta;
  *refined = ur_at_ul + (left_pt.x - ul);
  return true;
}

int StereoMatcher::Triangulate(const std::vector<StereoMatch>& matches, const FeatureSet& left,
                               std::vector<Feature>* features) const {
  int n = 0;
  for (const auto& m : matches) {
    Feature& f = (*features)[m.left];
    const cv::KeyPoint& kp = left.keypoints[m.left];
    const double u_right = m.u_right - options_.disparity_offset_px;
    const Eigen::Vector3d z(kp.pt.x, u_right, kp.pt.y);
    Eigen::Matrix3d J;
    const Eigen::Vector3d p = rig_.Triangulate(z, &J);
    if (!(p.z() > 0) || !p.allFinite()) continue;
    const int octave = left.kind == DescriptorKind::kBinary ? std::max(kp.octave, 0) : 0;
    const double sigma = options_.pixel_sigma_px * std::pow(options_.octave_scale_factor, octave);
    f.u_right = u_right;
    f.p_c = p;
    f.cov_p_c = J * StereoMeasurementCovariance(sigma, options_.DisparitySigma()) * J.transpose();
    ++n;
  }
  return n;
}

}  // namespace rsslam
