#include "rsslam/proposals/ransac.h"

#include "rsslam/core/errors.h"

namespace rsslam {

const char* ToString(RansacDegeneracy degeneracy) {
  switch (degeneracy) {
    case RansacDegeneracy::kNone: return "none";
    case RansacDegeneracy::kTooFewCorrespondences: return "too_few_correspondences";
    case RansacDegeneracy::kNoModel: return "no_model";
    case RansacDegeneracy::kLowInlierRatio: return "low_inlier_ratio";
    case RansacDegeneracy::kLowParallax: return "low_parallax";
  }
  return "?";
}

const char* ToString(MixtureWeighting weighting) {
  switch (weighting) {
    case MixtureWeighting::kInlierCount: return "inlier_count";
    case MixtureWeighting::kScoreSoftmax: return "score_softmax";
  }
  return "?";
}

MixtureWeighting MixtureWeightingFromString(const std::string& name) {
  if (name == "inlier_count") return MixtureWeighting::kInlierCount;
  if (name == "score_softmax") return MixtureWeighting::kScoreSoftmax;
  throw InputError("", 0,
                   "unknown mixture weighting '" + name + "' (known: inlier_count, score_softmax)");
}

bool RansacOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (!(threshold_px > 0)) return fail("threshold_px must be > 0");
  if (!(confidence > 0 && confidence < 1)) return fail("confidence must be in (0, 1)");
  if (min_iterations < 0) return fail("min_iterations must be >= 0");
  if (max_iterations < 1 || max_iterations < min_iterations)
    return fail("max_iterations must be >= 1 and >= min_iterations");
  if (min_num_data < 0) return fail("min_num_data must be >= 0");
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1)) return fail("min_inlier_ratio must be in [0, 1]");
  if (min_inliers < -1) return fail("min_inliers must be >= 0, or -1 for twice the minimal sample");
  if (max_hypotheses < 1) return fail("max_hypotheses must be >= 1");
  if (!(min_rotation_diff_deg >= 0) || !(min_translation_diff >= 0))
    return fail("min_rotation_diff_deg and min_translation_diff must be >= 0");
  if (!(min_relative_support >= 0 && min_relative_support <= 1))
    return fail("min_relative_support must be in [0, 1]");
  if (second_iterations < 0) return fail("second_iterations must be >= 0");
  if (refine_iterations < 0) return fail("refine_iterations must be >= 0");
  if (refine_top < 0) return fail("refine_top must be >= 0 (0: refine every kept hypothesis)");
  if (refine_top > 0 && second_ransac)
    return fail("refine_top needs second_ransac: false (it keeps the best few, not a mixture)");
  if (screen_inliers < 1) return fail("screen_inliers must be >= 1");
  if (screen_iterations < 0) return fail("screen_iterations must be >= 0");
  if (!(sigma_px > 0)) return fail("sigma_px must be > 0");
  if (!(softmax_temperature > 0)) return fail("softmax_temperature must be > 0");
  return true;
}

}  // namespace rsslam
