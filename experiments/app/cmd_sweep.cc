// `rsslam sweep SWEEP.yaml --out DIR -j N [--dry-run]` (experiments/sweep.h).
#include <iostream>
#include <string>

#include "command.h"
#include "rsslam/experiments/run_outputs.h"
#include "rsslam/experiments/sweep.h"

namespace rsslam::app {
namespace {

struct SweepArgs {
  std::string sweep_file;
  std::string out_dir;
  int jobs = 1;
  bool dry_run = false;
  std::string run_command;
};

const bool kRegistered = RegisterCommand(
    {"sweep", "Run a grid of configs as local processes, skipping complete runs; writes summary.csv",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<SweepArgs>();
       sub->add_option("sweep", args->sweep_file, "sweep file (base config and grid)")
           ->required()
           ->check(CLI::ExistingFile);
       sub->add_option("--out,-o", args->out_dir, "output folder, one sub-folder a run");
       sub->add_option("-j,--jobs", args->jobs, "runs at once")->check(CLI::PositiveNumber);
       sub->add_flag("--dry-run", args->dry_run, "list the runs and their parameters; run nothing");
       sub->add_option("--run-command", args->run_command,
                       "shell command for one run instead of `rsslam run`; gets the run's "
                       "config as $1 and its folder as $2");
       return [args]() -> int {
         // Every config is built and validated here, before anything runs.
         const Sweep sweep = LoadSweep(args->sweep_file);
         if (args->dry_run) {
           std::cout << DescribeRuns(sweep);
           return 0;
         }
         if (args->out_dir.empty()) {
           std::cerr << "rsslam sweep: --out DIR is required (except with --dry-run)\n";
           return 2;
         }
         SweepOptions options;
         options.out_dir = args->out_dir;
         options.jobs = args->jobs;
         options.log = &std::cerr;
         if (!args->run_command.empty())
           options.command = {"/bin/sh", "-c", args->run_command, "sh", "{config}", "{out}"};
         const SweepResult result = RunSweep(sweep, options);
         std::cerr << sweep.runs.size() << " runs: " << result.finished + result.skipped
                   << " finished (" << result.skipped << " already complete), " << result.failed
                   << " failed; summary in " << args->out_dir << "/summary.csv\n";
         if (result.interrupted) return kInterruptedExitStatus;
         return result.failed > 0 ? 1 : 0;
       };
     }});

}  // namespace
}  // namespace rsslam::app
