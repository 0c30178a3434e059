// The bad-input suite (issue 12, item 3): every case in tests/bad_input/cases
// breaks one thing of an intact base dataset (tests/bad_input/BASE) or of a
// config and runs the real CLI on it: `rsslam run` or `rsslam eval`. Each must
// end with a non-zero exit status (never a signal), a message holding the
// case's `expect` strings (the file, the line or key, what was expected), and,
// when it fails before the run starts, no output folder. tests/bad_input/
// README.md describes the case format.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "rsslam/experiments/json.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::testing::HasSubstr;

const fs::path kSuite = fs::path(RSSLAM_SOURCE_DIR) / "tests" / "bad_input";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

struct Outcome {
  bool signalled = false;
  int code = 0;  // exit status, or the signal
  std::string output;
};

Outcome RunCli(const std::string& args) {
  Outcome o;
  FILE* pipe = popen((std::string(RSSLAM_CLI) + " " + args + " 2>&1").c_str(), "r");
  if (!pipe) return {true, -1, "popen failed"};
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) o.output.append(buffer, n);
  const int status = pclose(pipe);
  o.signalled = WIFSIGNALED(status);
  o.code = o.signalled ? WTERMSIG(status) : WEXITSTATUS(status);
  return o;
}

// The base copied to `data`, then the case's edits.
void PrepareData(const YAML::Node& c, const fs::path& data) {
  const std::string base = c["base"].as<std::string>();
  fs::copy(kSuite / base, data, fs::copy_options::recursive);
  for (const auto& w : c["write"]) std::ofstream(data / w.first.as<std::string>()) << w.second.as<std::string>();
  for (const auto& t : c["truncate"]) fs::resize_file(data / t.first.as<std::string>(), t.second.as<size_t>());
  for (const auto& d : c["delete"]) {
    const fs::path p = data / d.as<std::string>();
    if (fs::is_directory(p)) {
      for (const auto& entry : fs::directory_iterator(p)) fs::remove_all(entry.path());
    } else {
      fs::remove(p);
    }
  }
  for (const auto& i : c["image"]) {
    const cv::Mat grey(i.second[1].as<int>(), i.second[0].as<int>(), CV_8UC1, cv::Scalar(128));
    ASSERT_TRUE(cv::imwrite((data / i.first.as<std::string>()).string(), grey));
  }
}

std::vector<fs::path> Cases() {
  std::vector<fs::path> cases;
  for (const auto& entry : fs::directory_iterator(kSuite / "cases"))
    if (entry.path().extension() == ".yaml") cases.push_back(entry.path());
  std::sort(cases.begin(), cases.end());
  return cases;
}

TEST(BadInputSuite, TheIntactBasesRun) {
  for (const char* base : {"kitti", "tum"}) {
    TempDir tmp;
    fs::copy(kSuite / base, tmp.path() / "data", fs::copy_options::recursive);
    std::ofstream(tmp.path() / "run.yaml")
        << Replace(ReadText(kSuite / base / "run.yaml"), "{DATA}", (tmp.path() / "data").string());
    const Outcome o =
        RunCli("run " + (tmp.path() / "run.yaml").string() + " --out " + (tmp.path() / "out").string());
    EXPECT_FALSE(o.signalled) << base;
    EXPECT_EQ(o.code, 0) << base << ": " << o.output;
  }
}

TEST(BadInputSuite, EveryCaseFailsCleanlyWithAMessageNamingTheProblem) {
  const std::vector<fs::path> cases = Cases();
  ASSERT_GE(cases.size(), 15u);
  for (const fs::path& file : cases) {
    SCOPED_TRACE(file.filename().string());
    const YAML::Node c = YAML::LoadFile(file.string());
    TempDir tmp;
    const fs::path data = tmp.path() / "data", out = tmp.path() / "out";
    PrepareData(c, data);
    const std::string command = c["command"] ? c["command"].as<std::string>() : "run";
    std::string args;
    if (command == "run") {
      const std::string config = c["config"] ? c["config"].as<std::string>()
                                             : ReadText(kSuite / c["base"].as<std::string>() / "run.yaml");
      const fs::path config_path = tmp.path() / "case.yaml";
      std::ofstream(config_path) << Replace(config, "{DATA}", data.string());
      args = "run " + config_path.string() + " --out " + out.string() + " --quiet";
    } else {
      ASSERT_EQ(command, "eval");
      args = "eval " + Replace(c["args"].as<std::string>(), "{DATA}", data.string());
    }
    const Outcome o = RunCli(args);
    if (std::getenv("RSSLAM_SHOW_MESSAGES")) std::cout << file.filename() << ": " << o.output;
    EXPECT_FALSE(o.signalled) << "killed by signal " << o.code << ":\n" << o.output;
    EXPECT_NE(o.code, 0) << o.output;
    EXPECT_LT(o.code, 128) << o.output;
    for (const auto& e : c["expect"]) EXPECT_THAT(o.output, HasSubstr(e.as<std::string>()));
    EXPECT_LT(std::count(o.output.begin(), o.output.end(), '\n'), 4) << "one clear message:\n" << o.output;
    const bool before_start = !c["fails_before_start"] || c["fails_before_start"].as<bool>();
    if (command == "run" && before_start) {
      EXPECT_FALSE(fs::exists(out)) << "nothing may be written for a bad input found up front";
    } else if (command == "run") {
      // Found mid-run: the frames before it are kept and the manifest says so.
      const Json manifest = ReadJsonFile((out / "manifest.json").string());
      EXPECT_EQ(manifest.Find("status")->AsString(), "failed");
      EXPECT_TRUE(fs::exists(out / "steps.csv"));
    }
  }
}

}  // namespace
}  // namespace rsslam
