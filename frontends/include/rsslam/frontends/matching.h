// Descriptor matching through FLANN (issue 6, item 2), kept behind our own
// small interface (STYLE.md rule 12): an LSH index for binary descriptors
// (Hamming), a KD-tree forest for float descriptors (L2), or an exact linear
// scan (FLANN's for float rows, ours for binary rows: core/hamming.h);
// k-nearest-neighbour search and Lowe's ratio test.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/frontends/features.h"

namespace rsslam {

// One correspondence: row `query` of the query descriptors with row `train`
// of the indexed descriptors. Distances: Hamming bits or L2.
struct Match {
  int query = -1;
  int train = -1;
  float distance = 0;
  float second_distance = -1;  // next-best train distance, -1 when there was none
};

struct Neighbor {
  int index = -1;
  float distance = 0;
};

enum class IndexType { kAuto, kLsh, kKdTree, kLinear };
const char* ToString(IndexType type);  // "auto", "lsh", "kd_tree", "linear"
IndexType IndexTypeFromString(const std::string& name);

struct IndexOptions {
  // kAuto: exact linear scan for binary descriptors (deterministic: FLANN's
  // LSH is seeded from std::random_device; and faster at frontend sizes),
  // KD-tree forest for float ones.
  IndexType type = IndexType::kAuto;
  // LSH (Muja & Lowe 2014): hash tables, key bits, multi-probe level.
  int lsh_tables = 10, lsh_key_size = 16, lsh_multi_probe = 2;
  int kdtree_trees = 4;
  int checks = 64;  // leaves visited per query (KD-tree); FLANN's precision knob

  bool IsValid(std::string* error) const;
};

// Nearest-neighbour index over one descriptor matrix. The descriptors are
// copied, so the caller's matrix may change afterwards.
class DescriptorIndex {
 public:
  virtual ~DescriptorIndex() = default;
  // Throws std::invalid_argument for a descriptor type that does not fit
  // `kind` (binary needs CV_8U, float CV_32F) or invalid options.
  static std::unique_ptr<DescriptorIndex> Create(const cv::Mat& descriptors, DescriptorKind kind,
                                                 const IndexOptions& options = {});
  virtual int size() const = 0;
  // Up to k neighbours of each query row, nearest first (fewer when the
  // index is small, or LSH found fewer).
  virtual std::vector<std::vector<Neighbor>> KnnSearch(const cv::Mat& queries, int k) const = 0;
};

// The k nearest `train` rows of every query row, and for every train row its
// nearest query row (-1 when none) in *reverse_best: a tracker's match and
// its bijective cross-check. With binary descriptors and the exact linear
// scan both come from one pass over the distances, the same answers as two
// DescriptorIndex searches (ties: the lower index); otherwise it makes the
// two indexes.
std::vector<std::vector<Neighbor>> KnnSearchWithReverseBest(const cv::Mat& train,
                                                            const cv::Mat& queries,
                                                            DescriptorKind kind,
                                                            const IndexOptions& options, int k,
                                                            std::vector<int>* reverse_best);

struct MatcherOptions {
  IndexOptions index;
  // Lowe's ratio test: keep when best < ratio * second best; 1 disables it.
  double ratio = 0.8;
  // Absolute limits on the best distance; <= 0 disables them. Binary:
  // Hamming bits of 256 (ORB); float: L2 (SIFT descriptors are ~512-normed).
  double max_binary_distance = 64;
  double max_float_distance = 0;

  bool IsValid(std::string* error) const;
};

// Matches from k >= 2 nearest neighbours per query: the ratio test and the
// distance limit applied to the best one.
std::vector<Match> RatioTest(const std::vector<std::vector<Neighbor>>& knn, DescriptorKind kind,
                             const MatcherOptions& options);

// Best train match of every query row that passes the ratio test and the
// distance limit; query order. Empty when either side is empty.
std::vector<Match> MatchDescriptors(const cv::Mat& query, const DescriptorIndex& train,
                                    const MatcherOptions& options);
std::vector<Match> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                    DescriptorKind kind, const MatcherOptions& options);

// Exact descriptor distance between two rows (Hamming or L2).
float DescriptorDistance(const cv::Mat& a, const cv::Mat& b, DescriptorKind kind);

}  // namespace rsslam
