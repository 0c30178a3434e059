#include "rsslam/proposals/hypothesis_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace rsslam {

bool RelativePoseEngineOptions::IsValid(std::string* error) const {
  if (!ransac.IsValid(error)) return false;
  if (!(min_parallax_deg >= 0) || !(min_parallax_p90_deg >= 0) ||
      !(min_parallax_sigmas >= 0) || !(min_parallax_p90_sigmas >= 0) ||
      !(rotation_support_ratio > 0 && rotation_support_ratio <= 1)) {
    if (error)
      *error =
          "min_parallax_deg, min_parallax_p90_deg, min_parallax_sigmas and min_parallax_p90_sigmas "
          "must be >= 0, rotation_support_ratio in (0, 1]";
    return false;
  }
  return true;
}

namespace {

std::vector<double> ParallaxAnglesDeg(const std::vector<Eigen::Vector3d>& f1,
                                      const std::vector<Eigen::Vector3d>& f2,
                                      const Eigen::Matrix3d& R_1_2, const std::vector<int>& indices) {
  std::vector<double> angles;
  angles.reserve(indices.size());
  for (int i : indices) {
    const Eigen::Vector3d a = f1[i], b = R_1_2 * f2[i];
    angles.push_back(std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI);
  }
  return angles;
}

template <class Estimator, class Model>
int CountBelow(const Estimator& estimator, const Model& model, double threshold_px) {
  std::vector<double> e(estimator.NumData());
  const double t2 = threshold_px * threshold_px;
  estimator.SquaredErrors(model, t2, 0, estimator.NumData(), e.data());
  return static_cast<int>(std::count_if(e.begin(), e.end(), [t2](double x) { return x < t2; }));
}

// The element at floor(q n) (clamped to the set); reorders `angles`.
double Quantile(std::vector<double>* angles, double quantile) {
  if (angles->empty()) return 0.0;
  const size_t k = std::min(angles->size() - 1,
                            static_cast<size_t>(std::clamp(quantile, 0.0, 1.0) * angles->size()));
  std::nth_element(angles->begin(), angles->begin() + k, angles->end());
  return (*angles)[k];
}

}  // namespace

double ParallaxQuantileDeg(const std::vector<Eigen::Vector3d>& f1,
                           const std::vector<Eigen::Vector3d>& f2, const Eigen::Matrix3d& R_1_2,
                           const std::vector<int>& indices, double quantile) {
  std::vector<double> angles = ParallaxAnglesDeg(f1, f2, R_1_2, indices);
  return Quantile(&angles, quantile);
}

ParallaxQuantiles MeasureParallax(const std::vector<Eigen::Vector3d>& f1,
                                  const std::vector<Eigen::Vector3d>& f2,
                                  const Eigen::Matrix3d& R_1_2, const std::vector<int>& indices) {
  std::vector<double> angles = ParallaxAnglesDeg(f1, f2, R_1_2, indices);
  ParallaxQuantiles q;
  q.median_deg = Quantile(&angles, 0.5);
  q.p90_deg = Quantile(&angles, 0.9);
  return q;
}

ParallaxQuantiles NoParallaxThresholds(const RelativePoseEngineOptions& options, double sigma_px,
                                       double focal_px) {
  const double sigma_deg = sigma_px / focal_px * 180.0 / M_PI;
  ParallaxQuantiles t;
  t.median_deg = std::max(options.min_parallax_deg, options.min_parallax_sigmas * sigma_deg);
  t.p90_deg = std::max(options.min_parallax_p90_deg, options.min_parallax_p90_sigmas * sigma_deg);
  return t;
}

bool NoParallax(const ParallaxQuantiles& parallax, const ParallaxQuantiles& thresholds) {
  return parallax.median_deg < thresholds.median_deg && parallax.p90_deg < thresholds.p90_deg;
}

MotionModelGric EssentialAgainstRotationGric(const FivePointEstimator& five,
                                             const Eigen::Matrix3d& E,
                                             const RotationOnlyEstimator& rotation,
                                             const Eigen::Matrix3d& R_1_2,
                                             const std::vector<int>& indices, double sigma_px) {
  constexpr double r = 4;  // two image points a correspondence
  const double n = static_cast<double>(indices.size());
  const double inv_var = 1.0 / (sigma_px * sigma_px);
  MotionModelGric g;
  if (indices.empty() || !(sigma_px > 0)) return g;
  for (int i : indices) {
    const double e = five.SampsonResidual(E, i);
    // Cap first: std::min(cap, NaN) is the cap.
    g.essential += std::min(2.0 * (r - 3), e * e * inv_var);
    g.rotation += std::min(2.0 * (r - 2), 0.5 * rotation.SquaredError(R_1_2, i) * inv_var);
  }
  g.essential += 3 * n * std::log(r) + 5 * std::log(r * n);
  g.rotation += 2 * n * std::log(r) + 3 * std::log(r * n);
  return g;
}

double MeasureNoisePx(const FivePointEstimator& estimator, const Eigen::Matrix3d& E,
                      const std::vector<int>& inliers) {
  if (static_cast<int>(inliers.size()) < kMinNoiseInliers) return 0.0;
  std::vector<double> d;
  d.reserve(inliers.size());
  for (int i : inliers) d.push_back(std::abs(estimator.SampsonResidual(E, i)));
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return 1.4826 * d[d.size() / 2];
}

RansacResult<RelativePose> EstimateRelativePose(const std::vector<Eigen::Vector3d>& f1,
                                                const std::vector<Eigen::Vector3d>& f2,
                                                double focal_px,
                                                const RelativePoseEngineOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const FivePointEstimator five(&f1, &f2, focal_px, options.solver, options.check_cheirality);
  RansacResult<RelativePose> result = RunRansac(five, options.ransac);
  result.report.noise_px = options.ransac.sigma_px;
  if (!result.report.success) return result;
  if (options.measure_noise) {
    const double measured =
        MeasureNoisePx(five, result.best().model.Essential(), result.best().inliers);
    if (measured > 0) {
      result.report.noise_px = measured;
      result.report.noise_measured = true;
    }
  }
  // Degenerate motion: sample rotations instead of garbage essential matrices.
  // Only a rotation with rotation_support_ratio of the inliers matters, so the
  // iterations are bounded by the formula at that inlier ratio.
  const RotationOnlyEstimator rotation(&f1, &f2, focal_px);
  RansacOptions rotation_options = options.ransac;
  rotation_options.min_translation_diff = 1.0;  // rotation-only models have no translation
  const double needed_ratio = options.rotation_support_ratio * result.report.inlier_ratio;
  rotation_options.max_iterations =
      RansacIterations(options.ransac.confidence, 1.0 - needed_ratio,
                       RotationOnlyEstimator::kMinNumSamples, 1, options.ransac.max_iterations);
  rotation_options.min_iterations = std::min(rotation_options.min_iterations,
                                             rotation_options.max_iterations);
  const RansacResult<Eigen::Matrix3d> rot = RunRansac(rotation, rotation_options);
  if (!rot.report.success) return result;
  const ParallaxQuantiles parallax =
      MeasureParallax(f1, f2, result.best().model.R_1_2, result.best().inliers);
  const ParallaxQuantiles thresholds =
      NoParallaxThresholds(options, result.report.noise_px, focal_px);
  // The support: the RANSACs' own inlier counts, or with a measured noise
  // below the configured one both models' residuals under the threshold
  // scaled to it.
  int rotation_count = rot.report.num_inliers, essential_count = result.report.num_inliers;
  if (result.report.noise_px < options.ransac.sigma_px) {
    const double scale = std::max(result.report.noise_px / options.ransac.sigma_px, 0.2);
    const double t = options.ransac.threshold_px * scale;
    essential_count = CountBelow(five, result.best().model, t);
    rotation_count = CountBelow(rotation, rot.best().model, t);
  }
  const double support = double(rotation_count) / std::max(1, essential_count);
  if (!NoParallax(parallax, thresholds) && support < options.rotation_support_ratio) return result;
  RansacResult<RelativePose> out;
  out.report = rot.report;
  out.report.noise_px = result.report.noise_px;
  out.report.noise_measured = result.report.noise_measured;
  out.report.iterations += result.report.iterations;
  out.report.second_iterations += result.report.second_iterations;
  out.report.models_evaluated += result.report.models_evaluated;
  out.report.degeneracy = RansacDegeneracy::kLowParallax;
  out.report.degeneracy_reason = "median parallax " + std::to_string(parallax.median_deg) +
                                 " deg (90th percentile " + std::to_string(parallax.p90_deg) +
                                 ", thresholds " + std::to_string(thresholds.median_deg) + " and " +
                                 std::to_string(thresholds.p90_deg) + " at noise " +
                                 std::to_string(result.report.noise_px) +
                                 " px), a rotation keeps " + std::to_string(support) +
                                 " of the essential matrix's inliers";
  for (const auto& h : rot.hypotheses) {
    Hypothesis<RelativePose> r;
    r.model.R_1_2 = h.model;
    r.model.t_1_2.setZero();
    r.inliers = h.inliers;
    r.score = h.score;
    r.weight = h.weight;
    r.covariance = h.covariance;
    r.from_second_ransac = h.from_second_ransac;
    out.hypotheses.push_back(std::move(r));
  }
  out.report.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace rsslam
