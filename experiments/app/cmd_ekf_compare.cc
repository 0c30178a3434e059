// `rsslam ekf-compare --out DIR [--seeds N] [--duration S] [--near R]
// [--far R] [--motion imu|constant_velocity]`: the UAV seed paper's
// figures 5-8 as data. The EKF SLAM with 1-point and with 5-point RANSAC on
// the simulated UAV flight with IMU (ekf_compare.h), N seeds; writes
// DIR/ekf_comparison.csv (one row a method, seed and frame: errors,
// hypotheses, times) and DIR/ekf_summary.csv, and prints the summary.
// Plot: /usr/bin/python3 experiments/plots/plot_ekf_comparison.py DIR.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "command.h"
#include "ekf_compare.h"
#include "rsslam/core/errors.h"

namespace rsslam::app {
namespace {

struct CompareArgs {
  std::string out;
  int seeds = 10;
  double duration = 30.0;
  double near = 0.1;
  double far = 0.05;
  std::string motion = "imu";
};

void WriteRows(const std::string& path, const std::vector<ekf_compare::Row>& rows) {
  std::ofstream out(path);
  if (!out) throw InputError(path, 0, "cannot open the CSV file for writing");
  out << "method,seed,frame,t,position_error_m,orientation_error_deg,nees,compatible,hypotheses,models,"
         "low_innovation_inliers,rescued,accepted_mismatches,ransac_ms,update_ms,rescue_ms,total_ms\n";
  out.precision(9);
  for (const ekf_compare::Row& r : rows)
    out << r.method << ',' << r.seed << ',' << r.frame << ',' << r.t << ',' << r.position_error << ','
        << r.orientation_error << ',' << r.nees << ',' << r.compatible << ',' << r.hypotheses << ','
        << r.models << ',' << r.inliers << ',' << r.rescued << ',' << r.accepted_mismatches << ','
        << r.ransac_ms << ',' << r.update_ms << ',' << r.rescue_ms << ',' << r.total_ms << '\n';
  if (!out) throw InputError(path, 0, "failed while writing the CSV file");
}

void WriteSummary(const std::string& path, const std::vector<ekf_compare::Summary>& summary) {
  std::ofstream out(path);
  if (!out) throw InputError(path, 0, "cannot open the CSV file for writing");
  out << "method,runs,rms_position_m,final_position_mean_m,final_position_std_m,rms_orientation_deg,"
         "mean_nees,hypotheses_per_frame,models_per_frame,accepted_mismatches_per_frame,ransac_ms,"
         "total_ms,median_total_ms\n";
  out.precision(9);
  for (const ekf_compare::Summary& s : summary)
    out << s.method << ',' << s.runs << ',' << s.rms_position << ',' << s.final_position_mean << ','
        << s.final_position_std << ',' << s.rms_orientation_deg << ',' << s.mean_nees << ',' << s.hypotheses
        << ',' << s.models << ',' << s.mismatches_accepted_per_frame << ',' << s.ransac_ms << ','
        << s.total_ms << ',' << s.median_total_ms << '\n';
  if (!out) throw InputError(path, 0, "failed while writing the CSV file");
}

const bool kRegistered = RegisterCommand(
    {"ekf-compare",
     "EKF SLAM with 1-point vs 5-point RANSAC on the simulated UAV flight with IMU (seed paper "
     "figs. 5-8): per-frame CSV for experiments/plots/plot_ekf_comparison.py",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<CompareArgs>();
       sub->add_option("--out,-o", args->out, "output folder")->required();
       sub->add_option("--seeds", args->seeds, "runs, seeds 1..N (default 10)");
       sub->add_option("--duration", args->duration, "flight duration, s (default 30)");
       sub->add_option("--near", args->near, "fraction of features moved 3-8 px (default 0.1)");
       sub->add_option("--far", args->far, "fraction of features at a random pixel (default 0.05)");
       sub->add_option("--motion", args->motion, "prediction: imu (default) or constant_velocity");
       return [args] {
         ekf_compare::Options o;
         if (args->seeds < 1) throw InputError("--seeds", 0, "expected a number >= 1");
         if (!(args->duration > 1.0)) throw InputError("--duration", 0, "expected more than 1 s");
         if (!(args->near >= 0 && args->near < 1)) throw InputError("--near", 0, "expected a ratio in [0, 1)");
         if (!(args->far >= 0 && args->far < 1)) throw InputError("--far", 0, "expected a ratio in [0, 1)");
         try {
           o.motion = EkfMotionModelFromString(args->motion);
         } catch (const std::invalid_argument& e) {
           throw InputError("--motion", 0, e.what());
         }
         o.seeds = args->seeds;
         o.duration_s = args->duration;
         o.near_outlier_ratio = args->near;
         o.far_outlier_ratio = args->far;
         std::filesystem::create_directories(args->out);
         std::vector<ekf_compare::Row> rows;
         for (int seed = 1; seed <= o.seeds; ++seed) {
           const std::vector<ekf_compare::Row> run = ekf_compare::Run(o, static_cast<uint64_t>(seed));
           rows.insert(rows.end(), run.begin(), run.end());
           std::fprintf(stderr, "\rseed %d/%d", seed, o.seeds);
         }
         std::fprintf(stderr, "\n");
         const std::vector<ekf_compare::Summary> summary = ekf_compare::Summarise(rows);
         const std::filesystem::path dir(args->out);
         WriteRows((dir / "ekf_comparison.csv").string(), rows);
         WriteSummary((dir / "ekf_summary.csv").string(), summary);
         std::printf("%-11s %5s %9s %15s %9s %7s %8s %8s %9s %9s %9s\n", "method", "runs", "rms pos", "final pos",
                     "rms deg", "NEES", "hyp/fr", "models", "mism/fr", "ransac ms", "total ms");
         for (const ekf_compare::Summary& s : summary)
           std::printf("%-11s %5d %8.3fm %7.3f+-%5.3fm %9.4f %7.1f %8.2f %8.2f %9.3f %9.3f %9.2f\n", s.method.c_str(),
                       s.runs, s.rms_position, s.final_position_mean, s.final_position_std, s.rms_orientation_deg,
                       s.mean_nees, s.hypotheses, s.models, s.mismatches_accepted_per_frame, s.ransac_ms,
                       s.total_ms);
         std::printf("wrote %s and %s\n", (dir / "ekf_comparison.csv").c_str(), (dir / "ekf_summary.csv").c_str());
         return 0;
       };
     }});

}  // namespace
}  // namespace rsslam::app
