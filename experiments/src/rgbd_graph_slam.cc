#include "rsslam/experiments/rgbd_graph_slam.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include "rsslam/frontends/match_filters.h"
#include "rsslam/frontends/matching.h"
#include "rsslam/proposals/estimators.h"
#include "rsslam/vocab/descriptors.h"

namespace rsslam {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / M_PI;

class Stopwatch {
 public:
  Stopwatch() : t0_(std::chrono::steady_clock::now()) {}
  double Ms() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace

RansacOptions RgbdGraphSlamOptions::DefaultEgomotionRansac() {
  RansacOptions r;
  r.threshold_px = 3.0;  // on the 3-vector (u, u_virtual, v): ~2.4 sigma of 3 dof at 1 px
  r.confidence = 0.999;
  r.max_iterations = 500;
  r.min_iterations = 20;
  r.second_ransac = false;  // one egomotion a frame, not a proposal mixture
  r.max_hypotheses = 1;
  r.refine_iterations = 20;
  r.sigma_px = 1.0;
  return r;
}

FrontendOptions RgbdGraphSlamOptions::DefaultFrontend() {
  FrontendOptions f = MunozRgbdOptions();
  f.tracker.matcher.index.type = IndexType::kLinear;
  // The gate needs only a median image motion of about a pixel or more:
  // fewer corners and a smaller window and pyramid than the generic defaults
  // (300, 21 px, 3 levels) estimate it well enough (LK forward and back on
  // 100 corners: ~3 ms at 640x480 here, against ~15 ms).
  f.gate.max_corners = 100;
  f.gate.window_px = 15;
  f.gate.pyramid_levels = 2;
  return f;
}

DepthAlignmentOptions RgbdGraphSlamOptions::DefaultDense() {
  DepthAlignmentOptions d;
  d.max_iterations = 8;  // started from the sparse estimate, it converges in a few
  return d;
}

bool RgbdGraphSlamOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  if (frontend.sensor != SensorKind::kRgbd) return fail("rgbd_slam.frontend.sensor must be rgbd");
  if (!frontend.IsValid(error)) return false;
  if (!ransac.IsValid(error)) return false;
  if (!std::isfinite(virtual_baseline_m)) return fail("rgbd_slam.virtual_baseline_m must be finite");
  if (min_correspondences < 3) return fail("rgbd_slam.min_correspondences must be >= 3");
  if (min_inliers < 3) return fail("rgbd_slam.min_inliers must be >= 3");
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1))
    return fail("rgbd_slam.min_inlier_ratio must be in [0, 1]");
  if (!(max_translation_m > 0)) return fail("rgbd_slam.max_translation_m must be > 0");
  if (!(max_rotation_deg > 0 && max_rotation_deg <= 180))
    return fail("rgbd_slam.max_rotation_deg must be in (0, 180]");
  if (!(information_scale > 0)) return fail("rgbd_slam.information_scale must be > 0");
  if (!(neighbourhood_radius_m > 0)) return fail("rgbd_slam.neighbourhood_radius_m must be > 0");
  if (!(neighbourhood_max_angle_deg > 0 && neighbourhood_max_angle_deg <= 180))
    return fail("rgbd_slam.neighbourhood_max_angle_deg must be in (0, 180]");
  if (neighbourhood_min_separation < 2)
    return fail("rgbd_slam.neighbourhood_min_separation must be >= 2");
  if (loop_separation < neighbourhood_min_separation)
    return fail("rgbd_slam.loop_separation must be >= neighbourhood_min_separation");
  if (local_candidates < 0 || loop_candidates < 0)
    return fail("rgbd_slam.local_candidates and loop_candidates must be >= 0");
  if (neighbourhood_every < 1) return fail("rgbd_slam.neighbourhood_every must be >= 1");
  if (loop_min_inliers < 3) return fail("rgbd_slam.loop_min_inliers must be >= 3");
  if (!(loop_min_inlier_ratio >= 0 && loop_min_inlier_ratio <= 1))
    return fail("rgbd_slam.loop_min_inlier_ratio must be in [0, 1]");
  if (!(loop_max_hamming > 0)) return fail("rgbd_slam.loop_max_hamming must be > 0");
  if (!(loop_ratio > 0 && loop_ratio <= 1)) return fail("rgbd_slam.loop_ratio must be in (0, 1]");
  if (!loop_detector.IsValid(error)) return false;
  if (!pose_graph.IsValid(error)) return false;
  if (optimize_interval < 1) return fail("rgbd_slam.optimize_interval must be >= 1");
  if (background_apply_after < 0) return fail("rgbd_slam.background_apply_after must be >= 0");
  if (max_consecutive_failures < 1) return fail("rgbd_slam.max_consecutive_failures must be >= 1");
  if (!(reanchor_information > 0)) return fail("rgbd_slam.reanchor_information must be > 0");
  if (!dense.IsValid(error)) return false;
  if (dense_keep_nodes < 2) return fail("rgbd_slam.dense_keep_nodes must be >= 2");
  if (dense_keyframe_every < 0) return fail("rgbd_slam.dense_keyframe_every must be >= 0");
  if (!map.IsValid(error)) return false;
  if (map_pixel_stride < 1) return fail("rgbd_slam.map_pixel_stride must be >= 1");
  if (map_every_nodes < 1) return fail("rgbd_slam.map_every_nodes must be >= 1");
  if (!(map_max_depth_m > 0)) return fail("rgbd_slam.map_max_depth_m must be > 0");
  return true;
}

// What a node keeps of its frame: features with their track ids, 3D points
// and virtual-stereo measurements, descriptors, and its voxelised cloud.
struct RgbdGraphSlam::NodeData {
  int frame_index = 0;
  double timestamp = 0;
  std::vector<Eigen::Vector2d> uv;
  std::vector<Eigen::Vector3d> bearings;
  std::vector<int64_t> track_ids;
  std::vector<Eigen::Vector3d> p_c;  // NaN where no depth
  std::vector<Eigen::Vector3d> z;    // (u, u - f b / d, v), NaN where no depth
  cv::Mat descriptors;               // one row per feature
  std::unordered_map<int64_t, int> by_track;
  struct CloudPoint {
    Eigen::Vector3f p_c;
    Rgb8 colour;
    uint32_t count;
  };
  std::vector<CloudPoint> cloud;
  DepthSurface surface;  // empty without dense refinement or once out of the window
  bool HasDepth(int i) const { return p_c[i].allFinite(); }
};

struct RgbdGraphSlam::Egomotion {
  bool success = false;
  std::string reason;
  SE3 T_a_b;
  Matrix6d information = Matrix6d::Zero();
  int correspondences = 0;
  int inliers = 0;
  double inlier_ratio = 0;
  double ms = 0;
  bool dense_refined = false;
  double dense_ms = 0;
  SparseTerm inliers_term;  // the RANSAC inliers, for the joint dense refinement
};

RgbdGraphSlam::RgbdGraphSlam(const RgbdGraphSlamOptions& options,
                             const DatasetCalibration& calibration,
                             std::shared_ptr<const Vocabulary> vocabulary)
    : options_(options), calibration_(calibration), graph_(options.pose_graph) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("RgbdGraphSlamOptions: " + error);
  if (!calibration.rgbd)
    throw std::invalid_argument("RGB-D graph SLAM needs a calibration with an RGB-D camera");
  rig_.left = calibration.camera;
  double b = options.virtual_baseline_m;
  if (!(b > 0)) {
    const double k = calibration.rgbd->depth_noise.k_quadratic;
    b = k > 0 ? options.frontend.pixel_sigma / (calibration.camera.fx * k) : 0.1;
  }
  rig_.baseline = b;
  frontend_ = Frontend::Create(options.frontend, calibration);
  if (vocabulary && options.vocabulary_loops)
    loop_detector_ = std::make_unique<LoopDetector>(vocabulary, rig_, options.loop_detector);
}

RgbdGraphSlam::~RgbdGraphSlam() = default;

void RgbdGraphSlam::SetInitialPose(const SE3& T_w_c0) {
  if (!nodes_.empty()) throw std::logic_error("SetInitialPose after the first frame");
  T_w_c0_ = T_w_c0;
}

std::vector<std::pair<int, int>> RgbdGraphSlam::MatchByTrack(const NodeData& a,
                                                             const NodeData& b) const {
  std::vector<std::pair<int, int>> pairs;
  for (size_t j = 0; j < b.track_ids.size(); ++j) {
    if (!b.HasDepth(static_cast<int>(j))) continue;
    auto it = a.by_track.find(b.track_ids[j]);
    if (it == a.by_track.end() || !a.HasDepth(it->second)) continue;
    pairs.emplace_back(it->second, static_cast<int>(j));
  }
  return pairs;
}

std::vector<std::pair<int, int>> RgbdGraphSlam::MatchByDescriptor(
    const NodeData& a, const NodeData& b, const MatchFilterOptions* filters) const {
  std::vector<std::pair<int, int>> pairs;
  if (a.descriptors.empty() || b.descriptors.empty()) return pairs;
  IndexOptions linear;
  linear.type = IndexType::kLinear;  // exact: a few hundred rows a side
  MatcherOptions mo;
  mo.index = linear;
  mo.ratio = options_.loop_ratio;
  mo.max_binary_distance = options_.loop_max_hamming;
  const auto index_a = DescriptorIndex::Create(a.descriptors, DescriptorKind::kBinary, linear);
  std::vector<Match> matches = MatchDescriptors(b.descriptors, *index_a, mo);  // query b, train a
  const auto index_b = DescriptorIndex::Create(b.descriptors, DescriptorKind::kBinary, linear);
  const std::vector<int> reverse = ReverseBestMatches(a.descriptors, *index_b);
  MatchFilterOptions f;
  if (filters) {
    f = *filters;
  } else {  // loops: viewpoints differ, so only the filters without a flow model
    f.intersection = f.directionality = f.dispersion = false;
  }
  std::vector<cv::Point2f> qp(b.uv.size()), tp(a.uv.size());
  for (size_t i = 0; i < b.uv.size(); ++i) qp[i] = cv::Point2f(b.uv[i].x(), b.uv[i].y());
  for (size_t i = 0; i < a.uv.size(); ++i) tp[i] = cv::Point2f(a.uv[i].x(), a.uv[i].y());
  MatchGeometry g;
  g.query_points = &qp;
  g.train_points = &tp;
  g.query_size = g.train_size = cv::Size(calibration_.camera.width, calibration_.camera.height);
  ApplyMatchFilters(f, g, &reverse, &matches);
  for (const Match& m : matches)
    if (a.HasDepth(m.train) && b.HasDepth(m.query)) pairs.emplace_back(m.train, m.query);
  return pairs;
}

RgbdGraphSlam::Egomotion RgbdGraphSlam::EstimateMotion(
    const NodeData& a, const NodeData& b, const std::vector<std::pair<int, int>>& pairs) const {
  Stopwatch watch;
  Egomotion e;
  e.correspondences = static_cast<int>(pairs.size());
  if (e.correspondences < options_.min_correspondences) {
    e.reason = "too few matches with depth (" + std::to_string(e.correspondences) + ", need " +
               std::to_string(options_.min_correspondences) + ")";
    e.ms = watch.Ms();
    return e;
  }
  std::vector<Eigen::Vector3d> p1, p2, z2;
  p1.reserve(pairs.size());
  p2.reserve(pairs.size());
  z2.reserve(pairs.size());
  for (const auto& [i, j] : pairs) {
    p1.push_back(a.p_c[i]);
    p2.push_back(b.p_c[j]);
    z2.push_back(b.z[j]);
  }
  const StereoThreePointEstimator estimator(&p1, &p2, &z2, rig_);
  const auto result = RunRansac(estimator, options_.ransac);
  e.ms = watch.Ms();
  if (!result.report.success || result.hypotheses.empty()) {
    e.reason = "RANSAC failed: " + result.report.degeneracy_reason;
    return e;
  }
  const auto& best = result.best();
  e.inliers = static_cast<int>(best.inliers.size());
  e.inlier_ratio = double(e.inliers) / e.correspondences;
  e.T_a_b = best.model;
  e.inliers_term.rig = &rig_;
  e.inliers_term.sigma_px = options_.ransac.sigma_px;
  for (int k : best.inliers) {
    e.inliers_term.p_a.push_back(p1[k]);
    e.inliers_term.z_b.push_back(z2[k]);
  }
  if (e.inliers < options_.min_inliers) {
    e.reason = "too few inliers (" + std::to_string(e.inliers) + ", need " +
               std::to_string(options_.min_inliers) + ")";
    return e;
  }
  if (e.inlier_ratio < options_.min_inlier_ratio) {
    e.reason = "inlier ratio " + std::to_string(e.inlier_ratio) + " below " +
               std::to_string(options_.min_inlier_ratio);
    return e;
  }
  const double rot_deg = RotationAngle(e.T_a_b.rotation()) * kRadToDeg;
  const double trans_m = e.T_a_b.translation().norm();
  if (trans_m > options_.max_translation_m || rot_deg > options_.max_rotation_deg) {
    e.reason = "implausible motion (" + std::to_string(trans_m) + " m, " +
               std::to_string(rot_deg) + " deg)";
    return e;
  }
  const Eigen::MatrixXd& cov = best.covariance;
  if (cov.rows() != 6 || !cov.allFinite()) {
    e.reason = "egomotion covariance is singular";
    return e;
  }
  const Matrix6d cov6 = cov;
  Eigen::FullPivLU<Matrix6d> lu(cov6);
  if (!lu.isInvertible()) {
    e.reason = "egomotion covariance is singular";
    return e;
  }
  Matrix6d info = lu.inverse() * options_.information_scale;
  info = 0.5 * (info + info.transpose());
  e.information = info;
  e.success = true;
  return e;
}

bool RgbdGraphSlam::RefineDense(const NodeData& a, const NodeData& b, Egomotion* e) const {
  if (!options_.dense_refinement || a.surface.empty() || b.surface.empty()) return false;
  const DepthAlignmentResult r = AlignDepth(a.surface, b.surface, e->T_a_b, calibration_.camera,
                                            calibration_.rgbd->depth_noise, options_.dense,
                                            &e->inliers_term);
  e->dense_ms += r.ms;
  if (!r.success) return false;
  e->T_a_b = r.T_a_b;
  e->dense_refined = true;
  return true;
}

bool RgbdGraphSlam::TryLoop(int from_node, int to_node,
                            const std::vector<std::pair<int, int>>& pairs,
                            int descriptor_matches) {
  Egomotion e = EstimateMotion(*nodes_[from_node], *nodes_[to_node], pairs);
  if (!e.success || e.inliers < options_.loop_min_inliers ||
      e.inliers < options_.loop_min_inlier_ratio * descriptor_matches)
    return false;
  RefineDense(*nodes_[from_node], *nodes_[to_node], &e);
  PoseGraphEdge edge;
  edge.from = from_node;
  edge.to = to_node;
  edge.T_from_to = e.T_a_b;
  edge.information = e.information;
  edge.kind = PoseEdgeKind::kLoop;
  graph_.AddEdge(edge);
  return true;
}

void RgbdGraphSlam::DetectLoops(int node, RgbdSlamStep* step) {
  Stopwatch watch;
  const NodeData& cur = *nodes_[node];
  std::unordered_set<int> connected;  // one edge per node pair
  connected.insert(node - 1);
  bool closed = false;
  // Verifies and adds an edge; true when it was a loop closure.
  auto add = [&](int other, const std::vector<std::pair<int, int>>& pairs, int matches) {
    ++step->loop_candidates;
    if (!TryLoop(other, node, pairs, matches)) return false;
    connected.insert(other);
    if (node - other < options_.loop_separation) {
      ++step->local_edges;
      ++stats_.local_edges;
      return false;
    }
    ++step->loop_closures;
    ++stats_.loop_closures;
    closed = true;
    return true;
  };
  // The graph neighbourhood of the current pose (the paper's loop search).
  if (options_.neighbourhood_loops && node % options_.neighbourhood_every == 0) {
    const SE3 T_w_cur = graph_.pose(node);
    const Eigen::Vector3d axis_cur = T_w_cur.rotation().col(2);
    std::vector<std::pair<double, int>> local, loops;
    for (int k = 0; k + options_.neighbourhood_min_separation <= node; ++k) {
      const SE3 T_w_k = graph_.pose(k);
      const double d = (T_w_k.translation() - T_w_cur.translation()).norm();
      const double angle =
          std::acos(std::clamp(axis_cur.dot(T_w_k.rotation().col(2)), -1.0, 1.0)) * kRadToDeg;
      if (d > options_.neighbourhood_radius_m || angle > options_.neighbourhood_max_angle_deg)
        continue;
      (node - k < options_.loop_separation ? local : loops).emplace_back(d, k);
    }
    std::sort(local.begin(), local.end());
    // Loop candidates that keep a depth surface give a dense edge: first.
    std::sort(loops.begin(), loops.end(), [&](const auto& a, const auto& b) {
      const bool sa = !nodes_[a.second]->surface.empty(), sb = !nodes_[b.second]->surface.empty();
      return sa != sb ? sa : a < b;
    });
    local.resize(std::min<size_t>(local.size(), options_.local_candidates));
    loops.resize(std::min<size_t>(loops.size(), options_.loop_candidates));
    for (const auto* list : {&loops, &local}) {
      for (const auto& [d, k] : *list) {
        // A recent node often still shares tracks with this one: free matches.
        auto pairs = list == &local ? MatchByTrack(*nodes_[k], cur)
                                    : std::vector<std::pair<int, int>>();
        if (static_cast<int>(pairs.size()) < options_.loop_min_inliers)
          pairs = MatchByDescriptor(*nodes_[k], cur, nullptr);
        if (add(k, pairs, static_cast<int>(pairs.size()))) {
          ++step->neighbourhood_loops;
          ++stats_.neighbourhood_loops;
        }
      }
    }
  }
  // The vocabulary tree.
  if (loop_detector_) {
    LoopFrame lf;
    lf.frame_id = node;
    lf.descriptors = DescriptorSet::FromRows(DescriptorType::kBinary256, cur.descriptors.rows,
                                             cur.descriptors.data, cur.descriptors.step[0]);
    lf.bearings = cur.bearings;
    lf.points_c = cur.p_c;
    lf.stereo_z = cur.z;
    const LoopResult r = loop_detector_->Process(lf);
    const int match = static_cast<int>(r.match_frame);
    if (r.detected() && match >= 0 && !connected.count(match)) {
      // The nearest keyframe with a depth surface gives a dense edge.
      int keyframe = -1;
      const int every = options_.dense_keyframe_every;
      if (options_.dense_refinement && every > 0 && nodes_[match]->surface.empty()) {
        for (int k : {match - match % every, match - match % every + every})
          if (k >= 0 && k < node && std::abs(k - match) <= every / 2 + 1 &&
              !nodes_[k]->surface.empty() && !connected.count(k))
            keyframe = k;
      }
      bool added = false;
      if (keyframe >= 0) {
        const auto pairs = MatchByDescriptor(*nodes_[keyframe], cur, nullptr);
        added = add(keyframe, pairs, static_cast<int>(pairs.size()));
      }
      if (!added) {
        std::vector<std::pair<int, int>> pairs;  // (match node feature, current feature)
        const NodeData& other = *nodes_[match];
        for (const auto& [q, m] : r.inlier_pairs)
          if (cur.HasDepth(q) && other.HasDepth(m)) pairs.emplace_back(m, q);
        added = add(match, pairs, r.matches);
      }
      if (added) {
        ++step->vocabulary_loops;
        ++stats_.vocabulary_loops;
      }
    }
  }
  step->ms.loop = watch.Ms();
  MaybeOptimize(closed, step);
}

void RgbdGraphSlam::MaybeOptimize(bool loop_added, RgbdSlamStep* step) {
  Stopwatch watch;
  pending_loop_ = pending_loop_ || loop_added;
  const int node = graph_.num_nodes() - 1;
  const bool due = pending_loop_ && node - last_optimized_node_ >= options_.optimize_interval;
  if (options_.background_optimization) {
    if (graph_.optimizing() && processed_since_start_ >= options_.background_apply_after) {
      if (auto s = graph_.FinishOptimize()) {
        step->optimized = true;
        step->optimization = *s;
        ++stats_.optimizations;
      }
    }
    if (due && !graph_.optimizing() && graph_.StartOptimize()) {
      processed_since_start_ = 0;
      last_optimized_node_ = node;
      pending_loop_ = false;
    }
  } else if (due) {
    step->optimization = graph_.Optimize();
    step->optimized = true;
    ++stats_.optimizations;
    last_optimized_node_ = node;
    pending_loop_ = false;
  }
  step->ms.pose_graph += watch.Ms();
}

void RgbdGraphSlam::AddNodeCloud(const Frame& frame, NodeData* node) const {
  if (frame.depth.empty()) return;
  const PinholeCamera& cam = calibration_.camera;
  VoxelMap local(options_.map);
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb8> colours;
  const int s = options_.map_pixel_stride;
  const bool colour = !frame.color.empty() && frame.color.type() == CV_8UC3;
  for (int v = 0; v < frame.depth.rows; v += s) {
    const float* d = frame.depth.ptr<float>(v);
    for (int u = 0; u < frame.depth.cols; u += s) {
      const float z = d[u];
      if (!(z > calibration_.rgbd->min_depth) || !(z < options_.map_max_depth_m)) continue;
      points.emplace_back(static_cast<float>((u - cam.cx) / cam.fx * z),
                          static_cast<float>((v - cam.cy) / cam.fy * z), z);
      if (colour) {
        const cv::Vec3b bgr = frame.color.at<cv::Vec3b>(v, u);
        colours.push_back(Rgb8{{bgr[2], bgr[1], bgr[0]}});
      } else {
        const uint8_t g = frame.left.at<uint8_t>(v, u);
        colours.push_back(Rgb8{{g, g, g}});
      }
    }
  }
  local.Insert(SE3(), points, &colours);
  for (const VoxelPoint& p : local.Points())
    node->cloud.push_back({p.centroid.cast<float>(), p.colour, p.count});
}

RgbdSlamStep RgbdGraphSlam::Process(const Frame& frame) {
  Stopwatch total;
  RgbdSlamStep step;
  step.frame_index = static_cast<int>(frame.index);
  step.timestamp = frame.timestamp;
  ++stats_.frames;
  ++processed_since_start_;

  const FrameMeasurements m = frontend_->Process(frame);
  step.ms.optical_flow = m.timings.Get("gate");
  step.ms.shi_tomasi = m.timings.Get("detect");
  step.ms.descriptor = m.timings.Get("describe");
  step.ms.matching = m.timings.Get("match") + m.timings.Get("filter");
  step.ms.depth = m.timings.Get("depth");
  const int last = static_cast<int>(nodes_.size()) - 1;
  auto finish = [&](int ref_node) {
    frames_.push_back({frame.timestamp, ref_node});
    step.T_w_c = ref_node >= 0 ? graph_.pose(ref_node) : T_w_c0_;
    step.ms.total = total.Ms();
    return step;
  };
  if (m.skipped) {
    step.skipped = true;
    ++stats_.skipped;
    // A background result still lands at its fixed frame.
    MaybeOptimize(false, &step);
    return finish(last);
  }

  auto node = std::make_unique<NodeData>();
  node->frame_index = step.frame_index;
  node->timestamp = frame.timestamp;
  node->descriptors = frontend_->descriptors().clone();
  const size_t n = m.features.size();
  node->uv.resize(n);
  node->bearings.resize(n);
  node->track_ids.resize(n);
  node->p_c.assign(n, Eigen::Vector3d::Constant(kNaN));
  node->z.assign(n, Eigen::Vector3d::Constant(kNaN));
  const double fb = rig_.left.fx * rig_.baseline;
  // Shi-Tomasi corners come at integer pixels; the saddle point of the
  // gradient field (cv::cornerSubPix, Foerstner's operator) places them to
  // a fraction of a pixel before they become 3D points.
  std::vector<cv::Point2f> refined;
  if (options_.subpixel_window_px > 0 && n > 0) {
    Stopwatch sub;
    for (const Feature& f : m.features) refined.emplace_back(f.uv.x(), f.uv.y());
    const int w = options_.subpixel_window_px;
    cv::cornerSubPix(frame.left, refined, cv::Size(w, w), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01));
    step.ms.shi_tomasi += sub.Ms();
  }
  const PinholeCamera& cam = calibration_.camera;
  for (size_t i = 0; i < n; ++i) {
    const Feature& f = m.features[i];
    node->uv[i] = f.uv;
    if (!refined.empty()) {
      const Eigen::Vector2d r(refined[i].x, refined[i].y);
      if ((r - f.uv).norm() < 0.5 * options_.subpixel_window_px && cam.InImage(r)) node->uv[i] = r;
    }
    node->bearings[i] = cam.Bearing(node->uv[i]);
    node->track_ids[i] = f.track_id;
    node->by_track[f.track_id] = static_cast<int>(i);
    if (f.p_c && f.HasDepth() && f.depth > 0) {
      node->p_c[i] = cam.Backproject(node->uv[i], f.depth);
      node->z[i] = Eigen::Vector3d(node->uv[i].x(), node->uv[i].x() - fb / f.depth, node->uv[i].y());
      ++step.with_depth;
    }
  }
  step.features = static_cast<int>(n);

  SE3 T_w_node = T_w_c0_;
  PoseGraphEdge odometry;
  bool have_edge = false;
  if (last >= 0) {
    const NodeData& ref = *nodes_[last];
    Egomotion e = EstimateMotion(ref, *node, MatchByTrack(ref, *node));
    if (!e.success) {
      // Tracks may have broken (a jump, a blur): match the last good node directly.
      const MatchFilterOptions filters = options_.frontend.tracker.filters;
      Egomotion e2 = EstimateMotion(ref, *node, MatchByDescriptor(ref, *node, &filters));
      e2.ms += e.ms;
      if (e2.success) step.fallback_matching = true;
      e = e2.success || e2.correspondences > e.correspondences ? e2 : e;
    }
    if (e.success) {
      if (options_.dense_refinement) {
        Stopwatch surface;
        node->surface = DepthSurface::FromDepth(frame.depth, calibration_.camera, options_.dense);
        step.ms.dense += surface.Ms();
      }
      step.dense_refined = RefineDense(ref, *node, &e);
      step.ms.dense += e.dense_ms;
    }
    step.ms.ransac = e.ms;
    step.matches = e.correspondences;
    step.inliers = e.inliers;
    step.inlier_ratio = e.inlier_ratio;
    if (!e.success) {
      step.failed = true;
      step.failure_reason = e.reason;
      ++stats_.failed;
      // A frame without enough depth features would make a useless anchor.
      if (++consecutive_failures_ < options_.max_consecutive_failures ||
          step.with_depth < options_.min_correspondences) {
        MaybeOptimize(false, &step);
        return finish(last);
      }
      // Lost for too long: continue from the last good pose with a weak tie.
      step.reanchored = true;
      ++stats_.reanchors;
      odometry.T_from_to = SE3();
      odometry.information = Matrix6d::Identity() * options_.reanchor_information;
    } else {
      odometry.T_from_to = e.T_a_b;
      odometry.information = e.information;
    }
    consecutive_failures_ = 0;
    have_edge = true;
    odometry.from = last;
    odometry.kind = PoseEdgeKind::kOdometry;
    T_w_node = graph_.pose(last) * odometry.T_from_to;
    T_w_node.Normalize();
  }

  Stopwatch graph_watch;
  const int id = graph_.AddNode(T_w_node);
  odometry_poses_.push_back(last >= 0 ? odometry_poses_[last] * odometry.T_from_to : T_w_c0_);
  if (have_edge) {
    odometry.to = id;
    graph_.AddEdge(odometry);
    ++stats_.odometry_edges;
  }
  step.ms.pose_graph = graph_watch.Ms();
  step.node = id;
  ++stats_.nodes;

  if (options_.dense_refinement && node->surface.empty()) {  // first node, re-anchor
    Stopwatch surface;
    node->surface = DepthSurface::FromDepth(frame.depth, calibration_.camera, options_.dense);
    step.ms.dense += surface.Ms();
  }
  if (id >= options_.dense_keep_nodes) {
    const int old = id - options_.dense_keep_nodes;
    if (options_.dense_keyframe_every == 0 || old % options_.dense_keyframe_every != 0)
      nodes_[old]->surface = DepthSurface();
  }
  if (options_.build_map && id % options_.map_every_nodes == 0) {
    Stopwatch map_watch;
    AddNodeCloud(frame, node.get());
    step.ms.map = map_watch.Ms();
  }
  nodes_.push_back(std::move(node));
  DetectLoops(id, &step);
  return finish(id);
}

PoseGraphSummary RgbdGraphSlam::Finish() {
  if (graph_.optimizing()) {
    graph_.FinishOptimize();
    ++stats_.optimizations;
  }
  PoseGraphSummary s = graph_.Optimize();
  if (s.success) ++stats_.optimizations;
  return s;
}

Trajectory RgbdGraphSlam::EstimatedTrajectory() const {
  Trajectory t;
  t.reserve(frames_.size());
  for (const FrameRef& f : frames_)
    t.push_back({f.timestamp, f.node >= 0 ? graph_.pose(f.node) : T_w_c0_});
  return t;
}

Trajectory RgbdGraphSlam::OdometryTrajectory() const {
  Trajectory t;
  t.reserve(frames_.size());
  for (const FrameRef& f : frames_)
    t.push_back({f.timestamp, f.node >= 0 ? odometry_poses_[f.node] : T_w_c0_});
  return t;
}

int RgbdGraphSlam::node_frame(int node) const { return nodes_.at(node)->frame_index; }

std::vector<SE3> RgbdGraphSlam::OdometryNodePoses() const { return odometry_poses_; }

VoxelMap RgbdGraphSlam::BuildMap() const { return BuildMap(graph_.poses()); }

VoxelMap RgbdGraphSlam::BuildMap(const std::vector<SE3>& node_poses) const {
  if (node_poses.size() != nodes_.size())
    throw std::invalid_argument("BuildMap: " + std::to_string(node_poses.size()) +
                                " poses for " + std::to_string(nodes_.size()) + " nodes");
  VoxelMap map(options_.map);
  for (size_t k = 0; k < nodes_.size(); ++k) {
    const SE3& T = node_poses[k];
    for (const auto& p : nodes_[k]->cloud)
      map.InsertAggregate(T * p.p_c.cast<double>(), p.count, p.colour, nullptr);
  }
  return map;
}

}  // namespace rsslam
