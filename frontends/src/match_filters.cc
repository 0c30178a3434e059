#include "rsslam/frontends/match_filters.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace rsslam {

bool MatchFilterOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(intersection_margin_px >= 0)) return fail("filters.intersection_margin_px must be >= 0");
  if (!(directionality_k_sigma > 0)) return fail("filters.directionality_k_sigma must be > 0");
  if (directionality_max_iterations <= 0)
    return fail("filters.directionality_max_iterations must be positive");
  if (!(directionality_min_flow_px >= 0))
    return fail("filters.directionality_min_flow_px must be >= 0");
  if (directionality_min_matches < 2) return fail("filters.directionality_min_matches must be >= 2");
  if (!(directionality_min_sigma_deg >= 0))
    return fail("filters.directionality_min_sigma_deg must be >= 0");
  if (!(dispersion_min_px >= 0)) return fail("filters.dispersion_min_px must be >= 0");
  return true;
}

const FilterCount* MatchFilterReport::Find(const std::string& name) const {
  for (const auto& s : stages) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

namespace {

void RequireGeometry(const MatchGeometry& g, const char* filter) {
  if (!g.query_points || !g.train_points)
    throw std::invalid_argument(std::string(filter) + " filter needs the keypoint positions");
}

cv::Point2f Flow(const Match& m, const MatchGeometry& g) {
  return (*g.train_points)[m.train] - (*g.query_points)[m.query];
}

bool Inside(const cv::Point2f& p, cv::Size size, double margin) {
  return p.x >= -margin && p.y >= -margin && p.x <= size.width - 1 + margin &&
         p.y <= size.height - 1 + margin;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

double WrapAngle(double a) {
  while (a > M_PI) a -= 2 * M_PI;
  while (a < -M_PI) a += 2 * M_PI;
  return a;
}

}  // namespace

std::vector<Match> FilterIntersection(const std::vector<Match>& matches, const MatchGeometry& g,
                                      double margin_px) {
  RequireGeometry(g, "intersection");
  if (matches.empty()) return {};
  std::vector<double> dx, dy;
  dx.reserve(matches.size());
  dy.reserve(matches.size());
  for (const auto& m : matches) {
    const cv::Point2f f = Flow(m, g);
    dx.push_back(f.x);
    dy.push_back(f.y);
  }
  // The median flow is the shift of the common field of view; it is robust
  // to the outliers the filter is meant to find.
  const cv::Point2f shift(static_cast<float>(Median(dx)), static_cast<float>(Median(dy)));
  std::vector<Match> out;
  out.reserve(matches.size());
  for (const auto& m : matches) {
    const cv::Point2f q = (*g.query_points)[m.query], t = (*g.train_points)[m.train];
    if (Inside(q + shift, g.train_size, margin_px) && Inside(t - shift, g.query_size, margin_px))
      out.push_back(m);
  }
  return out;
}

std::vector<Match> FilterUnicity(const std::vector<Match>& matches) {
  std::unordered_map<int, size_t> best;  // train -> index into matches
  for (size_t i = 0; i < matches.size(); ++i) {
    auto [it, inserted] = best.emplace(matches[i].train, i);
    if (!inserted) {
      const Match& cur = matches[it->second];
      if (matches[i].distance < cur.distance ||
          (matches[i].distance == cur.distance && matches[i].query < cur.query))
        it->second = i;
    }
  }
  std::vector<Match> out;
  out.reserve(best.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    if (best.at(matches[i].train) == i) out.push_back(matches[i]);
  }
  return out;
}

std::vector<Match> FilterBijective(const std::vector<Match>& matches,
                                   const std::vector<int>& reverse_best) {
  std::vector<Match> out;
  out.reserve(matches.size());
  for (const auto& m : matches) {
    if (m.train >= 0 && m.train < static_cast<int>(reverse_best.size()) &&
        reverse_best[m.train] == m.query)
      out.push_back(m);
  }
  return out;
}

std::vector<Match> FilterDirectionality(const std::vector<Match>& matches, const MatchGeometry& g,
                                        const MatchFilterOptions& o) {
  RequireGeometry(g, "directionality");
  std::vector<char> keep(matches.size(), 1);
  std::vector<double> angle(matches.size(), 0);
  std::vector<char> has_angle(matches.size(), 0);
  for (size_t i = 0; i < matches.size(); ++i) {
    const cv::Point2f f = Flow(matches[i], g);
    if (std::hypot(f.x, f.y) >= o.directionality_min_flow_px) {
      has_angle[i] = 1;
      angle[i] = std::atan2(f.y, f.x);
    }
  }
  const double min_sigma = o.directionality_min_sigma_deg * M_PI / 180.0;
  for (int iter = 0; iter < o.directionality_max_iterations; ++iter) {
    // Circular mean and standard deviation sqrt(-2 ln R) (Mardia & Jupp
    // 2000, sec. 2.3.4), over the matches still kept.
    double s = 0, c = 0;
    int n = 0;
    for (size_t i = 0; i < matches.size(); ++i) {
      if (!keep[i] || !has_angle[i]) continue;
      s += std::sin(angle[i]);
      c += std::cos(angle[i]);
      ++n;
    }
    if (n < o.directionality_min_matches) break;
    const double R = std::hypot(s, c) / n;
    if (R <= 1e-12) break;  // no dominant direction: nothing is an outlier
    const double mean = std::atan2(s, c);
    const double sigma = std::max(std::sqrt(std::max(0.0, -2.0 * std::log(R))), min_sigma);
    const double limit = o.directionality_k_sigma * sigma;
    if (limit >= M_PI) break;  // the whole circle is within k sigma
    int rejected = 0;
    for (size_t i = 0; i < matches.size(); ++i) {
      if (keep[i] && has_angle[i] && std::abs(WrapAngle(angle[i] - mean)) > limit) {
        keep[i] = 0;
        ++rejected;
      }
    }
    if (rejected == 0) break;
  }
  std::vector<Match> out;
  out.reserve(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    if (keep[i]) out.push_back(matches[i]);
  }
  return out;
}

namespace {

// Grid hash of accepted points with cell size r: a point's neighbours within
// r are in its own or the 8 surrounding cells.
class PointGrid {
 public:
  explicit PointGrid(double r) : r_(std::max(r, 1e-6)) {}
  bool HasNeighbour(const cv::Point2f& p, double r) const {
    const long cx = Cell(p.x), cy = Cell(p.y);
    for (long y = cy - 1; y <= cy + 1; ++y) {
      for (long x = cx - 1; x <= cx + 1; ++x) {
        auto it = cells_.find(Key(x, y));
        if (it == cells_.end()) continue;
        for (const auto& q : it->second) {
          const double dx = q.x - p.x, dy = q.y - p.y;
          if (dx * dx + dy * dy < r * r) return true;
        }
      }
    }
    return false;
  }
  void Add(const cv::Point2f& p) { cells_[Key(Cell(p.x), Cell(p.y))].push_back(p); }

 private:
  long Cell(float v) const { return static_cast<long>(std::floor(v / r_)); }
  static long long Key(long x, long y) { return (static_cast<long long>(x) << 32) ^ (y & 0xffffffffLL); }
  double r_;
  std::unordered_map<long long, std::vector<cv::Point2f>> cells_;
};

}  // namespace

std::vector<Match> FilterDispersion(const std::vector<Match>& matches, const MatchGeometry& g,
                                    double min_px) {
  RequireGeometry(g, "dispersion");
  if (min_px <= 0) return matches;
  std::vector<size_t> order(matches.size());
  std::iota(order.begin(), order.end(), 0);
  // Best descriptor distance first, so of two close matches the better stays.
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return matches[a].distance < matches[b].distance;
  });
  PointGrid query_grid(min_px), train_grid(min_px);
  std::vector<char> keep(matches.size(), 0);
  for (size_t i : order) {
    const cv::Point2f q = (*g.query_points)[matches[i].query];
    const cv::Point2f t = (*g.train_points)[matches[i].train];
    if (query_grid.HasNeighbour(q, min_px) || train_grid.HasNeighbour(t, min_px)) continue;
    keep[i] = 1;
    query_grid.Add(q);
    train_grid.Add(t);
  }
  std::vector<Match> out;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (keep[i]) out.push_back(matches[i]);
  }
  return out;
}

std::vector<int> ReverseBestMatches(const cv::Mat& train, const DescriptorIndex& query_index) {
  std::vector<int> best(train.rows, -1);
  const auto knn = query_index.KnnSearch(train, 1);
  for (int t = 0; t < train.rows; ++t) {
    if (!knn[t].empty()) best[t] = knn[t][0].index;
  }
  return best;
}

MatchFilterReport ApplyMatchFilters(const MatchFilterOptions& o, const MatchGeometry& g,
                                    const std::vector<int>* reverse_best,
                                    std::vector<Match>* matches, MatchFilterReport report) {
  auto stage = [&](const char* name, auto&& filter) {
    const int in = static_cast<int>(matches->size());
    *matches = filter(*matches);
    report.stages.push_back({name, in, static_cast<int>(matches->size())});
  };
  if (o.intersection)
    stage("intersection", [&](const auto& m) { return FilterIntersection(m, g, o.intersection_margin_px); });
  if (o.unicity) stage("unicity", [&](const auto& m) { return FilterUnicity(m); });
  if (o.bijective) {
    if (!reverse_best) throw std::invalid_argument("bijective filter needs the reverse matches");
    stage("bijective", [&](const auto& m) { return FilterBijective(m, *reverse_best); });
  }
  if (o.directionality)
    stage("directionality", [&](const auto& m) { return FilterDirectionality(m, g, o); });
  if (o.dispersion)
    stage("dispersion", [&](const auto& m) { return FilterDispersion(m, g, o.dispersion_min_px); });
  return report;
}

}  // namespace rsslam
