// The fuzz targets' inputs in the normal suite (tests/fuzz/, scripts/fuzz.sh):
// every input kept in tests/fuzz/regressions/TARGET/ once crashed, hung or let
// something other than an InputError escape the parser of TARGET, and is
// replayed here through the same harness (tests/fuzz/fuzz_harness.h); the
// seed corpus must be accepted, so the fixtures and seeds stay meaningful.
// The tests after those check the message of each fixed finding.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <string>

// The harness includes these; named here too so that tests/CMakeLists.txt
// links their libraries.
#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/vocab/vocabulary.h"
#include "fuzz/fuzz_harness.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const fs::path kFuzzDir = fs::path(RSSLAM_SOURCE_DIR) / "tests" / "fuzz";

const fuzz::Target* FindTarget(const std::string& name) {
  for (const fuzz::Target& t : fuzz::Targets()) {
    if (name == t.name) return &t;
  }
  return nullptr;
}

fuzz::Outcome Replay(const std::string& target, const std::string& file) {
  const fuzz::Target* t = FindTarget(target);
  if (t == nullptr) throw std::invalid_argument("no fuzz target " + target);
  return t->run(testing::ReadText(kFuzzDir / "regressions" / target / file));
}

TEST(FuzzRegressions, EveryKeptInputIsAcceptedOrAnInputError) {
  size_t inputs = 0;
  for (const auto& folder : fs::directory_iterator(kFuzzDir / "regressions")) {
    const fuzz::Target* target = FindTarget(folder.path().filename().string());
    ASSERT_NE(target, nullptr) << folder.path() << " names no fuzz target";
    for (const auto& file : fs::directory_iterator(folder.path())) {
      SCOPED_TRACE(file.path().string());
      fuzz::Outcome outcome;
      EXPECT_NO_THROW(outcome = target->run(testing::ReadText(file.path())));
      if (!outcome.accepted) {
        EXPECT_FALSE(outcome.error.empty());
      }
      ++inputs;
    }
  }
  EXPECT_GT(inputs, 0u);
}

// Seeds are valid examples (files named bad_* are meant to be rejected).
TEST(FuzzRegressions, SeedCorpusIsAccepted) {
  for (const fuzz::Target& target : fuzz::Targets()) {
    size_t seeds = 0;
    const fs::path folder = kFuzzDir / "corpus" / target.name;
    ASSERT_TRUE(fs::is_directory(folder)) << folder;
    for (const auto& file : fs::directory_iterator(folder)) {
      SCOPED_TRACE(file.path().string());
      const fuzz::Outcome outcome = target.run(testing::ReadText(file.path()));
      const bool bad = file.path().filename().string().rfind("bad_", 0) == 0;
      EXPECT_EQ(outcome.accepted, !bad) << outcome.error;
      ++seeds;
    }
    EXPECT_GT(seeds, 0u) << "no seeds in " << folder;
  }
}

// The vocabulary seeds fuzz_make_seeds writes: a saved tree loads, as
// written and with the harness's checksum repair (which must reproduce
// Vocabulary::Save's checksum), and a flipped payload byte is caught.
TEST(FuzzRegressions, SavedVocabularyLoadsAndChecksumIsVerified) {
  for (DescriptorType type : {DescriptorType::kBinary256, DescriptorType::kFloat128}) {
    const std::string file = fuzz::TinyVocabularyFile(type);
    ASSERT_GT(file.size(), 64u);
    uint64_t stored;
    std::memcpy(&stored, &file[56], 8);
    EXPECT_EQ(fuzz::VocabularyChecksum(file), stored);
    EXPECT_TRUE(fuzz::VocabularyFile(std::string(1, '\0') + file).accepted);
    EXPECT_TRUE(fuzz::VocabularyFile(std::string(1, '\1') + file).accepted);
    std::string flipped = file;
    flipped[70] ^= 1;
    const fuzz::Outcome outcome = fuzz::VocabularyFile(std::string(1, '\0') + flipped);
    EXPECT_FALSE(outcome.accepted);
    EXPECT_THAT(outcome.error, HasSubstr("checksum mismatch"));
  }
}

// Findings, one test each (the input in tests/fuzz/regressions/).

// EuRoC sensor.yaml: a resolution beyond int's range was cast to int
// (undefined behaviour, UBSan), and a huge one made the undistortion maps
// allocate without bound (8 bytes a pixel: 320 GB for 200000 x 200000).
TEST(FuzzRegressions, EurocResolutionOutOfRangeIsAnInputError) {
  for (const char* file : {"resolution_beyond_int", "resolution_200000_mono"}) {
    SCOPED_TRACE(file);
    const fuzz::Outcome outcome = Replay("euroc_sensor_yaml", file);
    EXPECT_FALSE(outcome.accepted);
    EXPECT_THAT(outcome.error, HasSubstr("cam0/sensor.yaml:"));
    EXPECT_THAT(outcome.error, HasSubstr("resolution: expected [width, height] in whole pixels"));
  }
}

// World files: a list as a key ("[a, b]: 1") let yaml-cpp's
// TypedBadConversion escape instead of an InputError.
TEST(FuzzRegressions, WorldListAsKeyIsAnInputError) {
  const fuzz::Outcome outcome = Replay("world", "list_as_key");
  EXPECT_FALSE(outcome.accepted);
  EXPECT_THAT(outcome.error, HasSubstr("fuzz.yaml:1:"));
  EXPECT_THAT(outcome.error, HasSubstr("expected key names, got a list as a key"));
}

// World files: a street_canyon preset 10^12 m long filled it with buildings
// at parse time (a hang, then memory without bound).
TEST(FuzzRegressions, WorldHugePresetIsAnInputError) {
  const fuzz::Outcome outcome = Replay("world", "street_canyon_1e12_m");
  EXPECT_FALSE(outcome.accepted);
  EXPECT_THAT(outcome.error, HasSubstr("preset size must be at most 10000 m a side"));
}

// Trajectory files: an EuRoC stamp beyond int64 nanoseconds (9.4e18) was
// accepted, and writing it back overflowed long long in the writer's
// nanosecond search (UBSan). The reader now rejects it and the writer
// refuses stamps it cannot write.
TEST(FuzzRegressions, EurocStampBeyondInt64IsAnInputError) {
  const fuzz::Outcome outcome = Replay("trajectory", "euroc_ns_beyond_int64");
  EXPECT_FALSE(outcome.accepted);
  EXPECT_THAT(outcome.error, HasSubstr(":3: expected a timestamp in int64 nanoseconds"));
  const testing::TempDir tmp;
  Trajectory trajectory(1);
  trajectory[0].timestamp = 1e10;  // s: 1e19 ns
  try {
    WriteEurocTrajectory((tmp.path() / "t.csv").string(), trajectory);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.detail(), HasSubstr("does not fit EuRoC's int64 nanoseconds"));
  }
}

}  // namespace
}  // namespace rsslam
