// rsslam: the command-line front of the framework. Each sub-command lives in
// its own cmd_*.cc and registers itself (command.h).
#include <algorithm>
#include <exception>
#include <iostream>

#include "command.h"
#include "rsslam/core/errors.h"

namespace rsslam::app {

std::vector<Command>& Commands() {
  static std::vector<Command> commands;
  return commands;
}

bool RegisterCommand(Command command) {
  Commands().push_back(std::move(command));
  return true;
}

std::vector<Benchmark>& Benchmarks() {
  static std::vector<Benchmark> benchmarks;
  return benchmarks;
}

bool RegisterBenchmark(Benchmark benchmark) {
  Benchmarks().push_back(std::move(benchmark));
  return true;
}

}  // namespace rsslam::app

int main(int argc, char** argv) {
  using rsslam::app::Commands;
  CLI::App app{"rsslam: visual particle-filter SLAM experiments (RS-SLAM, 1-point EKF, RGB-D)"};
  app.require_subcommand(1);
  auto commands = Commands();
  std::sort(commands.begin(), commands.end(),
            [](const auto& a, const auto& b) { return a.name < b.name; });
  std::function<int()> action;
  for (const auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.help);
    auto run = command.setup(sub);
    sub->callback([&action, run] { action = run; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return action ? action() : 0;
  } catch (const rsslam::InputError& e) {
    std::cerr << "rsslam: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "rsslam: error: " << e.what() << "\n";
    return 1;
  }
}
