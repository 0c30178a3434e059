// Resampling of a weighted particle set (Douc, Cappe, Moulines, "Comparison
// of resampling schemes for particle filtering", ISPA 2005): every scheme
// draws N ancestors with E[copies of i] = N w_i; stratified and systematic
// have lower variance of the copy counts than multinomial, residual (Liu &
// Chen 1998) copies floor(N w_i) deterministically and draws the rest.
// Resampling is adaptive: only when ESS / N falls below a threshold.
#pragma once

#include <string>
#include <vector>

#include "rsslam/core/rng.h"

namespace rsslam {

enum class ResamplingScheme { kMultinomial, kStratified, kSystematic, kResidual };
const char* ToString(ResamplingScheme scheme);
// Throws std::invalid_argument listing the known names.
ResamplingScheme ResamplingSchemeFromString(const std::string& name);
const std::vector<ResamplingScheme>& AllResamplingSchemes();

struct ResamplingOptions {
  ResamplingScheme scheme = ResamplingScheme::kSystematic;
  double ess_threshold = 0.5;  // resample when ESS / N falls below this; in (0, 1]
  bool IsValid(std::string* error) const;
};

// Normalises log weights in place by log-sum-exp (sum exp = 1); returns the
// log of the sum before normalisation. All -inf (or empty) gives uniform
// weights and -inf.
double NormalizeLogWeights(std::vector<double>* log_weights);

// Effective sample size 1 / sum w_i^2 of normalised weights.
double EffectiveSampleSize(const std::vector<double>& weights);

// N ancestors drawn from normalised weights `weights` (sum 1), sorted
// ascending. Deterministic given the rng state.
std::vector<int> Resample(ResamplingScheme scheme, const std::vector<double>& weights, int n,
                          CounterRng* rng);

}  // namespace rsslam
