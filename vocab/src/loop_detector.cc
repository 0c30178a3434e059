#include "rsslam/vocab/loop_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <flann/flann.hpp>

#include "rsslam/proposals/estimators.h"

namespace rsslam {

const char* ToString(LoopStatus status) {
  switch (status) {
    case LoopStatus::kDetected: return "detected";
    case LoopStatus::kDatabaseTooSmall: return "database_too_small";
    case LoopStatus::kNoPrevious: return "no_previous";
    case LoopStatus::kNoCandidate: return "no_candidate";
    case LoopStatus::kNotConsistent: return "not_consistent";
    case LoopStatus::kGeometryFailed: return "geometry_failed";
  }
  return "?";
}

bool LoopDetectorOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) { if (error) *error = m; return false; };
  if (!database.IsValid(error)) return false;
  if (exclude_recent < 1) return fail("exclude_recent must be >= 1");
  if (max_results < 1) return fail("max_results must be >= 1");
  if (!(min_normalised_score >= 0)) return fail("min_normalised_score must be >= 0");
  if (!(min_normaliser > 0)) return fail("min_normaliser must be > 0");
  if (island_gap < 0) return fail("island_gap must be >= 0");
  if (min_consistent_frames < 1) return fail("min_consistent_frames must be >= 1");
  if (!(ratio > 0 && ratio <= 1)) return fail("ratio must be in (0, 1]");
  if (min_inliers < 5) return fail("min_inliers must be >= 5 (the minimal sample)");
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1)) return fail("min_inlier_ratio must be in [0, 1]");
  return ransac.IsValid(error);
}

namespace {

constexpr int kFlannMinRows = 64;  // smaller nodes: a linear scan is faster than a KD-tree

struct Best2 {
  int index = -1;
  double d1 = std::numeric_limits<double>::infinity();
  double d2 = std::numeric_limits<double>::infinity();
  void Offer(int i, double d) {
    if (d < d1) { d2 = d1; d1 = d; index = i; }
    else if (d < d2) { d2 = d; }
  }
};

// Two nearest train rows of each query row through a FLANN KD-tree forest
// (float descriptors under L2; FLANN reports squared distances).
void FlannTwoNearest(const DescriptorSet& query, const std::vector<int>& q_rows, const DescriptorSet& train,
                     const std::vector<int>& t_rows, std::vector<Best2>* best) {
  std::vector<float> t(t_rows.size() * 128), q(q_rows.size() * 128);
  for (size_t i = 0; i < t_rows.size(); ++i) std::copy_n(train.float_row(t_rows[i]), 128, &t[i * 128]);
  for (size_t i = 0; i < q_rows.size(); ++i) std::copy_n(query.float_row(q_rows[i]), 128, &q[i * 128]);
  flann::Matrix<float> tm(t.data(), t_rows.size(), 128), qm(q.data(), q_rows.size(), 128);
  flann::Index<flann::L2<float>> index(tm, flann::KDTreeIndexParams(4));
  index.buildIndex();
  std::vector<std::vector<size_t>> idx;
  std::vector<std::vector<float>> dist;
  flann::SearchParams params(64);
  params.cores = 1;  // deterministic
  index.knnSearch(qm, idx, dist, 2, params);
  best->assign(q_rows.size(), Best2());
  for (size_t i = 0; i < q_rows.size(); ++i)
    for (size_t j = 0; j < idx[i].size(); ++j) (*best)[i].Offer(t_rows[idx[i][j]], dist[i][j]);
}

}  // namespace

std::vector<std::pair<int, int>> MatchByNode(const DescriptorSet& query, const DirectIndex& qd,
                                             const DescriptorSet& train, const DirectIndex& td,
                                             double max_distance, double ratio) {
  if (qd.level != td.level) throw std::invalid_argument("MatchByNode: direct indices of different levels");
  const bool binary = query.type() == DescriptorType::kBinary256;
  // Squared L2 for float rows: compare squared quantities.
  const double max_d = binary ? max_distance : max_distance * max_distance;
  const double ratio_d = binary ? ratio : ratio * ratio;
  std::vector<std::pair<int, int>> matches;
  std::vector<int> q_rows, t_rows;
  std::vector<Best2> best;
  size_t i = 0, j = 0;
  while (i < qd.nodes.size() && j < td.nodes.size()) {
    if (qd.nodes[i] < td.nodes[j]) { ++i; continue; }
    if (td.nodes[j] < qd.nodes[i]) { ++j; continue; }
    q_rows.assign(qd.features.begin() + qd.offsets[i], qd.features.begin() + qd.offsets[i + 1]);
    t_rows.assign(td.features.begin() + td.offsets[j], td.features.begin() + td.offsets[j + 1]);
    if (!binary && t_rows.size() >= size_t(kFlannMinRows)) {
      FlannTwoNearest(query, q_rows, train, t_rows, &best);
    } else {
      best.assign(q_rows.size(), Best2());
      for (size_t a = 0; a < q_rows.size(); ++a)
        for (int t : t_rows) best[a].Offer(t, DescriptorDistance(query.type(), query.row(q_rows[a]), train.row(t)));
    }
    for (size_t a = 0; a < q_rows.size(); ++a) {
      const Best2& b = best[a];
      if (b.index < 0 || b.d1 > max_d) continue;
      if (std::isfinite(b.d2) && !(b.d1 < ratio_d * b.d2)) continue;
      matches.emplace_back(q_rows[a], b.index);
    }
    ++i;
    ++j;
  }
  // One query per train row: keep the closest.
  std::vector<double> dist(matches.size());
  for (size_t m = 0; m < matches.size(); ++m)
    dist[m] = DescriptorDistance(query.type(), query.row(matches[m].first), train.row(matches[m].second));
  std::vector<size_t> order(matches.size());
  for (size_t m = 0; m < order.size(); ++m) order[m] = m;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return matches[a].second < matches[b].second ||
           (matches[a].second == matches[b].second && (dist[a] < dist[b] || (dist[a] == dist[b] && a < b)));
  });
  std::vector<std::pair<int, int>> unique;
  for (size_t m = 0; m < order.size(); ++m)
    if (m == 0 || matches[order[m]].second != matches[order[m - 1]].second) unique.push_back(matches[order[m]]);
  std::sort(unique.begin(), unique.end());
  return unique;
}

LoopDetector::LoopDetector(std::shared_ptr<const Vocabulary> vocabulary, const StereoRig& rig,
                           const LoopDetectorOptions& options)
    : vocabulary_(vocabulary), rig_(rig), options_(options), db_(vocabulary, options.database) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("LoopDetectorOptions: " + error);
  // Verification matches through the direct index.
  options_.database.use_direct_index = true;
}

LoopResult LoopDetector::Process(const LoopFrame& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!frame.bearings.empty() && frame.bearings.size() != frame.descriptors.size())
    throw std::invalid_argument("LoopFrame: bearings and descriptors differ in count");
  Stored s;
  s.frame_id = frame.frame_id;
  s.descriptors = frame.descriptors;
  s.bearings = frame.bearings;
  s.points_c = frame.points_c;
  s.stereo_z = frame.stereo_z;
  vocabulary_->Transform(frame.descriptors, &s.bow, &s.direct, options_.database.direct_index_level);

  LoopResult r;
  r.query_entry = static_cast<uint32_t>(frames_.size());
  const int64_t window_end = int64_t(frames_.size()) - options_.exclude_recent;  // entries < this
  std::vector<Island> islands;
  if (window_end <= 0) {
    r.status = LoopStatus::kDatabaseTooSmall;
  } else if (frames_.empty() ||
             (r.normaliser = L1Score(s.bow, frames_.back().bow)) < options_.min_normaliser) {
    r.status = LoopStatus::kNoPrevious;
  } else {
    std::vector<QueryResult> results = db_.Query(s.bow, options_.max_results, window_end);
    results.erase(std::remove_if(results.begin(), results.end(),
                                 [&](const QueryResult& q) {
                                   return q.score / r.normaliser < options_.min_normalised_score;
                                 }),
                  results.end());
    if (results.empty()) {
      r.status = LoopStatus::kNoCandidate;
    } else {
      // Islands: runs of entries no more than island_gap apart (DBoW2 eq. 8).
      std::sort(results.begin(), results.end(),
                [](const QueryResult& a, const QueryResult& b) { return a.entry < b.entry; });
      struct Scored { Island island; double sum; QueryResult best; int count; };
      std::vector<Scored> scored;
      for (const QueryResult& q : results) {
        if (scored.empty() || q.entry > scored.back().island.last + uint32_t(options_.island_gap)) {
          scored.push_back({{q.entry, q.entry, 1}, 0.0, q, 0});
        }
        Scored& cur = scored.back();
        cur.island.last = q.entry;
        cur.sum += q.score;
        ++cur.count;
        if (q.score > cur.best.score) cur.best = q;
      }
      // Temporal consistency: an island continues a previous one that it
      // overlaps, widened by the gap.
      for (Scored& sc : scored) {
        int best = 0;
        for (const Island& p : previous_islands_) {
          const int64_t gap = options_.island_gap;
          if (int64_t(sc.island.first) <= int64_t(p.last) + gap && int64_t(p.first) <= int64_t(sc.island.last) + gap)
            best = std::max(best, p.consistent);
        }
        sc.island.consistent = best + 1;
        islands.push_back(sc.island);
      }
      const Scored* top = &scored.front();
      for (const Scored& sc : scored)
        if (sc.sum > top->sum) top = &sc;
      r.match_entry = top->best.entry;
      r.match_frame = frames_[top->best.entry].frame_id;
      r.score = top->best.score;
      r.normalised_score = top->best.score / r.normaliser;
      r.island_size = top->count;
      r.consistent_frames = top->island.consistent;
      r.query_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (r.consistent_frames < options_.min_consistent_frames) {
        r.status = LoopStatus::kNotConsistent;
      } else if (!options_.geometric_check) {
        r.status = LoopStatus::kDetected;
      } else {
        const auto t1 = std::chrono::steady_clock::now();
        r.status = Verify(s, frames_[top->best.entry], &r) ? LoopStatus::kDetected : LoopStatus::kGeometryFailed;
        r.verify_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
      }
    }
  }
  if (r.query_ms == 0)
    r.query_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  previous_islands_ = std::move(islands);
  db_.Add(s.bow, &s.direct);
  frames_.push_back(std::move(s));
  return r;
}

bool LoopDetector::Verify(const Stored& q, const Stored& m, LoopResult* r) const {
  const double max_d = q.descriptors.type() == DescriptorType::kBinary256 ? options_.max_hamming : options_.max_l2;
  const auto matches = MatchByNode(q.descriptors, q.direct, m.descriptors, m.direct, max_d, options_.ratio);
  r->matches = static_cast<int>(matches.size());
  if (int(matches.size()) < options_.min_inliers || q.bearings.empty() || m.bearings.empty()) return false;

  // Stereo when enough matched features have 3D points in both frames.
  std::vector<Eigen::Vector3d> p1, p2, z2;
  std::vector<int> stereo_index;
  const bool have_stereo = !q.points_c.empty() && !m.points_c.empty() && !q.stereo_z.empty();
  if (have_stereo && rig_.baseline > 0) {
    for (size_t i = 0; i < matches.size(); ++i) {
      const Eigen::Vector3d& a = m.points_c[matches[i].second];
      const Eigen::Vector3d& b = q.points_c[matches[i].first];
      if (!a.allFinite() || !b.allFinite() || !q.stereo_z[matches[i].first].allFinite()) continue;
      p1.push_back(a);
      p2.push_back(b);
      z2.push_back(q.stereo_z[matches[i].first]);
      stereo_index.push_back(static_cast<int>(i));
    }
  }
  std::vector<int> inliers;
  if (int(p1.size()) >= options_.min_inliers) {
    const StereoThreePointEstimator estimator(&p1, &p2, &z2, rig_);
    const auto result = RunRansac(estimator, options_.ransac);
    if (!result.report.success) return false;
    r->stereo = true;
    r->T_match_query = result.best().model;
    for (int i : result.best().inliers) inliers.push_back(stereo_index[i]);
  } else {
    std::vector<Eigen::Vector3d> f1, f2;
    for (const auto& mt : matches) {
      f1.push_back(m.bearings[mt.second]);
      f2.push_back(q.bearings[mt.first]);
    }
    const FivePointEstimator estimator(&f1, &f2, rig_.left.fx);
    const auto result = RunRansac(estimator, options_.ransac);
    if (!result.report.success) return false;
    r->R_match_query = result.best().model.R_1_2;
    r->t_match_query = result.best().model.t_1_2;
    inliers = result.best().inliers;
  }
  r->inliers = static_cast<int>(inliers.size());
  for (int i : inliers) r->inlier_pairs.push_back(matches[i]);
  return r->inliers >= options_.min_inliers &&
         r->inliers >= options_.min_inlier_ratio * double(matches.size());
}

}  // namespace rsslam
