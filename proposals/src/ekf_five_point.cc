#include "rsslam/proposals/ekf_five_point.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rsslam/core/rng.h"

namespace rsslam {

bool FivePointRejectionOptions::IsValid(std::string* error) const {
  std::string why;
  if (!EngineOptions(1).IsValid(&why)) {
    if (error) *error = "five_point: " + why;
    return false;
  }
  return true;
}

RelativePoseEngineOptions FivePointRejectionOptions::EngineOptions(uint64_t seed) const {
  RelativePoseEngineOptions e;
  e.ransac.threshold_px = threshold_px;
  e.ransac.confidence = confidence;
  e.ransac.max_iterations = max_iterations;
  e.ransac.min_iterations = 1;
  e.ransac.local_optimization = local_optimization;
  e.ransac.second_ransac = false;
  e.ransac.max_hypotheses = 1;
  e.ransac.seed = seed;
  e.solver = solver;
  e.min_parallax_deg = min_parallax_deg;
  // The 90th percentile's threshold keeps the noise-only ratio to the
  // median's (hypothesis_engine.h), so min_parallax_deg alone sets both.
  e.min_parallax_p90_deg = kParallaxP90OverMedian * min_parallax_deg;
  return e;
}

FivePointRejection::FivePointRejection(const FivePointRejectionOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("FivePointRejectionOptions: " + error);
}

EkfRejectionResult FivePointRejection::Select(const EkfRejectionInput& input) const {
  EkfRejectionResult result;
  const std::vector<EkfMatch>& matches = *input.matches;
  std::vector<int> index;  // into matches
  std::vector<Eigen::Vector3d> f1, f2;
  for (int k = 0; k < static_cast<int>(matches.size()); ++k) {
    if (!matches[k].has_previous) continue;
    index.push_back(k);
    f1.push_back(input.camera->Bearing(matches[k].z_previous));
    f2.push_back(input.camera->Bearing(matches[k].z));
  }
  const uint64_t seed =
      CounterRng::SplitMix64(input.seed ^ CounterRng::SplitMix64(static_cast<uint64_t>(input.step) + 1));
  const RansacResult<RelativePose> r =
      EstimateRelativePose(f1, f2, input.camera->fx, options_.EngineOptions(seed));
  result.hypotheses = r.report.iterations;
  result.models = r.report.models_evaluated;
  if (r.hypotheses.empty()) {
    result.degeneracy = ToString(r.report.degeneracy);
    return result;
  }
  // The success flag of the report also reflects min_inlier_ratio (0 here);
  // a low-parallax frame still gives a rotation-only consensus set.
  result.success = true;
  if (r.report.degeneracy != RansacDegeneracy::kNone) result.degeneracy = ToString(r.report.degeneracy);
  for (int i : r.best().inliers) result.inliers.push_back(index[i]);
  std::sort(result.inliers.begin(), result.inliers.end());
  return result;
}

bool EkfRejectionOptions::IsValid(std::string* error) const {
  return one_point.IsValid(error) && five_point.IsValid(error);
}

std::unique_ptr<EkfOutlierRejection> CreateEkfOutlierRejection(EkfOutlierRejectionType type,
                                                               const EkfRejectionOptions& options) {
  switch (type) {
    case EkfOutlierRejectionType::kOnePoint: return std::make_unique<OnePointRansac>(options.one_point);
    case EkfOutlierRejectionType::kFivePoint: return std::make_unique<FivePointRejection>(options.five_point);
    case EkfOutlierRejectionType::kNone: return std::make_unique<AcceptAllMatches>();
  }
  throw std::invalid_argument("unknown outlier rejection type");
}

}  // namespace rsslam
