// RGB-D depth measurement (issue 6, item 6): the registered depth at a
// feature, with validity checks (no measurement, outside the sensor's range,
// a depth discontinuity around the pixel), and the point in the camera frame
// with covariance from RgbdCamera::Backproject's Jacobian:
// cov(p_c) = J diag(s_px^2, s_px^2, s_z(z)^2) J^T, with s_z(z) of the
// DepthNoiseModel (growing with z^2, Khoshelham & Elberink 2012).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/frame_measurements.h"

namespace rsslam {

struct DepthLookupOptions {
  // Neighbourhood (2r+1)^2 checked for discontinuities.
  int neighbourhood_radius_px = 2;
  // Discontinuity: the valid depths of the neighbourhood spread (max - min)
  // more than max_relative_spread * z + spread_sigmas * sigma_z(z).
  double max_relative_spread = 0.05;
  double spread_sigmas = 4.0;
  // At least this fraction of the neighbourhood must hold a depth (an edge
  // of missing depth is where Kinect depth is least reliable).
  double min_valid_fraction = 0.5;

  bool IsValid(std::string* error) const;
};

enum class DepthStatus { kValid, kOutsideImage, kMissing, kOutOfRange, kDiscontinuity };
const char* ToString(DepthStatus status);

struct DepthSample {
  DepthStatus status = DepthStatus::kMissing;
  double z = 0;  // m, when valid
};

// Depth at the pixel nearest to uv of a CV_32F depth image in metres (0 or
// NaN: no measurement). Throws std::invalid_argument for another type.
DepthSample LookupDepth(const cv::Mat& depth, const Eigen::Vector2d& uv, const RgbdCamera& camera,
                        const DepthLookupOptions& options);

struct DepthReport {
  int features = 0;
  int valid = 0, outside = 0, missing = 0, out_of_range = 0, discontinuity = 0;
};

// Fills depth, p_c and cov_p_c of each feature with a valid depth.
// pixel_sigma: noise of the feature's pixel (px).
DepthReport MeasureDepth(const cv::Mat& depth, const RgbdCamera& camera,
                         const DepthLookupOptions& options, double pixel_sigma,
                         std::vector<Feature>* features);

}  // namespace rsslam
