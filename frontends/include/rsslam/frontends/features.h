// Feature detection and description (issue 6, item 1): ORB, SIFT, and
// Shi-Tomasi corners with ORB descriptors (the detector of Munoz et al.'s
// RGB-D SLAM; SURF is not in Debian's OpenCV). Detections are bucketed on a
// grid, the strongest per cell kept, so that features cover the image evenly.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace rsslam {

enum class FeatureType { kOrb, kSift, kShiTomasi };
const char* ToString(FeatureType type);  // "orb", "sift", "shi_tomasi"
// Throws std::invalid_argument listing the known names.
FeatureType FeatureTypeFromString(const std::string& name);

// Descriptors are either binary (CV_8U rows, Hamming distance) or float
// (CV_32F rows, L2 distance).
enum class DescriptorKind { kBinary, kFloat };
DescriptorKind DescriptorKindOf(FeatureType type);

struct FeatureOptions {
  FeatureType type = FeatureType::kOrb;
  int num_features = 1000;  // kept after bucketing (at most)
  // Bucketing grid: the image is split into grid_cols x grid_rows cells and
  // each keeps at most ceil(num_features / cells) detections by response;
  // cells with fewer leave their share to the strongest leftovers elsewhere.
  int grid_cols = 8, grid_rows = 4;
  // The detector is asked for oversample * num_features candidates.
  double oversample = 1.5;
  // ORB: pyramid and FAST threshold (OpenCV defaults).
  int orb_levels = 8;
  double orb_scale_factor = 1.2;
  int orb_fast_threshold = 20;
  // Shi-Tomasi (cv::goodFeaturesToTrack).
  double shi_tomasi_quality = 0.01;   // fraction of the best corner's min-eigenvalue
  double shi_tomasi_min_distance = 7; // px between corners
  int shi_tomasi_block_size = 3;      // px
  // SIFT contrast threshold (OpenCV default).
  double sift_contrast_threshold = 0.04;

  bool IsValid(std::string* error) const;
};

struct FeatureSet {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  // one row per keypoint (same order)
  DescriptorKind kind = DescriptorKind::kBinary;
  double detect_ms = 0, describe_ms = 0;

  size_t size() const { return keypoints.size(); }
};

class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;
  // Throws std::invalid_argument when the options are not valid.
  static std::unique_ptr<FeatureExtractor> Create(const FeatureOptions& options);

  // Bucketed detections on an 8-bit grey image (any size; empty or flat
  // images give no keypoints). Throws std::invalid_argument for another type.
  virtual std::vector<cv::KeyPoint> Detect(const cv::Mat& gray) const = 0;
  // Descriptors of `keypoints`; keypoints that cannot be described (too near
  // the border) are removed, so rows and keypoints stay in step.
  virtual cv::Mat Describe(const cv::Mat& gray, std::vector<cv::KeyPoint>* keypoints) const = 0;
  // Detect + Describe, timed.
  FeatureSet Extract(const cv::Mat& gray) const;

  const FeatureOptions& options() const { return options_; }
  DescriptorKind descriptor_kind() const { return DescriptorKindOf(options_.type); }

 protected:
  explicit FeatureExtractor(const FeatureOptions& options) : options_(options) {}
  FeatureOptions options_;
};

// Keeps at most `max_total` keypoints, at most ceil(max_total / cells) per
// grid cell by response, then fills up to max_total with the strongest
// leftovers. Order of the result: by cell, strongest first.
std::vector<cv::KeyPoint> BucketKeypoints(const std::vector<cv::KeyPoint>& keypoints,
                                          cv::Size image_size, int grid_cols, int grid_rows,
                                          int max_total);

}  // namespace rsslam
