// Our own RANSAC loop over minimal solvers (STYLE.md rule 4, after COLMAP's
// RANSAC<Estimator>): the estimator declares kMinNumSamples and returns every
// solution of a minimal sample; the loop scores each in image space with the
// MSAC truncated quadratic (Torr & Zisserman 2000), adapts its iteration count
// to the best inlier ratio (RansacIterations), refines every new best on its
// inliers (LO-RANSAC, Chum et al. 2003), keeps the best distinct hypotheses,
// and then runs the RS-SLAM second RANSAC (Lee et al., IROS 2011, Sec. III-B):
// minimal samples drawn only from the best consensus set find the alternative
// consensus sets that image noise makes plausible. The kept hypotheses, each
// refined with a first-order covariance, form a weighted mixture. A caller
// that wants one pose rather than a mixture sets refine_top: the kept
// hypotheses are then screened cheaply and only the best few refined fully.
//
// An Estimator provides:
//   using Model = ...;
//   static constexpr int kMinNumSamples = s;
//   int NumData() const;
//   void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
//   // Squared image-space errors (px^2) of data begin..end-1 into e[0..end-begin):
//   // exact where below max_error, otherwise any value >= max_error (lets
//   // costly tests be skipped).
//   void SquaredErrors(const Model& m, double max_error, int begin, int end,
//                      double* e) const;
//   // Least squares on `inliers` starting at *m; covariance (tangent space of
//   // the model, sigma_px image noise) if `covariance` is not null.
//   bool Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations,
//               Model* m, Eigen::MatrixXd* covariance) const;
//   // Rotation difference (deg) and translation difference (estimator units).
//   void Distance(const Model& a, const Model& b, double* rot_deg, double* trans) const;
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "rsslam/proposals/ransac_iterations.h"

namespace rsslam {

enum class RansacDegeneracy {
  kNone,
  kTooFewCorrespondences,  // fewer than the minimal sample or options.min_num_data
  kNoModel,                // no sample gave a model
  kLowInlierRatio,         // best inlier ratio below options.min_inlier_ratio
  kLowParallax,            // relative pose: rotation explains the motion (pure rotation / standstill)
};
const char* ToString(RansacDegeneracy degeneracy);

// How the mixture weights come from the scores.
//  kInlierCount:  w_h proportional to the size of the consensus set of h.
//  kScoreSoftmax: w_h proportional to exp(-(C_h - C_best) / (2 sigma^2 T)), C the
//                 MSAC cost (px^2), i.e. the truncated Gaussian log-likelihood
//                 with temperature T (T > 1 flattens it).
enum class MixtureWeighting { kInlierCount, kScoreSoftmax };
const char* ToString(MixtureWeighting weighting);
// Throws InputError("", 0, ...) listing the known names on an unknown name.
MixtureWeighting MixtureWeightingFromString(const std::string& name);

struct RansacOptions {
  double threshold_px = 1.0;   // inlier threshold on the image-space error, px
  double confidence = 0.99;    // p of N = log(1 - p) / log(1 - (1 - eps)^s)
  int min_iterations = 1;
  int max_iterations = 2000;
  uint64_t seed = 1;           // the loop's mt19937_64 seed: same seed, same result
  bool local_optimization = true;  // refine each new best and rescore (LO-RANSAC)
  // Stop scoring a model once its partial cost shows it cannot be kept (or
  // win a refinement round). It changes no result, only the time; off is
  // for checking that (tests) or timing the difference.
  bool bounded_scoring = true;
  int min_num_data = 0;        // fewer correspondences than this: degenerate
  double min_inlier_ratio = 0.0;   // below this: degenerate (kLowInlierRatio)
  // Fewer inliers of the best hypothesis than this: degenerate too
  // (kLowInlierRatio). A model that little more than its own minimal sample
  // supports is as likely chance as motion (at 99.9% outliers 26 of 31 frames
  // got such a "model"). -1: twice the minimal sample.
  int min_inliers = -1;

  // Hypotheses kept (first and second RANSAC together), best first.
  int max_hypotheses = 8;
  // Two hypotheses are the same when both differences are below these.
  double min_rotation_diff_deg = 0.02;
  double min_translation_diff = 0.2;  // deg of direction (relative pose) or m (6-dof)
  // A hypothesis joins the mixture only with at least this fraction of the best's inliers.
  double min_relative_support = 0.8;

  bool second_ransac = true;
  int second_iterations = 50;  // minimal samples drawn from the best consensus set

  int refine_iterations = 20;  // Levenberg-Marquardt iterations per refinement
  // 0: every kept hypothesis is refined fully (all its inliers, up to 3 rounds
  // of re-selecting them), as the proposal mixture needs. k > 0: each is first
  // screened (screen_iterations steps on at most screen_inliers of its
  // inliers, evenly spread, then rescored on all data), and only the k best go
  // on to the full refinement and the result. Several refined hypotheses are
  // what avoid the wrong local minima of forward motion (on 100 KITTI pairs the
  // best one alone fails 11 times, the best 3 of 8 screened none), and the
  // screening makes that about 2x cheaper than refining all 8. Needs
  // second_ransac off: its alternatives would be ranked, screened only,
  // against fully refined first-pass hypotheses. A screen_inliers below the
  // minimal sample leaves the hypotheses unscreened (ranked as sampled).
  int refine_top = 0;
  int screen_inliers = 200;
  int screen_iterations = 5;
  double sigma_px = 1.0;       // image noise, px: covariance and softmax weights
  MixtureWeighting weighting = MixtureWeighting::kInlierCount;
  double softmax_temperature = 1.0;

  bool IsValid(std::string* error) const;
};

// One call's summary (STYLE.md rule 5).
struct RansacReport {
  bool success = false;
  RansacDegeneracy degeneracy = RansacDegeneracy::kNone;
  std::string degeneracy_reason;
  int num_data = 0;
  int iterations = 0;         // first RANSAC
  int second_iterations = 0;  // second RANSAC
  int models_evaluated = 0;   // solutions scored (a sample can give several)
  int num_inliers = 0;        // of the best hypothesis
  double inlier_ratio = 0.0;
  int hypotheses_kept = 0;
  double time_ms = 0.0;
  // EstimateRelativePose: the image noise its no-parallax thresholds used, px,
  // and whether it was measured on the pair (else ransac.sigma_px).
  double noise_px = 0.0;
  bool noise_measured = false;
};

template <class Model>
struct Hypothesis {
  Model model;
  std::vector<int> inliers;   // consensus set (indices into the data)
  double score = 0.0;         // MSAC cost, px^2: lower is better
  double weight = 0.0;        // mixture weight, the weights sum to 1
  Eigen::MatrixXd covariance; // first order, the model's tangent space
  bool from_second_ransac = false;
  bool refined = false;       // refined on its consensus set (RefineAll)
};

template <class Model>
struct RansacResult {
  std::vector<Hypothesis<Model>> hypotheses;  // best (lowest score) first
  RansacReport report;
  const Hypothesis<Model>& best() const { return hypotheses.front(); }
};

namespace ransac_internal {

// Uniform integer in [0, n) by rejection: exact, and identical on every
// standard library (std::uniform_int_distribution is not).
inline int UniformIndex(std::mt19937_64* rng, int n) {
  const uint64_t un = static_cast<uint64_t>(n);
  const uint64_t limit = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % un;
  uint64_t x;
  do x = (*rng)(); while (x >= limit);
  return static_cast<int>(x % un);
}

// s distinct entries of `pool`.
inline void DrawSample(const std::vector<int>& pool, int s, std::mt19937_64* rng,
                       std::vector<int>* sample) {
  sample->clear();
  while (static_cast<int>(sample->size()) < s) {
    const int candidate = pool[UniformIndex(rng, static_cast<int>(pool.size()))];
    if (std::find(sample->begin(), sample->end(), candidate) == sample->end())
      sample->push_back(candidate);
  }
}

}  // namespace ransac_internal

template <class Estimator>
class Ransac {
 public:
  using Model = typename Estimator::Model;
  static constexpr int kS = Estimator::kMinNumSamples;

  // `options` must be valid (a bug otherwise). `estimator` is not owned.
  Ransac(const Estimator* estimator, const RansacOptions& options)
      : est_(*estimator), options_(options) {}

  RansacResult<Model> Run() const {
    const auto t0 = std::chrono::steady_clock::now();
    RansacResult<Model> result;
    RansacReport& report = result.report;
    const int n = est_.NumData();
    report.num_data = n;
    if (n < kS || n < options_.min_num_data) {
      report.degeneracy = RansacDegeneracy::kTooFewCorrespondences;
      report.degeneracy_reason = std::to_string(n) + " correspondences, need " +
                                 std::to_string(std::max(kS, options_.min_num_data));
      report.time_ms = ElapsedMs(t0);
      return result;
    }
    std::mt19937_64 rng(options_.seed);
    std::vector<int> all(n);
    for (int i = 0; i < n; ++i) all[i] = i;

    std::vector<Hypothesis<Model>> kept;
    double best_score = std::numeric_limits<double>::infinity();
    int best_inliers = 0;
    int max_iterations = options_.max_iterations;
    std::vector<int> sample;
    std::vector<Model> models;
    std::vector<int> inliers;
    int it = 0;
    for (; it < max_iterations; ++it) {
      ransac_internal::DrawSample(all, kS, &rng, &sample);
      models.clear();
      est_.Estimate(sample, &models);
      for (Model& model : models) {
        ++report.models_evaluated;
        // Once max_hypotheses are kept, a model scoring at or above the worst
        // of them changes nothing (Keep drops it, and it is no new best):
        // scoring stops there, which most wrong models reach early.
        const bool full = options_.bounded_scoring &&
                          static_cast<int>(kept.size()) >= options_.max_hypotheses;
        double score = Score(model, &inliers,
                             full ? kept.back().score : std::numeric_limits<double>::infinity());
        if (score < best_score && options_.local_optimization &&
            static_cast<int>(inliers.size()) > kS) {
          Model refined = model;
          std::vector<int> refined_inliers;
          // A few steps suffice to rescore; the kept ones are refined later.
          if (est_.Refine(inliers, options_.sigma_px, std::min(5, options_.refine_iterations),
                          &refined, nullptr)) {
            const double refined_score = Score(refined, &refined_inliers);
            if (refined_score < score) {
              model = refined;
              score = refined_score;
              inliers.swap(refined_inliers);
            }
          }
        }
        Keep(model, score, inliers, /*second=*/false, &kept);
        if (score < best_score) {
          best_score = score;
          best_inliers = static_cast<int>(inliers.size());
          max_iterations = RansacIterations(options_.confidence, 1.0 - double(best_inliers) / n,
                                            kS, options_.min_iterations, options_.max_iterations);
        }
      }
    }
    report.iterations = it;
    if (kept.empty()) {
      report.degeneracy = RansacDegeneracy::kNoModel;
      report.degeneracy_reason = "no minimal sample gave a model";
      report.time_ms = ElapsedMs(t0);
      return result;
    }

    // Refine the kept hypotheses on their consensus sets, then rescore.
    RefineKept(&kept);

    if (options_.second_ransac && static_cast<int>(kept.front().inliers.size()) > kS) {
      const std::vector<int> pool = kept.front().inliers;
      for (int j = 0; j < options_.second_iterations; ++j) {
        ransac_internal::DrawSample(pool, kS, &rng, &sample);
        models.clear();
        est_.Estimate(sample, &models);
        for (Model& model : models) {
          ++report.models_evaluated;
          const double score = Score(model, &inliers);
          if (inliers.size() >= options_.min_relative_support * pool.size())
            Keep(model, score, inliers, /*second=*/true, &kept);
        }
        ++report.second_iterations;
      }
      // Each alternative refined on its own consensus set; those that
      // converge onto another are merged by Keep.
      RefineKept(&kept);
    }

    // Mixture: the hypotheses with enough support, their covariances and weights.
    const double support = options_.min_relative_support * kept.front().inliers.size();
    kept.erase(std::remove_if(kept.begin() + 1, kept.end(),
                              [&](const Hypothesis<Model>& h) { return h.inliers.size() < support; }),
               kept.end());
    for (auto& h : kept) {
      Model m = h.model;
      if (static_cast<int>(h.inliers.size()) >= kS)
        est_.Refine(h.inliers, options_.sigma_px, 0, &m, &h.covariance);
    }
    Weigh(&kept);

    report.num_inliers = static_cast<int>(kept.front().inliers.size());
    report.inlier_ratio = double(report.num_inliers) / n;
    report.hypotheses_kept = static_cast<int>(kept.size());
    report.success = true;
    const int min_inliers = options_.min_inliers < 0 ? 2 * kS : options_.min_inliers;
    if (report.inlier_ratio < options_.min_inlier_ratio) {
      report.success = false;
      report.degeneracy = RansacDegeneracy::kLowInlierRatio;
      report.degeneracy_reason = "inlier ratio " + std::to_string(report.inlier_ratio) +
                                 " below " + std::to_string(options_.min_inlier_ratio);
    } else if (report.num_inliers < min_inliers) {
      report.success = false;
      report.degeneracy = RansacDegeneracy::kLowInlierRatio;
      report.degeneracy_reason = std::to_string(report.num_inliers) + " inliers, fewer than " +
                                 std::to_string(min_inliers) + " (min_inliers)";
    }
    result.hypotheses = std::move(kept);
    report.time_ms = ElapsedMs(t0);
    return result;
  }

  // MSAC cost sum_i min(e_i, th^2) over all data, and the inliers (e_i < th^2).
  // With a finite `bound`, +inf (and a partial inlier list) as soon as the
  // partial cost reaches it: the cost only grows, so such a model could not
  // score below the bound. The sum runs in the same order either way, so the
  // models scored to the end get the same bits.
  double Score(const Model& model, std::vector<int>* inliers,
               double bound = std::numeric_limits<double>::infinity()) const {
    constexpr int kChunk = 128;
    const double th2 = options_.threshold_px * options_.threshold_px;
    const int n = est_.NumData();
    inliers->clear();
    errors_.resize(std::min(n, kChunk));
    double cost = 0;
    for (int begin = 0; begin < n; begin += kChunk) {
      const int end = std::min(n, begin + kChunk);
      est_.SquaredErrors(model, th2, begin, end, errors_.data());
      for (int i = begin; i < end; ++i) {
        const double e = errors_[i - begin];
        if (e < th2) {
          cost += e;
          inliers->push_back(i);
        } else {
          cost += th2;
        }
      }
      if (cost >= bound) return std::numeric_limits<double>::infinity();
    }
    return cost;
  }

 private:
  static double ElapsedMs(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // `bound`, or no bound when bounded_scoring is off.
  double Bound(double bound) const {
    return options_.bounded_scoring ? bound : std::numeric_limits<double>::infinity();
  }

  bool Same(const Model& a, const Model& b) const {
    double rot = 0, trans = 0;
    est_.Distance(a, b, &rot, &trans);
    return rot < options_.min_rotation_diff_deg && trans < options_.min_translation_diff;
  }

  // Keeps the max_hypotheses best distinct hypotheses, sorted by score.
  void Keep(const Model& model, double score, const std::vector<int>& inliers, bool second,
            std::vector<Hypothesis<Model>>* kept) const {
    // The common case, a model worse than all kept: no copy of its inliers.
    if (static_cast<int>(kept->size()) >= options_.max_hypotheses && score >= kept->back().score)
      return;
    Hypothesis<Model> h;
    h.model = model;
    h.inliers = inliers;
    h.score = score;
    h.from_second_ransac = second;
    Keep(h, kept);
  }
  void Keep(const Hypothesis<Model>& h, std::vector<Hypothesis<Model>>* kept) const {
    const Model& model = h.model;
    const double score = h.score;
    const int k = options_.max_hypotheses;
    if (static_cast<int>(kept->size()) >= k && score >= kept->back().score) return;
    for (auto it = kept->begin(); it != kept->end(); ++it) {
      if (!Same(it->model, model)) continue;
      if (score >= it->score) return;  // a better copy is kept already
      kept->erase(it);
      break;
    }
    auto pos = std::upper_bound(kept->begin(), kept->end(), score,
                                [](double s, const Hypothesis<Model>& o) { return s < o.score; });
    kept->insert(pos, h);
    if (static_cast<int>(kept->size()) > k) kept->pop_back();
  }

  // RefineAll, after the screening that refine_top asks for.
  void RefineKept(std::vector<Hypothesis<Model>>* kept) const {
    if (options_.refine_top > 0 && static_cast<int>(kept->size()) > options_.refine_top) {
      Screen(kept);
      if (static_cast<int>(kept->size()) > options_.refine_top) kept->resize(options_.refine_top);
    }
    RefineAll(kept);
  }

  // At most screen_inliers of `inliers`, evenly spread over them.
  const std::vector<int>& SpreadSubset(const std::vector<int>& inliers,
                                       std::vector<int>* subset) const {
    const int n = static_cast<int>(inliers.size());
    const int m = std::min(n, options_.screen_inliers);
    subset->clear();
    for (int k = 0; k < m; ++k) subset->push_back(inliers[static_cast<int64_t>(k) * n / m]);
    return *subset;
  }

  // A few refinement steps of every unrefined hypothesis on a spread subset of
  // its inliers, and a rescore on all data; the order and merges follow the
  // new scores. Those that do not improve stay as they were.
  void Screen(std::vector<Hypothesis<Model>>* kept) const {
    std::vector<Hypothesis<Model>> screened;
    std::vector<int> subset, inliers;
    for (const auto& h : *kept) {
      Hypothesis<Model> r = h;
      if (!h.refined && std::min<int>(h.inliers.size(), options_.screen_inliers) > kS) {
        Model candidate = h.model;
        if (est_.Refine(SpreadSubset(h.inliers, &subset), options_.sigma_px,
                        options_.screen_iterations, &candidate, nullptr)) {
          // Bounded: a candidate not below the unscreened score is dropped.
          const double score = Score(candidate, &inliers, Bound(r.score));
          if (score < r.score) {
            r.model = candidate;
            r.score = score;
            r.inliers.swap(inliers);
          }
        }
      }
      Keep(r, &screened);
    }
    kept->swap(screened);
  }

  // Refine on the consensus set, rescore, and repeat while the set changes
  // (at most 3 rounds); hypotheses that converge onto one another merge.
  void RefineAll(std::vector<Hypothesis<Model>>* kept) const {
    std::vector<Hypothesis<Model>> refined;
    std::vector<int> new_inliers;
    for (auto& h : *kept) {
      if (h.refined) {
        Keep(h, &refined);
        continue;
      }
      Model m = h.model;
      std::vector<int> inliers = h.inliers;
      double score = h.score;
      for (int round = 0; round < 3 && static_cast<int>(inliers.size()) > kS; ++round) {
        Model candidate = m;
        if (!est_.Refine(inliers, options_.sigma_px, options_.refine_iterations, &candidate,
                         nullptr))
          break;
        // Bounded just above `score`: a worse candidate ends the rounds.
        const double new_score = Score(
            candidate, &new_inliers,
            Bound(std::nextafter(score, std::numeric_limits<double>::infinity())));
        if (new_score > score) break;
        m = candidate;
        score = new_score;
        const bool same_set = new_inliers == inliers;
        inliers.swap(new_inliers);
        if (same_set) break;
      }
      Hypothesis<Model> r;
      r.model = m;
      r.inliers = std::move(inliers);
      r.score = score;
      r.from_second_ransac = h.from_second_ransac;
      r.refined = true;
      Keep(r, &refined);
    }
    kept->swap(refined);
  }

  void Weigh(std::vector<Hypothesis<Model>>* kept) const {
    double sum = 0;
    const double best = kept->front().score;
    for (auto& h : *kept) {
      if (options_.weighting == MixtureWeighting::kInlierCount) {
        h.weight = static_cast<double>(h.inliers.size());
      } else {
        const double s2 = options_.sigma_px * options_.sigma_px;
        h.weight = std::exp(-(h.score - best) / (2.0 * s2 * options_.softmax_temperature));
      }
      sum += h.weight;
    }
    for (auto& h : *kept) h.weight /= sum;
  }

  const Estimator& est_;
  RansacOptions options_;
  mutable std::vector<double> errors_;  // scratch of Score; a Ransac is not shared between threads
};

// Convenience: one call.
template <class Estimator>
RansacResult<typename Estimator::Model> RunRansac(const Estimator& estimator,
                                                  const RansacOptions& options) {
  return Ransac<Estimator>(&estimator, options).Run();
}

}  // namespace rsslam
