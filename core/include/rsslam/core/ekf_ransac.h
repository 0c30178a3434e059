// Outlier rejection of the EKF SLAM (ekf_slam.h) as a strategy (STYLE.md
// rule 3): given the individually compatible matches of a frame (those
// inside their 95% innovation ellipse), it returns the set the first EKF
// update uses. The filter then rescues the rest by a chi-square test on the
// updated state (Civera et al., JFR 2010, Algorithm 1, second half).
//
//  - OnePointRansac (here): Civera et al.'s 1-point RANSAC. A hypothesis is
//    the state after the EKF update with one match (the filter's prior
//    supplies the other degrees of freedom); its support is the matches
//    whose predicted pixel, from that state, lies within threshold_px of the
//    measurement; the hypothesis count adapts with sample size s = 1. The
//    most supported hypothesis' support is the low-innovation inlier set.
//  - the 5-point RANSAC alternative: proposals/ekf_five_point.h (it needs
//    OpenGV's solver, which core may not use).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rsslam/core/camera.h"

namespace rsslam {

enum class EkfOutlierRejectionType { kOnePoint, kFivePoint, kNone };
// "one_point", "five_point", "none" (every compatible match is an inlier).
const char* ToString(EkfOutlierRejectionType type);
// Throws std::invalid_argument listing the known names.
EkfOutlierRejectionType EkfOutlierRejectionTypeFromString(const std::string& name);

// One individually compatible match of a frame.
struct EkfMatch {
  int feature = 0;        // index into the filter's features
  int64_t track_id = -1;
  Eigen::Vector2d z = Eigen::Vector2d::Zero();  // measured pixel
  Eigen::Vector2d h = Eigen::Vector2d::Zero();  // predicted pixel (prior)
  Eigen::Matrix2d S = Eigen::Matrix2d::Identity();  // innovation covariance, px^2 (noise included)
  Eigen::Matrix2d R = Eigen::Matrix2d::Identity();  // measurement noise, px^2
  // The same track's pixel in the previous frame, when it was seen there.
  bool has_previous = false;
  Eigen::Vector2d z_previous = Eigen::Vector2d::Zero();
};

// What a strategy may ask of the filter: the predicted pixels of every
// match from the state after the EKF update with match i alone
// (Civera 2010 Algorithm 1: EKF_state_update, predict_all_measurements).
// Returns false when that update is not possible.
class EkfHypothesisGenerator {
 public:
  virtual ~EkfHypothesisGenerator() = default;
  virtual bool PredictAfterSingleUpdate(int i, std::vector<Eigen::Vector2d>* h) const = 0;
};

struct EkfRejectionInput {
  const std::vector<EkfMatch>* matches = nullptr;        // non-owning, never null
  const EkfHypothesisGenerator* generator = nullptr;     // non-owning, never null
  const PinholeCamera* camera = nullptr;                 // non-owning, never null
  double pixel_sigma = 1.0;                              // px
  uint64_t seed = 0;  // the filter seed
  int step = 0;       // with seed: the random stream of this frame
};

struct EkfRejectionResult {
  std::vector<int> inliers;  // indices into the matches, ascending
  int hypotheses = 0;        // minimal samples drawn
  int models = 0;            // models scored (a 5-point sample can give several)
  // A frame the strategy could not judge (too few matches, no model): the
  // filter then uses no match in its first update and only rescues.
  bool success = false;
  std::string degeneracy;
};

class EkfOutlierRejection {
 public:
  virtual ~EkfOutlierRejection() = default;
  virtual std::string name() const = 0;
  virtual EkfRejectionResult Select(const EkfRejectionInput& input) const = 0;
};

struct OnePointRansacOptions {
  // Support: |z_j - h_j(hypothesis)| below this, px. A few times the image
  // noise; the hypothesis state carries the prior's error in the degrees of
  // freedom one match does not fix.
  double threshold_px = 2.0;
  double confidence = 0.99;   // p of n_hyp = log(1 - p) / log(1 - (1 - eps)^1)
  int max_hypotheses = 1000;  // the initial n_hyp (Civera 2010 Algorithm 1)
  int min_hypotheses = 1;
  bool IsValid(std::string* error) const;
};

class OnePointRansac : public EkfOutlierRejection {
 public:
  // Throws std::invalid_argument for invalid options.
  explicit OnePointRansac(const OnePointRansacOptions& options = OnePointRansacOptions());
  std::string name() const override { return "one_point"; }
  // Hypotheses are drawn uniformly with replacement from the matches by a
  // counter-based stream keyed by (seed, step), so results are reproducible.
  EkfRejectionResult Select(const EkfRejectionInput& input) const override;
  const OnePointRansacOptions& options() const { return options_; }

 private:
  OnePointRansacOptions options_;
};

// Accepts every individually compatible match ("none"): the baseline
// without RANSAC.
class AcceptAllMatches : public EkfOutlierRejection {
 public:
  std::string name() const override { return "none"; }
  EkfRejectionResult Select(const EkfRejectionInput& input) const override;
};

}  // namespace rsslam
