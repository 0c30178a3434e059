// `rsslam sweep SWEEP.yaml --out DIR -j N`: a base config and a grid of
// option paths, expanded to the cartesian product, run as local child
// processes, at most N at once.
//
//   base: kitti06.yaml               # relative to SWEEP.yaml; and/or
//   config: {output: {map_ply: false}}   # inline overrides on top of base
//   grid:                            # file order; the last key varies fastest
//     estimator.kind: [fastslam, ekf_1point]
//     seeds.filter: [1, 2, 3]
//
// Each run gets DIR/NAME, NAME built from its parameters
// ("kind=fastslam__filter=2"), and its effective config DIR/NAME/config.yaml;
// the run's child writes its outputs there (run_outputs.h). A restart skips
// runs whose manifest says "finished" and whose config is unchanged. Every
// config is built and validated (unknown paths, bad values) before any run
// starts. DIR/summary.csv gets one row a run: its parameters, status, and
// the headline metrics from its metrics.json (empty where absent).
//
// Larger sweeps belong on a cluster engine: sweep_slurm.h submits the same
// runs as a Slurm job array. Both backends record the expanded sweep in
// DIR/sweep.json, from which SweepStatusFromOutputs (`--status`) and
// `--collect` work with the folder alone.
#pragma once

#include <yaml-cpp/yaml.h>

#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "rsslam/experiments/config_schema.h"

namespace rsslam {

struct SweepAxis {
  std::string path;                // dotted option path
  std::string name;                // in run names: the last path component, unless ambiguous
  std::vector<YAML::Node> values;  // as written in the sweep file
  std::vector<std::string> texts;  // the values as text
  ConfigLocation where;            // the grid key's line
};

struct SweepRun {
  std::string name;  // folder name under the output folder
  // (path, value text) for each axis, in axis order.
  std::vector<std::pair<std::string, std::string>> parameters;
  std::string config_yaml;  // the effective config
  // ConfigHash(config_yaml); the only trace of the config in a sweep read
  // back from DIR/sweep.json (ReadSweepIndex), where config_yaml is empty.
  std::string config_hash;
};

struct Sweep {
  std::string file;
  std::vector<SweepAxis> axes;
  std::vector<SweepRun> runs;  // in expansion order
};

// Reads SWEEP.yaml, expands the grid and builds and validates every run's
// config. Throws InputError (file, line, what) for any problem: unknown
// top-level keys, an option path the config does not have (naming the valid
// keys), a value of the wrong type, an invalid combination, two runs
// mapping to the same folder name.
Sweep LoadSweep(const std::string& path);

// The headline metrics summary.csv takes from each run's metrics.json.
const std::vector<std::string>& SummaryMetricPaths();

struct SweepOptions {
  std::string out_dir;
  int jobs = 1;  // processes at once, >= 1
  // argv of one run; "{config}", "{out}" and "{name}" are replaced in each
  // element. Empty: this executable (/proc/self/exe) with
  // run {config} --out {out}.
  std::vector<std::string> command;
  std::ostream* log = nullptr;  // a line as each run starts and ends; nullptr: quiet
  bool IsValid(std::string* error) const;
};

struct SweepRunResult {
  std::string name;
  bool skipped = false;  // complete already
  bool launched = false;
  // Exit status of the child (128 + signal when killed), -1 when not launched.
  int exit_status = -1;
  std::string status;  // as summary.csv: finished, failed, interrupted, pending
};

struct SweepResult {
  std::vector<SweepRunResult> runs;  // in expansion order
  size_t launched = 0, skipped = 0, finished = 0, failed = 0;
  bool interrupted = false;  // SIGINT / SIGTERM stopped the sweep
};

// Runs the sweep: skips complete runs, launches the others, records
// failures without stopping, stops launching on SIGINT / SIGTERM (running
// children get SIGTERM) and writes OUT/summary.csv after every run.
// Throws std::invalid_argument for invalid options and std::runtime_error
// when the output folder or a child cannot be created.
SweepResult RunSweep(const Sweep& sweep, const SweepOptions& options);

// The summary table from the run folders under `out_dir`: header
// run,<axis paths>,status,<metrics>, one row a run in expansion order.
// status: the manifest's "finished" or "interrupted"; "failed" when the run
// was started but did not finish (a manifest saying failed or running, or
// none); "pending" when it never started.
std::string SummaryCsv(const Sweep& sweep, const std::string& out_dir);

// `--dry-run`: one line a run, "NAME  path=value ...", and a count.
std::string DescribeRuns(const Sweep& sweep);

// --- The sweep folder: index, status, collect (both backends) ---------------

// A short hash of a config's text (64-bit FNV-1a, hex): tells whether a run
// folder's config.yaml is the one the sweep asks for now.
std::string ConfigHash(const std::string& config_yaml);

// This program's path (/proc/self/exe): the runs a sweep starts, and the
// calibration cache's key. Throws std::runtime_error when it cannot be read.
std::string SelfExecutable();

// DIR/sweep.json: the sweep file, the axes and, for each run in expansion
// order, its name, parameter values and config hash. Written atomically.
void WriteSweepIndex(const Sweep& sweep, const std::string& out_dir);
// The sweep as DIR/sweep.json recorded it (config_yaml empty, config_hash
// set). Throws InputError naming the file when it is missing or malformed.
Sweep ReadSweepIndex(const std::string& out_dir);

enum class SweepRunState { kDone, kRunning, kFailed, kPending };
const char* ToString(SweepRunState state);  // "done", "running", "failed", "pending"

struct SweepRunStatus {
  std::string name;
  SweepRunState state = SweepRunState::kPending;
  std::string manifest;  // the manifest's status ("finished", "running", ...); "" without one
  std::string detail;    // why, for a person ("interrupted", "queued as 12_3", ...)
  std::string log;       // the newest log of the run; "" when there is none
  std::string task;      // Slurm array task of its latest submission ("12_3"); "" for none
  bool queued = false;   // waiting in a scheduler's queue: starts without a resubmission
};

struct SweepStatus {
  std::vector<SweepRunStatus> runs;  // in expansion order
  size_t done = 0, running = 0, failed = 0, pending = 0;
  std::vector<std::string> warnings;  // what could not be checked
  void Count();                       // recomputes the four counts from `runs`
};

// The state of each run from its folder alone:
//   done     the manifest says finished and config.yaml is the sweep's config;
//   running  the manifest says running and its process is alive (checked on
//            the host that wrote it; taken on trust from another host);
//   failed   started but did not finish: manifest failed or interrupted, a
//            "running" manifest whose process is gone (killed), or a log
//            without a manifest;
//   pending  never started, or finished with a config the sweep has changed.
SweepStatus SweepStatusFromOutputs(const Sweep& sweep, const std::string& out_dir);

// The summary table with its status column taken from `status` (finished,
// running, interrupted, failed, pending); otherwise as SummaryCsv above.
std::string SummaryCsv(const Sweep& sweep, const std::string& out_dir, const SweepStatus& status);

// `--status`: one aligned line a run (state, name, detail, log) and the counts.
std::string DescribeStatus(const SweepStatus& status);

}  // namespace rsslam
