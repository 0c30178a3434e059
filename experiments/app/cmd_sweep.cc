// `rsslam sweep SWEEP.yaml --out DIR [-j N] [--backend local|slurm ...]`,
// `rsslam sweep --status DIR` and `rsslam sweep --collect DIR`
// (experiments/sweep.h, experiments/sweep_slurm.h).
#include <iostream>
#include <string>
#include <vector>

#include "command.h"
#include "rsslam/experiments/run_outputs.h"
#include "rsslam/experiments/sweep.h"
#include "rsslam/experiments/sweep_slurm.h"

namespace rsslam::app {
namespace {

struct SweepArgs {
  std::string sweep_file;
  std::string out_dir;
  int jobs = 1;
  bool dry_run = false;
  std::string run_command;
  std::string backend = "local";
  std::string partition, time, mem;
  int cpus = 1;
  std::vector<std::string> sbatch_args;
  std::string status_dir, collect_dir;
};

int Usage(const std::string& message) {
  std::cerr << "rsslam sweep: " << message << "\n";
  return 2;
}

const bool kRegistered = RegisterCommand(
    {"sweep",
     "Run a grid of configs as local processes or a Slurm job array, skipping complete runs; "
     "--status and --collect read a sweep folder",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<SweepArgs>();
       sub->add_option("sweep", args->sweep_file, "sweep file (base config and grid)")
           ->check(CLI::ExistingFile);
       sub->add_option("--out,-o", args->out_dir, "output folder, one sub-folder a run");
       CLI::Option* jobs = sub->add_option(
           "-j,--jobs", args->jobs,
           "runs at once (local); with --backend slurm, the most array tasks running at once");
       jobs->check(CLI::PositiveNumber);
       sub->add_flag("--dry-run", args->dry_run, "list the runs and their parameters; run nothing");
       sub->add_option("--run-command", args->run_command,
                       "shell command for one run instead of `rsslam run`; gets the run's "
                       "config as $1 and its folder as $2");
       sub->add_option("--backend", args->backend,
                       "local: child processes here; slurm: one job array, submitted with sbatch")
           ->check(CLI::IsMember({"local", "slurm"}));
       CLI::Option* partition =
           sub->add_option("--partition", args->partition, "slurm: sbatch --partition");
       CLI::Option* time = sub->add_option("--time", args->time,
                                           "slurm: time limit a run (sbatch --time, e.g. 2:00:00)");
       CLI::Option* mem =
           sub->add_option("--mem", args->mem, "slurm: memory a run (sbatch --mem, e.g. 4G)");
       CLI::Option* cpus =
           sub->add_option("--cpus", args->cpus, "slurm: CPUs a run (--cpus-per-task)");
       cpus->check(CLI::PositiveNumber);
       CLI::Option* sbatch_args = sub->add_option("--sbatch-arg", args->sbatch_args,
                                                  "slurm: another sbatch option for the script, "
                                                  "e.g. --sbatch-arg=--account=abc (repeatable)");
       CLI::Option* status = sub->add_option(
           "--status", args->status_dir,
           "report done / running / failed / pending for each run of the sweep folder DIR");
       CLI::Option* collect =
           sub->add_option("--collect", args->collect_dir,
                           "write DIR/summary.csv from the runs that have finished");
       status->excludes(collect);
       return [=]() -> int {
         if (!args->status_dir.empty() || !args->collect_dir.empty()) {
           if (!args->sweep_file.empty() || !args->out_dir.empty())
             return Usage("--status DIR and --collect DIR take only the sweep folder");
           if (!args->status_dir.empty()) {
             std::cout << DescribeStatus(CheckSweep(args->status_dir));
             return 0;
           }
           const Sweep index = ReadSweepIndex(args->collect_dir);
           const SweepStatus state = CheckSweep(args->collect_dir, &index);
           for (const std::string& warning : state.warnings)
             std::cerr << "warning: " << warning << '\n';
           const std::string path = args->collect_dir + "/summary.csv";
           WriteFileAtomically(path, SummaryCsv(index, args->collect_dir, state));
           std::cerr << path << ": " << index.runs.size() << " runs, " << state.done
                     << " finished, " << state.running << " running, " << state.failed
                     << " failed, " << state.pending << " pending\n";
           return 0;
         }
         if (args->sweep_file.empty())
           return Usage("expected a sweep file (or --status DIR / --collect DIR)");
         const bool slurm = args->backend == "slurm";
         for (const CLI::Option* option : {partition, time, mem, cpus, sbatch_args}) {
           if (!slurm && option->count() > 0)
             return Usage(option->get_name() + " needs --backend slurm");
         }
         // Every config is built and validated here, before anything runs.
         const Sweep sweep = LoadSweep(args->sweep_file);
         if (args->dry_run) {
           std::cout << DescribeRuns(sweep);
           return 0;
         }
         if (args->out_dir.empty()) return Usage("--out DIR is required (except with --dry-run)");
         std::vector<std::string> command;
         if (!args->run_command.empty())
           command = {"/bin/sh", "-c", args->run_command, "sh", "{config}", "{out}"};

         if (slurm) {
           SlurmOptions options;
           options.out_dir = args->out_dir;
           options.partition = args->partition;
           options.time = args->time;
           options.mem = args->mem;
           options.cpus = args->cpus;
           if (jobs->count() > 0) options.max_running = args->jobs;
           options.sbatch_args = args->sbatch_args;
           options.command = command;
           options.log = &std::cerr;
           std::string error;
           if (!options.IsValid(&error)) return Usage(error);
           const SlurmSubmitResult result = SubmitSweepToSlurm(sweep, options);
           // stdout: the job ids alone, for scripts.
           for (const SlurmSubmission& submission : result.submissions)
             std::cout << submission.job_id << '\n';
           if (result.submissions.empty()) {
             std::cerr << "nothing to submit: " << result.done << " runs done, " << result.active
                       << " running or queued\n";
           }
           std::cerr << "follow with: rsslam sweep --status " << args->out_dir << "\n";
           return 0;
         }

         SweepOptions options;
         options.out_dir = args->out_dir;
         options.jobs = args->jobs;
         options.log = &std::cerr;
         options.command = command;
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
