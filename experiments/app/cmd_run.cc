// `rsslam run CONFIG.yaml --out DIR [--set PATH=VALUE ...] [--quiet]`: one
// experiment (runner.h). --set overrides any option by its dotted path, as a
// sweep's grid does: --set estimator.fastslam.num_particles=50.
#include <unistd.h>

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/runner.h"

namespace rsslam::app {
namespace {

struct RunArgs {
  std::string config;
  std::string out;
  std::vector<std::string> set;
  bool quiet = false;
  std::string cache;
};

ExperimentConfig LoadWithOverrides(const RunArgs& args) {
  ExperimentConfig config;
  ConfigSchema schema(&config, BindExperimentConfig);
  schema.ApplyFile(args.config);
  for (const std::string& assignment : args.set) {
    const size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError("--set", 0, "expected PATH=VALUE (e.g. seeds.filter=3), got '" +
                                       assignment + "'");
    YAML::Node value;
    try {
      value = YAML::Load(assignment.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw InputError("--set", 0, "value of '" + assignment + "' is not YAML: " + e.msg);
    }
    schema.Set(assignment.substr(0, eq), value, ConfigLocation{"--set", 0});
  }
  schema.Validate();
  return config;
}

const bool kRegistered = RegisterCommand(
    {"run", "Run one experiment config: trajectory, steps.csv, metrics.json, map.ply",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<RunArgs>();
       sub->add_option("config", args->config, "experiment config (YAML)")->required();
       sub->add_option("--out", args->out, "output folder")->required();
       sub->add_option("--set", args->set, "override an option: PATH=VALUE (repeatable)");
       sub->add_flag("--quiet", args->quiet, "no progress bar");
       sub->add_option("--cache", args->cache,
                       "reuse the self-calibration pass of an earlier run with the same dataset, "
                       "frontend and self_calibration (kept in DIR; rsslam sweep passes its own)");
       return [args] {
         const ExperimentConfig config = LoadWithOverrides(*args);
         RunOptions options;
         options.out_dir = args->out;
         options.cache_dir = args->cache;
         options.command_line = {"rsslam", "run", args->config, "--out", args->out};
         for (const std::string& s : args->set) {
           options.command_line.push_back("--set");
           options.command_line.push_back(s);
         }
         if (!args->cache.empty()) {
           options.command_line.push_back("--cache");
           options.command_line.push_back(args->cache);
         }
         options.progress = args->quiet ? nullptr : &std::cerr;
         options.progress_is_terminal = isatty(STDERR_FILENO) != 0;
         const RunResult result = RunExperiment(config, options);
         if (result.status == RunStatus::kInterrupted) {
           std::cerr << "rsslam run: interrupted after " << result.frames
                     << " frames; outputs in " << args->out << " hold that prefix\n";
           return kInterruptedExitStatus;
         }
         return 0;
       };
     }});

}  // namespace
}  // namespace rsslam::app
