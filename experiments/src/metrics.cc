#include "rsslam/experiments/metrics.h"

#include <Eigen/SVD>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rsslam {
namespace {

void CheckPair(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
               const char* who) {
  if (reference.size() != estimate.size()) {
    throw std::invalid_argument(std::string(who) + ": reference has " +
                                std::to_string(reference.size()) + " poses, estimate " +
                                std::to_string(estimate.size()));
  }
  if (reference.empty()) throw std::invalid_argument(std::string(who) + ": no poses");
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, result.ptr);
}

std::vector<Eigen::Vector3d> Positions(const std::vector<SE3>& poses) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(poses.size());
  for (const SE3& T : poses) out.push_back(T.translation());
  return out;
}

// KITTI devkit rotationError: the angle of R from its trace, clamped.
double DevkitRotationError(const Eigen::Matrix3d& R) {
  const double d = 0.5 * (R(0, 0) + R(1, 1) + R(2, 2) - 1.0);
  return std::acos(std::max(std::min(d, 1.0), -1.0));
}

}  // namespace

const char* ToString(Alignment alignment) {
  switch (alignment) {
    case Alignment::kNone:
      return "none";
    case Alignment::kSE3:
      return "se3";
    case Alignment::kSim3:
      return "sim3";
  }
  return "unknown";
}

Alignment AlignmentFromString(const std::string& name) {
  for (Alignment a : {Alignment::kNone, Alignment::kSE3, Alignment::kSim3}) {
    if (name == ToString(a)) return a;
  }
  throw std::invalid_argument("unknown alignment '" + name + "'; known: none, se3, sim3");
}

const char* ToString(DeltaUnit unit) {
  switch (unit) {
    case DeltaUnit::kFrames:
      return "f";
    case DeltaUnit::kMeters:
      return "m";
  }
  return "unknown";
}

DeltaUnit DeltaUnitFromString(const std::string& name) {
  if (name == "f" || name == "frames") return DeltaUnit::kFrames;
  if (name == "m" || name == "meters" || name == "metres") return DeltaUnit::kMeters;
  throw std::invalid_argument("unknown delta unit '" + name + "'; known: f (frames), m (metres)");
}

std::string Statistics::ToJson() const {
  return "{\"rmse\": " + JsonNumber(rmse) + ", \"mean\": " + JsonNumber(mean) +
         ", \"median\": " + JsonNumber(median) + ", \"std\": " + JsonNumber(std) +
         ", \"min\": " + JsonNumber(min) + ", \"max\": " + JsonNumber(max) +
         ", \"count\": " + std::to_string(count) + "}";
}

Statistics ComputeStatistics(const std::vector<double>& errors) {
  if (errors.empty()) throw std::invalid_argument("ComputeStatistics: no errors");
  Statistics s;
  const size_t n = errors.size();
  s.count = n;
  double sum = 0, sum_sq = 0;
  for (double e : errors) {
    sum += e;
    sum_sq += e * e;
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  double var = 0;
  for (double e : errors) var += (e - s.mean) * (e - s.mean);
  s.std = std::sqrt(var / n);  // population std, as numpy.std
  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  s.min = sorted.front();
  s.max = sorted.back();
  s.median = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
  return s;
}

SE3 Sim3::operator*(const SE3& T_w_c) const {
  return SE3(R * T_w_c.rotation(), scale * (R * T_w_c.translation()) + t);
}

UmeyamaResult UmeyamaAlignment(const std::vector<Eigen::Vector3d>& from,
                               const std::vector<Eigen::Vector3d>& to, bool with_scale) {
  if (from.size() != to.size()) {
    throw std::invalid_argument("UmeyamaAlignment: point lists differ in length");
  }
  UmeyamaResult result;
  const size_t n = from.size();
  if (n < 3) return result;
  Eigen::Vector3d mean_from = Eigen::Vector3d::Zero(), mean_to = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mean_from += from[i];
    mean_to += to[i];
  }
  mean_from /= n;
  mean_to /= n;
  double sigma_from = 0;  // eq. 36
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // eq. 38
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = from[i] - mean_from;
    sigma_from += a.squaredNorm();
    cov += (to[i] - mean_to) * a.transpose();
  }
  sigma_from /= n;
  cov /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  // Rank 0: the points coincide and nothing is determined. Rank 1
  // (collinear, e.g. a straight drive): the rotation about the line is free,
  // but every rotation mapping the line onto the line gives the same
  // residuals, so the ATE is still defined; eq. 40 picks one of them.
  const int rank = (d.array() > std::numeric_limits<double>::epsilon()).count();
  if (rank < 1) return result;
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  Eigen::Vector3d s(1, 1, 1);  // eq. 43: a proper rotation, not a reflection
  if (U.determinant() * V.determinant() < 0) s(2) = -1;
  result.T_to_from.R = U * s.asDiagonal() * V.transpose();                       // eq. 40
  result.T_to_from.scale = with_scale ? d.dot(s) / sigma_from : 1.0;             // eq. 42
  result.T_to_from.t = mean_to - result.T_to_from.scale * result.T_to_from.R * mean_from;  // eq. 41
  result.success = true;
  return result;
}

AlignedEstimate AlignEstimate(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                              Alignment alignment) {
  CheckPair(reference, estimate, "AlignEstimate");
  AlignedEstimate out;
  if (alignment != Alignment::kNone) {
    const UmeyamaResult u = UmeyamaAlignment(Positions(estimate), Positions(reference),
                                             alignment == Alignment::kSim3);
    if (!u.success) return out;
    out.T_ref_est = u.T_to_from;
  }
  out.poses.reserve(estimate.size());
  for (const SE3& T : estimate) out.poses.push_back(out.T_ref_est * T);
  out.success = true;
  return out;
}

AteResult ComputeAte(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                     Alignment alignment) {
  CheckPair(reference, estimate, "ComputeAte");
  AteResult result;
  const AlignedEstimate aligned = AlignEstimate(reference, estimate, alignment);
  if (!aligned.success) return result;
  result.T_ref_est = aligned.T_ref_est;
  result.errors.reserve(reference.size());
  for (size_t i = 0; i < reference.size(); ++i) {
    result.errors.push_back((aligned.poses[i].translation() - reference[i].translation()).norm());
  }
  result.stats = ComputeStatistics(result.errors);
  result.success = true;
  return result;
}

bool RpeOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(std::isfinite(delta) && delta > 0)) return fail("RPE delta must be positive");
  if (delta_unit == DeltaUnit::kFrames && delta != std::floor(delta)) {
    return fail("RPE delta in frames must be an integer");
  }
  return true;
}

std::vector<std::pair<size_t, size_t>> ConsecutivePairs(const std::vector<SE3>& poses,
                                                        double delta, DeltaUnit unit) {
  std::vector<size_t> ids;
  if (unit == DeltaUnit::kFrames) {
    const size_t step = static_cast<size_t>(delta);
    if (step == 0) throw std::invalid_argument("ConsecutivePairs: delta must be >= 1 frame");
    for (size_t i = 0; i < poses.size(); i += step) ids.push_back(i);
  } else {
    // evo filter_pairs_by_path: the first index is where the path from pose 0
    // first reaches delta (pose 0 itself is not an index).
    double path = 0;
    for (size_t i = 1; i < poses.size(); ++i) {
      path += (poses[i].translation() - poses[i - 1].translation()).norm();
      if (path >= delta) {
        ids.push_back(i);
        path = 0;
      }
    }
  }
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t k = 1; k < ids.size(); ++k) pairs.emplace_back(ids[k - 1], ids[k]);
  return pairs;
}

RpeResult ComputeRpe(const std::vector<SE3>& reference, const std::vector<SE3>& estimate,
                     const RpeOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("ComputeRpe: " + why);
  CheckPair(reference, estimate, "ComputeRpe");
  RpeResult result;
  const AlignedEstimate aligned = AlignEstimate(reference, estimate, options.alignment);
  if (!aligned.success) {
    result.message = "degenerate alignment (fewer than 3 poses, or all at one position)";
    return result;
  }
  const std::vector<SE3>& P = aligned.poses;
  result.pairs = ConsecutivePairs(options.pairs_from_reference ? reference : P, options.delta,
                                  options.delta_unit);
  if (result.pairs.empty()) {
    result.message = "no pose pairs " + JsonNumber(options.delta) +
                     (options.delta_unit == DeltaUnit::kFrames ? " frames" : " m") +
                     " apart: the trajectory is too short for this delta";
    return result;
  }
  result.errors.reserve(result.pairs.size());
  for (const auto& [i, j] : result.pairs) {
    const SE3 Q_ij = reference[i].Inverse() * reference[j];
    const SE3 P_ij = P[i].Inverse() * P[j];
    result.errors.push_back((Q_ij.Inverse() * P_ij).translation().norm());
  }
  result.stats = ComputeStatistics(result.errors);
  result.success = true;
  return result;
}

double PathLength(const std::vector<SE3>& poses) {
  double length = 0;
  for (size_t i = 1; i < poses.size(); ++i) {
    length += (poses[i].translation() - poses[i - 1].translation()).norm();
  }
  return length;
}

KittiOdometryResult ComputeKittiOdometryError(const std::vector<SE3>& reference,
                                              const std::vector<SE3>& estimate) {
  CheckPair(reference, estimate, "ComputeKittiOdometryError");
  constexpr double kLengths[] = {100, 200, 300, 400, 500, 600, 700, 800};  // m
  constexpr size_t kStep = 10;  // frames between segment starts (devkit step_size)
  KittiOdometryResult result;
  // Distance along the reference path up to each frame (devkit trajectoryDistances).
  std::vector<double> dist(reference.size(), 0.0);
  for (size_t i = 1; i < reference.size(); ++i) {
    dist[i] = dist[i - 1] + (reference[i].translation() - reference[i - 1].translation()).norm();
  }
  result.path_length = dist.back();
  double t_sum = 0, r_sum = 0;
  for (double length : kLengths) {
    KittiSegmentErrors per;
    per.length = length;
    double t_len = 0, r_len = 0;
    for (size_t first = 0; first < reference.size(); first += kStep) {
      // devkit lastFrameFromSegmentLength: the first frame strictly beyond
      // `length` metres of path.
      size_t last = first;
      while (last < dist.size() && !(dist[last] > dist[first] + length)) ++last;
      if (last == dist.size()) continue;
      const SE3 delta_ref = reference[first].Inverse() * reference[last];
      const SE3 delta_est = estimate[first].Inverse() * estimate[last];
      const SE3 error = delta_est.Inverse() * delta_ref;
      t_len += error.translation().norm() / length;
      r_len += DevkitRotationError(error.rotation()) / length;
      ++per.segments;
    }
    if (per.segments == 0) continue;
    t_sum += t_len;
    r_sum += r_len;
    result.segments += per.segments;
    per.translation_percent = 100.0 * t_len / per.segments;
    per.rotation_deg_per_m = (180.0 / M_PI) * r_len / per.segments;
    result.per_length.push_back(per);
  }
  if (result.segments == 0) {
    result.message = "too short for the KITTI odometry metric: the reference path is " +
                     JsonNumber(result.path_length) +
                     " m long, the shortest segment is 100 m";
    return result;
  }
  result.translation_percent = 100.0 * t_sum / result.segments;
  result.rotation_deg_per_m = (180.0 / M_PI) * r_sum / result.segments;
  result.success = true;
  return result;
}

DriftResult ComputeEndPointDrift(const std::vector<SE3>& reference,
                                 const std::vector<SE3>& estimate, Alignment alignment) {
  CheckPair(reference, estimate, "ComputeEndPointDrift");
  DriftResult result;
  result.path_length = PathLength(reference);
  const AlignedEstimate aligned = AlignEstimate(reference, estimate, alignment);
  if (!aligned.success || !(result.path_length > 0)) return result;
  result.end_point_error =
      (aligned.poses.back().translation() - reference.back().translation()).norm();
  result.drift_percent = 100.0 * result.end_point_error / result.path_length;
  result.success = true;
  return result;
}

}  // namespace rsslam
