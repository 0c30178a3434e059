// Sub-commands of the rsslam tool register themselves here, one file each
// (cmd_eval.cc, cmd_simulate.cc, ...), so adding one never edits main.cc.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace rsslam::app {

struct Command {
  std::string name;
  std::string help;
  // Adds options to `sub` and returns the action to run when it is chosen.
  // The action returns the process exit status; it may throw InputError.
  std::function<std::function<int()>(CLI::App* sub)> setup;
};

std::vector<Command>& Commands();
bool RegisterCommand(Command command);

// `rsslam bench NAME`: each benchmark registers a name and a runner that
// prints a table and returns its rows as JSON objects (one string each).
struct Benchmark {
  std::string name;
  std::string help;
  std::function<std::vector<std::string>(bool quick)> run;
};
std::vector<Benchmark>& Benchmarks();
bool RegisterBenchmark(Benchmark benchmark);

// The real-data folder of the benchmarks: $RSSLAM_SHARED_DATA, else
// ../shared/data. Throws InputError when it is not there, saying it must hold
// `holding` (e.g. "tum_rgbd/").
std::filesystem::path BenchSharedData(const std::string& holding);

// The median of a benchmark's repetitions (the mean of the middle two for an
// even count); 0 for none.
double BenchMedian(std::vector<double> values);

}  // namespace rsslam::app
