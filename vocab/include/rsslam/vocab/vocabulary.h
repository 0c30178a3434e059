// Vocabulary tree (Nister & Stewenius, "Scalable Recognition with a
// Vocabulary Tree", CVPR 2006): hierarchical k-means with k-means++ seeding
// (Arthur & Vassilvitskii 2007), branching factor k, depth L; binary
// descriptors cluster under Hamming distance with bitwise-majority centres,
// float descriptors under L2 with mean centres. Words are the leaves, each
// weighted by its inverse document frequency over the training images.
//
// Storage (Save / Load): one little-endian binary file,
//   header (64 bytes): magic "RSSLVOC\0", version, descriptor type, k, L,
//                      weighting, node count, word count, payload bytes,
//                      FNV-1a 64 checksum of the payload;
//   payload: first_child[n] u32, num_children[n] u32, word_of_node[n] i32,
//            node_of_word[w] u32, weight[w] f32, centres[n * row bytes];
//   checksum: FNV-1a 64 of the header bytes before it, then of the payload
//            as 64-bit little-endian words.
// Loading reads the file in one block and copies the arrays (no per-word
// parsing); a bad magic, an unknown version, a truncated file or a checksum
// mismatch is an InputError naming the file and what is wrong.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rsslam/vocab/descriptors.h"

namespace rsslam {

// Word weights. kTfIdf: value = tf * log(N / n_i) (N training images, n_i of
// them containing word i); kTf: value = tf (every weight 1).
enum class WordWeighting { kTfIdf, kTf };
const char* ToString(WordWeighting weighting);  // "tf_idf", "tf"
WordWeighting WordWeightingFromString(const std::string& name);  // throws, listing the names

struct VocabularyOptions {
  int k = 10;                 // branching factor
  int L = 5;                  // depth (levels below the root)
  uint64_t seed = 1;          // k-means++ seeding: same seed, same tree, whatever the threads
  int max_iterations = 15;    // Lloyd iterations per node (stops earlier when stable)
  int num_threads = 2;        // subtrees are clustered in parallel
  WordWeighting weighting = WordWeighting::kTfIdf;
  bool IsValid(std::string* error) const;
};

// Sparse bag-of-words vector, sorted by word id, L1-normalised (values sum
// to 1; empty when no word had a positive weight).
struct BowVector {
  std::vector<uint32_t> words;
  std::vector<float> values;
  size_t size() const { return words.size(); }
};

// Direct index of one image (Galvez-Lopez & Tardos 2012): the features that
// fell under each node of a chosen level, nodes sorted by id. Features of
// node nodes[j] are features[offsets[j] .. offsets[j + 1]).
struct DirectIndex {
  int level = 0;
  std::vector<uint32_t> nodes;
  std::vector<uint32_t> offsets;
  std::vector<uint32_t> features;
};

// Progress of a long operation, fraction in [0, 1]; called from any thread,
// never concurrently.
using ProgressCallback = std::function<void(double fraction)>;

class Vocabulary {
 public:
  // The arrays of a tree (see the storage layout above). Root = node 0; the
  // children of a node are contiguous; leaves have no children and a word id.
  struct Arrays {
    DescriptorType type = DescriptorType::kBinary256;
    int k = 0, L = 0;
    WordWeighting weighting = WordWeighting::kTfIdf;
    std::vector<uint32_t> first_child, num_children;
    std::vector<int32_t> word_of_node;
    std::vector<uint32_t> node_of_word;
    std::vector<float> weights;
    std::vector<uint64_t> centres;  // node_count * row_words
  };

  // Hierarchical k-means over the descriptors of `images` (one set per
  // training image, all of one type). std::invalid_argument for invalid
  // options, mixed types or no descriptors.
  static Vocabulary Train(const std::vector<DescriptorSet>& images, const VocabularyOptions& options,
                          const ProgressCallback& progress = nullptr);
  // A tree from its arrays; std::invalid_argument naming the inconsistency.
  static Vocabulary FromArrays(Arrays arrays);

  void Save(const std::string& path) const;  // InputError when it cannot be written
  static Vocabulary Load(const std::string& path);  // InputError (see above)

  DescriptorType type() const { return a_.type; }
  int k() const { return a_.k; }
  int L() const { return a_.L; }
  WordWeighting weighting() const { return a_.weighting; }
  size_t num_nodes() const { return a_.first_child.size(); }
  size_t num_words() const { return a_.node_of_word.size(); }
  float weight(uint32_t word) const { return a_.weights[word]; }
  const Arrays& arrays() const { return a_; }
  // Depth of node (root 0).
  int NodeLevel(uint32_t node) const { return level_[node]; }

  // Leaf word of one descriptor; with `node_at_level`, also its ancestor at
  // `level` (the leaf itself if the leaf is shallower).
  uint32_t Quantize(const uint64_t* descriptor, int level = 0, uint32_t* node_at_level = nullptr) const;
  // Bag-of-words vector of a descriptor set (type must match; std::invalid_argument
  // otherwise) and, when `direct` is not null, its direct index at `direct_level`.
  void Transform(const DescriptorSet& descriptors, BowVector* bow, DirectIndex* direct = nullptr,
                 int direct_level = 2) const;
  // The vector of a list of word ids (one per feature): tf * weight, L1-normalised.
  // std::invalid_argument for a word id >= num_words().
  BowVector FromWords(std::vector<uint32_t> words) const;

 private:
  explicit Vocabulary(Arrays arrays);
  Arrays a_;
  std::vector<uint8_t> level_;
  // (first_child, num_children) of every node side by side: Quantize's descent
  // reads both at each level, one cache line instead of two.
  struct Children {
    uint32_t first, count;
  };
  std::vector<Children> children_;
};

// L1 score of Nister & Stewenius (eq. 5 with p = 1) for L1-normalised
// vectors: s = 1 - |q - d|_1 / 2 = sum_i min(q_i, d_i) over common words
// (since |q_i - d_i| - q_i - d_i = -2 min(q_i, d_i) for non-negative values),
// in [0, 1], 1 for identical vectors. Common words are summed in increasing id.
float L1Score(const BowVector& q, const BowVector& d);

// FNV-1a 64 of a byte range (the vocabulary file checksum).
uint64_t Fnv1a64(const void* data, size_t bytes);

}  // namespace rsslam
