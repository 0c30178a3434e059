#include "rsslam/frontends/rgbd_frontend.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rsslam {

bool DepthLookupOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (neighbourhood_radius_px < 0) return fail("depth.neighbourhood_radius_px must be >= 0");
  if (!(max_relative_spread >= 0)) return fail("depth.max_relative_spread must be >= 0");
  if (!(spread_sigmas >= 0)) return fail("depth.spread_sigmas must be >= 0");
  if (!(min_valid_fraction >= 0 && min_valid_fraction <= 1))
    return fail("depth.min_valid_fraction must be in [0, 1]");
  return true;
}

const char* ToString(DepthStatus status) {
  switch (status) {
    case DepthStatus::kValid: return "valid";
    case DepthStatus::kOutsideImage: return "outside_image";
    case DepthStatus::kMissing: return "missing";
    case DepthStatus::kOutOfRange: return "out_of_range";
    case DepthStatus::kDiscontinuity: return "discontinuity";
  }
  return "unknown";
}

namespace {
bool HasDepth(float z) { return z > 0 && std::isfinite(z); }
}  // namespace

DepthSample LookupDepth(const cv::Mat& depth, const Eigen::Vector2d& uv, const RgbdCamera& camera,
                        const DepthLookupOptions& options) {
  if (depth.type() != CV_32FC1)
    throw std::invalid_argument("depth image must be CV_32F metres");
  DepthSample s;
  const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
  if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) {
    s.status = DepthStatus::kOutsideImage;
    return s;
  }
  const float z = depth.at<float>(v, u);
  if (!HasDepth(z)) {
    s.status = DepthStatus::kMissing;
    return s;
  }
  if (z < camera.min_depth || z > camera.max_depth) {
    s.status = DepthStatus::kOutOfRange;
    return s;
  }
  const int r = options.neighbourhood_radius_px;
  float lo = z, hi = z;
  int valid = 0, total = 0;
  for (int y = std::max(0, v - r); y <= std::min(depth.rows - 1, v + r); ++y) {
    const float* row = depth.ptr<float>(y);
    for (int x = std::max(0, u - r); x <= std::min(depth.cols - 1, u + r); ++x) {
      ++total;
      if (!HasDepth(row[x])) continue;
      ++valid;
      lo = std::min(lo, row[x]);
      hi = std::max(hi, row[x]);
    }
  }
  const double limit =
      options.max_relative_spread * z + options.spread_sigmas * camera.depth_noise.Sigma(z);
  if (valid < options.min_valid_fraction * total || hi - lo > limit) {
    s.status = DepthStatus::kDiscontinuity;
    return s;
  }
  s.status = DepthStatus::kValid;
  s.z = z;
  return s;
}

DepthReport MeasureDepth(const cv::Mat& depth, const RgbdCamera& camera,
                         const DepthLookupOptions& options, double pixel_sigma,
                         std::vector<Feature>* features) {
  DepthReport rep;
  rep.features = static_cast<int>(features->size());
  for (Feature& f : *features) {
    const DepthSample s = LookupDepth(depth, f.uv, camera, options);
    switch (s.status) {
      case DepthStatus::kValid: ++rep.valid; break;
      case DepthStatus::kOutsideImage: ++rep.outside; continue;
      case DepthStatus::kMissing: ++rep.missing; continue;
      case DepthStatus::kOutOfRange: ++rep.out_of_range; continue;
      case DepthStatus::kDiscontinuity: ++rep.discontinuity; continue;
    }
    Eigen::Matrix3d J;
    const Eigen::Vector3d p = camera.Backproject(Eigen::Vector3d(f.uv.x(), f.uv.y(), s.z), &J);
    const double sz = camera.depth_noise.Sigma(s.z);
    const Eigen::Vector3d var(pixel_sigma * pixel_sigma, pixel_sigma * pixel_sigma, sz * sz);
    f.depth = s.z;
    f.p_c = p;
    f.cov_p_c = J * var.asDiagonal() * J.transpose();
  }
  return rep;
}

}  // namespace rsslam
