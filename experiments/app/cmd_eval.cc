// `rsslam eval`: trajectory metrics of an estimate against a reference, with
// evo's definitions (experiments/metrics.h), so the numbers compare with
// evo_ape / evo_rpe output.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/metrics.h"

namespace rsslam::app {
namespace {

struct EvalArgs {
  std::string ref;
  std::string est;
  std::string format = "auto";
  std::string ref_format;
  std::string est_format;
  std::string align = "none";
  std::string metric = "ate";
  double delta = 1;
  std::string delta_unit = "f";
  double max_diff = 0.01;  // s, evo's default
  bool pairs_from_reference = false;
  bool allow_duplicate_timestamps = false;
  std::string json;
};

// Guesses the format from the first data line: a csv is EuRoC, 12 columns
// KITTI, 8 columns TUM.
TrajectoryFormat DetectFormat(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    if (line.find(',') != std::string::npos) return TrajectoryFormat::kEuroc;
    int fields = 0;
    bool in_field = false;
    for (char c : line) {
      const bool sep = c == ' ' || c == '\t' || c == '\r';
      if (!sep && !in_field) ++fields;
      in_field = !sep;
    }
    if (fields == 12) return TrajectoryFormat::kKitti;
    if (fields == 8) return TrajectoryFormat::kTum;
    throw InputError(path, line_no,
                     "cannot tell the trajectory format: expected 8 columns (TUM), 12 (KITTI) "
                     "or a csv (EuRoC), found " +
                         std::to_string(fields) + " columns; pass --format");
  }
  throw InputError(path, 0, "expected at least one pose, the file has none");
}

TrajectoryFormat ChooseFormat(const std::string& specific, const std::string& common,
                              const std::string& path) {
  const std::string& name = specific.empty() ? common : specific;
  if (name == "auto") return DetectFormat(path);
  return TrajectoryFormatFromString(name);
}

void WriteJsonFile(const std::string& path, const std::string& json) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw InputError(tmp, 0, "cannot open file for writing");
    out << json << "\n";
    if (!out) throw InputError(tmp, 0, "write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    throw InputError(path, 0, "cannot rename " + tmp + " to this path");
  }
}

std::string Full(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

std::string Exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

void PrintStatistics(const Statistics& s) {
  std::cout << "rmse   " << Full(s.rmse) << "\n"
            << "mean   " << Full(s.mean) << "\n"
            << "median " << Full(s.median) << "\n"
            << "std    " << Full(s.std) << "\n"
            << "min    " << Full(s.min) << "\n"
            << "max    " << Full(s.max) << "\n";
}

int RunEval(const EvalArgs& args) {
  const Alignment alignment = AlignmentFromString(args.align);
  const TrajectoryFormat ref_format = ChooseFormat(args.ref_format, args.format, args.ref);
  const TrajectoryFormat est_format = ChooseFormat(args.est_format, args.format, args.est);
  // Matrices as read (no SVD projection), as evo reads them.
  TrajectoryReadOptions read_options;
  read_options.orthonormalize_rotations = false;
  read_options.allow_duplicate_timestamps = args.allow_duplicate_timestamps;
  auto read = [&](const std::string& path, TrajectoryFormat format) {
    try {
      return ReadTrajectory(path, format, read_options);
    } catch (const InputError& e) {
      if (e.detail().rfind("duplicate timestamp", 0) != 0) throw;
      throw InputError(e.file(), e.line(),
                       e.detail() + " (--allow-duplicate-timestamps keeps both poses, as evo does)");
    }
  };
  const Trajectory ref = read(args.ref, ref_format);
  const Trajectory est = read(args.est, est_format);

  // KITTI files have no timestamps: poses pair by index, as evo_ape kitti.
  std::vector<SE3> ref_poses, est_poses;
  std::string association;
  if (ref_format == TrajectoryFormat::kKitti || est_format == TrajectoryFormat::kKitti) {
    if (ref.size() != est.size()) {
      throw InputError(args.est, 0,
                       "expected " + std::to_string(ref.size()) + " poses as in " + args.ref +
                           " (KITTI poses pair by index), found " + std::to_string(est.size()));
    }
    for (size_t i = 0; i < ref.size(); ++i) {
      ref_poses.push_back(ref[i].T_w_c);
      est_poses.push_back(est[i].T_w_c);
    }
    association = "paired by index";
  } else {
    const auto pairs = AssociateByTimestamp(ref, est, args.max_diff);
    if (pairs.empty()) {
      throw InputError(args.est, 0,
                       "no timestamp within " + Full(args.max_diff) + " s of one in " + args.ref +
                           " (reference " + Full(ref.front().timestamp) + ".." +
                           Full(ref.back().timestamp) + " s, estimate " +
                           Full(est.front().timestamp) + ".." + Full(est.back().timestamp) +
                           " s); expected overlapping timestamps in seconds (EuRoC: ns)");
    }
    for (const auto& [i, j] : pairs) {
      ref_poses.push_back(ref[i].T_w_c);
      est_poses.push_back(est[j].T_w_c);
    }
    association = "associated by timestamp, max difference " + Full(args.max_diff) + " s";
  }
  std::cout << "reference " << args.ref << " (" << ToString(ref_format) << ", " << ref.size()
            << " poses)\nestimate  " << args.est << " (" << ToString(est_format) << ", "
            << est.size() << " poses)\n"
            << ref_poses.size() << " pose pairs, " << association << "\n";

  std::string json;
  if (args.metric == "ate") {
    const AteResult ate = ComputeAte(ref_poses, est_poses, alignment);
    if (!ate.success) {
      throw InputError(args.est, 0,
                       "the " + args.align +
                           " alignment is degenerate: expected at least 3 distinct, "
                           "non-collinear positions");
    }
    std::cout << "ATE, translation part (m), alignment " << ToString(alignment);
    if (alignment == Alignment::kSim3) std::cout << ", scale " << Full(ate.T_ref_est.scale);
    std::cout << "\n";
    PrintStatistics(ate.stats);
    json = ate.stats.ToJson();
  } else if (args.metric == "rpe") {
    RpeOptions options;
    options.delta = args.delta;
    options.delta_unit = DeltaUnitFromString(args.delta_unit);
    options.alignment = alignment;
    options.pairs_from_reference = args.pairs_from_reference;
    std::string why;
    if (!options.IsValid(&why)) throw std::invalid_argument(why);
    const RpeResult rpe = ComputeRpe(ref_poses, est_poses, options);
    if (!rpe.success) throw InputError(args.est, 0, rpe.message);
    std::cout << "RPE, translation part (m), delta " << Full(options.delta) << " "
              << ToString(options.delta_unit) << ", consecutive pairs (" << rpe.pairs.size()
              << "), alignment " << ToString(alignment) << "\n";
    PrintStatistics(rpe.stats);
    json = rpe.stats.ToJson();
  } else if (args.metric == "kitti") {
    const KittiOdometryResult k = ComputeKittiOdometryError(ref_poses, est_poses);
    if (!k.success) {
      if (!args.json.empty()) {
        WriteJsonFile(args.json, "{\"success\": false, \"too_short\": true, \"path_length\": " +
                                     Exact(k.path_length) + "}");
      }
      std::cerr << "rsslam: " << args.ref << ": " << k.message << "\n";
      return 1;
    }
    std::cout << "KITTI odometry metric over " << k.segments << " segments (100..800 m), path "
              << Full(k.path_length) << " m\n";
    for (const KittiSegmentErrors& s : k.per_length) {
      std::cout << "  " << s.length << " m: " << s.segments << " segments, "
                << Full(s.translation_percent) << " %, " << Full(s.rotation_deg_per_m)
                << " deg/m\n";
    }
    std::cout << "translation_percent " << Full(k.translation_percent) << "\n"
              << "rotation_deg_per_m  " << Full(k.rotation_deg_per_m) << "\n";
    json = "{\"translation_percent\": " + Exact(k.translation_percent) +
           ", \"rotation_deg_per_m\": " + Exact(k.rotation_deg_per_m) +
           ", \"segments\": " + std::to_string(k.segments) +
           ", \"path_length\": " + Exact(k.path_length) + "}";
  } else if (args.metric == "drift") {
    const DriftResult d = ComputeEndPointDrift(ref_poses, est_poses, alignment);
    if (!d.success) {
      throw InputError(args.ref, 0,
                       "end-point drift needs a reference path of positive length and a "
                       "non-degenerate alignment");
    }
    std::cout << "end-point drift, alignment " << ToString(alignment) << "\n"
              << "drift_percent   " << Full(d.drift_percent) << "\n"
              << "end_point_error " << Full(d.end_point_error) << "\n"
              << "path_length     " << Full(d.path_length) << "\n";
    json = "{\"drift_percent\": " + Exact(d.drift_percent) +
           ", \"end_point_error\": " + Exact(d.end_point_error) +
           ", \"path_length\": " + Exact(d.path_length) + "}";
  }
  if (!args.json.empty()) WriteJsonFile(args.json, json);
  return 0;
}

const bool kRegistered = RegisterCommand(
    {"eval", "Trajectory metrics (ATE, RPE, KITTI odometry, drift) as evo defines them",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<EvalArgs>();
       sub->add_option("--ref", args->ref, "Reference (ground-truth) trajectory file")
           ->required();
       sub->add_option("--est", args->est, "Estimated trajectory file")->required();
       sub->add_option("--format", args->format,
                       "Format of both files: auto (from the columns), kitti, tum, euroc")
           ->check(CLI::IsMember({"auto", "kitti", "tum", "euroc"}))
           ->capture_default_str();
       sub->add_option("--ref-format", args->ref_format, "Format of --ref (overrides --format)")
           ->check(CLI::IsMember({"auto", "kitti", "tum", "euroc"}));
       sub->add_option("--est-format", args->est_format, "Format of --est (overrides --format)")
           ->check(CLI::IsMember({"auto", "kitti", "tum", "euroc"}));
       sub->add_option("--align", args->align, "Umeyama alignment of the estimate: none, se3, sim3")
           ->check(CLI::IsMember({"none", "se3", "sim3"}))
           ->capture_default_str();
       sub->add_option("--metric", args->metric, "ate, rpe, kitti or drift")
           ->check(CLI::IsMember({"ate", "rpe", "kitti", "drift"}))
           ->capture_default_str();
       sub->add_option("--delta", args->delta, "RPE pair distance (frames or metres)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       sub->add_option("--delta-unit", args->delta_unit, "RPE delta unit: f (frames), m (metres)")
           ->check(CLI::IsMember({"f", "m"}))
           ->capture_default_str();
       sub->add_option("--max-diff", args->max_diff,
                       "Largest timestamp difference (s) for association (TUM, EuRoC)")
           ->check(CLI::NonNegativeNumber)
           ->capture_default_str();
       sub->add_flag("--pairs-from-reference", args->pairs_from_reference,
                     "Choose RPE pairs on the reference path (evo default: the estimate)");
       sub->add_flag("--allow-duplicate-timestamps", args->allow_duplicate_timestamps,
                     "Accept repeated timestamps (TUM, EuRoC) and keep every pose, as evo does");
       sub->add_option("--json", args->json, "Write the statistics as JSON to this file");
       return [args] { return RunEval(*args); };
     }});

}  // namespace
}  // namespace rsslam::app
