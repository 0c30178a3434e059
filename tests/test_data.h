// Locating the real data excerpts (../shared/data, or $RSSLAM_SHARED_DATA)
// and skipping, with a message, where they are absent.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

namespace rsslam::testing {

inline std::filesystem::path SharedDataDir() {
  const char* env = std::getenv("RSSLAM_SHARED_DATA");
  return std::filesystem::path(env && *env ? env : RSSLAM_SHARED_DATA_DEFAULT);
}

// Path of `relative` under the shared data folder, or empty if it is absent.
inline std::filesystem::path SharedDataPath(const std::string& relative) {
  const auto p = SharedDataDir() / relative;
  return std::filesystem::exists(p) ? p : std::filesystem::path();
}

// The whole file as text (binary read; empty when it cannot be opened).
inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Writes `text` to `path`, making its folders first.
inline void WriteText(const std::filesystem::path& path, const std::string& text) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// The lines of `text`, without their newlines.
inline std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A per-test temporary folder, removed at destruction.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = info ? std::string(info->test_suite_name()) + "_" + info->name() : "rsslam";
    for (char& c : name) if (c == '/') c = '_';
    path_ = std::filesystem::temp_directory_path() /
            ("rsslam_test_" + name + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace rsslam::testing

// Skips the current test when shared data `relative` is missing.
#define RSSLAM_REQUIRE_SHARED_DATA(var, relative)                                    \
  const std::filesystem::path var = ::rsslam::testing::SharedDataPath(relative);    \
  if (var.empty()) {                                                                 \
    GTEST_SKIP() << "real data not found: " << (::rsslam::testing::SharedDataDir() / \
                                                (relative))                          \
                 << " (set RSSLAM_SHARED_DATA to the shared data folder)";           \
  }
