// `rsslam bench [NAME] [--quick] [--json FILE]`: lists the registered
// benchmarks (no NAME) or runs one, which prints its table; --json writes its
// rows as a JSON list.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include "command.h"
#include "rsslam/core/errors.h"

namespace rsslam::app {
namespace {

struct BenchArgs {
  std::string name;
  std::string json;
  bool quick = false;
};

const bool kRegistered = RegisterCommand(
    {"bench", "Run a registered benchmark (no name: list them)",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<BenchArgs>();
       sub->add_option("name", args->name, "benchmark to run");
       sub->add_flag("--quick", args->quick, "a reduced, short run");
       sub->add_option("--json", args->json, "write the rows to this JSON file");
       return [args] {
         if (args->name.empty()) {
           for (const Benchmark& b : Benchmarks()) std::cout << b.name << "\t" << b.help << "\n";
           return 0;
         }
         for (const Benchmark& b : Benchmarks()) {
           if (b.name != args->name) continue;
           const std::vector<std::string> rows = b.run(args->quick);
           if (!args->json.empty()) {
             std::ofstream out(args->json);
             if (!out) throw InputError(args->json, 0, "cannot open the JSON file for writing");
             out << "[\n";
             for (size_t i = 0; i < rows.size(); ++i) out << "  " << rows[i] << (i + 1 < rows.size() ? ",\n" : "\n");
             out << "]\n";
             if (!out) throw InputError(args->json, 0, "failed while writing the JSON file");
           }
           return 0;
         }
         std::string known;
         for (const Benchmark& b : Benchmarks()) known += (known.empty() ? "" : ", ") + b.name;
         std::cerr << "rsslam bench: unknown benchmark '" << args->name << "' (known: " << known << ")\n";
         return 2;
       };
     }});

}  // namespace
std::filesystem::path BenchSharedData(const std::string& holding) {
  const char* env = std::getenv("RSSLAM_SHARED_DATA");
  const std::filesystem::path p = env && *env ? env : "../shared/data";
  if (!std::filesystem::is_directory(p))
    throw InputError(p.string(), 0,
                     "shared data folder not found (set RSSLAM_SHARED_DATA to the folder holding " +
                         holding + ")");
  return p;
}

double BenchMedian(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace rsslam::app
