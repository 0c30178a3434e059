// Loop detection over a vocabulary-tree database, after DBoW2's
// TemplatedLoopDetector (Galvez-Lopez & Tardos, "Bags of Binary Words for
// Fast Place Recognition in Image Sequences", T-RO 2012, Sec. V):
//  1. query the database, excluding the recent window;
//  2. normalise each score by the score of the current image against the
//     previous one (eq. 7, the best score a revisit could expect) and keep
//     candidates above min_normalised_score;
//  3. group candidates with nearby entry ids into islands, score an island
//     by the sum of its scores (eq. 8), take the best;
//  4. temporal consistency: the best island must continue islands matched
//     by the previous min_consistent_frames - 1 queries;
//  5. geometric verification of the island's best entry: descriptor matches
//     restricted to common direct-index nodes, then RANSAC with the
//     proposals engine: 3-point (Arun) on stereo points when both frames
//     have them, else 5-point (Stewenius) on bearings.
// Every frame is added to the database after its query.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"
#include "rsslam/proposals/ransac.h"
#include "rsslam/vocab/database.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam {

struct LoopDetectorOptions {
  DatabaseOptions database;
  int exclude_recent = 50;            // frames just before the query that cannot be loops
  int max_results = 50;               // database results considered per query
  double min_normalised_score = 0.3;  // alpha of DBoW2 (s / s(v_t, v_t-1))
  double min_normaliser = 0.005;      // below this the previous frame is no reference: no detection
  int island_gap = 3;                 // entries at most this far apart share an island
  int min_consistent_frames = 3;      // consecutive queries whose islands overlap (k of DBoW2)
  // Matching for verification.
  double max_hamming = 50;            // bits (binary descriptors)
  double max_l2 = 250;                // L2 (float descriptors, SIFT ~512-normed)
  double ratio = 0.8;                 // best < ratio * second best, within the node
  // Geometric verification.
  bool geometric_check = true;
  int min_inliers = 30;
  double min_inlier_ratio = 0.3;      // of the tentative matches
  RansacOptions ransac = DefaultRansac();
  bool IsValid(std::string* error) const;

  static RansacOptions DefaultRansac() {
    RansacOptions r;
    r.threshold_px = 2.0;
    r.max_iterations = 500;
    r.second_ransac = false;
    r.max_hypotheses = 1;
    return r;
  }
};

enum class LoopStatus {
  kDetected,
  kDatabaseTooSmall,     // no entry outside the recent window yet
  kNoPrevious,           // first frame, or the previous frame shares too little (normaliser)
  kNoCandidate,          // nothing above min_normalised_score
  kNotConsistent,        // an island, but not yet temporally consistent
  kGeometryFailed,       // consistent, but verification rejected it
};
const char* ToString(LoopStatus status);

// One frame for the detector. bearings (unit, camera frame) are required for
// verification, one per descriptor row; stereo points are optional (p_c, and
// z = (u_left, u_right, v) px), NaN rows where a feature has none.
struct LoopFrame {
  int64_t frame_id = 0;
  DescriptorSet descriptors;
  std::vector<Eigen::Vector3d> bearings;
  std::vector<Eigen::Vector3d> points_c;
  std::vector<Eigen::Vector3d> stereo_z;
};

struct LoopResult {
  LoopStatus status = LoopStatus::kDatabaseTooSmall;
  bool detected() const { return status == LoopStatus::kDetected; }
  uint32_t query_entry = 0;
  int64_t match_frame = -1;    // the candidate (also when rejected), -1 when none
  uint32_t match_entry = 0;
  double score = 0;            // raw L1 score of the candidate
  double normaliser = 0;       // score against the previous frame
  double normalised_score = 0;
  int island_size = 0;
  int consistent_frames = 0;
  int matches = 0;             // tentative descriptor matches
  int inliers = 0;
  bool stereo = false;         // verified with 3-point stereo
  // Query-to-candidate geometry: T_match_query (stereo, metric) or the
  // relative pose up to scale R_1_2, t_1_2 (mono; 1 = match, 2 = query).
  SE3 T_match_query;
  Eigen::Matrix3d R_match_query = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_match_query = Eigen::Vector3d::Zero();
  // Correspondences (query feature row, match feature row) of the inliers.
  std::vector<std::pair<int, int>> inlier_pairs;
  double query_ms = 0, verify_ms = 0;
};

class LoopDetector {
 public:
  // `vocabulary` not null; the camera gives the focal length of the
  // verification thresholds and, with a baseline, the stereo rig.
  // std::invalid_argument for invalid options.
  LoopDetector(std::shared_ptr<const Vocabulary> vocabulary, const StereoRig& rig,
               const LoopDetectorOptions& options = {});

  LoopResult Process(const LoopFrame& frame);
  const Database& database() const { return db_; }
  size_t size() const { return frames_.size(); }

 private:
  struct Stored {
    int64_t frame_id;
    DescriptorSet descriptors;
    std::vector<Eigen::Vector3d> bearings, points_c, stereo_z;
    BowVector bow;
    DirectIndex direct;
  };
  struct Island {
    uint32_t first, last;
    int consistent;
  };
  bool Verify(const Stored& query, const Stored& match, LoopResult* result) const;

  std::shared_ptr<const Vocabulary> vocabulary_;
  StereoRig rig_;
  LoopDetectorOptions options_;
  Database db_;
  std::vector<Stored> frames_;
  std::vector<Island> previous_islands_;
};

// Matches of query rows to train rows restricted to features under the same
// direct-index node (both indices of one level), best within the node,
// Lowe's ratio test against the second best, below max_distance (Hamming
// bits or L2), one query per train row (the closest kept).
std::vector<std::pair<int, int>> MatchByNode(const DescriptorSet& query, const DirectIndex& query_direct,
                                             const DescriptorSet& train, const DirectIndex& train_direct,
                                             double max_distance, double ratio);

}  // namespace rsslam
