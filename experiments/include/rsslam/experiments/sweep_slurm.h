// `rsslam sweep SWEEP.yaml --out DIR --backend slurm`: the runs of a sweep
// as a Slurm job array, one array task a run, instead of local processes.
// Slurm schedules, retries nothing and keeps the logs; this file only writes
// the job script, submits it with sbatch and reads the state back.
//
//   DIR/sweep.json                the expanded sweep (sweep.h)
//   DIR/NAME/                     one run's folder (run_outputs.h), plus
//     slurm_task.txt              its latest array task: task, host, log, exit
//   DIR/slurm/array-K.sh          job script of submission K (a plain sbatch script)
//   DIR/slurm/array-K.runs        its run list: task i runs the run named on line i + 1
//   DIR/slurm/jobs.tsv            "K<TAB>JOB_ID" a submission
//   DIR/slurm/logs/JOB_TASK.log   stdout + stderr of every task ever run; never overwritten
//
// A resubmission submits only the runs that are neither done nor running
// nor waiting in the queue. DIR must be on a filesystem the compute nodes
// share (the script and every run use absolute paths under it).
#pragma once

#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "rsslam/experiments/sweep.h"

namespace rsslam {

struct SlurmOptions {
  std::string out_dir;
  // sbatch --partition / --time / --mem; "" leaves the cluster's default.
  std::string partition;
  std::string time;     // e.g. "02:00:00" or "1-00:00:00"
  std::string mem;      // per node, e.g. "4G"
  int cpus = 1;         // --cpus-per-task, >= 1
  int max_running = 0;  // array throttle ("--array=0-99%N"); 0: no limit
  // Runs per job array; larger sweeps become several arrays. Slurm's
  // default MaxArraySize (1001) allows 1001 tasks.
  size_t max_array_size = 1000;
  std::string job_name = "rsslam-sweep";
  std::vector<std::string> sbatch_args;  // more #SBATCH options, e.g. "--account=abc"
  // argv of one run as SweepOptions::command ("{config}", "{out}", "{name}"
  // replaced). Empty: this executable with run {config} --out {out}.
  std::vector<std::string> command;
  std::string sbatch = "sbatch";  // programs, found on PATH
  std::string squeue = "squeue";
  std::ostream* log = nullptr;  // what is submitted; nullptr: quiet
  bool IsValid(std::string* error) const;
};

struct SlurmSubmission {
  int number = 0;                 // K of DIR/slurm/array-K.sh
  std::string job_id;             // the array's job id
  std::string script;             // path of the job script
  std::vector<std::string> runs;  // task i runs runs[i]
};

struct SlurmSubmitResult {
  std::vector<SlurmSubmission> submissions;  // none when nothing was left to run
  size_t submitted = 0;                      // runs submitted now
  size_t done = 0;                           // already complete
  size_t active = 0;                         // already running or queued
};

// The job script of one array of `runs` tasks whose names are in
// `runs_file`. `command` as SlurmOptions::command, not empty.
std::string SlurmJobScript(const SlurmOptions& options, const std::string& runs_file, size_t runs,
                           const std::vector<std::string>& command);

// Writes DIR/sweep.json, works out which runs are still to do (CheckSweep),
// prepares their folders (config.yaml; outputs of an earlier attempt
// removed, its logs kept), writes the script and run list and submits with
// `sbatch --parsable`. Throws std::invalid_argument for invalid options and
// std::runtime_error when sbatch fails (with its message).
SlurmSubmitResult SubmitSweepToSlurm(const Sweep& sweep, const SlurmOptions& options);

// squeue's view of one array task.
struct SlurmTaskState {
  std::string state;  // PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, ...
  std::string node;
};
// Parses `squeue -h -r -t all -o %i|%T|%N` output, keyed by "JOB_TASK".
std::map<std::string, SlurmTaskState> ParseSqueue(const std::string& text);

// The submissions of DIR: for each run name, the array task ("JOB_TASK") of
// its latest submission.
std::map<std::string, std::string> SlurmTasksOfRuns(const std::string& out_dir);

// Corrects the outputs' view with the queue's, for the runs submitted to
// Slurm: a queued task is pending (queued), a running one running, and a
// task that has left the queue while its manifest still says running (or
// without a manifest after it started) is failed: it was killed.
void ApplySlurmQueue(const std::string& out_dir, const std::map<std::string, std::string>& tasks,
                     const std::map<std::string, SlurmTaskState>& queue, SweepStatus* status);

// `rsslam sweep --status DIR` for either backend: SweepStatusFromOutputs
// of DIR's recorded sweep (or of `sweep` when given), and, where DIR has
// Slurm submissions, ApplySlurmQueue with what `squeue` reports. When
// squeue cannot be asked, the outputs' view stands and a warning says so.
SweepStatus CheckSweep(const std::string& out_dir, const Sweep* sweep = nullptr,
                       const std::string& squeue = "squeue");

}  // namespace rsslam
