#include "rsslam/core/resampling.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rsslam {

const char* ToString(ResamplingScheme scheme) {
  switch (scheme) {
    case ResamplingScheme::kMultinomial: return "multinomial";
    case ResamplingScheme::kStratified: return "stratified";
    case ResamplingScheme::kSystematic: return "systematic";
    case ResamplingScheme::kResidual: return "residual";
  }
  return "?";
}

const std::vector<ResamplingScheme>& AllResamplingSchemes() {
  static const std::vector<ResamplingScheme> all = {
      ResamplingScheme::kMultinomial, ResamplingScheme::kStratified, ResamplingScheme::kSystematic,
      ResamplingScheme::kResidual};
  return all;
}

ResamplingScheme ResamplingSchemeFromString(const std::string& name) {
  std::string known;
  for (ResamplingScheme s : AllResamplingSchemes()) {
    if (name == ToString(s)) return s;
    known += known.empty() ? "" : ", ";
    known += ToString(s);
  }
  throw std::invalid_argument("unknown resampling scheme '" + name + "' (known: " + known + ")");
}

bool ResamplingOptions::IsValid(std::string* error) const {
  if (!(ess_threshold > 0 && ess_threshold <= 1)) {
    if (error) *error = "resampling ess_threshold must be in (0, 1]";
    return false;
  }
  return true;
}

double NormalizeLogWeights(std::vector<double>* log_weights) {
  std::vector<double>& lw = *log_weights;
  if (lw.empty()) return -std::numeric_limits<double>::infinity();
  const double max = *std::max_element(lw.begin(), lw.end());
  if (!std::isfinite(max)) {
    const double u = -std::log(static_cast<double>(lw.size()));
    std::fill(lw.begin(), lw.end(), u);
    return -std::numeric_limits<double>::infinity();
  }
  double sum = 0;
  for (double x : lw) sum += std::exp(x - max);
  const double log_sum = max + std::log(sum);
  for (double& x : lw) x -= log_sum;
  return log_sum;
}

double EffectiveSampleSize(const std::vector<double>& weights) {
  double s2 = 0;
  for (double w : weights) s2 += w * w;
  return s2 > 0 ? 1.0 / s2 : 0.0;
}

namespace {

// Ancestors of sorted positions u_0 <= ... < u_{n-1} in [0, 1) through the
// cumulative weights (one merge pass).
std::vector<int> FromSortedPositions(const std::vector<double>& weights,
                                     const std::vector<double>& u) {
  std::vector<int> out;
  out.reserve(u.size());
  const int m = static_cast<int>(weights.size());
  double cumulative = weights[0];
  int i = 0;
  for (double x : u) {
    while (x >= cumulative && i < m - 1) cumulative += weights[++i];
    out.push_back(i);
  }
  return out;
}

std::vector<int> Multinomial(const std::vector<double>& weights, int n, CounterRng* rng) {
  // Sorted uniforms by normalised exponential spacings (Devroye, ch. V.3):
  // O(n) and no sort.
  std::vector<double> u(n);
  double total = 0;
  for (int k = 0; k < n; ++k) {
    total += -std::log(rng->UniformOpen());
    u[k] = total;
  }
  total += -std::log(rng->UniformOpen());
  for (double& x : u) x /= total;
  return FromSortedPositions(weights, u);
}

}  // namespace

std::vector<int> Resample(ResamplingScheme scheme, const std::vector<double>& weights, int n,
                          CounterRng* rng) {
  assert(!weights.empty() && n >= 0);
  std::vector<double> u(n);
  switch (scheme) {
    case ResamplingScheme::kMultinomial:
      return Multinomial(weights, n, rng);
    case ResamplingScheme::kStratified:
      for (int k = 0; k < n; ++k) u[k] = (k + rng->Uniform()) / n;
      return FromSortedPositions(weights, u);
    case ResamplingScheme::kSystematic: {
      const double u0 = rng->Uniform();
      for (int k = 0; k < n; ++k) u[k] = (k + u0) / n;
      return FromSortedPositions(weights, u);
    }
    case ResamplingScheme::kResidual: {
      std::vector<int> out;
      out.reserve(n);
      std::vector<double> residual(weights.size());
      double residual_sum = 0;
      for (size_t i = 0; i < weights.size(); ++i) {
        const double nw = n * weights[i];
        const int copies = static_cast<int>(std::floor(nw));
        out.insert(out.end(), copies, static_cast<int>(i));
        residual[i] = nw - copies;
        residual_sum += residual[i];
      }
      const int rest = n - static_cast<int>(out.size());
      if (rest > 0 && residual_sum > 0) {
        for (double& r : residual) r /= residual_sum;
        const std::vector<int> extra = Multinomial(residual, rest, rng);
        out.insert(out.end(), extra.begin(), extra.end());
      }
      // Round-off may leave the count off by one: fill with the heaviest.
      while (static_cast<int>(out.size()) < n)
        out.push_back(static_cast<int>(std::max_element(weights.begin(), weights.end()) - weights.begin()));
      out.resize(n);
      std::sort(out.begin(), out.end());
      return out;
    }
  }
  return {};
}

}  // namespace rsslam
