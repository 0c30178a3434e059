#include "rsslam/frontends/tracker.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "frontend_util.h"

namespace rsslam {
namespace {
constexpr double kSameSpotPx = 3.0;  // keypoints closer than this are one image spot
}  // namespace

bool ReassociationOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(search_radius_px > 0)) return fail("reassociation.search_radius_px must be > 0");
  if (!(max_binary_distance > 0)) return fail("reassociation.max_binary_distance must be > 0");
  if (!(max_float_distance > 0)) return fail("reassociation.max_float_distance must be > 0");
  if (!(ratio > 0 && ratio <= 1)) return fail("reassociation.ratio must be in (0, 1]");
  return true;
}

bool TrackerOptions::IsValid(std::string* error) const {
  if (!matcher.IsValid(error) || !filters.IsValid(error) || !reassociation.IsValid(error))
    return false;
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (max_missed_frames < 0) return fail("tracker.max_missed_frames must be >= 0");
  if (lost_memory_frames < 0) return fail("tracker.lost_memory_frames must be >= 0");
  return true;
}

Tracker::Tracker(const TrackerOptions& options, DescriptorKind kind)
    : options_(options), kind_(kind) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
}

void Tracker::Forget() {
  // Tracks unseen for longer than max_missed_frames leave the matchable set
  // and go to the memory of lost tracks; the memory forgets old ones.
  std::vector<TrackState> still;
  still.reserve(active_.size());
  for (auto& t : active_) {
    if (frame_ - t.last_frame <= options_.max_missed_frames + 1) still.push_back(std::move(t));
    else if (options_.lost_memory_frames > 0) memory_[t.id] = std::move(t);
  }
  active_ = std::move(still);
  for (auto it = memory_.begin(); it != memory_.end();) {
    if (frame_ - it->second.last_frame > options_.lost_memory_frames) it = memory_.erase(it);
    else ++it;
  }
}

TrackingResult Tracker::Track(const std::vector<cv::KeyPoint>& keypoints,
                              const cv::Mat& descriptors, cv::Size image_size) {
  if (static_cast<int>(keypoints.size()) != descriptors.rows)
    throw std::invalid_argument("tracker: keypoints and descriptor rows differ in number");
  frontend_internal::Stopwatch watch;
  Forget();
  TrackingResult r;
  const int n = static_cast<int>(keypoints.size());
  r.track_ids.assign(n, -1);
  r.is_new.assign(n, 1);
  r.active_tracks = static_cast<int>(active_.size());

  std::vector<Match> matches;
  if (n > 0 && !active_.empty()) {
    cv::Mat train(static_cast<int>(active_.size()), descriptors.cols, descriptors.type());
    std::vector<cv::Point2f> train_uv(active_.size());
    for (size_t i = 0; i < active_.size(); ++i) {
      active_[i].descriptor.copyTo(train.row(static_cast<int>(i)));
      train_uv[i] = active_[i].uv;
    }
    std::vector<cv::Point2f> query_uv(n);
    for (int i = 0; i < n; ++i) query_uv[i] = keypoints[i].pt;

    // The bijective filter's backward search comes with the forward one.
    std::vector<int> reverse_best;
    std::vector<std::vector<Neighbor>> knn;
    if (options_.filters.bijective) {
      knn = KnnSearchWithReverseBest(train, descriptors, kind_, options_.matcher.index, 4,
                                     &reverse_best);
    } else {
      knn = DescriptorIndex::Create(train, kind_, options_.matcher.index)->KnnSearch(descriptors, 4);
    }
    // A runner-up at the best's position (the same corner detected at
    // another ORB octave) is no ambiguity: the ratio test compares with the
    // best neighbour elsewhere.
    for (auto& nn : knn) {
      if (nn.size() < 2) continue;
      const cv::Point2f best = train_uv[nn[0].index];
      std::vector<Neighbor> kept = {nn[0]};
      for (size_t j = 1; j < nn.size(); ++j) {
        const cv::Point2f d = train_uv[nn[j].index] - best;
        if (d.x * d.x + d.y * d.y > kSameSpotPx * kSameSpotPx) kept.push_back(nn[j]);
      }
      nn = std::move(kept);
    }
    // The ratio stage counts, as input, the queries that had any neighbour.
    int with_neighbour = 0;
    for (const auto& nn : knn) with_neighbour += nn.empty() ? 0 : 1;
    matches = RatioTest(knn, kind_, options_.matcher);
    r.match_ms = watch.ElapsedMs();
    watch.Restart();

    MatchFilterReport report;
    report.stages.push_back({"ratio", with_neighbour, static_cast<int>(matches.size())});
    const MatchGeometry g{&query_uv, &train_uv, image_size, image_size};
    r.filters = ApplyMatchFilters(options_.filters, g, &reverse_best, &matches, std::move(report));
    if (options_.max_flow_px > 0) {
      const int in = static_cast<int>(matches.size());
      matches.erase(std::remove_if(matches.begin(), matches.end(),
                                   [&](const Match& m) {
                                     const cv::Point2f f = query_uv[m.query] - train_uv[m.train];
                                     return std::hypot(f.x, f.y) > options_.max_flow_px;
                                   }),
                    matches.end());
      r.filters.stages.push_back({"max_flow", in, static_cast<int>(matches.size())});
    }
    r.filter_ms = watch.ElapsedMs();
  } else {
    r.match_ms = watch.ElapsedMs();
  }

  for (const auto& m : matches) {
    TrackState& t = active_[m.train];
    r.track_ids[m.query] = t.id;
    r.is_new[m.query] = 0;
    descriptors.row(m.query).copyTo(t.descriptor);
    t.uv = keypoints[m.query].pt;
    t.last_frame = frame_;
    ++lengths_[t.id];
    ++r.matched;
  }
  for (int i = 0; i < n; ++i) {
    if (!r.is_new[i]) continue;
    TrackState t;
    t.id = next_id_++;
    descriptors.row(i).copyTo(t.descriptor);
    t.uv = keypoints[i].pt;
    t.last_frame = frame_;
    r.track_ids[i] = t.id;
    active_.push_back(std::move(t));
    lengths_.push_back(1);
    ++r.new_tracks;
  }
  last_keypoints_ = keypoints;
  last_descriptors_ = descriptors.clone();
  last_ids_ = r.track_ids;
  last_is_new_ = r.is_new;
  ++frame_;
  return r;
}

std::vector<Reassociation> Tracker::Reassociate(const std::vector<LostLandmark>& lost) {
  std::vector<Reassociation> out;
  if (lost.empty() || last_keypoints_.empty()) return out;
  const int last_frame = frame_ - 1;
  const auto& ro = options_.reassociation;
  const double max_d =
      kind_ == DescriptorKind::kBinary ? ro.max_binary_distance : ro.max_float_distance;
  std::unordered_map<int64_t, int> seen_now;  // track id -> feature of the last frame
  for (size_t i = 0; i < last_ids_.size(); ++i) seen_now[last_ids_[i]] = static_cast<int>(i);

  struct Candidate {
    size_t lost;
    int feature;
    float distance;
  };
  std::vector<Candidate> candidates;
  for (size_t l = 0; l < lost.size(); ++l) {
    const LostLandmark& q = lost[l];
    if (seen_now.count(q.track_id)) continue;  // not lost: tracked in the last frame
    cv::Mat descriptor = q.descriptor;
    if (descriptor.empty()) {
      auto it = memory_.find(q.track_id);
      if (it != memory_.end()) {
        descriptor = it->second.descriptor;
      } else {
        for (const auto& t : active_) {
          if (t.id == q.track_id) descriptor = t.descriptor;
        }
      }
    }
    if (descriptor.empty()) continue;  // unknown track, no descriptor given
    if (descriptor.cols != last_descriptors_.cols || descriptor.type() != last_descriptors_.type())
      throw std::invalid_argument("reassociation descriptor differs in width or type");
    const double radius = q.search_radius_px > 0 ? q.search_radius_px : ro.search_radius_px;
    float best = -1, second = -1;
    int best_i = -1;
    for (size_t i = 0; i < last_keypoints_.size(); ++i) {
      const double dx = last_keypoints_[i].pt.x - q.predicted_uv.x();
      const double dy = last_keypoints_[i].pt.y - q.predicted_uv.y();
      if (dx * dx + dy * dy > radius * radius) continue;
      const float d = DescriptorDistance(descriptor, last_descriptors_.row(static_cast<int>(i)), kind_);
      if (best < 0 || d < best) {
        second = best;
        best = d;
        best_i = static_cast<int>(i);
      } else if (second < 0 || d < second) {
        second = d;
      }
    }
    if (best_i < 0 || best > max_d) continue;
    if (second >= 0 && !(best < ro.ratio * second)) continue;  // ambiguous in the window
    if (!last_is_new_[best_i]) continue;  // the feature continues another track
    candidates.push_back({l, best_i, best});
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.distance < b.distance; });
  std::vector<char> feature_taken(last_keypoints_.size(), 0);
  for (const auto& c : candidates) {
    if (feature_taken[c.feature]) continue;
    feature_taken[c.feature] = 1;
    const int64_t landmark_id = lost[c.lost].track_id;
    const int64_t replaced = last_ids_[c.feature];
    // The feature's newborn track becomes the landmark's track; an older
    // matchable entry of the landmark's id (missed a frame or two) goes.
    active_.erase(std::remove_if(active_.begin(), active_.end(),
                                 [&](const TrackState& t) {
                                   return t.id == landmark_id && t.last_frame < last_frame;
                                 }),
                  active_.end());
    for (auto& t : active_) {
      if (t.id == replaced) t.id = landmark_id;
    }
    memory_.erase(landmark_id);
    if (replaced >= 0 && replaced < static_cast<int64_t>(lengths_.size())) --lengths_[replaced];
    if (landmark_id >= 0 && landmark_id < static_cast<int64_t>(lengths_.size()))
      ++lengths_[landmark_id];
    last_ids_[c.feature] = landmark_id;
    last_is_new_[c.feature] = 0;
    out.push_back({landmark_id, c.feature, replaced, c.distance});
  }
  return out;
}

TrackLengthStats Tracker::LengthStats() const {
  TrackLengthStats s;
  std::vector<int> lengths;
  for (int l : lengths_) {
    if (l > 0) lengths.push_back(l);
  }
  s.tracks = static_cast<int>(lengths.size());
  if (lengths.empty()) return s;
  double sum = 0, sum_matched = 0;
  int matched = 0;
  for (int l : lengths) {
    sum += l;
    if (l >= 2) {
      sum_matched += l;
      ++matched;
    }
    s.max_length = std::max(s.max_length, l);
  }
  s.mean_length = sum / lengths.size();
  s.mean_length_matched = matched ? sum_matched / matched : 0;
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  s.median_length = lengths[lengths.size() / 2];
  return s;
}

}  // namespace rsslam
