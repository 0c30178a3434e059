// Inverted-index image database over a vocabulary tree (Nister & Stewenius
// 2006, Sec. 4): one posting list per word (entry id, weight), scored with
// the L1 score s = sum over common words of min(q_i, d_i) (vocabulary.h),
// accumulated word by word in increasing word id, so that every score is
// bit-identical to L1Score of the same two vectors. Optional direct index per
// entry (features per node at one level) for matching in geometric
// verification (Galvez-Lopez & Tardos 2012). IDF weights come from training.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rsslam/vocab/vocabulary.h"

namespace rsslam {

struct DatabaseOptions {
  bool use_direct_index = true;
  int direct_index_level = 2;  // node level (root 0) whose features the direct index keeps
  bool IsValid(std::string* error) const;
};

struct QueryResult {
  uint32_t entry = 0;
  float score = 0;  // L1 score in [0, 1]
};

struct DatabaseMemory {
  size_t inverted_bytes = 0;  // posting lists, allocated
  size_t direct_bytes = 0;    // direct index, allocated
  size_t entries = 0;
  double BytesPerEntry() const { return entries ? double(inverted_bytes + direct_bytes) / entries : 0; }
  double InvertedBytesPerEntry() const { return entries ? double(inverted_bytes) / entries : 0; }
};

class Database {
 public:
  // `vocabulary` must not be null; std::invalid_argument for invalid options.
  Database(std::shared_ptr<const Vocabulary> vocabulary, const DatabaseOptions& options = {});

  // Adds an entry; returns its id (0, 1, ...). `direct` is kept only with
  // use_direct_index (its level must be the options' level).
  uint32_t Add(const BowVector& bow, const DirectIndex* direct = nullptr);
  // Transforms and adds.
  uint32_t Add(const DescriptorSet& descriptors, BowVector* bow = nullptr, DirectIndex* direct = nullptr);

  // The best `max_results` entries with id < `max_entry` (all entries when
  // max_entry < 0) and score > 0, best first; ties by lower entry id.
  std::vector<QueryResult> Query(const BowVector& query, int max_results, int64_t max_entry = -1) const;

  size_t size() const { return num_entries_; }
  const Vocabulary& vocabulary() const { return *vocabulary_; }
  const DatabaseOptions& options() const { return options_; }
  // The direct index of an entry (empty without use_direct_index). Features
  // are listed per node; the arrays mirror DirectIndex.
  DirectIndex Direct(uint32_t entry) const;
  DatabaseMemory Memory() const;
  void Clear();

 private:
  // Per entry, compactly: for each feature the rank of its node among the
  // nodes of the direct-index level (1 byte when there are at most 255 such
  // nodes, else 2); Direct() regroups them.
  struct CompactDirect {
    std::vector<uint8_t> ranks;
  };

  std::shared_ptr<const Vocabulary> vocabulary_;
  DatabaseOptions options_;
  // Inverted index, one byte list per word: its postings in increasing entry
  // id, each the difference to the previous posting's entry (LEB128 varint,
  // one byte while the word recurs within 128 entries) and then the float
  // value's 4 bytes: ~5 bytes a posting instead of 8, values exact.
  std::vector<std::vector<uint8_t>> inverted_;
  std::vector<uint32_t> last_entry_;  // per word, the entry of its last posting
  std::vector<CompactDirect> direct_;
  std::vector<int32_t> rank_of_node_;     // -1 for nodes not at the level
  std::vector<uint32_t> node_of_rank_;
  int rank_bytes_ = 1;
  size_t num_entries_ = 0;
  mutable std::vector<float> scratch_;  // per-entry accumulator of Query (not thread-safe)
};

}  // namespace rsslam
