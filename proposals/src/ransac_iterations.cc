#include "rsslam/proposals/ransac_iterations.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace rsslam {

double RansacIterationsExact(double confidence, double outlier_ratio, int sample_size) {
  assert(confidence > 0 && confidence < 1 && sample_size >= 1);
  const double clean = std::pow(1.0 - std::clamp(outlier_ratio, 0.0, 1.0), sample_size);
  if (clean <= 0) return std::numeric_limits<double>::infinity();
  if (clean >= 1) return 0.0;
  // log1p keeps precision when a clean sample is very unlikely.
  return std::log(1.0 - confidence) / std::log1p(-clean);
}

int RansacIterations(double confidence, double outlier_ratio, int sample_size,
                     int min_iterations, int max_iterations) {
  const double n = std::ceil(RansacIterationsExact(confidence, outlier_ratio, sample_size));
  if (!(n < static_cast<double>(max_iterations))) return max_iterations;
  return std::max(min_iterations, static_cast<int>(n));
}

}  // namespace rsslam
