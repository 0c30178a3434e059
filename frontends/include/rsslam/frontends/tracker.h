// Feature tracking with stable track ids (issue 6, item 3): the features of
// a new frame are matched by descriptor (FLANN, ratio test, Munoz et al.'s
// filters) against the tracks seen in the last few frames; a matched feature
// continues its track, an unmatched one starts a new id. Tracks lost longer
// keep their last descriptor for a while, so that an estimator can
// re-associate them to the landmarks it predicts back in view.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "rsslam/frontends/features.h"
#include "rsslam/frontends/match_filters.h"
#include "rsslam/frontends/matching.h"

namespace rsslam {

struct ReassociationOptions {
  double search_radius_px = 15;     // default radius around the predicted pixel
  double max_binary_distance = 50;  // Hamming bits (ORB: of 256)
  double max_float_distance = 250;  // L2 (SIFT)
  // Best candidate must beat the second best in the window by this ratio.
  double ratio = 0.9;

  bool IsValid(std::string* error) const;
};

// Tracker default filters: all but dispersion, which drops true matches of
// ORB corners found at several octaves within a pixel (KITTI 06: mean
// matched-track length 2.7 with it, 3.3 without). MunozRgbdOptions turns it
// on for Shi-Tomasi corners, as in the paper.
inline MatchFilterOptions TrackerDefaultFilters() {
  MatchFilterOptions f;
  f.dispersion = false;
  return f;
}

struct TrackerOptions {
  MatcherOptions matcher;
  MatchFilterOptions filters = TrackerDefaultFilters();
  // A match moving more than this (px) between frames is dropped; <= 0: no
  // limit (KITTI's near-field flow exceeds 100 px).
  double max_flow_px = 0;
  // A track stays matchable this many frames after it was last seen (so a
  // feature missed by the detector once is not a new track).
  int max_missed_frames = 2;
  // Afterwards its descriptor is kept this many frames for Reassociate.
  int lost_memory_frames = 60;
  ReassociationOptions reassociation;

  bool IsValid(std::string* error) const;
};

struct TrackingResult {
  std::vector<int64_t> track_ids;  // one per feature of the frame, in its order
  std::vector<char> is_new;        // 1 where the track starts in this frame
  int matched = 0;                 // features that continue a track
  int new_tracks = 0;
  int active_tracks = 0;           // tracks that were matchable (query side)
  MatchFilterReport filters;       // "ratio" first, then the enabled filters
  double match_ms = 0, filter_ms = 0;
};

// A landmark the estimator has lost and predicts at `predicted_uv` in the
// last tracked frame. `descriptor` may be empty: the tracker then uses the
// last descriptor of track `track_id` (when still in memory).
struct LostLandmark {
  int64_t track_id = -1;
  Eigen::Vector2d predicted_uv = Eigen::Vector2d::Zero();
  double search_radius_px = 0;  // <= 0: ReassociationOptions::search_radius_px
  cv::Mat descriptor;
};

struct Reassociation {
  int64_t track_id = -1;          // the landmark's track, now continued
  int feature_index = -1;         // feature of the last tracked frame
  int64_t replaced_track_id = -1; // the new id the feature had before
  float distance = 0;
};

struct TrackLengthStats {
  int tracks = 0;              // ids ever handed out
  double mean_length = 0;      // frames per track, over all tracks
  double mean_length_matched = 0;  // over tracks seen in >= 2 frames
  int median_length = 0;
  int max_length = 0;
};

class Tracker {
 public:
  // Throws std::invalid_argument when the options are not valid.
  Tracker(const TrackerOptions& options, DescriptorKind kind);

  // Assigns track ids to the features of the next frame. Rows of
  // `descriptors` follow `keypoints`.
  TrackingResult Track(const std::vector<cv::KeyPoint>& keypoints, const cv::Mat& descriptors,
                       cv::Size image_size);

  // Re-associates lost landmarks with features of the last tracked frame
  // that started a new track there: within the search radius of the
  // prediction, by descriptor distance and ratio, one-to-one (best pairs
  // first). The feature then continues the landmark's track id.
  std::vector<Reassociation> Reassociate(const std::vector<LostLandmark>& lost);

  TrackLengthStats LengthStats() const;
  int frames() const { return frame_; }

 private:
  struct TrackState {
    int64_t id = -1;
    cv::Mat descriptor;  // last seen, one row
    cv::Point2f uv;      // last seen
    int last_frame = -1;
  };

  void Forget();

  TrackerOptions options_;
  DescriptorKind kind_;
  int frame_ = 0;
  int64_t next_id_ = 0;
  std::vector<TrackState> active_;                      // matchable tracks
  std::unordered_map<int64_t, TrackState> memory_;      // lost, kept for Reassociate
  std::vector<int> lengths_;                       // frames per track id
  // The last frame, for Reassociate.
  std::vector<cv::KeyPoint> last_keypoints_;
  cv::Mat last_descriptors_;
  std::vector<int64_t> last_ids_;
  std::vector<char> last_is_new_;
};

}  // namespace rsslam
