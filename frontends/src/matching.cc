#include "rsslam/frontends/matching.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <stdexcept>

#include <flann/flann.hpp>
#include <opencv2/core.hpp>

#include "rsslam/core/hamming.h"
#include "rsslam/frontends/match_filters.h"  // ReverseBestMatches

namespace rsslam {

const char* ToString(IndexType type) {
  switch (type) {
    case IndexType::kAuto: return "auto";
    case IndexType::kLsh: return "lsh";
    case IndexType::kKdTree: return "kd_tree";
    case IndexType::kLinear: return "linear";
  }
  return "unknown";
}

IndexType IndexTypeFromString(const std::string& name) {
  for (IndexType t : {IndexType::kAuto, IndexType::kLsh, IndexType::kKdTree, IndexType::kLinear}) {
    if (name == ToString(t)) return t;
  }
  throw std::invalid_argument("unknown index type '" + name +
                              "' (known: auto, lsh, kd_tree, linear)");
}

bool IndexOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (lsh_tables <= 0) return fail("index.lsh_tables must be positive");
  if (lsh_key_size <= 0 || lsh_key_size > 32) return fail("index.lsh_key_size must be in 1..32");
  if (lsh_multi_probe < 0) return fail("index.lsh_multi_probe must be >= 0");
  if (kdtree_trees <= 0) return fail("index.kdtree_trees must be positive");
  if (checks <= 0) return fail("index.checks must be positive");
  return true;
}

bool MatcherOptions::IsValid(std::string* error) const {
  if (!index.IsValid(error)) return false;
  if (!(ratio > 0 && ratio <= 1)) {
    if (error) *error = "matcher.ratio must be in (0, 1]";
    return false;
  }
  return true;
}

namespace {

// FLANN index over a private copy of the descriptors (FLANN keeps pointers
// into the data it indexes).
template <typename Distance>
class FlannIndex : public DescriptorIndex {
 public:
  using Element = typename Distance::ElementType;

  FlannIndex(const cv::Mat& descriptors, const flann::IndexParams& params, int checks)
      : data_(descriptors.clone()), checks_(checks) {
    if (data_.rows > 0) {
      flann::Matrix<Element> m(data_.ptr<Element>(), data_.rows, data_.cols);
      index_ = std::make_unique<flann::Index<Distance>>(m, params);
      index_->buildIndex();
    }
  }

  int size() const override { return data_.rows; }

  std::vector<std::vector<Neighbor>> KnnSearch(const cv::Mat& queries, int k) const override {
    std::vector<std::vector<Neighbor>> out(queries.rows);
    if (!index_ || queries.rows == 0 || k <= 0) return out;
    if (queries.cols != data_.cols || queries.type() != data_.type())
      throw std::invalid_argument("query descriptors differ in width or type from the index");
    cv::Mat q = queries.isContinuous() ? queries : queries.clone();
    flann::Matrix<Element> qm(const_cast<Element*>(q.ptr<Element>()), q.rows, q.cols);
    std::vector<std::vector<size_t>> indices;
    std::vector<std::vector<typename Distance::ResultType>> dists;
    flann::SearchParams params(checks_);
    params.cores = 1;  // deterministic and no oversubscription of the 2 cores
    // FLANN's LSH reports a point once per hash table that holds it unless
    // the unique (heap) result set is used.
    params.use_heap = flann::FLANN_True;
    index_->knnSearch(qm, indices, dists, std::min(k, data_.rows), params);
    for (int i = 0; i < queries.rows; ++i) {
      for (size_t j = 0; j < indices[i].size(); ++j) {
        const int index = static_cast<int>(indices[i][j]);
        bool duplicate = false;
        for (const auto& n : out[i]) duplicate |= n.index == index;
        if (duplicate) continue;
        float d = static_cast<float>(dists[i][j]);
        // FLANN's L2 returns squared distances.
        if constexpr (std::is_same_v<Distance, flann::L2<float>>) d = std::sqrt(d);
        out[i].push_back({index, d});
      }
    }
    return out;
  }

 private:
  cv::Mat data_;
  int checks_;
  std::unique_ptr<flann::Index<Distance>> index_;
};

// Exact k nearest neighbours of binary rows by a linear scan with the
// kernels of core/hamming.h (popcnt or AVX-512, chosen at run time). FLANN's linear index computes the same
// distances with a bit-twiddling popcount (a generic x86-64 build has no popcnt
// instruction) and was a quarter of a KITTI run's time. Ties: lower index first.
class BinaryLinearIndex : public DescriptorIndex {
 public:
  explicit BinaryLinearIndex(const cv::Mat& descriptors)
      : rows_(descriptors.rows), bytes_(descriptors.cols), words_((descriptors.cols + 7) / 8) {
    data_.assign(size_t(rows_) * words_, 0);
    for (int i = 0; i < rows_; ++i)
      std::memcpy(data_.data() + size_t(i) * words_, descriptors.ptr(i), bytes_);
  }

  int size() const override { return rows_; }

  std::vector<std::vector<Neighbor>> KnnSearch(const cv::Mat& queries, int k) const override {
    return Search(queries, k, nullptr);
  }

  // KnnSearch, and with `reverse_best` the nearest query of every indexed
  // row from the same distances (ties: the lower query index, as a
  // KnnSearch(rows, 1) on an index of the queries finds).
  std::vector<std::vector<Neighbor>> Search(const cv::Mat& queries, int k,
                                            std::vector<int>* reverse_best) const {
    std::vector<std::vector<Neighbor>> out(queries.rows);
    std::vector<uint32_t> reverse_distance;
    if (reverse_best) {
      reverse_best->assign(rows_, -1);
      reverse_distance.assign(rows_, std::numeric_limits<uint32_t>::max());
    }
    if (rows_ == 0 || queries.rows == 0 || k <= 0) return out;
    if (queries.cols != bytes_ || queries.type() != CV_8UC1)
      throw std::invalid_argument("query descriptors differ in width or type from the index");
    k = std::min(k, rows_);
    std::vector<uint64_t> q(words_);
    std::vector<uint32_t> d(rows_);
    std::vector<std::pair<uint32_t, int>> best;  // (distance, row), nearest first
    for (int i = 0; i < queries.rows; ++i) {
      std::fill(q.begin(), q.end(), 0);
      std::memcpy(q.data(), queries.ptr(i), bytes_);
      static_assert(std::is_same_v<int, int32_t>, "reverse_best is passed as int32_t");
      if (reverse_best) {
        HammingDistancesAndNearest(data_.data(), rows_, words_, q.data(), i, d.data(),
                                   reverse_distance.data(), reverse_best->data());
      } else {
        HammingDistances(data_.data(), rows_, words_, q.data(), d.data());
      }
      // Insertion into the k best (k is a handful), in integers. Once k are
      // in, most rows fail the comparison with the k-th: a block of rows is
      // tested at once (a vectorised compare) and entered only when one passes.
      best.clear();
      constexpr int kBlock = 16;
      for (int start = 0; start < rows_; start += kBlock) {
        const int end = std::min(rows_, start + kBlock);
        if (static_cast<int>(best.size()) == k) {
          // As int32 (distances are at most 64 a word): SSE2 compares signed.
          const int32_t kth = static_cast<int32_t>(best.back().first);
          int32_t any = 0;
          for (int j = start; j < end; ++j) any |= static_cast<int32_t>(d[j]) < kth;
          if (!any) continue;
        }
        for (int j = start; j < end; ++j) {
          const uint32_t dj = d[j];
          if (static_cast<int>(best.size()) == k && !(dj < best.back().first)) continue;
          if (static_cast<int>(best.size()) < k) best.emplace_back(dj, j);
          int pos = static_cast<int>(best.size()) - 1;
          while (pos > 0 && dj < best[pos - 1].first) {
            best[pos] = best[pos - 1];
            --pos;
          }
          best[pos] = {dj, j};
        }
      }
      out[i].reserve(best.size());
      for (const auto& [dist, j] : best) out[i].push_back({j, static_cast<float>(dist)});
    }
    return out;
  }

 private:
  int rows_, bytes_, words_;
  std::vector<uint64_t> data_;  // rows padded to whole 64-bit words
};

IndexType ResolvedType(IndexType type, DescriptorKind kind) {
  if (type != IndexType::kAuto) return type;
  return kind == DescriptorKind::kBinary ? IndexType::kLinear : IndexType::kKdTree;
}

}  // namespace

std::vector<std::vector<Neighbor>> KnnSearchWithReverseBest(const cv::Mat& train,
                                                            const cv::Mat& queries,
                                                            DescriptorKind kind,
                                                            const IndexOptions& options, int k,
                                                            std::vector<int>* reverse_best) {
  if (kind == DescriptorKind::kBinary && ResolvedType(options.type, kind) == IndexType::kLinear &&
      train.type() == CV_8UC1) {
    std::string error;
    if (!options.IsValid(&error)) throw std::invalid_argument(error);
    return BinaryLinearIndex(train).Search(queries, k, reverse_best);
  }
  const auto train_index = DescriptorIndex::Create(train, kind, options);
  auto knn = train_index->KnnSearch(queries, k);
  *reverse_best = ReverseBestMatches(train, *DescriptorIndex::Create(queries, kind, options));
  return knn;
}

std::unique_ptr<DescriptorIndex> DescriptorIndex::Create(const cv::Mat& descriptors,
                                                         DescriptorKind kind,
                                                         const IndexOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const IndexType type = ResolvedType(options.type, kind);
  // Binary: an exact linear scan, not LSH. FLANN seeds its LSH tables from
  // std::random_device (lsh_table.h), so runs on images could not be
  // repeated bit for bit; and at a frontend's sizes (hundreds to a few
  // thousand descriptors) the exact scan measured faster (10.6 against
  // 13.0 ms a frame, 500 ORB features, rendered stereo room, with FLANN's
  // own linear index; BinaryLinearIndex above is faster still).
  if (kind == DescriptorKind::kBinary) {
    if (!descriptors.empty() && descriptors.type() != CV_8UC1)
      throw std::invalid_argument("binary descriptors must be CV_8U rows");
    if (type == IndexType::kKdTree)
      throw std::invalid_argument("a KD-tree index needs float descriptors (use lsh or linear)");
    if (type == IndexType::kLsh) {
      return std::make_unique<FlannIndex<flann::Hamming<unsigned char>>>(
          descriptors,
          flann::LshIndexParams(options.lsh_tables, options.lsh_key_size, options.lsh_multi_probe),
          options.checks);
    }
    return std::make_unique<BinaryLinearIndex>(descriptors);
  }
  if (!descriptors.empty() && descriptors.type() != CV_32FC1)
    throw std::invalid_argument("float descriptors must be CV_32F rows");
  if (type == IndexType::kLsh)
    throw std::invalid_argument("an LSH index needs binary descriptors (use kd_tree or linear)");
  if (type == IndexType::kKdTree) {
    return std::make_unique<FlannIndex<flann::L2<float>>>(
        descriptors, flann::KDTreeIndexParams(options.kdtree_trees), options.checks);
  }
  return std::make_unique<FlannIndex<flann::L2<float>>>(descriptors, flann::LinearIndexParams(),
                                                        options.checks);
}

std::vector<Match> RatioTest(const std::vector<std::vector<Neighbor>>& knn, DescriptorKind kind,
                             const MatcherOptions& options) {
  std::vector<Match> matches;
  const double max_d =
      kind == DescriptorKind::kBinary ? options.max_binary_distance : options.max_float_distance;
  for (size_t i = 0; i < knn.size(); ++i) {
    const auto& nn = knn[i];
    if (nn.empty()) continue;
    if (max_d > 0 && nn[0].distance > max_d) continue;
    // Ratio test (Lowe 2004, sec. 7.1); a lone neighbour passes.
    if (options.ratio < 1 && nn.size() > 1 && !(nn[0].distance < options.ratio * nn[1].distance))
      continue;
    matches.push_back({static_cast<int>(i), nn[0].index, nn[0].distance,
                       nn.size() > 1 ? nn[1].distance : -1.f});
  }
  return matches;
}

std::vector<Match> MatchDescriptors(const cv::Mat& query, const DescriptorIndex& train,
                                    const MatcherOptions& options) {
  if (query.rows == 0 || train.size() == 0) return {};
  const DescriptorKind kind = query.type() == CV_8UC1 ? DescriptorKind::kBinary : DescriptorKind::kFloat;
  return RatioTest(train.KnnSearch(query, 2), kind, options);
}

std::vector<Match> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                    DescriptorKind kind, const MatcherOptions& options) {
  const auto index = DescriptorIndex::Create(train, kind, options.index);
  return MatchDescriptors(query, *index, options);
}

float DescriptorDistance(const cv::Mat& a, const cv::Mat& b, DescriptorKind kind) {
  return static_cast<float>(
      cv::norm(a, b, kind == DescriptorKind::kBinary ? cv::NORM_HAMMING : cv::NORM_L2));
}

}  // namespace rsslam
