// Writes the seeds that are binary, so better made by the code than kept as
// files, into DIR/<target>/ (scripts/fuzz.sh adds them to the seeds of
// tests/fuzz/corpus/): small trained vocabularies as Vocabulary::Save writes
// them. `--list` prints the target names, one a line.
#include <cstdio>
#include <string>
#include <utility>

#include "fuzz_harness.h"

int main(int argc, char** argv) {
  namespace fuzz = rsslam::fuzz;
  if (argc == 2 && std::string(argv[1]) == "--list") {
    for (const fuzz::Target& t : fuzz::Targets()) std::printf("%s\n", t.name);
    return 0;
  }
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR | --list\n", argv[0]);
    return 2;
  }
  const fuzz::fs::path dir = fuzz::fs::path(argv[1]) / "vocabulary";
  for (const auto& [type, name] : {std::pair{rsslam::DescriptorType::kBinary256, "binary"},
                                   std::pair{rsslam::DescriptorType::kFloat128, "float"}}) {
    const std::string file = fuzz::TinyVocabularyFile(type);
    // First byte: the harness's selector (0: as written, 1: repair the checksum).
    for (const char mode : {'\0', '\1'}) {
      const std::string input = std::string(1, mode) + file;
      if (!fuzz::VocabularyFile(input).accepted) {
        std::fprintf(stderr, "fuzz_make_seeds: the %s vocabulary seed does not load\n", name);
        return 1;
      }
      fuzz::WriteFile(dir / (std::string(mode ? "repair_" : "valid_") + name), input);
    }
  }
  return 0;
}
