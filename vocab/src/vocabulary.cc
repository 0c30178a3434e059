#include "rsslam/vocab/vocabulary.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <limits>
#include <mutex>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>

namespace rsslam {

const char* ToString(WordWeighting weighting) {
  return weighting == WordWeighting::kTfIdf ? "tf_idf" : "tf";
}

WordWeighting WordWeightingFromString(const std::string& name) {
  if (name == "tf_idf") return WordWeighting::kTfIdf;
  if (name == "tf") return WordWeighting::kTf;
  throw std::invalid_argument("unknown word weighting '" + name + "' (known: tf_idf, tf)");
}

bool VocabularyOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) { if (error) *error = m; return false; };
  if (k < 2 || k > 255) return fail("k must be in [2, 255], got " + std::to_string(k));
  if (L < 1 || L > 16) return fail("L must be in [1, 16], got " + std::to_string(L));
  if (std::pow(double(k), double(L)) > 4e9) return fail("k^L must stay below 4e9 words");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  return true;
}

namespace {

// splitmix64: derives independent, reproducible seeds for the nodes.
uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// xorshift-free, library-independent uniform double in [0, 1) from raw bits.
double Uniform01(std::mt19937_64* rng) { return double((*rng)() >> 11) * 0x1.0p-53; }

struct TrainNode {
  std::vector<uint32_t> members;   // descriptor indices, increasing
  std::vector<uint64_t> centre;    // row_words
  std::vector<std::unique_ptr<TrainNode>> children;
  int depth = 0;
  uint64_t seed = 0;
};

// Byte b -> eight bytes, byte j = bit j of b: lets eight bit counters be
// incremented with one 64-bit add (SWAR) when computing bitwise majorities.
struct ExpandTable {
  uint64_t v[256];
  ExpandTable() {
    for (int b = 0; b < 256; ++b) {
      uint64_t x = 0;
      for (int j = 0; j < 8; ++j) if (b & (1 << j)) x |= uint64_t(1) << (8 * j);
      v[b] = x;
    }
  }
};
const ExpandTable kExpand;

class Trainer {
 public:
  Trainer(const DescriptorSet& data, const VocabularyOptions& options, const ProgressCallback& progress)
      : data_(data), options_(options), progress_(progress), words_(data.row_words()) {}

  // Clusters `node` into at most k children (none when it is a leaf).
  void Split(TrainNode* node) {
    const int n = static_cast<int>(node->members.size());
    const int k = options_.k;
    if (node->depth >= options_.L || n <= k) {
      Report(double(n) * (options_.L - node->depth));
      return;
    }
    std::mt19937_64 rng(node->seed);
    std::vector<uint64_t> centres = SeedPlusPlus(*node, &rng);
    const int kc = static_cast<int>(centres.size() / words_);
    std::vector<int> assign(n, -1);
    for (int it = 0; it < options_.max_iterations; ++it) {
      bool changed = false;
      for (int i = 0; i < n; ++i) {
        const int c = NearestRow(data_.type(), centres.data(), kc, data_.row(node->members[i]));
        if (c != assign[i]) { assign[i] = c; changed = true; }
      }
      if (!changed) break;
      UpdateCentres(*node, assign, kc, &centres);
    }
    // Children in centre order; empty clusters are dropped.
    std::vector<std::vector<uint32_t>> parts(kc);
    for (int i = 0; i < n; ++i) parts[assign[i]].push_back(node->members[i]);
    for (int c = 0; c < kc; ++c) {
      if (parts[c].empty()) continue;
      auto child = std::make_unique<TrainNode>();
      child->members = std::move(parts[c]);
      child->centre.assign(centres.begin() + size_t(c) * words_, centres.begin() + size_t(c + 1) * words_);
      child->depth = node->depth + 1;
      child->seed = Mix(node->seed ^ Mix(uint64_t(c) + 1));
      node->children.push_back(std::move(child));
    }
    Report(double(n));
    // Internal nodes do not keep their members: only the leaves count images.
    std::vector<uint32_t>().swap(node->members);
  }

 private:
  double Dist(const uint64_t* a, const uint64_t* b) const { return DescriptorDistance(data_.type(), a, b); }

  // k-means++: the first centre uniformly, each next one with probability
  // proportional to D(x)^2, the distance to the nearest chosen centre.
  std::vector<uint64_t> SeedPlusPlus(const TrainNode& node, std::mt19937_64* rng) const {
    const size_t n = node.members.size();
    std::vector<uint64_t> centres;
    std::vector<double> d2(n, std::numeric_limits<double>::infinity());
    size_t pick = (*rng)() % n;
    for (int c = 0; c < options_.k; ++c) {
      const uint64_t* row = data_.row(node.members[pick]);
      centres.insert(centres.end(), row, row + words_);
      double total = 0;
      for (size_t i = 0; i < n; ++i) {
        const double d = Dist(data_.row(node.members[i]), row);
        d2[i] = std::min(d2[i], d * d);
        total += d2[i];
      }
      if (c + 1 == options_.k) break;
      if (total <= 0) break;  // every member equals a centre already
      double r = Uniform01(rng) * total;
      pick = n - 1;
      for (size_t i = 0; i < n; ++i) {
        r -= d2[i];
        if (r < 0) { pick = i; break; }
      }
    }
    return centres;
  }

  void UpdateCentres(const TrainNode& node, const std::vector<int>& assign, int kc,
                     std::vector<uint64_t>* centres) const {
    const size_t n = node.members.size();
    if (data_.type() == DescriptorType::kBinary256) {
      // Bitwise majority; 8-bit SWAR counters flushed every 255 rows.
      std::vector<uint32_t> counts(size_t(kc) * 256, 0);
      std::vector<uint64_t> acc(size_t(kc) * 32, 0);
      std::vector<int> pending(kc, 0), total(kc, 0);
      auto flush = [&](int c) {
        for (int byte = 0; byte < 32; ++byte) {
          uint64_t a = acc[size_t(c) * 32 + byte];
          for (int j = 0; j < 8; ++j) counts[size_t(c) * 256 + byte * 8 + j] += (a >> (8 * j)) & 0xff;
          acc[size_t(c) * 32 + byte] = 0;
        }
        pending[c] = 0;
      };
      for (size_t i = 0; i < n; ++i) {
        const int c = assign[i];
        const uint8_t* b = data_.row_bytes_ptr(node.members[i]);
        uint64_t* a = &acc[size_t(c) * 32];
        for (int byte = 0; byte < 32; ++byte) a[byte] += kExpand.v[b[byte]];
        ++total[c];
        if (++pending[c] == 255) flush(c);
      }
      for (int c = 0; c < kc; ++c) {
        if (total[c] == 0) continue;  // empty cluster: keep its centre
        flush(c);
        uint8_t* out = reinterpret_cast<uint8_t*>(centres->data() + size_t(c) * words_);
        for (int byte = 0; byte < 32; ++byte) {
          uint8_t v = 0;
          for (int j = 0; j < 8; ++j)
            if (2 * counts[size_t(c) * 256 + byte * 8 + j] > uint32_t(total[c])) v |= uint8_t(1 << j);
          out[byte] = v;
        }
      }
      return;
    }
    std::vector<double> sum(size_t(kc) * 128, 0.0);
    std::vector<int> total(kc, 0);
    for (size_t i = 0; i < n; ++i) {
      const float* r = data_.float_row(node.members[i]);
      double* s = &sum[size_t(assign[i]) * 128];
      for (int j = 0; j < 128; ++j) s[j] += r[j];
      ++total[assign[i]];
    }
    for (int c = 0; c < kc; ++c) {
      if (total[c] == 0) continue;
      float* out = reinterpret_cast<float*>(centres->data() + size_t(c) * words_);
      for (int j = 0; j < 128; ++j) out[j] = static_cast<float>(sum[size_t(c) * 128 + j] / total[c]);
    }
  }

  void Report(double units) {
    if (!progress_) return;
    std::lock_guard<std::mutex> lock(progress_mutex_);
    done_ += units;
    const double fraction = done_ / (double(data_.size()) * options_.L);
    if (fraction - last_reported_ >= 0.005 || fraction >= 1.0) {
      last_reported_ = fraction;
      progress_(std::min(1.0, fraction));
    }
  }

  const DescriptorSet& data_;
  const VocabularyOptions& options_;
  const ProgressCallback& progress_;
  const size_t words_;
  std::mutex progress_mutex_;
  double done_ = 0, last_reported_ = -1;
};

// Runs Split over the tree with a shared work queue: every split pushes its
// children. A node's result depends only on its members and seed, so the
// tree is the same for any thread count.
void BuildTree(Trainer* trainer, TrainNode* root, int num_threads) {
  std::mutex mutex;
  std::condition_variable cv;
  std::deque<TrainNode*> queue{root};
  int busy = 0;
  auto worker = [&] {
    for (;;) {
      TrainNode* node = nullptr;
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait(lock, [&] { return !queue.empty() || busy == 0; });
        if (queue.empty()) return;
        node = queue.front();
        queue.pop_front();
        ++busy;
      }
      trainer->Split(node);
      {
        std::lock_guard<std::mutex> lock(mutex);
        // Largest first keeps both threads fed on unbalanced trees.
        for (auto& c : node->children) queue.push_back(c.get());
        --busy;
      }
      cv.notify_all();
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < num_threads; ++t) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
}

// Stable LSD radix sort of *v by key(x) < 2^bits, 11 bits a pass. For the
// ~1000 words of an image (17 bits for 70k words: two passes) it is several
// times faster than std::sort, which took two thirds of Transform's time.
template <typename T, typename Key>
void RadixSort(std::vector<T>* v, int bits, Key key) {
  constexpr int kPassBits = 11;
  constexpr uint32_t kBuckets = 1u << kPassBits;
  std::vector<T> sorted(v->size());
  std::vector<uint32_t> start(kBuckets);
  for (int shift = 0; shift < bits; shift += kPassBits) {
    std::fill(start.begin(), start.end(), 0u);
    for (const T& x : *v) ++start[(key(x) >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& c : start) {
      const uint32_t n = c;
      c = sum;
      sum += n;
    }
    for (const T& x : *v) sorted[start[(key(x) >> shift) & (kBuckets - 1)]++] = x;
    v->swap(sorted);
  }
}

// Bits needed for values below n (at least 1).
int BitsFor(uint64_t n) {
  int bits = 1;
  while (bits < 64 && (uint64_t(1) << bits) < n) ++bits;
  return bits;
}

}  // namespace

Vocabulary Vocabulary::Train(const std::vector<DescriptorSet>& images, const VocabularyOptions& options,
                             const ProgressCallback& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("VocabularyOptions: " + error);
  DescriptorSet all;
  std::vector<uint32_t> image_of;
  bool typed = false;
  for (size_t i = 0; i < images.size(); ++i) {
    if (images[i].empty()) continue;
    if (!typed) { all = DescriptorSet(images[i].type()); typed = true; }
    all.Append(images[i]);
    image_of.insert(image_of.end(), images[i].size(), static_cast<uint32_t>(i));
  }
  if (all.empty()) throw std::invalid_argument("Vocabulary::Train: no descriptors");
  const size_t words = all.row_words();

  TrainNode root;
  root.members.resize(all.size());
  for (size_t i = 0; i < all.size(); ++i) root.members[i] = static_cast<uint32_t>(i);
  root.centre.assign(words, 0);
  root.seed = Mix(options.seed);
  Trainer trainer(all, options, progress);
  BuildTree(&trainer, &root, options.num_threads);

  // Flatten breadth first: children of a node become contiguous.
  Arrays a;
  a.type = all.type();
  a.k = options.k;
  a.L = options.L;
  a.weighting = options.weighting;
  std::vector<const TrainNode*> order{&root};
  for (size_t i = 0; i < order.size(); ++i)
    for (const auto& c : order[i]->children) order.push_back(c.get());
  const size_t n = order.size();
  a.first_child.assign(n, 0);
  a.num_children.assign(n, 0);
  a.word_of_node.assign(n, -1);
  a.centres.resize(n * words);
  size_t next = 1;
  double num_images = 0;
  for (size_t i = 0; i < images.size(); ++i) num_images += images[i].empty() ? 0 : 1;
  for (size_t i = 0; i < n; ++i) {
    const TrainNode* node = order[i];
    std::copy(node->centre.begin(), node->centre.end(), a.centres.begin() + i * words);
    if (!node->children.empty()) {
      a.first_child[i] = static_cast<uint32_t>(next);
      a.num_children[i] = static_cast<uint32_t>(node->children.size());
      next += node->children.size();
      continue;
    }
    a.word_of_node[i] = static_cast<int32_t>(a.node_of_word.size());
    a.node_of_word.push_back(static_cast<uint32_t>(i));
    // n_i: training images with a descriptor in this leaf (members increase,
    // so image ids do not decrease: count the changes).
    int n_i = 0;
    int64_t last = -1;
    for (uint32_t m : node->members)
      if (int64_t(image_of[m]) != last) { ++n_i; last = image_of[m]; }
    a.weights.push_back(options.weighting == WordWeighting::kTfIdf
                            ? static_cast<float>(std::log(num_images / std::max(1, n_i)))
                            : 1.0f);
  }
  if (n == 1) {
    // A root that could not be split (at most k descriptors) is one word.
    a.word_of_node[0] = 0;
  }
  return FromArrays(std::move(a));
}

Vocabulary Vocabulary::FromArrays(Arrays a) {
  const size_t n = a.first_child.size();
  auto fail = [](const std::string& m) { throw std::invalid_argument("vocabulary arrays: " + m); };
  if (a.k < 2 || a.L < 1) fail("k must be >= 2 and L >= 1");
  if (n == 0) fail("no nodes");
  if (a.num_children.size() != n || a.word_of_node.size() != n) fail("node arrays differ in length");
  if (a.weights.size() != a.node_of_word.size()) fail("word arrays differ in length");
  if (a.centres.size() != n * (RowBytes(a.type) / 8)) fail("centre array has the wrong size");
  for (size_t w = 0; w < a.node_of_word.size(); ++w) {
    const uint32_t node = a.node_of_word[w];
    if (node >= n || a.word_of_node[node] != int32_t(w)) fail("word " + std::to_string(w) + " and its node disagree");
  }
  size_t leaves = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint64_t nc = a.num_children[i];
    if (nc > uint64_t(a.k)) fail("node " + std::to_string(i) + " has more than k children");
    if (nc == 0) {
      if (a.word_of_node[i] < 0) fail("leaf " + std::to_string(i) + " has no word");
      ++leaves;
      continue;
    }
    if (a.word_of_node[i] >= 0) fail("internal node " + std::to_string(i) + " has a word");
    // Breadth-first order: children come after their parent.
    if (a.first_child[i] <= i || uint64_t(a.first_child[i]) + nc > n)
      fail("node " + std::to_string(i) + " has children out of range");
  }
  if (leaves != a.node_of_word.size()) fail("leaf count differs from the word count");
  return Vocabulary(std::move(a));
}

Vocabulary::Vocabulary(Arrays arrays) : a_(std::move(arrays)) {
  const size_t n = a_.first_child.size();
  level_.assign(n, 0);
  children_.resize(n);
  for (size_t i = 0; i < n; ++i) children_[i] = {a_.first_child[i], a_.num_children[i]};
  std::vector<uint8_t> seen(n, 0);
  seen[0] = 1;
  for (size_t i = 0; i < n; ++i) {
    if (!seen[i]) throw std::invalid_argument("vocabulary arrays: node " + std::to_string(i) + " has no parent");
    for (uint32_t c = 0; c < a_.num_children[i]; ++c) {
      const uint32_t child = a_.first_child[i] + c;
      if (seen[child]) throw std::invalid_argument("vocabulary arrays: node " + std::to_string(child) + " has two parents");
      seen[child] = 1;
      level_[child] = static_cast<uint8_t>(level_[i] + 1);
      if (level_[child] > a_.L) throw std::invalid_argument("vocabulary arrays: tree deeper than L");
    }
  }
}

uint32_t Vocabulary::Quantize(const uint64_t* d, int level, uint32_t* node_at_level) const {
  const size_t words = RowBytes(a_.type) / 8;
  uint32_t node = 0;
  int depth = 0;
  uint32_t at_level = 0;
  while (children_[node].count > 0) {
    const Children c = children_[node];
    node = c.first + static_cast<uint32_t>(NearestRow(a_.type, a_.centres.data() + size_t(c.first) * words,
                                                      static_cast<int>(c.count), d));
    if (++depth <= level) at_level = node;
  }
  if (node_at_level) *node_at_level = depth < level ? node : at_level;
  return static_cast<uint32_t>(a_.word_of_node[node]);
}

BowVector Vocabulary::FromWords(std::vector<uint32_t> words) const {
  for (uint32_t w : words)
    if (w >= num_words())
      throw std::invalid_argument("FromWords: word " + std::to_string(w) + " of a " +
                                  std::to_string(num_words()) + "-word vocabulary");
  RadixSort(&words, BitsFor(num_words()), [](uint32_t w) { return w; });
  BowVector bow;
  double sum = 0;
  for (size_t i = 0; i < words.size();) {
    size_t j = i;
    while (j < words.size() && words[j] == words[i]) ++j;
    const float v = static_cast<float>(j - i) * a_.weights[words[i]];
    if (v > 0) {
      bow.words.push_back(words[i]);
      bow.values.push_back(v);
      sum += v;
    }
    i = j;
  }
  if (sum > 0) {
    const float inv = static_cast<float>(1.0 / sum);
    for (float& v : bow.values) v *= inv;
  }
  return bow;
}

void Vocabulary::Transform(const DescriptorSet& descriptors, BowVector* bow, DirectIndex* direct,
                           int direct_level) const {
  if (!descriptors.empty() && descriptors.type() != a_.type)
    throw std::invalid_argument(std::string("Transform: ") + ToString(descriptors.type()) +
                                " descriptors for a " + ToString(a_.type) + " vocabulary");
  const size_t n = descriptors.size();
  std::vector<uint32_t> words(n);
  std::vector<uint64_t> node_feature;  // (node << 32 | feature), sorted for the direct index
  if (direct) node_feature.resize(n);
  for (size_t i = 0; i < n; ++i) {
    uint32_t node = 0;
    words[i] = Quantize(descriptors.row(i), direct_level, direct ? &node : nullptr);
    if (direct) node_feature[i] = (uint64_t(node) << 32) | i;
  }
  *bow = FromWords(std::move(words));
  if (!direct) return;
  // By node; stable, so features stay in increasing order within a node.
  RadixSort(&node_feature, BitsFor(num_nodes()), [](uint64_t x) { return x >> 32; });
  direct->level = direct_level;
  direct->nodes.clear();
  direct->offsets.clear();
  direct->features.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t node = static_cast<uint32_t>(node_feature[i] >> 32);
    if (direct->nodes.empty() || direct->nodes.back() != node) {
      direct->nodes.push_back(node);
      direct->offsets.push_back(static_cast<uint32_t>(i));
    }
    direct->features[i] = static_cast<uint32_t>(node_feature[i] & 0xffffffffu);
  }
  direct->offsets.push_back(static_cast<uint32_t>(n));
}

float L1Score(const BowVector& q, const BowVector& d) {
  float s = 0;
  size_t i = 0, j = 0;
  while (i < q.words.size() && j < d.words.size()) {
    if (q.words[i] < d.words[j]) ++i;
    else if (d.words[j] < q.words[i]) ++j;
    else { s += std::min(q.values[i], d.values[j]); ++i; ++j; }
  }
  return s;
}

uint64_t Fnv1a64(const void* data, size_t bytes) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace rsslam
