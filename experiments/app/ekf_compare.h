// 1-point against 5-point RANSAC in the EKF SLAM on the simulated UAV
// flight (the UAV seed paper's figures 5-8; issue 8): the same frames, the
// same filter, only the outlier rejection differs. Shared by
// `rsslam ekf-compare` (per-frame CSV for experiments/plots/
// plot_ekf_comparison.py) and `rsslam bench ekf` (the summary table).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ekf_scenario.h"
#include "rsslam/proposals/ekf_five_point.h"

namespace rsslam::ekf_compare {

struct Options {
  int seeds = 10;                 // seeds 1..seeds
  double duration_s = 30.0;       // the flight
  double near_outlier_ratio = 0.1;
  double far_outlier_ratio = 0.05;  // the simulator's own mismatches
  double pixel_sigma = 0.5;       // px, the seed paper's image noise
  EkfMotionModel motion = EkfMotionModel::kImu;
  std::vector<EkfOutlierRejectionType> methods = {EkfOutlierRejectionType::kOnePoint,
                                                  EkfOutlierRejectionType::kFivePoint};
};

// One frame of one run.
struct Row {
  std::string method;
  uint64_t seed = 0;
  int frame = 0;
  double t = 0;                  // s
  double position_error = 0;     // m
  double orientation_error = 0;  // deg
  double nees = 0;
  int compatible = 0, hypotheses = 0, models = 0, inliers = 0, rescued = 0, accepted_mismatches = 0;
  double ransac_ms = 0, update_ms = 0, rescue_ms = 0, total_ms = 0;
};

inline std::vector<Row> Run(const Options& options, uint64_t seed) {
  ekf_scenario::Options so = ekf_scenario::Uav(seed, options.duration_s);
  so.features.near_outlier_ratio = options.near_outlier_ratio;
  so.features.outlier_ratio = options.far_outlier_ratio;
  so.features.pixel_sigma = options.pixel_sigma;
  const ekf_scenario::Scenario sc(so);
  // The frames once, for both methods.
  std::vector<FrameMeasurements> frames(sc.size());
  for (size_t i = 0; i < sc.size(); ++i) frames[i] = sc.Frame(i);
  std::vector<Row> rows;
  for (EkfOutlierRejectionType type : options.methods) {
    EkfSlam slam(ekf_scenario::FilterOptions(options.motion), sc.camera(),
                 std::shared_ptr<const EkfOutlierRejection>(CreateEkfOutlierRejection(type)));
    const TrajectoryState s0 = sc.State(0);
    slam.Initialize(s0.T_w_c, s0.v_w, s0.omega_c);
    for (size_t i = 0; i < sc.size(); ++i) {
      const EkfStepSummary s = slam.Step(frames[i], sc.truth()[i].T_w_c);
      Row r;
      r.method = ToString(type);
      r.seed = seed;
      r.frame = static_cast<int>(i);
      r.t = sc.truth()[i].timestamp;
      r.position_error = s.position_error;
      r.orientation_error = s.orientation_error * 180.0 / M_PI;
      r.nees = s.nees;
      r.compatible = s.compatible;
      r.hypotheses = s.hypotheses;
      r.models = s.models;
      r.inliers = s.low_innovation_inliers;
      r.rescued = s.rescued;
      std::vector<int64_t> mismatched;
      for (const Feature& f : frames[i].features)
        if (f.true_point_id < 0) mismatched.push_back(f.track_id);
      std::sort(mismatched.begin(), mismatched.end());
      for (int64_t id : s.used_tracks) r.accepted_mismatches += std::binary_search(mismatched.begin(), mismatched.end(), id);
      r.ransac_ms = s.ransac_ms;
      r.update_ms = s.update_ms;
      r.rescue_ms = s.rescue_ms;
      r.total_ms = s.total_ms;
      rows.push_back(r);
    }
  }
  return rows;
}

// Per method over all runs: RMS of the position error over all frames,
// mean final position error and its spread over the seeds, RMS orientation
// error, mean NEES, hypotheses and times per frame (the first frame excluded).
struct Summary {
  std::string method;
  int runs = 0;
  double rms_position = 0, final_position_mean = 0, final_position_std = 0;
  double rms_orientation_deg = 0, mean_nees = 0;
  double hypotheses = 0, models = 0, mismatches_accepted_per_frame = 0;
  double ransac_ms = 0, total_ms = 0, median_total_ms = 0;
};

inline std::vector<Summary> Summarise(const std::vector<Row>& rows) {
  std::vector<Summary> out;
  std::vector<std::string> methods;
  for (const Row& r : rows)
    if (std::find(methods.begin(), methods.end(), r.method) == methods.end()) methods.push_back(r.method);
  for (const std::string& m : methods) {
    Summary s;
    s.method = m;
    int n = 0;
    std::vector<double> finals, totals;
    for (size_t k = 0; k < rows.size(); ++k) {
      const Row& r = rows[k];
      if (r.method != m) continue;
      const bool last = k + 1 == rows.size() || rows[k + 1].method != m || rows[k + 1].seed != r.seed;
      if (last) finals.push_back(r.position_error);
      if (r.frame == 0) continue;
      ++n;
      s.rms_position += r.position_error * r.position_error;
      s.rms_orientation_deg += r.orientation_error * r.orientation_error;
      s.mean_nees += r.nees;
      s.hypotheses += r.hypotheses;
      s.models += r.models;
      s.mismatches_accepted_per_frame += r.accepted_mismatches;
      s.ransac_ms += r.ransac_ms;
      s.total_ms += r.total_ms;
      totals.push_back(r.total_ms);
    }
    if (n == 0) continue;
    s.runs = static_cast<int>(finals.size());
    s.rms_position = std::sqrt(s.rms_position / n);
    s.rms_orientation_deg = std::sqrt(s.rms_orientation_deg / n);
    s.mean_nees /= n;
    s.hypotheses /= n;
    s.models /= n;
    s.mismatches_accepted_per_frame /= n;
    s.ransac_ms /= n;
    s.total_ms /= n;
    std::nth_element(totals.begin(), totals.begin() + totals.size() / 2, totals.end());
    s.median_total_ms = totals[totals.size() / 2];
    for (double f : finals) s.final_position_mean += f / finals.size();
    for (double f : finals) s.final_position_std += (f - s.final_position_mean) * (f - s.final_position_mean);
    s.final_position_std = std::sqrt(s.final_position_std / std::max<size_t>(1, finals.size()));
    out.push_back(s);
  }
  return out;
}

}  // namespace rsslam::ekf_compare
