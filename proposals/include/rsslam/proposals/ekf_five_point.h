// The 5-point RANSAC alternative to 1-point RANSAC for the EKF SLAM
// (core/ekf_ransac.h; issue 8, item 4): the relative pose between the
// previous and the current frame from the bearings of the compatible
// matches seen in both, by the hypothesis engine (hypothesis_engine.h:
// 5-point RANSAC, with rotation-only hypotheses where the parallax is too
// low); the best hypothesis' consensus set is the inlier set of the EKF's
// first update. Matches without a previous observation cannot be judged and
// are left to the filter's rescue.
#pragma once

#include <memory>
#include <string>

#include "rsslam/core/ekf_ransac.h"
#include "rsslam/proposals/hypothesis_engine.h"

namespace rsslam {

struct FivePointRejectionOptions {
  // Sampson distance threshold, px (3 sigma at the seed paper's 0.5 px noise).
  double threshold_px = 1.5;
  double confidence = 0.99;
  int max_iterations = 2000;
  // Plain RANSAC, as in the comparison of the seed paper's Table I: no
  // local optimisation and no second RANSAC (the EKF, not RANSAC, estimates
  // the motion). The engine still polishes its best hypothesis on its inliers.
  bool local_optimization = false;
  FivePointSolver solver = FivePointSolver::kNisterSturm;
  // Median parallax below this (and its 90th percentile below 1.8 times it):
  // rotation-only hypotheses (hypothesis_engine.h).
  double min_parallax_deg = 0.1;
  bool IsValid(std::string* error) const;
  // The engine's options for one frame, seeded with `seed`.
  RelativePoseEngineOptions EngineOptions(uint64_t seed) const;
};

class FivePointRejection : public EkfOutlierRejection {
 public:
  // Throws std::invalid_argument for invalid options.
  explicit FivePointRejection(const FivePointRejectionOptions& options = FivePointRejectionOptions());
  std::string name() const override { return "five_point"; }
  EkfRejectionResult Select(const EkfRejectionInput& input) const override;
  const FivePointRejectionOptions& options() const { return options_; }

 private:
  FivePointRejectionOptions options_;
};

struct EkfRejectionOptions {
  OnePointRansacOptions one_point;
  FivePointRejectionOptions five_point;
  bool IsValid(std::string* error) const;
};

// The strategy by name (STYLE.md rule 2). Throws std::invalid_argument for
// invalid options.
std::unique_ptr<EkfOutlierRejection> CreateEkfOutlierRejection(EkfOutlierRejectionType type,
                                                               const EkfRejectionOptions& options = {});

}  // namespace rsslam
