// How many RANSAC iterations a sample size needs (Fischler & Bolles 1981):
// N = log(1 - p) / log(1 - (1 - eps)^s), for confidence p, outlier ratio eps
// and sample size s. The UAV seed paper's Table I lists N for s = 1, 2, 5, 6
// at p = 0.99, eps = 0.5 as 7, 16, 145, 292 (the values rounded to nearest).
#pragma once

namespace rsslam {

// The real-valued N of the formula; +infinity when no sample can be clean
// (eps = 1), 0 when every sample is (eps = 0). Requires 0 < p < 1, s >= 1.
double RansacIterationsExact(double confidence, double outlier_ratio, int sample_size);

// The iteration count a RANSAC loop uses: ceil(N), clamped to [min_iterations,
// max_iterations].
int RansacIterations(double confidence, double outlier_ratio, int sample_size,
                     int min_iterations, int max_iterations);

}  // namespace rsslam
