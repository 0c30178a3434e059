// The output folder of one run (DESIGN.md "Runs and their outputs"):
//
//   config.yaml     the effective config, written once at the start
//   manifest.json   build, host, times, command line, status, frames done;
//                   rewritten atomically at the start, on progress and at the end
//   steps.csv       one row a frame, appended and flushed row by row, so a
//                   killed run leaves a readable prefix; deterministic (same
//                   config and seed, same bytes)
//   timings.csv     the same frames' wall times (ms), which are not
//   metrics.json    written atomically when the run computes it
//   trajectory.*    through core/trajectory_io.h (atomic writers)
//
// A run is complete iff its manifest says "finished"; a sweep skips those.
// Ctrl-C (SIGINT) and SIGTERM set a flag the run loop polls (Interrupted());
// the loop then stops, writes what it has and calls
// Finish(RunStatus::kInterrupted).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "rsslam/core/trajectory.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/json.h"

namespace rsslam {

enum class RunStatus { kRunning, kFinished, kInterrupted, kFailed };
const char* ToString(RunStatus status);  // "running", "finished", "interrupted", "failed"
// Throws std::invalid_argument listing the known names.
RunStatus RunStatusFromString(const std::string& name);

// Exit status of `rsslam run` after an interrupt (128 + SIGINT, as shells do).
constexpr int kInterruptedExitStatus = 130;

// Writes `contents` to PATH.PID.tmp, flushes it to disk and renames it over
// PATH, so a reader sees the old file or the new one, never half of one, and
// two processes writing one path (runs sharing a cache) never share the
// temporary. Throws std::runtime_error naming the path on an I/O failure.
void WriteFileAtomically(const std::string& path, const std::string& contents);

// Status from DIR/manifest.json; nullopt when it is missing or unreadable.
std::optional<RunStatus> ReadRunStatus(const std::string& dir);
inline bool IsRunComplete(const std::string& dir) {
  return ReadRunStatus(dir) == RunStatus::kFinished;
}

// Peak resident set size of this process (getrusage ru_maxrss), MiB.
double PeakRssMb();
// The resident set now (MB), from /proc/self/statm; 0 where unreadable.
double CurrentRssMb();
// User + system CPU time of the process so far (all threads), ms.
double ProcessCpuMs();
// UTC time as ISO 8601, e.g. "2024-05-01T12:00:00.123Z".
std::string UtcTimestamp();

// A monotonic (steady_clock) stopwatch.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  double Milliseconds() const { return 1e3 * Seconds(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Installs SIGINT / SIGTERM handlers that set RunOutputs::Interrupted()
// for its lifetime (nested scopes share one installation; the previous
// handlers come back when the last ends). A second signal of the same kind
// kills the process the default way.
class InterruptHandlerScope {
 public:
  InterruptHandlerScope();
  ~InterruptHandlerScope();
  InterruptHandlerScope(const InterruptHandlerScope&) = delete;
  InterruptHandlerScope& operator=(const InterruptHandlerScope&) = delete;
};

// One row of steps.csv: named columns in a fixed order. Doubles print with
// round-trip precision (NaN as "nan"), integers exactly, strings quoted as
// RFC 4180 wants when they hold a comma, quote or newline.
class CsvRow {
 public:
  CsvRow& Add(const std::string& column, double value);
  CsvRow& Add(const std::string& column, int value) { return Add(column, int64_t{value}); }
  CsvRow& Add(const std::string& column, long value) { return AddInteger(column, value); }
  CsvRow& Add(const std::string& column, long long value) { return AddInteger(column, value); }
  CsvRow& Add(const std::string& column, unsigned value) { return Add(column, uint64_t{value}); }
  CsvRow& Add(const std::string& column, unsigned long value);
  CsvRow& Add(const std::string& column, unsigned long long value);
  CsvRow& Add(const std::string& column, bool value) { return AddInteger(column, value ? 1 : 0); }
  CsvRow& Add(const std::string& column, const std::string& value);
  CsvRow& Add(const std::string& column, const char* value) {
    return Add(column, std::string(value));
  }

  // Appends another row's columns after this one's.
  CsvRow& Append(const CsvRow& other);

  const std::vector<std::string>& columns() const { return columns_; }
  const std::vector<std::string>& cells() const { return cells_; }

 private:
  CsvRow& AddInteger(const std::string& column, long long value);
  std::vector<std::string> columns_;
  std::vector<std::string> cells_;
};

// A CSV cell, quoted when needed (RFC 4180).
std::string CsvEscape(const std::string& cell);

// A CSV file appended row by row: created (truncated) by Open, one write(2)
// a row, so a killed process leaves whole rows. The first row fixes the
// header; a later row with other columns is a std::logic_error (a bug in the
// caller).
class CsvFile {
 public:
  CsvFile() = default;
  ~CsvFile();
  CsvFile(const CsvFile&) = delete;
  CsvFile& operator=(const CsvFile&) = delete;
  // Throws std::runtime_error naming the path when it cannot be created.
  void Open(const std::string& path);
  void Append(const CsvRow& row);
  // fsync and close; a no-op when not open.
  void Close();
  bool is_open() const { return fd_ >= 0; }
  size_t rows() const { return rows_; }

 private:
  std::string path_;
  int fd_ = -1;
  size_t rows_ = 0;
  std::vector<std::string> columns_;
};

struct RunOutputsOptions {
  // The effective config (ExperimentConfigToYaml), written to config.yaml.
  std::string config_yaml;
  std::vector<std::string> command_line;
  // Install the SIGINT / SIGTERM handlers while this object lives (the
  // previous handlers come back afterwards).
  bool handle_signals = true;
  // Rewrite the manifest with the frame count at most this often (s); 0:
  // only at the start and at Finish.
  double manifest_interval_s = 5.0;
};

class RunOutputs {
 public:
  // Creates `dir` (and parents), writes config.yaml and a "running"
  // manifest, and truncates any steps.csv of an earlier attempt. Throws
  // std::runtime_error when the folder cannot be created or written.
  RunOutputs(std::string dir, RunOutputsOptions options);
  // Without Finish (an exception unwinding the run): status "failed".
  ~RunOutputs();
  RunOutputs(const RunOutputs&) = delete;
  RunOutputs& operator=(const RunOutputs&) = delete;

  const std::string& dir() const { return dir_; }
  std::string Path(const std::string& name) const;

  // Appends a row to steps.csv (and, when `timings` has columns, one to
  // timings.csv) and flushes it. The first row fixes the header; later rows
  // must have the same columns (std::logic_error otherwise: a bug in the
  // caller). Counts the frames done.
  void AppendStep(const CsvRow& row, const CsvRow& timings = CsvRow());
  size_t frames_done() const { return frames_done_; }
  // Overrides the frame count the manifest reports (when not one row a frame).
  void SetFramesDone(size_t frames);

  // Atomic writes into the folder.
  void WriteMetrics(const Json& metrics);
  void WriteTrajectory(const std::string& name, const Trajectory& trajectory,
                       TrajectoryFormat format);
  void WriteText(const std::string& name, const std::string& contents);

  // An extra manifest member (e.g. the dataset's name), kept across updates.
  void SetManifestField(const std::string& key, Json value);

  // True once SIGINT or SIGTERM arrived while an InterruptHandlerScope
  // lived (RunOutputs with handle_signals holds one).
  static bool Interrupted();
  // Sets the flag as the handler does (tests, or a caller's own stop reason).
  static void RequestInterrupt();
  static void ClearInterrupt();

  // Final manifest: status, end time, frames done, elapsed seconds and,
  // for failures, `message`. Call once; later calls are ignored.
  void Finish(RunStatus status, const std::string& message = "");

 private:
  Json Manifest() const;
  void WriteManifest();

  std::string dir_;
  RunOutputsOptions options_;
  std::string start_time_;
  Stopwatch clock_;
  double last_manifest_s_ = 0;
  RunStatus status_ = RunStatus::kRunning;
  std::string message_;
  std::string end_time_;
  size_t frames_done_ = 0;
  bool finished_ = false;
  CsvFile steps_;
  CsvFile timings_;
  std::vector<std::pair<std::string, Json>> extra_;
  std::optional<InterruptHandlerScope> signals_;
};

}  // namespace rsslam
