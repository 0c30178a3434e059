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
// Larger sweeps belong on a cluster engine (Slurm job arrays), not here.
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

}  // namespace rsslam
