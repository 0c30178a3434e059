#include "rsslam/core/ekf_ransac.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/core/rng.h"

namespace rsslam {

namespace {
// Counter-based stream of the 1-point hypotheses; apart from the RngStream
// values of rng.h so it never shares numbers with FastSLAM's draws.
constexpr uint32_t kOnePointStream = 21;

constexpr EkfOutlierRejectionType kTypes[] = {EkfOutlierRejectionType::kOnePoint,
                                              EkfOutlierRejectionType::kFivePoint,
                                              EkfOutlierRejectionType::kNone};

// Uniform in [0, n) by rejection, identical on every platform.
int UniformIndex(CounterRng* rng, int n) {
  const uint32_t un = static_cast<uint32_t>(n);
  const uint32_t limit = std::numeric_limits<uint32_t>::max() - std::numeric_limits<uint32_t>::max() % un;
  uint32_t x;
  do x = rng->NextU32(); while (x >= limit);
  return static_cast<int>(x % un);
}
}  // namespace

const char* ToString(EkfOutlierRejectionType type) {
  switch (type) {
    case EkfOutlierRejectionType::kOnePoint: return "one_point";
    case EkfOutlierRejectionType::kFivePoint: return "five_point";
    case EkfOutlierRejectionType::kNone: return "none";
  }
  return "?";
}

EkfOutlierRejectionType EkfOutlierRejectionTypeFromString(const std::string& name) {
  std::string known;
  for (EkfOutlierRejectionType t : kTypes) {
    if (name == ToString(t)) return t;
    known += std::string(known.empty() ? "" : ", ") + ToString(t);
  }
  throw std::invalid_argument("unknown outlier rejection '" + name + "' (known: " + known + ")");
}

bool OnePointRansacOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(threshold_px > 0 && std::isfinite(threshold_px))) return fail("threshold_px must be positive");
  if (!(confidence > 0 && confidence < 1)) return fail("confidence must be in (0, 1)");
  if (min_hypotheses < 1) return fail("min_hypotheses must be at least 1");
  if (max_hypotheses < min_hypotheses) return fail("max_hypotheses must be at least min_hypotheses");
  return true;
}

OnePointRansac::OnePointRansac(const OnePointRansacOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("OnePointRansacOptions: " + error);
}

EkfRejectionResult OnePointRansac::Select(const EkfRejectionInput& input) const {
  EkfRejectionResult result;
  const std::vector<EkfMatch>& matches = *input.matches;
  const int n = static_cast<int>(matches.size());
  if (n == 0) {
    result.degeneracy = "no_matches";
    return result;
  }
  CounterRng rng(input.seed, static_cast<uint64_t>(input.step), 0, kOnePointStream);
  const double th2 = options_.threshold_px * options_.threshold_px;
  std::vector<Eigen::Vector2d> h;
  std::vector<int> support;
  int n_hyp = options_.max_hypotheses;
  int i = 0;
  for (; i < n_hyp; ++i) {
    const int j = UniformIndex(&rng, n);
    ++result.models;
    if (!input.generator->PredictAfterSingleUpdate(j, &h)) continue;
    support.clear();
    for (int k = 0; k < n; ++k)
      if ((matches[k].z - h[k]).squaredNorm() < th2) support.push_back(k);
    if (support.size() > result.inliers.size()) {
      result.inliers = support;
      const double eps = 1.0 - static_cast<double>(support.size()) / n;
      n_hyp = AdaptiveRansacIterations(options_.confidence, eps, 1, options_.min_hypotheses,
                                       options_.max_hypotheses);
    }
  }
  result.hypotheses = i;
  result.success = !result.inliers.empty();
  if (!result.success) result.degeneracy = "no_hypothesis";
  return result;
}

EkfRejectionResult AcceptAllMatches::Select(const EkfRejectionInput& input) const {
  EkfRejectionResult result;
  const int n = static_cast<int>(input.matches->size());
  for (int k = 0; k < n; ++k) result.inliers.push_back(k);
  result.success = n > 0;
  if (!result.success) result.degeneracy = "no_matches";
  return result;
}

}  // namespace rsslam
