// Match filters of Munoz et al.'s RGB-D SLAM (seed paper, "feature matching"):
// intersection, unicity, bijective, directionality and dispersion. Each one is
// a free function (so tests can plant the exact bad matches it must drop) and
// switchable in ApplyMatchFilters, whose report counts what went in and out of
// every stage.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/frontends/matching.h"

namespace rsslam {

struct MatchFilterOptions {
  // Intersection: drop matches outside the common field of view of the two
  // images, estimated from the median flow (the dominant image motion). A
  // query point whose position shifted by the median flow leaves the train
  // image by more than the margin (and likewise backwards) is dropped.
  bool intersection = true;
  double intersection_margin_px = 10;
  // Unicity: one-to-one; of several queries matched to one train feature,
  // only the one of smallest descriptor distance stays.
  bool unicity = true;
  // Bijective: cross-check; a match stays only when the query is also the
  // best match of its train feature.
  bool bijective = true;
  // Directionality: iteratively reject matches whose flow angle lies more
  // than k_sigma circular standard deviations from the circular mean; flows
  // shorter than min_flow_px have no reliable angle and are kept.
  bool directionality = true;
  double directionality_k_sigma = 3.0;
  int directionality_max_iterations = 5;
  double directionality_min_flow_px = 2.0;
  int directionality_min_matches = 8;   // fewer: no statistics, nothing rejected
  double directionality_min_sigma_deg = 2.0;  // floor so a tight set keeps its noise
  // Dispersion: of two matches whose keypoints lie closer than min_px in
  // either image, the one of larger descriptor distance is dropped.
  bool dispersion = true;
  // ORB finds one corner at several octaves within ~1 px; those are kept
  // apart from true near-duplicates by this small default.
  double dispersion_min_px = 1.0;

  bool IsValid(std::string* error) const;
};

// Pixel positions of the two feature sets a match list refers to.
struct MatchGeometry {
  const std::vector<cv::Point2f>* query_points = nullptr;
  const std::vector<cv::Point2f>* train_points = nullptr;
  cv::Size query_size, train_size;
};

struct FilterCount {
  std::string name;  // "ratio", "intersection", "unicity", "bijective", "directionality", "dispersion"
  int input = 0;
  int output = 0;
};

struct MatchFilterReport {
  std::vector<FilterCount> stages;  // in the order applied; disabled filters absent
  int Output() const { return stages.empty() ? 0 : stages.back().output; }
  // The stage of that name, nullptr when it did not run.
  const FilterCount* Find(const std::string& name) const;
};

std::vector<Match> FilterIntersection(const std::vector<Match>& matches, const MatchGeometry& g,
                                      double margin_px);
std::vector<Match> FilterUnicity(const std::vector<Match>& matches);
// reverse_best[t]: the best query row of train row t (-1 when none).
std::vector<Match> FilterBijective(const std::vector<Match>& matches,
                                   const std::vector<int>& reverse_best);
std::vector<Match> FilterDirectionality(const std::vector<Match>& matches, const MatchGeometry& g,
                                        const MatchFilterOptions& options);
std::vector<Match> FilterDispersion(const std::vector<Match>& matches, const MatchGeometry& g,
                                    double min_px);

// For each row of `train`, its nearest row of the index built on the query
// descriptors (-1 when none): the backward search of the bijective filter.
std::vector<int> ReverseBestMatches(const cv::Mat& train, const DescriptorIndex& query_index);

// Applies the enabled filters in the order above to *matches (in place).
// `reverse_best` is needed only when the bijective filter is on
// (std::invalid_argument otherwise). A "ratio" stage already counted by the
// caller may be passed in `report` and is kept in front.
MatchFilterReport ApplyMatchFilters(const MatchFilterOptions& options, const MatchGeometry& g,
                                    const std::vector<int>* reverse_best,
                                    std::vector<Match>* matches, MatchFilterReport report = {});

}  // namespace rsslam
