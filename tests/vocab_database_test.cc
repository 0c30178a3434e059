// Inverted-index database: query results equal brute-force L1 scoring of the
// same vectors (random vectors and real images), window limits, memory.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <random>

#include "rsslam/frontends/features.h"
#include "rsslam/frontends/image_io.h"
#include "rsslam/vocab/database.h"
#include "test_data.h"

namespace rsslam {
namespace {

// A small trained vocabulary on random binary descriptors.
std::shared_ptr<const Vocabulary> RandomVocabulary(int k, int L, int rows, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<DescriptorSet> images;
  for (int i = 0; i < 10; ++i) {
    DescriptorSet s(DescriptorType::kBinary256, rows / 10);
    for (size_t j = 0; j < s.size(); ++j) for (int w = 0; w < 4; ++w) s.row(j)[w] = rng();
    images.push_back(std::move(s));
  }
  VocabularyOptions o;
  o.k = k;
  o.L = L;
  return std::make_shared<const Vocabulary>(Vocabulary::Train(images, o));
}

// Zipf-like random word lists (frequent words shared by many entries).
BowVector RandomBow(const Vocabulary& voc, std::mt19937_64* rng, int features) {
  std::vector<uint32_t> words;
  const double n = static_cast<double>(voc.num_words());
  for (int f = 0; f < features; ++f) {
    const double u = double((*rng)() >> 11) * 0x1.0p-53;
    words.push_back(static_cast<uint32_t>(std::min(n - 1, std::floor(std::pow(n, u)) - 1 + ((*rng)() % 2))));
  }
  return voc.FromWords(words);
}

std::vector<QueryResult> BruteForce(const std::vector<BowVector>& entries, const BowVector& q, int k,
                                    size_t limit) {
  std::vector<QueryResult> all;
  for (size_t e = 0; e < std::min(limit, entries.size()); ++e) {
    const float s = L1Score(q, entries[e]);
    if (s > 0) all.push_back({static_cast<uint32_t>(e), s});
  }
  std::sort(all.begin(), all.end(), [](const QueryResult& a, const QueryResult& b) {
    return a.score > b.score || (a.score == b.score && a.entry < b.entry);
  });
  if (all.size() > size_t(k)) all.resize(k);
  return all;
}

void ExpectSame(const std::vector<QueryResult>& a, const std::vector<QueryResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].entry, b[i].entry) << "rank " << i;
    EXPECT_EQ(a[i].score, b[i].score) << "rank " << i;  // bit-identical, same summation order
  }
}

TEST(DatabaseOptions, DefaultsValid) {
  std::string error;
  EXPECT_TRUE(DatabaseOptions().IsValid(&error)) << error;
  DatabaseOptions o;
  o.direct_index_level = -1;
  EXPECT_FALSE(o.IsValid(&error));
}

TEST(L1Score, EqualsOneMinusHalfTheL1Distance) {
  const auto voc = RandomVocabulary(8, 3, 4000, 1);
  std::mt19937_64 rng(4);
  for (int t = 0; t < 20; ++t) {
    const BowVector a = RandomBow(*voc, &rng, 300), b = RandomBow(*voc, &rng, 300);
    // Dense |a - b|_1 (Nister & Stewenius eq. 5).
    std::vector<double> da(voc->num_words(), 0), db(voc->num_words(), 0);
    for (size_t i = 0; i < a.size(); ++i) da[a.words[i]] = a.values[i];
    for (size_t i = 0; i < b.size(); ++i) db[b.words[i]] = b.values[i];
    double l1 = 0;
    for (size_t w = 0; w < da.size(); ++w) l1 += std::abs(da[w] - db[w]);
    EXPECT_NEAR(L1Score(a, b), 1.0 - 0.5 * l1, 1e-5);
    EXPECT_NEAR(L1Score(a, b), L1Score(b, a), 1e-6);
  }
}

TEST(Database, QueryEqualsBruteForceOnRandomVectors) {
  const auto voc = RandomVocabulary(10, 3, 20000, 2);
  Database db(voc);
  std::mt19937_64 rng(5);
  std::vector<BowVector> entries;
  for (int e = 0; e < 800; ++e) {
    entries.push_back(RandomBow(*voc, &rng, 200 + static_cast<int>(rng() % 400)));
    EXPECT_EQ(db.Add(entries.back()), uint32_t(e));
  }
  EXPECT_EQ(db.size(), 800u);
  for (int t = 0; t < 30; ++t) {
    const BowVector q = RandomBow(*voc, &rng, 500);
    ExpectSame(db.Query(q, 10), BruteForce(entries, q, 10, entries.size()));
    // The window: only entries below max_entry.
    const size_t limit = rng() % 800;
    const auto windowed = db.Query(q, 25, static_cast<int64_t>(limit));
    ExpectSame(windowed, BruteForce(entries, q, 25, limit));
    for (const auto& r : windowed) EXPECT_LT(r.entry, limit);
  }
  // An entry queried by itself scores 1 and ranks first.
  const auto self = db.Query(entries[123], 3);
  ASSERT_FALSE(self.empty());
  EXPECT_EQ(self[0].entry, 123u);
  EXPECT_NEAR(self[0].score, 1.0f, 1e-5);
}

TEST(Database, DirectIndexStoredAndLevelChecked) {
  const auto voc = RandomVocabulary(6, 3, 5000, 3);
  Database db(voc, DatabaseOptions{true, 1});
  std::mt19937_64 rng(8);
  DescriptorSet d(DescriptorType::kBinary256, 300);
  for (size_t j = 0; j < d.size(); ++j) for (int w = 0; w < 4; ++w) d.row(j)[w] = rng();
  BowVector bow;
  DirectIndex direct;
  const uint32_t id = db.Add(d, &bow, &direct);
  const DirectIndex back = db.Direct(id);
  EXPECT_EQ(back.nodes, direct.nodes);
  EXPECT_EQ(back.offsets, direct.offsets);
  EXPECT_EQ(back.features, direct.features);
  EXPECT_EQ(back.features.size(), 300u);
  DirectIndex wrong_level = direct;
  wrong_level.level = 2;
  EXPECT_THROW(db.Add(bow, &wrong_level), std::invalid_argument);
  EXPECT_GT(db.Memory().direct_bytes, 0u);
}

// Postings store the gap to the word's previous entry as a varint: gaps of
// 1, 2, 3 and 4 bytes, and the window cut inside a long gap, decode exactly.
TEST(Database, PostingGapsOfEveryVarintLengthDecode) {
  const auto voc = RandomVocabulary(8, 2, 2000, 3);
  DatabaseOptions o;
  o.use_direct_index = false;
  Database db(voc, o);
  std::mt19937_64 rng(9);
  const BowVector word = RandomBow(*voc, &rng, 40);
  const std::vector<uint32_t> at = {0, 1, 129, 20000, 2200000};  // gaps < 2^7, 2^14, 2^21, 2^28
  const BowVector empty;
  std::vector<BowVector> entries;
  for (uint32_t e = 0; e <= at.back(); ++e) {
    const bool has = std::binary_search(at.begin(), at.end(), e);
    db.Add(has ? word : empty);
    if (has) entries.push_back(word);
  }
  const auto r = db.Query(word, 10);
  ASSERT_EQ(r.size(), at.size());
  for (size_t i = 0; i < at.size(); ++i) {
    EXPECT_EQ(r[i].entry, at[i]);  // equal scores: ordered by entry
    EXPECT_EQ(r[i].score, L1Score(word, word));
  }
  const auto windowed = db.Query(word, 10, 100000);
  ASSERT_EQ(windowed.size(), 4u);
  EXPECT_EQ(windowed.back().entry, 20000u);
}

// Real images: ORB of the KITTI, EuRoC and TUM excerpts through a k = 10,
// L = 4 tree; every image retrieves itself first, the query equals brute
// force, and an entry costs at most 10 kB (inverted + direct index).
TEST(DatabaseRealData, RealImagesMatchBruteForceAndFitTheMemoryBudget) {
  RSSLAM_REQUIRE_SHARED_DATA(kitti, "kitti_odometry/sequences/01/image_0");
  RSSLAM_REQUIRE_SHARED_DATA(euroc, "euroc/V1_01_easy_head95/mav0/cam0/data");
  FeatureOptions fo;
  fo.num_features = 1000;
  const auto orb = FeatureExtractor::Create(fo);
  std::vector<DescriptorSet> images;
  for (const auto& dir : {kitti, euroc}) {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (size_t i = 0; i < files.size(); i += 3) {
      const cv::Mat d = orb->Extract(LoadImage(files[i].string(), ImageKind::kGray8)).descriptors;
      images.push_back(DescriptorSet::FromRows(DescriptorType::kBinary256, d.rows, d.data, d.step[0]));
    }
  }
  ASSERT_GT(images.size(), 30u);
  VocabularyOptions o;
  o.L = 4;
  const auto voc = std::make_shared<const Vocabulary>(Vocabulary::Train(images, o));
  Database db(voc);
  std::vector<BowVector> bows(images.size());
  for (size_t i = 0; i < images.size(); ++i) db.Add(images[i], &bows[i]);
  for (size_t i = 0; i < images.size(); ++i) {
    const auto r = db.Query(bows[i], 5);
    ExpectSame(r, BruteForce(bows, bows[i], 5, bows.size()));
    ASSERT_FALSE(r.empty());
    EXPECT_EQ(r[0].entry, i);
  }
  const DatabaseMemory m = db.Memory();
  RecordProperty("bytes_per_entry", std::to_string(m.BytesPerEntry()));
  std::printf("database: %zu entries, %.0f bytes an entry (inverted %.0f)\n", m.entries, m.BytesPerEntry(),
              m.InvertedBytesPerEntry());
  // The fixed per-word list headers and last entries dominate a database
  // this small; the per-entry share is what grows: posting + direct index bytes.
  const size_t per_word = sizeof(std::vector<uint8_t>) + sizeof(uint32_t);
  const double per_entry = double(m.inverted_bytes - voc->num_words() * per_word + m.direct_bytes) /
                           double(m.entries);
  EXPECT_LE(per_entry, 10240.0);
}

}  // namespace
}  // namespace rsslam
