// `rsslam bench vocab [--quick]`: the issue 7 benchmark. A k = 10, L = 5 ORB
// vocabulary trained on every image of ../shared/data (KITTI 01/06 left and
// right, EuRoC cam0/cam1, TUM rgb, ScanNet; 1000 ORB an image), then:
// training time, load time (this vocabulary, and a synthetic full k = 10,
// L = 6 tree of 1e6 words), transform of 1000 descriptors, and query time
// over databases of 1e3, 1e4, 1e5 entries with their bytes an entry and a
// top-10 check against brute-force scoring.
//
// Database entries: the real images give only ~430 vectors, so entry e is
// image (e mod N)'s per-feature word list with 30% of its features replaced
// by the words of random features of random images (word frequencies stay
// those of real images), a deterministic function of e (so brute force can
// regenerate it instead of holding 1e5 vectors). The direct index of an
// entry groups its features by the level-2 ancestor of their word.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sstream>

#include "command.h"
#include "rsslam/frontends/features.h"
#include "rsslam/vocab/database.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam::app {

std::vector<std::string> ExpandImageArguments(const std::vector<std::string>& args);  // cmd_vocab.cc
std::vector<DescriptorSet> ExtractDescriptors(const std::vector<std::string>& files,
                                              const FeatureOptions& features, bool progress);

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

std::string SharedData() {
  const char* env = std::getenv("RSSLAM_SHARED_DATA");
  if (env && *env) return env;
  for (const char* c : {"../shared/data", "../../shared/data", "/work/shared/data"})
    if (std::filesystem::exists(c)) return c;
  return "../shared/data";
}

// A full k-ary tree of depth L with random centres: the storage benchmark.
Vocabulary FullRandomTree(int k, int L, uint64_t seed) {
  Vocabulary::Arrays a;
  a.k = k;
  a.L = L;
  std::vector<uint32_t> level_begin{0};
  size_t count = 1, total = 1;
  for (int l = 1; l <= L; ++l) { count *= k; level_begin.push_back(static_cast<uint32_t>(total)); total += count; }
  a.first_child.assign(total, 0);
  a.num_children.assign(total, 0);
  a.word_of_node.assign(total, -1);
  std::mt19937_64 rng(seed);
  a.centres.resize(total * 4);
  for (auto& w : a.centres) w = rng();
  for (size_t n = 0; n < level_begin.back(); ++n) {
    a.first_child[n] = static_cast<uint32_t>(1 + n * k);
    a.num_children[n] = k;
  }
  for (size_t n = level_begin.back(); n < total; ++n) {
    a.word_of_node[n] = static_cast<int32_t>(a.node_of_word.size());
    a.node_of_word.push_back(static_cast<uint32_t>(n));
    a.weights.push_back(1.0f + float(rng() % 1000) / 1000.0f);
  }
  return Vocabulary::FromArrays(std::move(a));
}

struct EntryMaker {
  const Vocabulary* voc;
  std::vector<std::vector<uint32_t>> image_words;  // per real image, per feature
  std::vector<uint32_t> all_words;                 // every feature of every image
  std::vector<uint32_t> ancestor;                  // word -> node at level 2 (or shallower leaf)

  std::vector<uint32_t> Words(uint64_t e, uint64_t salt) const {
    std::mt19937_64 rng(e * 0x9e3779b97f4a7c15ull + salt);
    std::vector<uint32_t> w = image_words[e % image_words.size()];
    for (auto& x : w)
      if (rng() % 10 < 3) x = all_words[rng() % all_words.size()];
    return w;
  }
  DirectIndex Direct(const std::vector<uint32_t>& words) const {
    std::vector<uint64_t> nf(words.size());
    for (size_t i = 0; i < words.size(); ++i) nf[i] = (uint64_t(ancestor[words[i]]) << 32) | i;
    std::sort(nf.begin(), nf.end());
    DirectIndex d;
    d.level = 2;
    for (size_t i = 0; i < nf.size(); ++i) {
      const uint32_t node = uint32_t(nf[i] >> 32);
      if (d.nodes.empty() || d.nodes.back() != node) { d.nodes.push_back(node); d.offsets.push_back(uint32_t(i)); }
      d.features.push_back(uint32_t(nf[i]));
    }
    d.offsets.push_back(uint32_t(nf.size()));
    return d;
  }
};

std::vector<std::string> Run(bool quick) {
  std::vector<std::string> rows;
  const std::string data = SharedData();
  std::vector<std::string> dirs;
  for (const char* d : {"kitti_odometry", "euroc", "tum_rgbd/rgbd_dataset_freiburg1_desk_head9/rgb", "scannet_pairs"})
    dirs.push_back(data + "/" + d);
  std::vector<std::string> files;
  for (const std::string& f : ExpandImageArguments(dirs))
    if (f.find("/depth/") == std::string::npos) files.push_back(f);
  if (quick) {
    std::vector<std::string> some;
    for (size_t i = 0; i < files.size(); i += 4) some.push_back(files[i]);
    files.swap(some);
  }
  FeatureOptions fo;
  fo.num_features = 1000;
  auto t0 = Clock::now();
  const std::vector<DescriptorSet> images = ExtractDescriptors(files, fo, true);
  const double extract_s = Seconds(t0);
  size_t total = 0;
  for (const auto& s : images) total += s.size();

  VocabularyOptions vo;
  vo.k = 10;
  vo.L = quick ? 4 : 5;
  vo.num_threads = 2;
  t0 = Clock::now();
  const auto voc = std::make_shared<const Vocabulary>(Vocabulary::Train(images, vo));
  const double train_s = Seconds(t0);
  const std::string path = (std::filesystem::temp_directory_path() / "rsslam_bench_vocab.bin").string();
  voc->Save(path);
  const size_t file_bytes = std::filesystem::file_size(path);
  t0 = Clock::now();
  const Vocabulary loaded = Vocabulary::Load(path);
  const double load_s = Seconds(t0);
  std::filesystem::remove(path);

  std::printf("\nvocab: %zu images, %zu ORB descriptors (extraction %.1f s), k = %d, L = %d, %zu words, 2 threads\n",
              images.size(), total, extract_s, vo.k, vo.L, voc->num_words());
  std::printf("%-40s %12s %12s\n", "measure", "value", "target");
  auto row = [&](const std::string& name, double value, const std::string& unit, const std::string& target) {
    std::printf("%-40s %9.3f %-3s %12s\n", name.c_str(), value, unit.c_str(), target.c_str());
    std::ostringstream os;
    os << "{\"measure\": \"" << name << "\", \"value\": " << value << ", \"unit\": \"" << unit
       << "\", \"target\": \"" << target << "\", \"descriptors\": " << total << ", \"words\": " << voc->num_words()
       << "}";
    rows.push_back(os.str());
  };
  row("training time", train_s, "s", "(DBoW2 37 s)");
  row("load time (" + std::to_string(voc->num_words()) + " words, " + std::to_string(file_bytes >> 20) + " MB)",
      load_s, "s", "< 1 s");
  {
    const Vocabulary big = FullRandomTree(10, 6, 3);
    const std::string big_path = (std::filesystem::temp_directory_path() / "rsslam_bench_vocab_1m.bin").string();
    big.Save(big_path);
    const size_t big_bytes = std::filesystem::file_size(big_path);
    std::vector<double> s;
    for (int i = 0; i < 3; ++i) {
      t0 = Clock::now();
      const Vocabulary v = Vocabulary::Load(big_path);

      s.push_back(Seconds(t0));
      if (v.num_words() != big.num_words()) std::printf("load of the 1M tree lost words\n");
    }
    std::filesystem::remove(big_path);
    row("load time (1e6 words, " + std::to_string(big_bytes >> 20) + " MB, median of 3)", Median(s), "s", "< 1 s");
  }

  // Transform: every image's descriptors cut to 1000 rows.
  std::vector<double> ms;
  BowVector bow;
  DirectIndex direct;
  for (int rep = 0; rep < (quick ? 1 : 3); ++rep)
    for (const auto& img : images) {
      if (img.size() < 1000) continue;
      std::vector<uint32_t> first(1000);
      for (uint32_t i = 0; i < 1000; ++i) first[i] = i;
      const DescriptorSet d = img.Subset(first);
      t0 = Clock::now();
      voc->Transform(d, &bow, &direct, 2);
      ms.push_back(1e3 * Seconds(t0));
    }
  row("transform 1000 ORB (median, + direct idx)", Median(ms), "ms", "<= 0.7 ms");

  // Databases.
  EntryMaker maker;
  maker.voc = voc.get();
  for (const auto& img : images) {
    std::vector<uint32_t> w(img.size());
    for (size_t i = 0; i < img.size(); ++i) w[i] = voc->Quantize(img.row(i));
    maker.all_words.insert(maker.all_words.end(), w.begin(), w.end());
    maker.image_words.push_back(std::move(w));
  }
  maker.ancestor.assign(voc->num_words(), 0);
  {
    const auto& a = voc->arrays();
    std::vector<std::pair<uint32_t, uint32_t>> stack;  // (node, its level-2 ancestor)
    stack.push_back({0, 0});
    while (!stack.empty()) {
      auto [n, anc] = stack.back();
      stack.pop_back();
      if (voc->NodeLevel(n) <= 2) anc = n;
      if (a.num_children[n] == 0) maker.ancestor[a.word_of_node[n]] = anc;
      for (uint32_t c = 0; c < a.num_children[n]; ++c) stack.push_back({a.first_child[n] + c, anc});
    }
  }
  Database db(voc);
  const std::vector<size_t> sizes = quick ? std::vector<size_t>{1000, 10000} : std::vector<size_t>{1000, 10000, 100000};
  const int num_queries = 200, checked = 10, top = 10;
  std::vector<BowVector> queries(num_queries);
  for (int q = 0; q < num_queries; ++q) queries[q] = voc->FromWords(maker.Words(q * 7919 + 13, 0xabcdef));
  double fill_s = 0;
  for (size_t target : sizes) {
    t0 = Clock::now();
    while (db.size() < target) {
      const std::vector<uint32_t> w = maker.Words(db.size(), 0);
      const DirectIndex d = maker.Direct(w);
      db.Add(voc->FromWords(w), &d);
    }
    fill_s += Seconds(t0);
    std::vector<double> qms;
    std::vector<std::vector<QueryResult>> results(num_queries);
    for (int q = 0; q < num_queries; ++q) {
      t0 = Clock::now();
      results[q] = db.Query(queries[q], top);
      qms.push_back(1e3 * Seconds(t0));
    }
    // Brute force: every entry regenerated and scored against the checked queries.
    std::vector<std::vector<QueryResult>> brute(checked);
    for (size_t e = 0; e < db.size(); ++e) {
      const BowVector v = voc->FromWords(maker.Words(e, 0));
      for (int q = 0; q < checked; ++q) {
        const float s = L1Score(queries[q], v);
        if (s > 0) brute[q].push_back({uint32_t(e), s});
      }
    }
    int same = 0;
    for (int q = 0; q < checked; ++q) {
      auto& b = brute[q];
      std::sort(b.begin(), b.end(), [](const QueryResult& x, const QueryResult& y) {
        return x.score > y.score || (x.score == y.score && x.entry < y.entry);
      });
      b.resize(std::min<size_t>(b.size(), top));
      bool equal = b.size() == results[q].size();
      for (size_t i = 0; equal && i < b.size(); ++i)
        equal = b[i].entry == results[q][i].entry && b[i].score == results[q][i].score;
      same += equal;
    }
    const DatabaseMemory m = db.Memory();
    const std::string n = std::to_string(target);
    row("query over " + n + " entries (median)", Median(qms), "ms", target == 10000 ? "<= 5 ms" : "");
    row("  bytes an entry, inverted + direct (" + n + ")", m.BytesPerEntry(), "B", "<= 10 kB");
    row("  bytes an entry, inverted only (" + n + ")", m.InvertedBytesPerEntry(), "B", "(DBoW2 41 kB)");
    row("  top-10 equal to brute force (" + n + ", of " + std::to_string(checked) + ")", same, "", "all");
  }
  std::printf("(database filled in %.1f s)\n", fill_s);
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"vocab", "vocabulary tree: training, load, transform, database query (issue 7)", Run});

}  // namespace
}  // namespace rsslam::app
