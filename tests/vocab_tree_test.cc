// Vocabulary tree: clustering, determinism, transform, and the binary file
// (exact round trip, corrupted and truncated files rejected).
#include <gtest/gtest.h>

#include <cstring>
#include <iostream>
#include <limits>
#include <filesystem>
#include <fstream>
#include <array>
#include <map>
#include <random>

#include "rsslam/core/errors.h"
#include "rsslam/core/hamming.h"
#include "rsslam/frontends/features.h"
#include "rsslam/frontends/image_io.h"
#include "rsslam/vocab/vocabulary.h"
#include "test_data.h"

namespace rsslam {
namespace {

// `clusters` random 256-bit centres; each image holds `per_image`
// descriptors, each a centre with `flips` random bits flipped.
std::vector<DescriptorSet> ClusteredBinary(int clusters, int images, int per_image, int flips, uint64_t seed,
                                           std::vector<std::vector<int>>* truth = nullptr) {
  std::mt19937_64 rng(seed);
  std::vector<std::array<uint64_t, 4>> centres(clusters);
  for (auto& c : centres) for (auto& w : c) w = rng();
  std::vector<DescriptorSet> out;
  if (truth) truth->assign(images, {});
  for (int i = 0; i < images; ++i) {
    DescriptorSet set(DescriptorType::kBinary256);
    for (int j = 0; j < per_image; ++j) {
      const int c = static_cast<int>(rng() % clusters);
      std::array<uint64_t, 4> d = centres[c];
      for (int f = 0; f < flips; ++f) {
        const int bit = static_cast<int>(rng() % 256);
        d[bit / 64] ^= uint64_t(1) << (bit % 64);
      }
      set.AppendRow(d.data());
      if (truth) (*truth)[i].push_back(c);
    }
    out.push_back(std::move(set));
  }
  return out;
}

std::vector<DescriptorSet> ClusteredFloat(int clusters, int images, int per_image, double sigma, uint64_t seed,
                                          std::vector<std::vector<int>>* truth) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n01(0, 1);
  std::vector<std::vector<float>> centres(clusters, std::vector<float>(128));
  for (auto& c : centres) for (auto& v : c) v = 100.0f * n01(rng);
  std::vector<DescriptorSet> out;
  truth->assign(images, {});
  for (int i = 0; i < images; ++i) {
    DescriptorSet set(DescriptorType::kFloat128);
    for (int j = 0; j < per_image; ++j) {
      const int c = static_cast<int>(rng() % clusters);
      std::vector<float> d = centres[c];
      for (auto& v : d) v += static_cast<float>(sigma) * n01(rng);
      set.AppendRow(d.data());
      (*truth)[i].push_back(c);
    }
    out.push_back(std::move(set));
  }
  return out;
}

std::vector<uint8_t> ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::filesystem::path& p, const std::vector<uint8_t>& b) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(b.data()), b.size());
}

// Fraction of descriptor pairs from the same true cluster that share a word.
double SameClusterSameWord(const Vocabulary& voc, const std::vector<DescriptorSet>& images,
                           const std::vector<std::vector<int>>& truth, int clusters) {
  std::vector<std::map<uint32_t, int>> words_of(clusters);
  for (size_t i = 0; i < images.size(); ++i)
    for (size_t j = 0; j < images[i].size(); ++j) ++words_of[truth[i][j]][voc.Quantize(images[i].row(j))];
  double agree = 0, total = 0;
  for (const auto& m : words_of) {
    int sum = 0, best = 0;
    for (const auto& [w, n] : m) { sum += n; best = std::max(best, n); }
    agree += best;
    total += sum;
  }
  return agree / total;
}

TEST(VocabularyOptions, DefaultsAreValidAndBadValuesAreNamed) {
  std::string error;
  EXPECT_TRUE(VocabularyOptions().IsValid(&error)) << error;
  VocabularyOptions o;
  o.k = 1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("k"), std::string::npos);
  o = VocabularyOptions();
  o.L = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(WordWeightingFromString("bm25"), std::invalid_argument);
  EXPECT_EQ(WordWeightingFromString(ToString(WordWeighting::kTf)), WordWeighting::kTf);
  EXPECT_EQ(DescriptorTypeFromString(ToString(DescriptorType::kFloat128)), DescriptorType::kFloat128);
}

TEST(Descriptors, HammingAndNearestMatchANaiveCount) {
  std::mt19937_64 rng(3);
  DescriptorSet rows(DescriptorType::kBinary256, 37);
  for (size_t i = 0; i < rows.size(); ++i) for (int w = 0; w < 4; ++w) rows.row(i)[w] = rng();
  uint64_t q[4] = {rng(), rng(), rng(), rng()};
  int naive_best = -1, naive_d = 1000;
  for (size_t i = 0; i < rows.size(); ++i) {
    int d = 0;
    const uint8_t* a = rows.row_bytes_ptr(i);
    const uint8_t* b = reinterpret_cast<const uint8_t*>(q);
    for (int byte = 0; byte < 32; ++byte) for (int bit = 0; bit < 8; ++bit) d += ((a[byte] ^ b[byte]) >> bit) & 1;
    EXPECT_EQ(HammingDistance256(rows.row(i), q), uint32_t(d));
    if (d < naive_d) { naive_d = d; naive_best = static_cast<int>(i); }
  }
  double d = 0;
  EXPECT_EQ(NearestRow(DescriptorType::kBinary256, rows.row(0), 37, q, &d), naive_best);
  EXPECT_EQ(d, naive_d);
}

// Every kernel this CPU has gives the naive count, for 256-bit and wider
// rows and for row counts around the AVX-512 kernel's blocks of 8.
TEST(Descriptors, EveryHammingKernelMatchesANaiveCount) {
  std::mt19937_64 rng(5);
  int kernels_run = 0;
  for (HammingKernel kernel :
       {HammingKernel::kGeneric, HammingKernel::kPopcnt, HammingKernel::kAvx512}) {
    if (!HammingKernelSupported(kernel)) {
      std::cout << "[ SKIPPED ] kernel " << ToString(kernel) << ": not on this CPU\n";
      EXPECT_THROW(HammingDistancesWith(kernel, nullptr, 0, 4, nullptr, nullptr),
                   std::invalid_argument);
      continue;
    }
    ++kernels_run;
    for (int words : {4, 8}) {
      for (int n : {0, 1, 7, 8, 9, 16, 23, 64, 101}) {
        std::vector<uint64_t> rows(size_t(n) * words), q(words);
        for (auto& w : rows) w = rng();
        for (auto& w : q) w = rng();
        if (n > 3) rows[3 * words] = q[0];  // a zero word
        std::vector<uint32_t> out(n, 12345);
        HammingDistancesWith(kernel, rows.data(), n, words, q.data(), out.data());
        for (int i = 0; i < n; ++i) {
          uint32_t d = 0;
          for (int w = 0; w < words; ++w)
            for (int bit = 0; bit < 64; ++bit) d += ((rows[size_t(i) * words + w] ^ q[w]) >> bit) & 1;
          ASSERT_EQ(out[i], d) << ToString(kernel) << " words " << words << " n " << n << " row " << i;
        }
      }
    }
  }
  EXPECT_GE(kernels_run, 1);
  EXPECT_TRUE(HammingKernelSupported(HammingKernelInUse()));
  std::cout << "Hamming kernel in use: " << ToString(HammingKernelInUse()) << "\n";
}

// The distances with every row's running nearest query: over queries in
// ascending order, every kernel gives the naive scan's nearest (the first on
// ties) for row counts around the AVX-512 kernel's blocks of 16.
TEST(Descriptors, EveryHammingKernelKeepsEachRowsNearestQuery) {
  std::mt19937_64 rng(11);
  int kernels_run = 0;
  for (HammingKernel kernel :
       {HammingKernel::kGeneric, HammingKernel::kPopcnt, HammingKernel::kAvx512}) {
    if (!HammingKernelSupported(kernel)) {
      EXPECT_THROW(HammingDistancesAndNearestWith(kernel, nullptr, 0, 4, nullptr, 0, nullptr,
                                                  nullptr, nullptr),
                   std::invalid_argument);
      continue;
    }
    ++kernels_run;
    for (int words : {4, 8}) {
      for (int n : {0, 1, 15, 16, 17, 31, 32, 33, 100}) {
        // Few distinct bits, so that distances tie often.
        auto word = [&] { return rng() & rng() & rng() & 0x0F0F0F0F0F0F0F0Full; };
        std::vector<uint64_t> rows(size_t(n) * words);
        for (auto& w : rows) w = word();
        const int num_queries = 9;
        std::vector<uint64_t> queries(size_t(num_queries) * words);
        for (auto& w : queries) w = word();
        std::vector<uint32_t> nearest_d(n, std::numeric_limits<uint32_t>::max()), out(n);
        std::vector<int32_t> nearest_q(n, -1);
        std::vector<uint32_t> naive_d(n, std::numeric_limits<uint32_t>::max());
        std::vector<int32_t> naive_q(n, -1);
        for (int32_t query = 0; query < num_queries; ++query) {
          const uint64_t* q = &queries[size_t(query) * words];
          HammingDistancesAndNearestWith(kernel, rows.data(), n, words, q, query, out.data(),
                                         nearest_d.data(), nearest_q.data());
          for (int i = 0; i < n; ++i) {
            uint32_t d = 0;
            for (int w = 0; w < words; ++w) d += __builtin_popcountll(rows[size_t(i) * words + w] ^ q[w]);
            ASSERT_EQ(out[i], d) << ToString(kernel) << " n " << n << " row " << i;
            if (d < naive_d[i]) {
              naive_d[i] = d;
              naive_q[i] = query;
            }
          }
        }
        EXPECT_EQ(nearest_d, naive_d) << ToString(kernel) << " words " << words << " n " << n;
        EXPECT_EQ(nearest_q, naive_q) << ToString(kernel) << " words " << words << " n " << n;
      }
    }
  }
  EXPECT_GE(kernels_run, 1);
}

TEST(VocabularyTree, BinaryClustersRecoveredAndTreeShapeBounded) {
  std::vector<std::vector<int>> truth;
  const auto images = ClusteredBinary(100, 40, 250, 12, 7, &truth);
  VocabularyOptions o;
  o.k = 10;
  o.L = 2;
  const Vocabulary voc = Vocabulary::Train(images, o);
  EXPECT_LE(voc.num_words(), 100u);
  EXPECT_GE(voc.num_words(), 60u);
  EXPECT_LE(voc.num_nodes(), 1u + 10u + 100u);
  // 12 flipped bits against ~128 between random centres: descriptors of one
  // true cluster fall into one word.
  EXPECT_GT(SameClusterSameWord(voc, images, truth, 100), 0.95);
  for (size_t w = 0; w < voc.num_words(); ++w) EXPECT_GE(voc.weight(w), 0.0f);
}

TEST(VocabularyTree, FloatClustersRecovered) {
  std::vector<std::vector<int>> truth;
  const auto images = ClusteredFloat(50, 20, 200, 5.0, 9, &truth);
  VocabularyOptions o;
  o.k = 8;
  o.L = 2;
  const Vocabulary voc = Vocabulary::Train(images, o);
  EXPECT_EQ(voc.type(), DescriptorType::kFloat128);
  // k-means local minima may split a true cluster over two leaves.
  EXPECT_GT(SameClusterSameWord(voc, images, truth, 50), 0.9);
}

TEST(VocabularyTree, DeterministicForASeedAndAnyThreadCount) {
  const auto images = ClusteredBinary(300, 30, 300, 20, 11);
  VocabularyOptions o;
  o.k = 6;
  o.L = 4;
  o.num_threads = 1;
  const Vocabulary a = Vocabulary::Train(images, o);
  o.num_threads = 2;
  const Vocabulary b = Vocabulary::Train(images, o);
  EXPECT_EQ(a.arrays().centres, b.arrays().centres);
  EXPECT_EQ(a.arrays().first_child, b.arrays().first_child);
  EXPECT_EQ(a.arrays().weights, b.arrays().weights);
  o.seed = 2;
  const Vocabulary c = Vocabulary::Train(images, o);
  EXPECT_NE(a.arrays().centres, c.arrays().centres);
}

TEST(VocabularyTree, TransformIsL1NormalisedSortedAndDirectIndexCoversAllFeatures) {
  const auto images = ClusteredBinary(200, 20, 300, 15, 5);
  VocabularyOptions o;
  o.k = 5;
  o.L = 4;
  const Vocabulary voc = Vocabulary::Train(images, o);
  BowVector bow;
  DirectIndex direct;
  voc.Transform(images[3], &bow, &direct, 2);
  ASSERT_FALSE(bow.words.empty());
  double sum = 0;
  for (size_t i = 0; i < bow.size(); ++i) {
    sum += bow.values[i];
    EXPECT_GT(bow.values[i], 0);
    if (i) {
      EXPECT_LT(bow.words[i - 1], bow.words[i]);
    }
  }
  EXPECT_NEAR(sum, 1.0, 1e-5);
  EXPECT_NEAR(L1Score(bow, bow), 1.0, 1e-5);
  // Every feature once, under a node of level 2 (or a shallower leaf) that
  // is an ancestor of its word.
  ASSERT_EQ(direct.offsets.size(), direct.nodes.size() + 1);
  std::vector<int> seen(images[3].size(), 0);
  for (size_t j = 0; j < direct.nodes.size(); ++j) {
    EXPECT_LE(voc.NodeLevel(direct.nodes[j]), 2);
    if (j) {
      EXPECT_LT(direct.nodes[j - 1], direct.nodes[j]);
    }
    for (uint32_t f = direct.offsets[j]; f < direct.offsets[j + 1]; ++f) {
      ++seen[direct.features[f]];
      if (f > direct.offsets[j]) {
        EXPECT_LT(direct.features[f - 1], direct.features[f]);  // increasing within a node
      }
      uint32_t node = 0;
      voc.Quantize(images[3].row(direct.features[f]), 2, &node);
      EXPECT_EQ(node, direct.nodes[j]);
    }
  }
  for (int s : seen) EXPECT_EQ(s, 1);
  // Transform gives each descriptor Quantize's word.
  std::vector<uint32_t> words;
  for (size_t j = 0; j < images[3].size(); ++j) words.push_back(voc.Quantize(images[3].row(j)));
  const BowVector one_by_one = voc.FromWords(words);
  EXPECT_EQ(one_by_one.words, bow.words);
  EXPECT_EQ(one_by_one.values, bow.values);
  DescriptorSet wrong(DescriptorType::kFloat128, 2);
  EXPECT_THROW(voc.Transform(wrong, &bow), std::invalid_argument);
  EXPECT_THROW(voc.FromWords({0, static_cast<uint32_t>(voc.num_words())}), std::invalid_argument);
}

TEST(VocabularyFile, RoundTripIsExact) {
  testing::TempDir dir;
  const auto images = ClusteredBinary(200, 20, 300, 15, 5);
  VocabularyOptions o;
  o.k = 5;
  o.L = 4;
  const Vocabulary voc = Vocabulary::Train(images, o);
  const auto path = dir.path() / "voc.bin";
  voc.Save(path.string());
  const Vocabulary back = Vocabulary::Load(path.string());
  EXPECT_EQ(back.k(), voc.k());
  EXPECT_EQ(back.L(), voc.L());
  EXPECT_EQ(back.type(), voc.type());
  EXPECT_EQ(back.weighting(), voc.weighting());
  EXPECT_EQ(back.arrays().centres, voc.arrays().centres);
  EXPECT_EQ(back.arrays().first_child, voc.arrays().first_child);
  EXPECT_EQ(back.arrays().num_children, voc.arrays().num_children);
  EXPECT_EQ(back.arrays().word_of_node, voc.arrays().word_of_node);
  EXPECT_EQ(back.arrays().node_of_word, voc.arrays().node_of_word);
  EXPECT_EQ(back.arrays().weights, voc.arrays().weights);
  // Saving the loaded tree gives the same bytes.
  const auto path2 = dir.path() / "voc2.bin";
  back.Save(path2.string());
  EXPECT_EQ(ReadBytes(path), ReadBytes(path2));
  BowVector a, b;
  voc.Transform(images[0], &a);
  back.Transform(images[0], &b);
  EXPECT_EQ(a.words, b.words);
  EXPECT_EQ(a.values, b.values);
}

TEST(VocabularyFile, CorruptedTruncatedAndForeignFilesAreRejectedWithTheReason) {
  testing::TempDir dir;
  std::vector<std::vector<int>> truth;
  const auto images = ClusteredFloat(20, 5, 100, 5.0, 1, &truth);
  VocabularyOptions o;
  o.k = 4;
  o.L = 2;
  const auto path = dir.path() / "voc.bin";
  Vocabulary::Train(images, o).Save(path.string());
  const std::vector<uint8_t> good = ReadBytes(path);
  auto expect_error = [&](const std::vector<uint8_t>& bytes, const std::string& what) {
    const auto p = dir.path() / "bad.bin";
    WriteBytes(p, bytes);
    try {
      Vocabulary::Load(p.string());
      ADD_FAILURE() << "accepted a file that should fail with: " << what;
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), p.string());
      EXPECT_NE(e.detail().find(what), std::string::npos) << e.what();
    }
  };
  for (size_t at : {size_t(100), good.size() / 2, good.size() - 1}) {
    std::vector<uint8_t> bad = good;
    bad[at] ^= 0x10;
    expect_error(bad, "checksum mismatch");
  }
  std::vector<uint8_t> bad = good;
  bad[20] ^= 1;  // a header field (k): covered by the checksum too
  expect_error(bad, "checksum mismatch");
  expect_error(std::vector<uint8_t>(good.begin(), good.end() - 7), "truncated");
  expect_error(std::vector<uint8_t>(good.begin(), good.begin() + 30), "truncated");
  bad = good;
  bad[0] = 'X';
  expect_error(bad, "bad magic");
  bad = good;
  bad[8] = 9;
  expect_error(bad, "version 9");
  EXPECT_THROW(Vocabulary::Load((dir.path() / "absent.bin").string()), InputError);
}

TEST(VocabularyFromArrays, RejectsInconsistentTrees) {
  const auto images = ClusteredBinary(50, 5, 200, 10, 2);
  VocabularyOptions o;
  o.k = 4;
  o.L = 2;
  Vocabulary::Arrays a = Vocabulary::Train(images, o).arrays();
  Vocabulary::Arrays b = a;
  b.num_children[0] = 9;
  EXPECT_THROW(Vocabulary::FromArrays(b), std::invalid_argument);
  b = a;
  b.weights.pop_back();
  EXPECT_THROW(Vocabulary::FromArrays(b), std::invalid_argument);
  b = a;
  b.centres.pop_back();
  EXPECT_THROW(Vocabulary::FromArrays(b), std::invalid_argument);
}

// Real ORB descriptors: a tree trained on KITTI 06 images puts each image's
// own descriptors back into its most similar image and is deterministic.
TEST(VocabularyTreeRealData, KittiImagesRetrieveThemselves) {
  RSSLAM_REQUIRE_SHARED_DATA(dir, "kitti_odometry/sequences/06/image_0");
  FeatureOptions fo;
  fo.num_features = 1000;
  const auto orb = FeatureExtractor::Create(fo);
  std::vector<DescriptorSet> images;
  for (int i = 0; i <= 50; i += 5) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", i);
    const cv::Mat img = LoadImage((dir / name).string(), ImageKind::kGray8);
    const cv::Mat d = orb->Extract(img).descriptors;
    images.push_back(DescriptorSet::FromRows(DescriptorType::kBinary256, d.rows, d.data, d.step[0]));
  }
  VocabularyOptions o;
  o.k = 10;
  o.L = 3;
  const Vocabulary voc = Vocabulary::Train(images, o);
  EXPECT_GT(voc.num_words(), 500u);
  std::vector<BowVector> bows(images.size());
  for (size_t i = 0; i < images.size(); ++i) voc.Transform(images[i], &bows[i]);
  for (size_t i = 0; i < images.size(); ++i) {
    for (size_t j = 0; j < images.size(); ++j) {
      if (j != i) {
        EXPECT_LT(L1Score(bows[i], bows[j]), L1Score(bows[i], bows[i])) << i << " " << j;
      }
    }
    // Consecutive excerpts (5 frames apart) share more than distant ones.
    if (i + 5 < images.size()) {
      EXPECT_GT(L1Score(bows[i], bows[i + 1]), L1Score(bows[i], bows[i + 5]));
    }
  }
}

}  // namespace
}  // namespace rsslam
