#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <optional>
#include <vector>

#include "rsslam/core/landmark_map.h"
#include "rsslam/core/rng.h"

namespace rsslam {
namespace {

using IntMap = PersistentMap<int>;

TEST(LandmarkMap, OldVersionsAreUnchangedByUpdates) {
  IntMap a;
  for (int k = 0; k < 100; ++k) a.Set(k, k * 10);
  const IntMap b = a;  // O(1) copy: the same root
  EXPECT_EQ(a.root().get(), b.root().get());
  IntMap c = b;
  c.Set(42, -1);
  c.Set(1000, 7);
  c.Erase(3);
  // b still holds the old values and keys.
  EXPECT_EQ(*b.Find(42), 420);
  EXPECT_EQ(b.Find(1000), nullptr);
  ASSERT_NE(b.Find(3), nullptr);
  EXPECT_EQ(b.size(), 100u);
  EXPECT_EQ(*c.Find(42), -1);
  EXPECT_EQ(*c.Find(1000), 7);
  EXPECT_EQ(c.Find(3), nullptr);
  EXPECT_EQ(c.size(), 100u);
  EXPECT_TRUE(b.CheckInvariants());
  EXPECT_TRUE(c.CheckInvariants());
}

TEST(LandmarkMap, UpdateCopiesOnePathAndSharesTheRest) {
  IntMap a;
  const int m = 1 << 12;
  for (int k = 0; k < m; ++k) a.Set(k, k);
  IntMap b = a;
  const auto before = IntMap::Memory({&a, &b});
  EXPECT_EQ(before.unique_nodes, static_cast<size_t>(m));  // fully shared
  b.Set(1234, -5);  // replace: exactly one root-to-node path is new
  const auto after = IntMap::Memory({&a, &b});
  const size_t new_nodes = after.unique_nodes - before.unique_nodes;
  EXPECT_GE(new_nodes, 1u);
  EXPECT_LE(new_nodes, static_cast<size_t>(a.height()));
  EXPECT_EQ(after.unique_values, static_cast<size_t>(m) + 1);
  EXPECT_EQ(after.bytes, after.unique_nodes * IntMap::NodeBytes() + after.unique_values * IntMap::ValueBytes());
  // 100 copies with one update each: M + ~100 log M nodes, not 100 M.
  std::vector<IntMap> copies(100, a);
  std::vector<const IntMap*> ptrs;
  for (int i = 0; i < 100; ++i) {
    copies[i].Set(i * 37, i);
    ptrs.push_back(&copies[i]);
  }
  const auto many = IntMap::Memory(ptrs);
  EXPECT_LE(many.unique_nodes, static_cast<size_t>(m + 100 * a.height()));
}

TEST(LandmarkMap, SequentialInsertsStayBalanced) {
  IntMap a;
  const int m = 100000;
  for (int k = 0; k < m; ++k) a.Set(k, k);
  EXPECT_EQ(a.size(), static_cast<size_t>(m));
  EXPECT_TRUE(a.CheckInvariants());
  // AVL bound: height < 1.4405 log2(M + 2) - 0.3277.
  EXPECT_LT(a.height(), 1.4405 * std::log2(m + 2.0) - 0.3277);
  // Descending inserts too.
  IntMap d;
  for (int k = m; k > 0; --k) d.Set(k, k);
  EXPECT_LT(d.height(), 1.4405 * std::log2(m + 2.0) - 0.3277);
  // Erase every other key: still balanced and correct.
  for (int k = 0; k < m; k += 2) ASSERT_TRUE(a.Erase(k));
  EXPECT_FALSE(a.Erase(0));
  EXPECT_EQ(a.size(), static_cast<size_t>(m / 2));
  EXPECT_TRUE(a.CheckInvariants());
  EXPECT_LT(a.height(), 1.4405 * std::log2(m / 2 + 2.0) - 0.3277);
  EXPECT_EQ(a.Find(10), nullptr);
  EXPECT_EQ(*a.Find(11), 11);
}

TEST(LandmarkMap, RandomOperationsMatchStdMapAcrossVersions) {
  CounterRng rng(7, 0, 0, RngStream::kTest);
  IntMap map;
  std::map<int64_t, int> ref;
  std::vector<std::pair<IntMap, std::map<int64_t, int>>> snapshots;
  for (int op = 0; op < 20000; ++op) {
    const int64_t key = static_cast<int64_t>(rng.NextU32() % 2000);
    if (rng.Uniform() < 0.35) {
      EXPECT_EQ(map.Erase(key), ref.erase(key) == 1);
    } else {
      const int v = static_cast<int>(rng.NextU32() % 1000);
      map.Set(key, v);
      ref[key] = v;
    }
    if (op % 2000 == 0) snapshots.emplace_back(map, ref);
  }
  snapshots.emplace_back(map, ref);
  for (const auto& [m, r] : snapshots) {
    ASSERT_TRUE(m.CheckInvariants());
    ASSERT_EQ(m.size(), r.size());
    std::vector<int64_t> keys;
    for (const auto& kv : r) {
      keys.push_back(kv.first);
      ASSERT_NE(m.Find(kv.first), nullptr);
      EXPECT_EQ(*m.Find(kv.first), kv.second);
    }
    EXPECT_EQ(m.Keys(), keys);
  }
}

// Counts its live copies, to see when the map frees a value.
struct Tracked {
  explicit Tracked(int* live) : live(live) { ++*live; }
  Tracked(const Tracked& other) : live(other.live) { ++*live; }
  ~Tracked() { --*live; }
  int* live;
};

TEST(LandmarkMap, NodesAreFreedWhenNoVersionRefersToThem) {
  int live = 0;
  using TrackedMap = PersistentMap<Tracked>;
  auto value = TrackedMap::MakeValue(Tracked(&live));
  EXPECT_EQ(live, 1);
  {
    TrackedMap a;
    for (int k = 0; k < 50; ++k) a.Set(k, Tracked(&live));
    a.Set(60, value);
    value = nullptr;
    TrackedMap b = a;
    a.Erase(60);
    EXPECT_EQ(live, 51);  // b still holds the one under 60
    EXPECT_NE(b.Find(60), nullptr);
    b.Erase(60);
    EXPECT_EQ(live, 50);  // no version holds it now
  }
  EXPECT_EQ(live, 0);
}

// SetSorted on keys in the map gives the map that Set one key at a time
// gives, keeps the shape, leaves the old version alone, and creates only the
// union of the keys' paths.
TEST(LandmarkMap, SetSortedReplacingEqualsSetOneByOneAndCopiesTheUnionOfPaths) {
  const int m = 100000;
  IntMap base;
  for (int k = 0; k < m; ++k) base.Set(k, k);
  IntMap batched = base, one_by_one = base;
  std::vector<IntMap::Replacement> sorted;
  for (int k = 50000; k < 50400; ++k) {  // 400 nearby keys
    sorted.emplace_back(k, IntMap::MakeValue(-k));
    one_by_one.Set(k, -k);
  }
  sorted.emplace_back(99999, IntMap::MakeValue(7));  // and a far one
  one_by_one.Set(99999, 7);
  batched.SetSorted(sorted);
  ASSERT_TRUE(batched.CheckInvariants());
  EXPECT_EQ(batched.size(), base.size());
  EXPECT_EQ(batched.height(), base.height());
  for (int k = 0; k < m; k += 997) EXPECT_EQ(*batched.Find(k), *one_by_one.Find(k));
  for (const auto& r : sorted) EXPECT_EQ(*batched.Find(r.first), *r.second);
  EXPECT_EQ(*base.Find(50000), 50000);  // the old version is unchanged
  // The new version's own nodes are the union of the keys' paths (one at a
  // time ends with the same nodes, after allocating k log M on the way).
  const auto shared = IntMap::Memory({&base}).unique_nodes;
  const size_t batch_new = IntMap::Memory({&base, &batched}).unique_nodes - shared;
  std::cout << "[map numbers] 401 replacements in 1e5 keys (height " << base.height()
            << "): " << batch_new << " new nodes\n";
  EXPECT_LT(batch_new, sorted.size() + 3 * static_cast<size_t>(base.height()));
  EXPECT_EQ(batch_new, IntMap::Memory({&base, &one_by_one}).unique_nodes - shared);
  // Bad input changes nothing.
  const IntMap before = batched;
  std::vector<IntMap::Replacement> unsorted = {{6, IntMap::MakeValue(1)},
                                               {5, IntMap::MakeValue(1)}};
  EXPECT_THROW(batched.SetSorted(unsorted), std::logic_error);
  std::vector<IntMap::Replacement> twice = {{5, IntMap::MakeValue(1)},
                                            {5, IntMap::MakeValue(2)}};
  EXPECT_THROW(batched.SetSorted(twice), std::logic_error);
  EXPECT_EQ(batched.root(), before.root());
  EXPECT_EQ(*batched.Find(5), 5);
}

// FastSLAM's frame: new tracks (ids above every key) appended in one batch.
// The result is a valid AVL tree with the keys of Set one by one, and the
// batch allocates about the new nodes plus the rebalanced right spine.
TEST(LandmarkMap, SetSortedAppendingBuildsABalancedTreeFromFewNewNodes) {
  const int m = 100000, k = 400;
  IntMap base;
  for (int key = 0; key < m; ++key) base.Set(key, key);
  IntMap batched = base, one_by_one = base;
  std::vector<IntMap::Replacement> sorted;
  for (int key = m; key < m + k; ++key) {
    sorted.emplace_back(key, IntMap::MakeValue(-key));
    one_by_one.Set(key, -key);
  }
  batched.SetSorted(sorted);
  ASSERT_TRUE(batched.CheckInvariants());
  EXPECT_EQ(batched.size(), base.size() + k);
  EXPECT_EQ(batched.Keys(), one_by_one.Keys());
  EXPECT_EQ(*batched.Find(m + 17), -(m + 17));
  EXPECT_EQ(base.size(), size_t(m));
  EXPECT_EQ(base.Find(m), nullptr);
  const auto shared = IntMap::Memory({&base}).unique_nodes;
  const size_t batch_new = IntMap::Memory({&base, &batched}).unique_nodes - shared;
  std::cout << "[map numbers] " << k << " appended to 1e5 keys (height " << base.height()
            << "): " << batch_new << " new nodes\n";
  EXPECT_LT(batch_new, size_t(k) + 4 * static_cast<size_t>(base.height()));
}

// Random batches of insertions, replacements and erasures (of present and
// absent keys) against std::map: the same contents and a valid AVL tree
// after every batch, whatever the mix.
TEST(LandmarkMap, SetSortedMatchesAReferenceMapOverRandomBatches) {
  CounterRng rng(11, 0, 0, RngStream::kTest);
  IntMap map;
  std::map<int64_t, int> reference;
  size_t erased_present = 0, erased_absent = 0;
  for (int round = 0; round < 300; ++round) {
    std::map<int64_t, std::optional<int>> batch;  // nullopt: erase
    const int size = static_cast<int>(rng.Uniform() * 60);
    const double spread = round % 3 == 0 ? 50.0 : 5000.0;  // clustered or spread keys
    const double base_key = rng.Uniform() * 5000.0;
    // Erasure-heavy rounds empty parts of the tree, down to single nodes.
    const double erase_fraction = round % 4 == 0 ? 0.9 : 0.3;
    for (int i = 0; i < size; ++i) {
      const auto key = static_cast<int64_t>(base_key + rng.Uniform() * spread);
      if (rng.Uniform() < erase_fraction) batch[key] = std::nullopt;
      else batch[key] = round * 1000 + i;
    }
    std::vector<IntMap::Replacement> sorted;
    for (const auto& [key, value] : batch) {
      if (value) {
        sorted.emplace_back(key, IntMap::MakeValue(*value));
        reference[key] = *value;
      } else {
        sorted.emplace_back(key, nullptr);
        const bool present = reference.erase(key) == 1;
        erased_present += present ? 1 : 0;
        erased_absent += present ? 0 : 1;
      }
    }
    map.SetSorted(sorted);
    ASSERT_TRUE(map.CheckInvariants()) << "round " << round;
    ASSERT_EQ(map.size(), reference.size()) << "round " << round;
  }
  EXPECT_GT(erased_present, 500u);
  EXPECT_GT(erased_absent, 500u);
  EXPECT_GT(reference.size(), 500u);
  EXPECT_EQ(map.Keys().size(), reference.size());
  for (const auto& [key, value] : reference) EXPECT_EQ(*map.Find(key), value);
}

// Erasing in a batch leaves the other versions alone, shares what it does
// not touch, and erasing only absent keys copies nothing.
TEST(LandmarkMap, SetSortedErasesLikeEraseOneByOne) {
  IntMap base;
  for (int k = 0; k < 1000; ++k) base.Set(k, k);
  IntMap batched = base, one_by_one = base;
  std::vector<IntMap::Replacement> erase;
  for (int k = 100; k < 400; k += 3) {
    erase.emplace_back(k, nullptr);
    one_by_one.Erase(k);
  }
  batched.SetSorted(erase);
  EXPECT_EQ(batched.Keys(), one_by_one.Keys());
  EXPECT_TRUE(batched.CheckInvariants());
  EXPECT_EQ(base.size(), 1000u);
  EXPECT_NE(base.Find(100), nullptr);
  EXPECT_EQ(batched.Find(100), nullptr);
  // Far fewer nodes than 100 single erasures, each copying a root path.
  const size_t new_nodes = IntMap::Memory({&base, &batched}).unique_nodes - base.size();
  EXPECT_LT(new_nodes, 250u);

  IntMap absent = base;
  absent.SetSorted({{-5, nullptr}, {5000, nullptr}});
  EXPECT_EQ(absent.root(), base.root());
  EXPECT_EQ(absent.size(), 1000u);

  std::vector<IntMap::Replacement> all;
  for (int k = 0; k < 1000; ++k) all.emplace_back(k, nullptr);
  IntMap emptied = base;
  emptied.SetSorted(all);
  EXPECT_TRUE(emptied.empty());
  EXPECT_EQ(emptied.root(), nullptr);
}

TEST(LandmarkMap, FindSortedEqualsFindForEveryKeyOfABatch) {
  CounterRng rng(12, 0, 0, RngStream::kTest);
  IntMap map;
  for (int i = 0; i < 3000; ++i) {
    const auto key = static_cast<int64_t>(rng.Uniform() * 10000.0);
    map.Set(key, static_cast<int>(key) * 3);
  }
  std::vector<const int*> found;
  map.FindSorted({}, &found);
  EXPECT_TRUE(found.empty());
  for (int round = 0; round < 100; ++round) {
    // Present and absent keys, repeats, keys past both ends of the map.
    std::vector<int64_t> keys;
    const int size = 1 + static_cast<int>(rng.Uniform() * 400);
    for (int i = 0; i < size; ++i)
      keys.push_back(static_cast<int64_t>(rng.Uniform() * 10200.0) - 100);
    if (round % 2 == 0) keys.push_back(keys.front());
    std::sort(keys.begin(), keys.end());
    map.FindSorted(keys, &found);
    ASSERT_EQ(found.size(), keys.size());
    for (size_t i = 0; i < keys.size(); ++i)
      ASSERT_EQ(found[i], map.Find(keys[i])) << "round " << round << " key " << keys[i];
  }
  IntMap empty;
  empty.FindSorted({1, 2, 3}, &found);
  EXPECT_EQ(found, std::vector<const int*>(3, nullptr));
}

}  // namespace
}  // namespace rsslam
