#include "rsslam/frontends/sim/feature_simulator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rsslam/core/rng.h"
#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {
namespace {

constexpr uint64_t kWorldStream = 0x5EED0001;
constexpr uint64_t kFrameStream = 0x5EED0002;

struct LayoutName {
  PointLayout layout;
  const char* name;
};
constexpr LayoutName kLayoutNames[] = {{PointLayout::kFrustum, "frustum"},
                                       {PointLayout::kBox, "box"},
                                       {PointLayout::kRoomWalls, "room_walls"},
                                       {PointLayout::kCorridor, "corridor"}};

// The direction of travel at sample k (over a window of a few frames); the
// camera's optical axis where the camera does not move.
Eigen::Vector3d Heading(const Trajectory& truth, size_t k) {
  const size_t a = k >= 5 ? k - 5 : 0, b = std::min(truth.size() - 1, k + 5);
  const Eigen::Vector3d d = truth[b].T_w_c.translation() - truth[a].T_w_c.translation();
  if (d.norm() > 1e-6) return d.normalized();
  return truth[k].T_w_c.rotation().col(2);
}

}  // namespace

const char* ToString(PointLayout layout) {
  for (const auto& l : kLayoutNames)
    if (l.layout == layout) return l.name;
  return "unknown";
}

PointLayout PointLayoutFromString(const std::string& name) {
  for (const auto& l : kLayoutNames)
    if (name == l.name) return l.layout;
  throw std::invalid_argument("unknown point layout '" + name +
                              "' (known: frustum, box, room_walls, corridor)");
}

const char* ToString(OutlierKind kind) {
  return kind == OutlierKind::kMismatch ? "mismatch" : "fresh_track";
}

OutlierKind OutlierKindFromString(const std::string& name) {
  if (name == "mismatch") return OutlierKind::kMismatch;
  if (name == "fresh_track") return OutlierKind::kFreshTrack;
  throw std::invalid_argument("unknown outlier kind '" + name + "' (known: mismatch, fresh_track)");
}

bool FeatureSimOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  auto nonneg = [](double x) { return std::isfinite(x) && x >= 0; };
  std::string camera_error;
  if (!camera.IsValid(&camera_error)) return fail("camera: " + camera_error);
  if (sensor == SensorKind::kStereo && !(std::isfinite(baseline) && baseline > 0))
    return fail("baseline must be positive for a stereo sensor");
  if (!nonneg(depth_noise.sigma_0) || !nonneg(depth_noise.k_quadratic))
    return fail("depth_noise sigma_0 and k_quadratic must be non-negative");
  if (!(std::isfinite(min_depth) && std::isfinite(max_depth) && min_depth > 0 && max_depth > min_depth))
    return fail("need 0 < min_depth < max_depth");
  if (!(std::isfinite(min_disparity_px) && min_disparity_px > 0))
    return fail("min_disparity_px must be positive");
  if (!nonneg(pixel_sigma)) return fail("pixel_sigma must be non-negative");
  if (!(std::isfinite(outlier_ratio) && outlier_ratio >= 0 && outlier_ratio < 1))
    return fail("outlier_ratio must be in [0, 1)");
  if (!(std::isfinite(near_outlier_ratio) && near_outlier_ratio >= 0 && near_outlier_ratio < 1))
    return fail("near_outlier_ratio must be in [0, 1)");
  if (!(std::isfinite(near_outlier_min_px) && std::isfinite(near_outlier_max_px) &&
        near_outlier_min_px >= 0 && near_outlier_max_px >= near_outlier_min_px))
    return fail("need 0 <= near_outlier_min_px <= near_outlier_max_px");
  if (num_points < 1) return fail("num_points must be at least 1");
  if (!nonneg(box_margin)) return fail("box_margin must be non-negative");
  if (!(std::isfinite(corridor_half_width) && corridor_half_width > 0))
    return fail("corridor_half_width must be positive");
  if (!nonneg(corridor_half_height)) return fail("corridor_half_height must be non-negative");
  if (!up_w.allFinite() || up_w.norm() < 1e-9) return fail("up_w must be a finite non-zero vector");
  if (max_features_per_frame < 0) return fail("max_features_per_frame must be >= 0 (0: no limit)");
  return true;
}

FeatureSimulator::FeatureSimulator(const FeatureSimOptions& options, const Trajectory& truth)
    : options_(options), truth_(truth) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("FeatureSimOptions: " + error);
  if (truth_.empty()) throw std::invalid_argument("FeatureSimulator: empty trajectory");

  SimRandom rng(MixSeed(options_.seed, kWorldStream));
  const PinholeCamera& cam = options_.camera;
  Eigen::Vector3d lo = truth_[0].T_w_c.translation(), hi = lo;
  for (const StampedPose& s : truth_) {
    lo = lo.cwiseMin(s.T_w_c.translation());
    hi = hi.cwiseMax(s.T_w_c.translation());
  }
  lo.array() -= options_.box_margin;
  hi.array() += options_.box_margin;
  const Eigen::Vector3d up = options_.up_w.normalized();
  const int last = static_cast<int>(truth_.size()) - 1;
  std::vector<double> arc(truth_.size(), 0.0);  // path length up to each sample
  for (size_t k = 1; k < truth_.size(); ++k)
    arc[k] = arc[k - 1] + (truth_[k].T_w_c.translation() - truth_[k - 1].T_w_c.translation()).norm();

  points_w_.reserve(options_.num_points);
  for (int j = 0; j < options_.num_points; ++j) {
    Eigen::Vector3d p;
    switch (options_.layout) {
      case PointLayout::kFrustum: {
        const StampedPose& s = truth_[rng.UniformInt(0, last)];
        const Eigen::Vector2d uv(rng.Uniform(0, cam.width - 1), rng.Uniform(0, cam.height - 1));
        const double z = rng.Uniform(options_.min_depth, options_.max_depth);
        p = s.T_w_c * cam.Backproject(uv, z);
        break;
      }
      case PointLayout::kBox:
        for (int a = 0; a < 3; ++a) p[a] = rng.Uniform(lo[a], hi[a]);
        break;
      case PointLayout::kRoomWalls: {
        // A face chosen with probability proportional to its area.
        const Eigen::Vector3d e = (hi - lo).cwiseMax(1e-9);
        const double area[3] = {e.y() * e.z(), e.x() * e.z(), e.x() * e.y()};  // faces normal to x, y, z
        const double r = rng.Uniform(0, area[0] + area[1] + area[2]);
        const int axis = r < area[0] ? 0 : (r < area[0] + area[1] ? 1 : 2);
        for (int a = 0; a < 3; ++a) p[a] = rng.Uniform(lo[a], hi[a]);
        p[axis] = rng.Bernoulli(0.5) ? lo[axis] : hi[axis];
        break;
      }
      case PointLayout::kCorridor: {
        // A place along the path by arc length, extended by max_depth past
        // both ends so that the first and last views look down the corridor.
        const double ext = options_.max_depth;
        const double s = rng.Uniform(-ext, arc.back() + ext);
        const size_t k = static_cast<size_t>(
            std::clamp<std::ptrdiff_t>(std::lower_bound(arc.begin(), arc.end(), s) - arc.begin(), 0, last));
        Eigen::Vector3d h = Heading(truth_, k);
        h = (h - h.dot(up) * up);
        if (h.norm() < 1e-6) h = up.unitOrthogonal();
        h.normalize();
        const double beyond = s < 0 ? s : std::max(0.0, s - arc.back());
        const Eigen::Vector3d side = up.cross(h).normalized();
        p = truth_[k].T_w_c.translation() + beyond * h +
            (rng.Bernoulli(0.5) ? 1.0 : -1.0) * options_.corridor_half_width * side +
            rng.Uniform(-options_.corridor_half_height, options_.corridor_half_height) * up +
            rng.Uniform(-0.5, 0.5) * h;
        break;
      }
    }
    points_w_.push_back(p);
  }
  priority_.resize(points_w_.size());
  for (uint64_t& p : priority_) p = rng.NextU64();
}

std::vector<int64_t> FeatureSimulator::VisiblePoints(size_t i) const {
  if (i >= truth_.size()) throw std::out_of_range("FeatureSimulator: frame index out of range");
  const SE3 T_c_w = truth_[i].T_w_c.Inverse();
  const PinholeCamera& cam = options_.camera;
  const bool stereo = options_.sensor == SensorKind::kStereo;
  std::vector<int64_t> ids;
  for (size_t j = 0; j < points_w_.size(); ++j) {
    const Eigen::Vector3d p_c = T_c_w * points_w_[j];
    if (!(p_c.z() >= options_.min_depth && p_c.z() <= options_.max_depth)) continue;
    const Eigen::Vector2d uv = cam.Project(p_c);
    if (!cam.InImage(uv)) continue;
    if (stereo && !cam.InImage(Eigen::Vector2d(uv.x() - cam.fx * options_.baseline / p_c.z(), uv.y())))
      continue;
    ids.push_back(static_cast<int64_t>(j));
  }
  return ids;
}

FrameMeasurements FeatureSimulator::Frame(size_t i) const {
  std::vector<int64_t> ids = VisiblePoints(i);
  const size_t cap = static_cast<size_t>(options_.max_features_per_frame);
  if (cap > 0 && ids.size() > cap) {
    std::nth_element(ids.begin(), ids.begin() + cap, ids.end(),
                     [&](int64_t a, int64_t b) { return priority_[a] > priority_[b]; });
    ids.resize(cap);
    std::sort(ids.begin(), ids.end());
  }

  const PinholeCamera& cam = options_.camera;
  const StereoRig rig{cam, options_.baseline};
  RgbdCamera rgbd;
  rgbd.intrinsics = cam;
  rgbd.depth_noise = options_.depth_noise;
  rgbd.min_depth = options_.min_depth;
  rgbd.max_depth = options_.max_depth;
  const double sigma = options_.pixel_sigma;
  const double fb = cam.fx * options_.baseline;

  FrameMeasurements out;
  out.frame_index = static_cast<int>(i);
  out.timestamp = truth_[i].timestamp;
  out.sensor = options_.sensor;
  out.pixel_sigma = sigma;
  out.features.reserve(ids.size());

  SimRandom rng(MixSeed(MixSeed(options_.seed, kFrameStream), i));
  const SE3 T_c_w = truth_[i].T_w_c.Inverse();
  const int64_t n = options_.num_points;
  for (size_t slot = 0; slot < ids.size(); ++slot) {
    const int64_t j = ids[slot];
    const Eigen::Vector3d p_c = T_c_w * points_w_[j];
    const bool outlier = options_.outlier_ratio > 0 && rng.Bernoulli(options_.outlier_ratio);
    Feature f;
    double u_right = Feature::kNone, depth = Feature::kNone;
    if (!outlier) {
      f.uv = cam.Project(p_c) + sigma * Eigen::Vector2d(rng.Normal(), rng.Normal());
      if (!cam.InImage(f.uv)) continue;
      if (options_.sensor == SensorKind::kStereo) {
        u_right = cam.Project(p_c).x() - fb / p_c.z() + sigma * rng.Normal();
      } else if (options_.sensor == SensorKind::kRgbd) {
        depth = p_c.z() + options_.depth_noise.Sigma(p_c.z()) * rng.Normal();
      }
      f.track_id = j;
      f.true_point_id = j;
    } else {
      f.uv = Eigen::Vector2d(rng.Uniform(0, cam.width - 1), rng.Uniform(0, cam.height - 1));
      if (options_.sensor == SensorKind::kStereo) {
        const double d_lo = std::max(options_.min_disparity_px, fb / options_.max_depth);
        const double d_hi = std::min(fb / options_.min_depth, f.uv.x());
        if (d_hi > d_lo) u_right = f.uv.x() - rng.Uniform(d_lo, d_hi);
      } else if (options_.sensor == SensorKind::kRgbd) {
        depth = rng.Uniform(options_.min_depth, options_.max_depth);
      }
      f.track_id = options_.outlier_kind == OutlierKind::kMismatch ? j : n + static_cast<int64_t>(i) * n + static_cast<int64_t>(slot);
      f.true_point_id = -1;
    }
    f.bearing = cam.Bearing(f.uv);
    // Stereo / depth parts that a real matcher would reject are dropped, so
    // the feature stays a plain (mono) observation.
    if (u_right == u_right && f.uv.x() - u_right >= options_.min_disparity_px) {
      Eigen::Matrix3d J;
      f.u_right = u_right;
      f.p_c = rig.Triangulate(Eigen::Vector3d(f.uv.x(), u_right, f.uv.y()), &J);
      f.cov_p_c = sigma * sigma * J * J.transpose();
    }
    if (depth == depth && depth >= options_.min_depth && depth <= options_.max_depth) {
      Eigen::Matrix3d J;
      f.depth = depth;
      f.p_c = rgbd.Backproject(Eigen::Vector3d(f.uv.x(), f.uv.y(), depth), &J);
      const double sz = options_.depth_noise.Sigma(depth);
      f.cov_p_c = J * Eigen::Vector3d(sigma * sigma, sigma * sigma, sz * sz).asDiagonal() * J.transpose();
    }
    out.features.push_back(f);
  }
  if (options_.near_outlier_ratio > 0) AddNearMismatches(i, rig, rgbd, &out);
  return out;
}

void FeatureSimulator::AddNearMismatches(size_t i, const StereoRig& rig, const RgbdCamera& rgbd,
                                         FrameMeasurements* frame) const {
  const PinholeCamera& cam = options_.camera;
  CounterRng rng(options_.seed, i, 0, kNearOutlierStream);
  for (Feature& f : frame->features) {
    if (!(rng.Uniform() < options_.near_outlier_ratio)) continue;
    const double r = options_.near_outlier_min_px +
                     (options_.near_outlier_max_px - options_.near_outlier_min_px) * rng.Uniform();
    const double a = 2.0 * M_PI * rng.Uniform();
    const Eigen::Vector2d shift = r * Eigen::Vector2d(std::cos(a), std::sin(a));
    const Eigen::Vector2d uv = f.uv + shift;
    if (!cam.InImage(uv)) continue;
    f.uv = uv;
    f.bearing = cam.Bearing(uv);
    f.true_point_id = -1;
    // The right image's match moves along (same disparity), the depth stays;
    // the point's covariance keeps its form at the new pixel.
    const double sigma = frame->pixel_sigma;
    Eigen::Matrix3d J;
    if (f.HasStereo()) {
      f.u_right += shift.x();
      f.p_c = rig.Triangulate(Eigen::Vector3d(f.uv.x(), f.u_right, f.uv.y()), &J);
      f.cov_p_c = sigma * sigma * J * J.transpose();
    } else if (f.HasDepth()) {
      f.p_c = rgbd.Backproject(Eigen::Vector3d(f.uv.x(), f.uv.y(), f.depth), &J);
      const double sz = options_.depth_noise.Sigma(f.depth);
      f.cov_p_c = J * Eigen::Vector3d(sigma * sigma, sigma * sigma, sz * sz).asDiagonal() *
                  J.transpose();
    }
  }
}

}  // namespace rsslam
