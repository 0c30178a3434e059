// Persistent (immutable, structurally shared) balanced search tree: the
// landmark map of FastSLAM (Montemerlo et al., "FastSLAM", AAAI 2002, sec. 4:
// the balanced binary tree that lets resampled particles share landmarks).
//
// An AVL tree with path copying: a map value is one root pointer, so copying a
// particle's map at resampling is O(1); Insert / Update / Erase copy the
// O(log M) nodes on one root-to-leaf path (plus rebalancing rotations) and
// share everything else with the old version, which stays valid and
// unchanged. Nodes are ImmutablePtr<Node> (immutable_ptr.h: intrusive
// counts), so a subtree lives as long as any version refers to it. Values sit
// behind their own pointer: a path copy copies small nodes, not landmark
// payloads, and a value found in one version stays where it is in the next.
//
// A PersistentMap is safe to read from many threads at once; a single
// PersistentMap object must not be written by two threads at once (different
// objects sharing nodes may be, the nodes are immutable and the reference
// counts atomic).
#pragma once

#include <algorithm>
#include <cassert>
#include <cstdlib>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <unordered_set>
#include <utility>
#include <vector>

#include "rsslam/core/immutable_ptr.h"
#include "rsslam/core/landmark.h"

namespace rsslam {

template <typename V>
class PersistentMap {
 public:
  using Key = int64_t;
  using ValuePtr = ImmutablePtr<V>;
  struct Node;
  using NodePtr = ImmutablePtr<Node>;
  struct Node {
    Key key;
    int32_t height;  // leaves have height 1
    ValuePtr value;
    NodePtr left, right;
  };
  static ValuePtr MakeValue(V value) { return ValuePtr::Make(std::move(value)); }

  PersistentMap() = default;

  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  int height() const { return Height(root_); }
  const NodePtr& root() const { return root_; }

  // Non-owning pointer to the value, valid while this version (or any version
  // sharing the node) lives; nullptr when absent. O(log M).
  const V* Find(Key key) const {
    const Node* n = root_.get();
    while (n) {
      if (key < n->key) n = n->left.get();
      else if (n->key < key) n = n->right.get();
      else return n->value.get();
    }
    return nullptr;
  }
  bool Contains(Key key) const { return Find(key) != nullptr; }
  // Find for a batch: found[i] = Find(sorted[i]) for an ascending (not
  // necessarily strict) key array, in one descent that splits the batch at
  // every node, so it visits about the union of the keys' root paths. k
  // lookups of keys spread over the whole map visit about M nodes instead of
  // k log M: FastSLAM looks up most of a particle's recent landmarks each
  // frame, and every node visit is a likely cache miss.
  void FindSorted(const std::vector<Key>& sorted, std::vector<const V*>* found) const {
    found->assign(sorted.size(), nullptr);
    if (sorted.empty()) return;
    FindSortedRec(root_.get(), sorted.data(), sorted.data() + sorted.size(), sorted.data(),
                  found->data());
  }

  // Inserts or replaces the value under key. O(log M) new nodes.
  void Set(Key key, V value) { Set(key, MakeValue(std::move(value))); }
  void Set(Key key, ValuePtr value) {
    bool inserted = false;
    root_ = SetRec(root_, key, std::move(value), &inserted);
    if (inserted) ++size_;
  }
  // Inserts, replaces or (value nullptr) erases many keys in one pass:
  // `sorted` is ascending by key, without duplicates. The new nodes are about
  // the union of the keys' root paths (AVL union and difference by join:
  // Blelloch, Ferizovic & Sun, "Just Join for Parallel Ordered Sets", SPAA
  // 2016), so k changes of nearby keys allocate about k + log M nodes where
  // k calls of Set or Erase allocate k log M (most of them freed at once by
  // the next call). Replacing only keeps the shape; erasing an absent key
  // does nothing. This keeps FastSLAM's step time nearly flat in M: a frame's
  // landmarks are mostly recent tracks, hence nearby ids, and new tracks have
  // the largest ids. Throws std::logic_error, leaving the map unchanged, when
  // the order is wrong.
  using Replacement = std::pair<Key, ValuePtr>;
  void SetSorted(const std::vector<Replacement>& sorted) {
    for (size_t i = 1; i < sorted.size(); ++i)
      if (!(sorted[i - 1].first < sorted[i].first))
        throw std::logic_error("PersistentMap::SetSorted: keys not strictly ascending");
    if (sorted.empty()) return;
    Counts counts;
    root_ = SetSortedRec(root_, sorted.data(), sorted.data() + sorted.size(), &counts);
    size_ = size_ + counts.inserted - counts.erased;
  }
  // Removes key; returns false when it was absent (then nothing is copied).
  bool Erase(Key key) {
    if (!Contains(key)) return false;
    root_ = EraseRec(root_, key);
    --size_;
    return true;
  }

  // In-order traversal (ascending keys).
  void ForEach(const std::function<void(Key, const V&)>& fn) const { ForEachRec(root_.get(), fn); }
  std::vector<Key> Keys() const {
    std::vector<Key> keys;
    keys.reserve(size_);
    ForEach([&](Key k, const V&) { keys.push_back(k); });
    return keys;
  }

  // Checks the AVL and search-tree invariants and the stored heights (tests).
  bool CheckInvariants() const {
    size_t count = 0;
    return CheckRec(root_.get(), nullptr, nullptr, &count) >= 0 && count == size_;
  }

  // Memory shared by a set of versions: every node and value reachable from
  // any of them, each counted once.
  struct MemoryUsage {
    size_t unique_nodes = 0;
    size_t unique_values = 0;
    size_t bytes = 0;  // nodes and values with their counts
  };
  static MemoryUsage Memory(const std::vector<const PersistentMap*>& maps) {
    std::unordered_set<const Node*> nodes;
    std::unordered_set<const V*> values;
    std::vector<const Node*> stack;
    for (const PersistentMap* m : maps) {
      if (m->root_) stack.push_back(m->root_.get());
      while (!stack.empty()) {
        const Node* n = stack.back();
        stack.pop_back();
        if (!nodes.insert(n).second) continue;  // subtree already counted
        values.insert(n->value.get());
        if (n->left) stack.push_back(n->left.get());
        if (n->right) stack.push_back(n->right.get());
      }
    }
    MemoryUsage usage;
    usage.unique_nodes = nodes.size();
    usage.unique_values = values.size();
    usage.bytes = nodes.size() * NodeBytes() + values.size() * ValueBytes();
    return usage;
  }
  // One allocation a node and one a value, each with its count.
  static constexpr size_t NodeBytes() { return NodePtr::AllocationBytes(); }
  static constexpr size_t ValueBytes() { return ValuePtr::AllocationBytes(); }

 private:
  static int Height(const NodePtr& n) { return n ? n->height : 0; }
  static NodePtr Make(Key key, ValuePtr value, NodePtr left, NodePtr right) {
    const int32_t h = 1 + std::max(Height(left), Height(right));
    return NodePtr::Make(Node{key, h, std::move(value), std::move(left), std::move(right)});
  }
  static NodePtr With(const Node& n, NodePtr left, NodePtr right) {
    return Make(n.key, n.value, std::move(left), std::move(right));
  }
  // Rebuilds (key, value, l, r) as a balanced node; l and r are AVL trees
  // whose heights differ by at most 2 (the AVL rebalancing cases).
  static NodePtr Balance(Key key, const ValuePtr& value, NodePtr l, NodePtr r) {
    const int hl = Height(l), hr = Height(r);
    if (hl > hr + 1) {
      if (Height(l->left) >= Height(l->right)) {  // single right rotation
        return Make(l->key, l->value, l->left, Make(key, value, l->right, std::move(r)));
      }
      const Node& lr = *l->right;  // double rotation
      return Make(lr.key, lr.value, Make(l->key, l->value, l->left, lr.left),
                  Make(key, value, lr.right, std::move(r)));
    }
    if (hr > hl + 1) {
      if (Height(r->right) >= Height(r->left)) {
        return Make(r->key, r->value, Make(key, value, std::move(l), r->left), r->right);
      }
      const Node& rl = *r->left;
      return Make(rl.key, rl.value, Make(key, value, std::move(l), rl.left),
                  Make(r->key, r->value, rl.right, r->right));
    }
    return Make(key, value, std::move(l), std::move(r));
  }
  static NodePtr SetRec(const NodePtr& n, Key key, ValuePtr value, bool* inserted) {
    if (!n) {
      *inserted = true;
      return Make(key, std::move(value), nullptr, nullptr);
    }
    if (key < n->key) return Balance(n->key, n->value, SetRec(n->left, key, std::move(value), inserted), n->right);
    if (n->key < key) return Balance(n->key, n->value, n->left, SetRec(n->right, key, std::move(value), inserted));
    return Make(key, std::move(value), n->left, n->right);  // replace: same shape
  }
  // The tree of l, (key, value) and r, where every key of l is below key and
  // every key of r above it, for AVL trees of any heights: down the taller
  // tree's inner spine to a subtree of about the other's height, then
  // rebalanced on the way up (each level is off by at most 2).
  // l and r by value: the callers hand over subtrees they drop (a move
  // saves an atomic increment and decrement a node).
  static NodePtr Join(NodePtr l, Key key, const ValuePtr& value, NodePtr r) {
    const int hl = Height(l), hr = Height(r);
    if (hl > hr + 1)
      return Balance(l->key, l->value, l->left, Join(l->right, key, value, std::move(r)));
    if (hr > hl + 1)
      return Balance(r->key, r->value, Join(std::move(l), key, value, r->left), r->right);
    return Make(key, value, std::move(l), std::move(r));
  }
  // A balanced tree of a sorted batch's values (erasures skipped).
  static NodePtr Build(const Replacement* begin, const Replacement* end) {
    std::vector<const Replacement*> present;
    present.reserve(static_cast<size_t>(end - begin));
    for (const Replacement* r = begin; r != end; ++r)
      if (r->second) present.push_back(r);
    return BuildRec(present.data(), present.data() + present.size());
  }
  static NodePtr BuildRec(const Replacement* const* begin, const Replacement* const* end) {
    if (begin == end) return nullptr;
    const Replacement* const* mid = begin + (end - begin) / 2;
    return Make((*mid)->first, (*mid)->second, BuildRec(begin, mid), BuildRec(mid + 1, end));
  }
  // l and r joined without a middle key (every key of l below every key of r).
  static NodePtr Join2(NodePtr l, NodePtr r) {
    if (!l) return r;
    if (!r) return l;
    NodePtr min;
    NodePtr rest = EraseMin(r, &min);
    return Join(std::move(l), min->key, min->value, std::move(rest));
  }
  struct Counts {
    size_t inserted = 0, erased = 0;
  };
  static NodePtr SetSortedRec(const NodePtr& n, const Replacement* begin, const Replacement* end,
                              Counts* counts) {
    if (begin == end) return n;  // nothing below changes: share the subtree
    if (!n) {
      for (const Replacement* r = begin; r != end; ++r) counts->inserted += r->second ? 1 : 0;
      return Build(begin, end);
    }
    const Replacement* mid = std::lower_bound(
        begin, end, n->key, [](const Replacement& r, Key key) { return r.first < key; });
    const bool here = mid != end && mid->first == n->key;
    NodePtr left = SetSortedRec(n->left, begin, mid, counts);
    NodePtr right = SetSortedRec(n->right, here ? mid + 1 : mid, end, counts);
    if (here && !mid->second) {
      ++counts->erased;
      return Join2(std::move(left), std::move(right));
    }
    // Only absent keys erased below: nothing changed, share the subtree.
    if (!here && left == n->left && right == n->right) return n;
    return Join(std::move(left), n->key, here ? mid->second : n->value, std::move(right));
  }
  static void FindSortedRec(const Node* n, const Key* begin, const Key* end, const Key* base,
                            const V** found) {
    while (n && begin != end) {
      const Key* lo = std::lower_bound(begin, end, n->key);
      const Key* hi = lo;
      while (hi != end && *hi == n->key) found[hi++ - base] = n->value.get();
      // Recurse into the smaller half-batch, loop on the other.
      if (lo - begin < end - hi) {
        FindSortedRec(n->left.get(), begin, lo, base, found);
        begin = hi;
        n = n->right.get();
      } else {
        FindSortedRec(n->right.get(), hi, end, base, found);
        end = lo;
        n = n->left.get();
      }
    }
  }
  // Removes the minimum of a non-empty tree, returning it in *min.
  static NodePtr EraseMin(const NodePtr& n, NodePtr* min) {
    if (!n->left) {
      *min = n;
      return n->right;
    }
    return Balance(n->key, n->value, EraseMin(n->left, min), n->right);
  }
  static NodePtr EraseRec(const NodePtr& n, Key key) {
    assert(n);
    if (key < n->key) return Balance(n->key, n->value, EraseRec(n->left, key), n->right);
    if (n->key < key) return Balance(n->key, n->value, n->left, EraseRec(n->right, key));
    if (!n->left) return n->right;
    if (!n->right) return n->left;
    NodePtr min;
    NodePtr right = EraseMin(n->right, &min);
    return Balance(min->key, min->value, n->left, std::move(right));
  }
  static void ForEachRec(const Node* n, const std::function<void(Key, const V&)>& fn) {
    while (n) {
      ForEachRec(n->left.get(), fn);
      fn(n->key, *n->value);
      n = n->right.get();
    }
  }
  // Height of the subtree, or -1 when an invariant fails.
  static int CheckRec(const Node* n, const Key* lo, const Key* hi, size_t* count) {
    if (!n) return 0;
    if ((lo && !(*lo < n->key)) || (hi && !(n->key < *hi)) || !n->value) return -1;
    ++*count;
    const int hl = CheckRec(n->left.get(), lo, &n->key, count);
    const int hr = CheckRec(n->right.get(), &n->key, hi, count);
    if (hl < 0 || hr < 0 || std::abs(hl - hr) > 1) return -1;
    const int h = 1 + std::max(hl, hr);
    return h == n->height ? h : -1;
  }

  NodePtr root_;
  size_t size_ = 0;
};

// The map of one particle: landmark id -> landmark EKF.
using LandmarkMap = PersistentMap<Landmark>;

}  // namespace rsslam
