#include "rsslam/vocab/database.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace rsslam {

namespace {
// A posting's bytes at most: a 5-byte varint of a 32-bit difference, a float.
constexpr size_t kMaxPostingBytes = 5 + sizeof(float);
}  // namespace

bool DatabaseOptions::IsValid(std::string* error) const {
  if (direct_index_level < 0) {
    if (error) *error = "direct_index_level must be >= 0";
    return false;
  }
  return true;
}

Database::Database(std::shared_ptr<const Vocabulary> vocabulary, const DatabaseOptions& options)
    : vocabulary_(std::move(vocabulary)), options_(options) {
  if (!vocabulary_) throw std::invalid_argument("Database: null vocabulary");
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("DatabaseOptions: " + error);
  inverted_.resize(vocabulary_->num_words());
  last_entry_.assign(vocabulary_->num_words(), 0);
  // Nodes a feature can be listed under: those of the level, and leaves
  // above it.
  const int level = options_.direct_index_level;
  rank_of_node_.assign(vocabulary_->num_nodes(), -1);
  for (uint32_t n = 0; n < vocabulary_->num_nodes(); ++n) {
    const int l = vocabulary_->NodeLevel(n);
    if (l == level || (l < level && vocabulary_->arrays().num_children[n] == 0) || (level == 0 && n == 0)) {
      rank_of_node_[n] = static_cast<int32_t>(node_of_rank_.size());
      node_of_rank_.push_back(n);
    }
  }
  if (node_of_rank_.size() > 65536)
    throw std::invalid_argument("DatabaseOptions: direct_index_level " + std::to_string(level) + " has " +
                                std::to_string(node_of_rank_.size()) + " nodes, at most 65536 supported");
  rank_bytes_ = node_of_rank_.size() <= 256 ? 1 : 2;
}

uint32_t Database::Add(const BowVector& bow, const DirectIndex* direct) {
  const uint32_t id = static_cast<uint32_t>(num_entries_++);
  for (size_t i = 0; i < bow.words.size(); ++i) {
    const uint32_t w = bow.words[i];
    std::vector<uint8_t>& list = inverted_.at(w);
    // Growth by 1.25 instead of libstdc++'s 2 keeps the slack (and the bytes
    // an entry costs) low: ~11% unused on average against ~19% at 1.5,
    // still amortised O(1) a posting.
    if (list.size() + kMaxPostingBytes > list.capacity())
      list.reserve(list.size() + list.size() / 4 + kMaxPostingBytes);
    uint32_t delta = id - last_entry_[w];  // the first posting: id - 0
    last_entry_[w] = id;
    while (delta >= 0x80) {
      list.push_back(static_cast<uint8_t>(delta | 0x80));
      delta >>= 7;
    }
    list.push_back(static_cast<uint8_t>(delta));
    uint8_t value[sizeof(float)];
    std::memcpy(value, &bow.values[i], sizeof(float));
    list.insert(list.end(), value, value + sizeof(float));
  }
  if (options_.use_direct_index) {
    CompactDirect c;
    if (direct) {
      if (direct->level != options_.direct_index_level)
        throw std::invalid_argument("Database::Add: direct index of level " + std::to_string(direct->level) +
                                    ", the database keeps level " + std::to_string(options_.direct_index_level));
      const size_t n = direct->features.size();
      c.ranks.assign(n * rank_bytes_, 0);
      for (size_t j = 0; j < direct->nodes.size(); ++j) {
        const int32_t rank = rank_of_node_.at(direct->nodes[j]);
        if (rank < 0) throw std::invalid_argument("Database::Add: direct index lists a node not at its level");
        for (uint32_t f = direct->offsets[j]; f < direct->offsets[j + 1]; ++f) {
          if (direct->features[f] >= n) throw std::invalid_argument("Database::Add: direct index feature out of range");
          c.ranks[size_t(direct->features[f]) * rank_bytes_] = static_cast<uint8_t>(rank & 0xff);
          if (rank_bytes_ == 2) c.ranks[size_t(direct->features[f]) * 2 + 1] = static_cast<uint8_t>(rank >> 8);
        }
      }
    }
    direct_.push_back(std::move(c));
  }
  return id;
}

uint32_t Database::Add(const DescriptorSet& descriptors, BowVector* bow, DirectIndex* direct) {
  BowVector b;
  DirectIndex d;
  vocabulary_->Transform(descriptors, &b, options_.use_direct_index ? &d : nullptr,
                         options_.direct_index_level);
  const uint32_t id = Add(b, options_.use_direct_index ? &d : nullptr);
  if (bow) *bow = std::move(b);
  if (direct) *direct = std::move(d);
  return id;
}

std::vector<QueryResult> Database::Query(const BowVector& query, int max_results, int64_t max_entry) const {
  std::vector<QueryResult> out;
  const size_t limit = max_entry < 0 ? num_entries_ : std::min<size_t>(num_entries_, size_t(max_entry));
  if (limit == 0 || max_results <= 0) return out;
  // Dense accumulator: one float per entry, summed in increasing word id
  // (the order of L1Score), so scores equal the brute-force ones exactly.
  scratch_.assign(limit, 0.0f);
  for (size_t i = 0; i < query.words.size(); ++i) {
    const std::vector<uint8_t>& list = inverted_[query.words[i]];
    const float q = query.values[i];
    const uint8_t* p = list.data();
    const uint8_t* const end = p + list.size();
    uint32_t entry = 0;
    while (p < end) {
      uint32_t delta = 0;
      for (int shift = 0;; shift += 7) {
        const uint8_t b = *p++;
        delta |= uint32_t(b & 0x7f) << shift;
        if (!(b & 0x80)) break;
      }
      entry += delta;
      if (entry >= limit) break;  // postings are in increasing entry id: the window's end
      float value;
      std::memcpy(&value, p, sizeof(float));
      p += sizeof(float);
      scratch_[entry] += std::min(q, value);
    }
  }
  for (size_t e = 0; e < limit; ++e)
    if (scratch_[e] > 0) out.push_back({static_cast<uint32_t>(e), scratch_[e]});
  auto better = [](const QueryResult& a, const QueryResult& b) {
    return a.score > b.score || (a.score == b.score && a.entry < b.entry);
  };
  if (out.size() > size_t(max_results)) {
    std::nth_element(out.begin(), out.begin() + max_results, out.end(), better);
    out.resize(max_results);
  }
  std::sort(out.begin(), out.end(), better);
  return out;
}

DirectIndex Database::Direct(uint32_t entry) const {
  DirectIndex d;
  d.level = options_.direct_index_level;
  if (!options_.use_direct_index) return d;
  const CompactDirect& c = direct_.at(entry);
  const size_t n = c.ranks.size() / rank_bytes_;
  // Counting sort by rank; node ids increase with rank, features within a
  // node in increasing order, as Transform lists them.
  std::vector<uint32_t> count(node_of_rank_.size() + 1, 0);
  auto rank = [&](size_t f) {
    return rank_bytes_ == 1 ? uint32_t(c.ranks[f]) : uint32_t(c.ranks[2 * f]) | (uint32_t(c.ranks[2 * f + 1]) << 8);
  };
  for (size_t f = 0; f < n; ++f) ++count[rank(f) + 1];
  for (size_t r = 1; r < count.size(); ++r) count[r] += count[r - 1];
  d.features.resize(n);
  std::vector<uint32_t> at(count.begin(), count.end() - 1);
  for (size_t f = 0; f < n; ++f) d.features[at[rank(f)]++] = static_cast<uint32_t>(f);
  for (size_t r = 0; r + 1 < count.size(); ++r) {
    if (count[r + 1] == count[r]) continue;
    d.nodes.push_back(node_of_rank_[r]);
    d.offsets.push_back(count[r]);
  }
  d.offsets.push_back(static_cast<uint32_t>(n));
  return d;
}

DatabaseMemory Database::Memory() const {
  DatabaseMemory m;
  m.entries = num_entries_;
  m.inverted_bytes = inverted_.capacity() * sizeof(std::vector<uint8_t>) +
                     last_entry_.capacity() * sizeof(uint32_t);
  for (const auto& list : inverted_) m.inverted_bytes += list.capacity();
  m.direct_bytes = direct_.capacity() * sizeof(CompactDirect);
  for (const auto& c : direct_)
    m.direct_bytes += c.ranks.capacity();
  return m;
}

void Database::Clear() {
  for (auto& list : inverted_) std::vector<uint8_t>().swap(list);
  std::fill(last_entry_.begin(), last_entry_.end(), 0);
  direct_.clear();
  num_entries_ = 0;
}

}  // namespace rsslam
