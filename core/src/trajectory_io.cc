#include "rsslam/core/trajectory_io.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "rsslam/core/errors.h"
#include "rsslam/core/text_table.h"

namespace rsslam {
namespace {

// KITTI poses are printed with 6-9 significant digits, so their rotations are
// orthonormal only to ~1e-6; 1e-4 accepts those and rejects real corruption.
constexpr double kRotationTolerance = 1e-4;
// TUM files often print quaternions with 4-6 decimals (|q| - 1 ~ 1e-5).
constexpr double kQuaternionNormTolerance = 1e-3;

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// Shortest text that reads back to exactly `v` (std::to_chars round-trip).
std::string Exact(double v) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, result.ptr);
}

void CheckIncreasing(const std::string& path, int line, double previous, double current,
                     bool allow_duplicates = false) {
  if (current == previous && !allow_duplicates) {
    throw InputError(path, line, "duplicate timestamp " + Exact(current) +
                                     ": expected strictly increasing timestamps");
  }
  if (current < previous) {
    throw InputError(path, line, "timestamp " + Exact(current) + " is before the previous one (" +
                                     Exact(previous) +
                                     "): expected strictly increasing timestamps");
  }
}

// Quaternion -> rotation, rejecting norms far from 1 (a corrupt line rather
// than print rounding).
Eigen::Matrix3d RotationFromQuaternion(const std::string& path, int line, double w, double x,
                                       double y, double z) {
  const Eigen::Quaterniond q(w, x, y, z);
  const double norm = q.norm();
  if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
    throw InputError(path, line,
                     "expected a unit quaternion (|q| within " + Num(kQuaternionNormTolerance) +
                         " of 1), got |q| = " + Num(norm));
  }
  return q.normalized().toRotationMatrix();
}

// Writes through PATH.tmp and a rename so a reader never sees half a file.
void WriteAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(tmp, 0, "cannot open file for writing");
    out << text;
    out.flush();
    if (!out) throw InputError(tmp, 0, "write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, 0, "cannot rename " + tmp + " to this path");
  }
}

// EuRoC stamps are int64 nanoseconds; beyond this (year 2261) the search
// below would overflow long long.
constexpr double kMaxEurocNanoseconds = 9.2e18;

// Integer nanoseconds whose EuRoC reading (ns / 1e9) gives back exactly t,
// when one exists near t * 1e9 (doubles near 1e18 are 256 ns apart).
// |t| * 1e9 < kMaxEurocNanoseconds.
long long NanosecondsFor(double t) {
  const long long guess = std::llround(t * 1e9);
  if (static_cast<double>(guess) / 1e9 == t) return guess;
  for (long long step = 1; step <= 1024; ++step) {
    for (long long candidate : {guess - step, guess + step}) {
      if (static_cast<double>(candidate) / 1e9 == t) return candidate;
    }
  }
  return guess;
}

}  // namespace

const char* ToString(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::kTum:
      return "tum";
    case TrajectoryFormat::kKitti:
      return "kitti";
    case TrajectoryFormat::kEuroc:
      return "euroc";
  }
  return "unknown";
}

TrajectoryFormat TrajectoryFormatFromString(const std::string& name) {
  for (TrajectoryFormat f :
       {TrajectoryFormat::kTum, TrajectoryFormat::kKitti, TrajectoryFormat::kEuroc}) {
    if (name == ToString(f)) return f;
  }
  throw std::invalid_argument("unknown trajectory format '" + name +
                              "'; known formats: tum, kitti, euroc");
}

Trajectory ReadTumTrajectory(const std::string& path) {
  return ReadTumTrajectory(path, TrajectoryReadOptions());
}

Trajectory ReadTumTrajectory(const std::string& path, const TrajectoryReadOptions& read_options) {
  TextTableOptions options;
  options.columns = 8;
  options.column_names = "timestamp tx ty tz qx qy qz qw";
  const std::vector<TextRow> rows = ReadTextTable(path, options);
  if (rows.empty()) throw InputError(path, 0, "expected at least one pose, the file has none");
  Trajectory trajectory;
  trajectory.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& v = rows[i].values;
    if (i > 0) {
      CheckIncreasing(path, rows[i].line, rows[i - 1].values[0], v[0],
                      read_options.allow_duplicate_timestamps);
    }
    StampedPose pose;
    pose.timestamp = v[0];
    pose.T_w_c = SE3(RotationFromQuaternion(path, rows[i].line, v[7], v[4], v[5], v[6]),
                     Eigen::Vector3d(v[1], v[2], v[3]));
    trajectory.push_back(pose);
  }
  return trajectory;
}

Trajectory ReadKittiTrajectory(const std::string& path, const std::vector<double>& times) {
  return ReadKittiTrajectory(path, times, TrajectoryReadOptions());
}

Trajectory ReadKittiTrajectory(const std::string& path, const std::vector<double>& times,
                               const TrajectoryReadOptions& read_options) {
  TextTableOptions options;
  options.columns = 12;
  options.column_names = "row-major 3x4 [R | t]: r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz";
  const std::vector<TextRow> rows = ReadTextTable(path, options);
  if (rows.empty()) throw InputError(path, 0, "expected at least one pose, the file has none");
  if (!times.empty() && times.size() != rows.size()) {
    throw InputError(path, 0,
                     "expected one pose per timestamp (" + std::to_string(times.size()) +
                         " timestamps), found " + std::to_string(rows.size()) + " poses");
  }
  for (size_t i = 1; i < times.size(); ++i) {
    if (!(times[i] > times[i - 1])) {
      throw std::invalid_argument("ReadKittiTrajectory: timestamps must be strictly increasing");
    }
  }
  Trajectory trajectory;
  trajectory.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& v = rows[i].values;
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = v[4 * r + c];
      t(r) = v[4 * r + 3];
    }
    if (!IsRotation(R, kRotationTolerance)) {
      const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
      throw InputError(path, rows[i].line,
                       "expected an orthonormal rotation with det +1 (tolerance " +
                           Num(kRotationTolerance) + "), got max|R^T R - I| = " + Num(orth) +
                           ", det R = " + Num(R.determinant()));
    }
    // Re-orthonormalise the print-rounded rotation; skipping matrices that
    // already are orthonormal to machine precision keeps write -> read exact.
    if (read_options.orthonormalize_rotations &&
        !IsRotation(R, 4 * std::numeric_limits<double>::epsilon())) {
      R = ProjectToSO3(R);
    }
    StampedPose pose;
    pose.timestamp = times.empty() ? static_cast<double>(i) : times[i];
    pose.T_w_c = SE3(R, t);
    trajectory.push_back(pose);
  }
  return trajectory;
}

Trajectory ReadEurocTrajectory(const std::string& path) {
  return ReadEurocTrajectory(path, TrajectoryReadOptions());
}

Trajectory ReadEurocTrajectory(const std::string& path, const TrajectoryReadOptions& read_options) {
  TextTableOptions options;
  options.separators = ", \t";
  options.min_columns = 8;
  options.max_columns = 17;
  options.column_names = "timestamp_ns, px, py, pz, qw, qx, qy, qz[, velocity, biases]";
  const std::vector<TextRow> rows = ReadTextTable(path, options);
  if (rows.empty()) throw InputError(path, 0, "expected at least one pose, the file has none");
  Trajectory trajectory;
  trajectory.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& v = rows[i].values;
    if (i > 0) {
      CheckIncreasing(path, rows[i].line, rows[i - 1].values[0], v[0],
                      read_options.allow_duplicate_timestamps);
    }
    if (!(std::abs(v[0]) < kMaxEurocNanoseconds)) {
      throw InputError(path, rows[i].line,
                       "expected a timestamp in int64 nanoseconds (below 9.2e18), got " +
                           Exact(v[0]));
    }
    StampedPose pose;
    pose.timestamp = v[0] / 1e9;  // ns in the file
    pose.T_w_c = SE3(RotationFromQuaternion(path, rows[i].line, v[4], v[5], v[6], v[7]),
                     Eigen::Vector3d(v[1], v[2], v[3]));
    trajectory.push_back(pose);
  }
  return trajectory;
}

Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format) {
  return ReadTrajectory(path, format, TrajectoryReadOptions());
}

Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format,
                          const TrajectoryReadOptions& options) {
  switch (format) {
    case TrajectoryFormat::kTum:
      return ReadTumTrajectory(path, options);
    case TrajectoryFormat::kKitti:
      return ReadKittiTrajectory(path, {}, options);
    case TrajectoryFormat::kEuroc:
      return ReadEurocTrajectory(path, options);
  }
  throw std::invalid_argument("ReadTrajectory: unknown format");
}

std::vector<double> ReadTimestamps(const std::string& path) {
  TextTableOptions options;
  options.columns = 1;
  options.column_names = "timestamp (s)";
  const std::vector<TextRow> rows = ReadTextTable(path, options);
  std::vector<double> times;
  times.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    if (i > 0) CheckIncreasing(path, rows[i].line, times.back(), rows[i].values[0]);
    times.push_back(rows[i].values[0]);
  }
  return times;
}

// Writers print the shortest text that reads back to the same double, so
// write -> read is exact for timestamps, translations and KITTI matrices.
void WriteTumTrajectory(const std::string& path, const Trajectory& trajectory) {
  std::string text = "# timestamp tx ty tz qx qy qz qw\n";
  for (const StampedPose& pose : trajectory) {
    const Eigen::Vector3d& t = pose.T_w_c.translation();
    const Eigen::Quaterniond q = pose.T_w_c.quaternion();
    text += Exact(pose.timestamp);
    for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) text += " " + Exact(v);
    text += "\n";
  }
  WriteAtomically(path, text);
}

void WriteKittiTrajectory(const std::string& path, const Trajectory& trajectory) {
  std::string text;
  for (const StampedPose& pose : trajectory) {
    const Eigen::Matrix<double, 3, 4> M = pose.T_w_c.Matrix3x4();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        if (r > 0 || c > 0) text += " ";
        text += Exact(M(r, c));
      }
    }
    text += "\n";
  }
  WriteAtomically(path, text);
}

void WriteEurocTrajectory(const std::string& path, const Trajectory& trajectory) {
  std::string text = "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []\n";
  for (const StampedPose& pose : trajectory) {
    const Eigen::Vector3d& t = pose.T_w_c.translation();
    const Eigen::Quaterniond q = pose.T_w_c.quaternion();
    if (!(std::abs(pose.timestamp) * 1e9 < kMaxEurocNanoseconds)) {
      throw InputError(path, 0,
                       "timestamp " + Exact(pose.timestamp) +
                           " s does not fit EuRoC's int64 nanoseconds (below 9.2e18)");
    }
    text += std::to_string(NanosecondsFor(pose.timestamp));
    for (double v : {t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z()}) text += "," + Exact(v);
    text += "\n";
  }
  WriteAtomically(path, text);
}

void WriteTrajectory(const std::string& path, const Trajectory& trajectory,
                     TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::kTum:
      return WriteTumTrajectory(path, trajectory);
    case TrajectoryFormat::kKitti:
      return WriteKittiTrajectory(path, trajectory);
    case TrajectoryFormat::kEuroc:
      return WriteEurocTrajectory(path, trajectory);
  }
  throw std::invalid_argument("WriteTrajectory: unknown format");
}

std::vector<std::pair<size_t, size_t>> AssociateByTimestamp(const Trajectory& reference,
                                                            const Trajectory& estimate,
                                                            double max_difference) {
  // As evo's associate_trajectories (sync.matching_time_indices): every pose
  // of the shorter trajectory (the estimate when both are equally long) takes
  // the nearest stamp of the longer one (the earlier on ties) and the pair is
  // kept when the two differ by at most max_difference.
  std::vector<std::pair<size_t, size_t>> pairs;
  if (reference.empty() || estimate.empty()) return pairs;
  const bool estimate_longer = estimate.size() > reference.size();
  const Trajectory& shorter = estimate_longer ? reference : estimate;
  const Trajectory& longer = estimate_longer ? estimate : reference;
  size_t j = 0;  // first index of `longer` with a stamp >= t
  for (size_t i = 0; i < shorter.size(); ++i) {
    const double t = shorter[i].timestamp;
    while (j < longer.size() && longer[j].timestamp < t) ++j;
    size_t best;
    if (j == longer.size()) {
      best = j - 1;
    } else if (j == 0) {
      best = 0;
    } else {
      best = std::abs(longer[j - 1].timestamp - t) <= std::abs(longer[j].timestamp - t) ? j - 1
                                                                                          : j;
    }
    // The first of repeated stamps, as numpy.argmin.
    while (best > 0 && longer[best - 1].timestamp == longer[best].timestamp) --best;
    if (std::abs(longer[best].timestamp - t) <= max_difference) {
      pairs.emplace_back(estimate_longer ? i : best, estimate_longer ? best : i);
    }
  }
  return pairs;
}

}  // namespace rsslam
