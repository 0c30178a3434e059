#include "rsslam/experiments/sweep.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/run_outputs.h"

extern char** environ;

namespace rsslam {

namespace fs = std::filesystem;

namespace {

int LineOf(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.line >= 0 ? mark.line + 1 : 0;
}

std::string ValueText(const YAML::Node& node) {
  if (node.IsScalar()) return node.Scalar();
  if (node.IsNull()) return "~";
  YAML::Emitter out;
  out << YAML::Flow << node;
  return out.c_str();
}

// Folder-name-safe text: letters, digits and . _ + - kept, the rest '_'.
std::string Sanitize(const std::string& text) {
  std::string out;
  for (const char c : text) {
    const bool keep = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' ||
                      c == '+' || c == '-';
    out += keep ? c : '_';
  }
  if (out.empty()) out = "_";
  if (out[0] == '.') out[0] = '_';  // no hidden folders, no ".."
  return out;
}

std::string Hex64(uint64_t value) {
  char buffer[20];
  std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(value));
  return buffer;
}

uint64_t Fnv1a(const std::string& text) {
  uint64_t hash = 1469598103934665603ull;
  for (const char c : text) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 1099511628211ull;
  }
  return hash;
}

std::string RunName(const std::vector<SweepAxis>& axes, const std::vector<size_t>& index) {
  if (axes.empty()) return "base";
  std::string name;
  for (size_t a = 0; a < axes.size(); ++a) {
    if (a) name += "__";
    name += Sanitize(axes[a].name) + "=" + Sanitize(axes[a].texts[index[a]]);
  }
  // Folder names are limited to 255 bytes; keep them readable and unique.
  constexpr size_t kMaxName = 200;
  if (name.size() > kMaxName) name = name.substr(0, kMaxName - 18) + "__" + Hex64(Fnv1a(name));
  return name;
}

// Short axis names: the last path component, or more of the path where two
// axes would share it.
void NameAxes(std::vector<SweepAxis>* axes) {
  std::vector<std::vector<std::string>> parts;
  for (const SweepAxis& axis : *axes) {
    std::vector<std::string> p;
    std::stringstream in(axis.path);
    for (std::string part; std::getline(in, part, '.');) p.push_back(part);
    parts.push_back(p);
  }
  std::vector<size_t> depth(axes->size(), 1);
  for (bool changed = true; changed;) {
    changed = false;
    std::map<std::string, std::vector<size_t>> by_name;
    for (size_t a = 0; a < axes->size(); ++a) {
      std::string name;
      const auto& p = parts[a];
      for (size_t k = p.size() - std::min(depth[a], p.size()); k < p.size(); ++k)
        name += (name.empty() ? "" : ".") + p[k];
      (*axes)[a].name = name;
      by_name[name].push_back(a);
    }
    for (const auto& [name, users] : by_name) {
      if (users.size() < 2) continue;
      for (const size_t a : users) {
        if (depth[a] < parts[a].size()) {
          ++depth[a];
          changed = true;
        }
      }
    }
  }
}

struct SweepFile {
  std::string path;
  std::string base;  // resolved path of the base config, "" for none
  bool has_inline_config = false;
  YAML::Node inline_config;
};

// The config of one run: base file, inline overrides, then the axis values.
ExperimentConfig BuildRunConfig(const SweepFile& file, const std::vector<SweepAxis>& axes,
                                const std::vector<size_t>& index, std::string* yaml) {
  ExperimentConfig config;
  ConfigSchema schema(&config, BindExperimentConfig);
  if (!file.base.empty()) schema.ApplyFile(file.base);
  if (file.has_inline_config) schema.Apply(file.inline_config, file.path);
  for (size_t a = 0; a < axes.size(); ++a)
    schema.Set(axes[a].path, axes[a].values[index[a]], axes[a].where);
  schema.Validate();
  *yaml = schema.ToYaml();
  return config;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string ThisHost() {
  char name[256] = {0};
  if (::gethostname(name, sizeof(name) - 1) != 0) return "";
  return name;
}

std::string Substitute(std::string text, const std::string& key, const std::string& value) {
  for (size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + value.size()))
    text.replace(at, key.size(), value);
  return text;
}

std::string RunStatusText(const std::string& dir) {
  const std::optional<RunStatus> status = ReadRunStatus(dir);
  if (status == RunStatus::kFinished) return "finished";
  if (status == RunStatus::kInterrupted) return "interrupted";
  std::error_code ec;
  if (status.has_value() || fs::exists(fs::path(dir) / "run.log", ec)) return "failed";
  return "pending";
}

}  // namespace

const std::vector<std::string>& SummaryMetricPaths() {
  static const std::vector<std::string> paths = {
      "ate_se3.rmse", "ate_sim3.rmse", "rpe_frame.rmse", "drift_percent", "path_length",
      "ms_per_frame.median", "fps", "peak_rss_mb"};
  return paths;
}

Sweep LoadSweep(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw InputError(path, 0, "cannot open the sweep file");
  } catch (const YAML::ParserException& e) {
    throw InputError(path, e.mark.line >= 0 ? e.mark.line + 1 : 0, "YAML syntax: " + e.msg);
  }
  if (!root.IsMap()) throw InputError(path, LineOf(root), "a sweep file is a mapping with keys base, config, grid");

  SweepFile file;
  file.path = path;
  YAML::Node grid;
  for (const auto& entry : root) {
    const std::string key = entry.first.Scalar();
    if (key == "base") {
      if (!entry.second.IsScalar())
        throw InputError(path, LineOf(entry.second), "'base' expects a config file name");
      fs::path base = entry.second.Scalar();
      if (base.is_relative()) base = fs::path(path).parent_path() / base;
      file.base = base.string();
      std::error_code ec;
      if (!fs::is_regular_file(file.base, ec))
        throw InputError(path, LineOf(entry.second), "cannot read the base config " + file.base);
    } else if (key == "config") {
      if (!entry.second.IsMap())
        throw InputError(path, LineOf(entry.second), "'config' expects a mapping (a config)");
      file.inline_config = entry.second;
      file.has_inline_config = true;
    } else if (key == "grid") {
      if (!entry.second.IsMap() && !entry.second.IsNull())
        throw InputError(path, LineOf(entry.second),
                         "'grid' expects a mapping from option paths to lists of values");
      grid = entry.second;
    } else {
      throw InputError(path, LineOf(entry.first),
                       "unknown key '" + key + "' in the sweep file; valid keys: base, config, grid");
    }
  }

  Sweep sweep;
  sweep.file = path;
  // Option paths are checked against the schema before anything else.
  ExperimentConfig defaults;
  ConfigSchema schema(&defaults, BindExperimentConfig);
  std::set<std::string> seen;
  if (grid && grid.IsMap()) {
    for (const auto& entry : grid) {
      SweepAxis axis;
      axis.path = entry.first.Scalar();
      axis.where = ConfigLocation{path, LineOf(entry.first)};
      if (!seen.insert(axis.path).second)
        throw InputError(path, axis.where.line, "grid path '" + axis.path + "' given twice");
      if (!entry.second.IsSequence() || entry.second.size() == 0) {
        throw InputError(path, LineOf(entry.second),
                         "grid path '" + axis.path + "' expects a non-empty list of values");
      }
      for (const auto& value : entry.second) {
        axis.values.push_back(value);
        axis.texts.push_back(ValueText(value));
      }
      // Unknown path: InputError naming the valid keys where it failed.
      schema.Set(axis.path, axis.values.front(), axis.where);
      sweep.axes.push_back(std::move(axis));
    }
  }
  NameAxes(&sweep.axes);

  // Cartesian product, last axis fastest (nested loops in file order).
  std::vector<size_t> index(sweep.axes.size(), 0);
  std::map<std::string, std::string> names;  // folder name -> first run's parameters
  while (true) {
    SweepRun run;
    run.name = RunName(sweep.axes, index);
    std::string described;
    for (size_t a = 0; a < sweep.axes.size(); ++a) {
      run.parameters.emplace_back(sweep.axes[a].path, sweep.axes[a].texts[index[a]]);
      described += (a ? ", " : "") + sweep.axes[a].path + "=" + sweep.axes[a].texts[index[a]];
    }
    if (!names.emplace(run.name, described).second) {
      throw InputError(path, 0,
                       "runs (" + names[run.name] + ") and (" + described +
                           ") map to the same folder name '" + run.name + "'");
    }
    try {
      BuildRunConfig(file, sweep.axes, index, &run.config_yaml);
      run.config_hash = ConfigHash(run.config_yaml);
    } catch (const InputError& e) {
      throw InputError(e.file(), e.line(), "run " + run.name + ": " + e.detail());
    }
    sweep.runs.push_back(std::move(run));
    bool wrapped = true;  // every axis wrapped: the product is done
    for (size_t a = sweep.axes.size(); a-- > 0;) {
      if (++index[a] < sweep.axes[a].values.size()) {
        wrapped = false;
        break;
      }
      index[a] = 0;
    }
    if (wrapped) break;
  }
  return sweep;
}

bool SweepOptions::IsValid(std::string* error) const {
  if (out_dir.empty()) {
    if (error) *error = "out_dir: expected the sweep's output folder";
    return false;
  }
  if (jobs < 1) {
    if (error) *error = "jobs: expected at least 1";
    return false;
  }
  return true;
}

namespace {

std::string SummaryCsvWith(const Sweep& sweep, const std::string& out_dir,
                           const std::function<std::string(size_t, const std::string&)>& status) {
  std::string csv = "run";
  for (const SweepAxis& axis : sweep.axes) csv += "," + CsvEscape(axis.path);
  csv += ",status";
  for (const std::string& metric : SummaryMetricPaths()) csv += "," + metric;
  csv += '\n';
  for (size_t i = 0; i < sweep.runs.size(); ++i) {
    const SweepRun& run = sweep.runs[i];
    const std::string dir = (fs::path(out_dir) / run.name).string();
    csv += CsvEscape(run.name);
    for (const auto& parameter : run.parameters) csv += "," + CsvEscape(parameter.second);
    csv += "," + status(i, dir);
    Json metrics;
    try {
      const std::string metrics_path = (fs::path(dir) / "metrics.json").string();
      std::error_code ec;
      if (fs::exists(metrics_path, ec)) metrics = ReadJsonFile(metrics_path);
    } catch (const InputError&) {
      metrics = Json();  // unreadable: cells stay empty
    }
    for (const std::string& metric : SummaryMetricPaths()) {
      csv += ',';
      const Json* value = metrics.FindPath(metric);
      if (value != nullptr && value->is_number()) csv += FormatDouble(value->AsNumber());
    }
    csv += '\n';
  }
  return csv;
}

}  // namespace

std::string SummaryCsv(const Sweep& sweep, const std::string& out_dir) {
  return SummaryCsvWith(sweep, out_dir,
                        [](size_t, const std::string& dir) { return RunStatusText(dir); });
}

std::string DescribeRuns(const Sweep& sweep) {
  std::ostringstream out;
  for (const SweepRun& run : sweep.runs) {
    out << run.name;
    for (const auto& [path, value] : run.parameters) out << "  " << path << "=" << value;
    out << '\n';
  }
  out << sweep.runs.size() << " run" << (sweep.runs.size() == 1 ? "" : "s") << '\n';
  return out.str();
}

namespace {

struct ActiveRun {
  size_t index;
  pid_t pid;
  Stopwatch clock;
};

pid_t Launch(const std::vector<std::string>& argv, const std::string& log_path) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0)
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(rc));
  return pid;
}

int ExitStatus(int wait_status) {
  if (WIFEXITED(wait_status)) return WEXITSTATUS(wait_status);
  if (WIFSIGNALED(wait_status)) return 128 + WTERMSIG(wait_status);
  return -1;
}

}  // namespace

SweepResult RunSweep(const Sweep& sweep, const SweepOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("SweepOptions: " + error);
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) throw std::runtime_error("cannot create " + options.out_dir + ": " + ec.message());

  // `--status` and `--collect` read the run list from here.
  WriteSweepIndex(sweep, options.out_dir);

  std::vector<std::string> command = options.command;
  // The runs share one cache: a pass that only depends on the dataset and
  // frontend (the stereo self-calibration) runs once per sequence.
  if (command.empty())
    command = {SelfExecutable(), "run", "{config}", "--out", "{out}", "--cache",
               (fs::path(options.out_dir) / "cache").string()};

  SweepResult result;
  result.runs.resize(sweep.runs.size());
  std::vector<size_t> pending;
  for (size_t i = 0; i < sweep.runs.size(); ++i) {
    const SweepRun& run = sweep.runs[i];
    result.runs[i].name = run.name;
    result.runs[i].status = "pending";
    const std::string dir = (fs::path(options.out_dir) / run.name).string();
    if (IsRunComplete(dir)) {
      if (ReadFile((fs::path(dir) / "config.yaml").string()) == run.config_yaml) {
        result.runs[i].skipped = true;
        result.runs[i].status = "finished";
        ++result.skipped;
        continue;
      }
      if (options.log) *options.log << run.name << ": config changed since it finished; rerunning\n";
    }
    pending.push_back(i);
  }
  if (options.log && result.skipped > 0)
    *options.log << result.skipped << " of " << sweep.runs.size() << " runs complete, skipped\n";

  const std::string summary_path = (fs::path(options.out_dir) / "summary.csv").string();
  const auto write_summary = [&] {
    WriteFileAtomically(summary_path, SummaryCsv(sweep, options.out_dir));
  };

  InterruptHandlerScope interrupt_scope;
  std::vector<ActiveRun> active;
  size_t next = 0, done = 0;
  bool forwarded = false;
  while (next < pending.size() || !active.empty()) {
    const bool stop = RunOutputs::Interrupted();
    if (stop && !forwarded) {
      // A terminal's Ctrl-C reaches the children too; a SIGTERM to the sweep
      // alone does not, so pass it on: each run then finishes "interrupted".
      for (const ActiveRun& a : active) ::kill(a.pid, SIGTERM);
      forwarded = true;
      result.interrupted = true;
    }
    while (!stop && next < pending.size() && active.size() < static_cast<size_t>(options.jobs)) {
      const size_t i = pending[next++];
      const SweepRun& run = sweep.runs[i];
      const fs::path dir = fs::path(options.out_dir) / run.name;
      fs::create_directories(dir, ec);
      if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
      // Outputs of an earlier attempt must not be taken for this one's.
      fs::remove(dir / "manifest.json", ec);
      fs::remove(dir / "metrics.json", ec);
      fs::remove(dir / "local_task.txt", ec);
      const std::string config_path = (dir / "config.yaml").string();
      WriteFileAtomically(config_path, run.config_yaml);
      std::vector<std::string> argv;
      for (const std::string& arg : command) {
        argv.push_back(Substitute(Substitute(Substitute(arg, "{config}", config_path), "{out}",
                                             dir.string()),
                                  "{name}", run.name));
      }
      active.push_back(ActiveRun{i, Launch(argv, (dir / "run.log").string()), Stopwatch()});
      // Who runs it, for --status until the run's own manifest says so.
      WriteFileAtomically((dir / "local_task.txt").string(),
                          "pid=" + std::to_string(active.back().pid) + "\nhost=" + ThisHost() +
                              "\n");
      result.runs[i].launched = true;
      ++result.launched;
      if (options.log) *options.log << "start " << run.name << '\n' << std::flush;
    }
    bool reaped = false;
    for (size_t k = 0; k < active.size();) {
      int wait_status = 0;
      const pid_t pid = ::waitpid(active[k].pid, &wait_status, WNOHANG);
      if (pid == 0 || (pid < 0 && errno == EINTR)) {
        ++k;
        continue;
      }
      const size_t i = active[k].index;
      SweepRunResult& r = result.runs[i];
      r.exit_status = pid < 0 ? -1 : ExitStatus(wait_status);
      const std::string dir = (fs::path(options.out_dir) / sweep.runs[i].name).string();
      fs::remove(fs::path(dir) / "local_task.txt", ec);  // its pid may be reused from now on
      r.status = RunStatusText(dir);
      // A child that exits with an error is failed whatever its manifest says.
      if (r.exit_status != 0 && r.status == "finished") r.status = "failed";
      if (r.status == "finished") ++result.finished;
      if (r.status == "failed") ++result.failed;
      ++done;
      if (options.log) {
        char seconds[32];
        std::snprintf(seconds, sizeof(seconds), "%.1f", active[k].clock.Seconds());
        *options.log << "[" << done << "/" << pending.size() << "] " << sweep.runs[i].name << ": "
                     << r.status << " (exit " << r.exit_status << ", " << seconds << " s)\n"
                     << std::flush;
      }
      active.erase(active.begin() + static_cast<std::ptrdiff_t>(k));
      reaped = true;
      write_summary();
    }
    if (!reaped) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (stop) next = pending.size();  // interrupted: what never started stays pending
  }
  write_summary();
  return result;
}

// --- The sweep folder ---------------------------------------------------------

std::string SelfExecutable() {
  char buffer[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buffer, sizeof(buffer) - 1);
  if (n <= 0) throw std::runtime_error("cannot read /proc/self/exe");
  buffer[n] = '\0';
  return buffer;
}

std::string ConfigHash(const std::string& config_yaml) { return Hex64(Fnv1a(config_yaml)); }

void WriteSweepIndex(const Sweep& sweep, const std::string& out_dir) {
  Json index = Json::Object();
  index.Set("format", "rsslam sweep index 1");
  std::error_code ec;
  const fs::path file = fs::absolute(sweep.file, ec);
  index.Set("sweep_file", ec ? sweep.file : file.lexically_normal().string());
  Json axes = Json::Array();
  for (const SweepAxis& axis : sweep.axes) {
    Json a = Json::Object();
    a.Set("path", axis.path);
    a.Set("name", axis.name);
    axes.Append(std::move(a));
  }
  index.Set("axes", std::move(axes));
  Json runs = Json::Array();
  for (const SweepRun& run : sweep.runs) {
    Json r = Json::Object();
    r.Set("name", run.name);
    Json values = Json::Array();
    for (const auto& parameter : run.parameters) values.Append(parameter.second);
    r.Set("parameters", std::move(values));
    r.Set("config_hash", run.config_hash.empty() ? ConfigHash(run.config_yaml) : run.config_hash);
    runs.Append(std::move(r));
  }
  index.Set("runs", std::move(runs));
  fs::create_directories(out_dir, ec);
  WriteFileAtomically((fs::path(out_dir) / "sweep.json").string(), index.Dump(2) + "\n");
}

Sweep ReadSweepIndex(const std::string& out_dir) {
  const std::string path = (fs::path(out_dir) / "sweep.json").string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(path, 0,
                     "no sweep index: " + out_dir +
                         " is not the output folder of `rsslam sweep` (or predates sweep.json)");
  }
  const Json index = ReadJsonFile(path);
  const auto text = [&](const Json* node, const std::string& what) -> const std::string& {
    if (node == nullptr || !node->is_string()) throw InputError(path, 0, "expected " + what);
    return node->AsString();
  };
  const auto list = [&](const Json* node, const std::string& what) -> const std::vector<Json>& {
    if (node == nullptr || !node->is_array()) throw InputError(path, 0, "expected " + what);
    return node->items();
  };
  if (!index.is_object() || text(index.Find("format"), "'format'") != "rsslam sweep index 1")
    throw InputError(path, 0, "expected an object with format \"rsslam sweep index 1\"");
  Sweep sweep;
  sweep.file = text(index.Find("sweep_file"), "'sweep_file', a string");
  for (const Json& a : list(index.Find("axes"), "'axes', a list")) {
    SweepAxis axis;
    axis.path = text(a.Find("path"), "a path string in each of 'axes'");
    axis.name = text(a.Find("name"), "a name string in each of 'axes'");
    sweep.axes.push_back(std::move(axis));
  }
  for (const Json& r : list(index.Find("runs"), "'runs', a list")) {
    SweepRun run;
    run.name = text(r.Find("name"), "a name string in each of 'runs'");
    const std::vector<Json>& values = list(r.Find("parameters"), "'parameters' of run " + run.name);
    if (values.size() != sweep.axes.size()) {
      throw InputError(path, 0,
                       "run " + run.name + ": " + std::to_string(values.size()) +
                           " parameters for " + std::to_string(sweep.axes.size()) + " axes");
    }
    for (size_t a = 0; a < values.size(); ++a)
      run.parameters.emplace_back(sweep.axes[a].path, text(&values[a], "parameter strings"));
    run.config_hash = text(r.Find("config_hash"), "'config_hash' of run " + run.name);
    sweep.runs.push_back(std::move(run));
  }
  return sweep;
}

const char* ToString(SweepRunState state) {
  switch (state) {
    case SweepRunState::kDone: return "done";
    case SweepRunState::kRunning: return "running";
    case SweepRunState::kFailed: return "failed";
    case SweepRunState::kPending: return "pending";
  }
  return "?";
}

void SweepStatus::Count() {
  done = running = failed = pending = 0;
  for (const SweepRunStatus& run : runs) {
    switch (run.state) {
      case SweepRunState::kDone: ++done; break;
      case SweepRunState::kRunning: ++running; break;
      case SweepRunState::kFailed: ++failed; break;
      case SweepRunState::kPending: ++pending; break;
    }
  }
}

namespace {

// Whether `pid` on this host is still the process that wrote the manifest:
// alive, and (where /proc tells) running the same program, so a reused pid
// is not taken for the run.
bool SameProcessAlive(long pid, const std::string& program) {
  if (pid <= 0) return false;
  if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno != EPERM) return false;
  const std::string cmdline = ReadFile("/proc/" + std::to_string(pid) + "/cmdline");
  if (cmdline.empty() || program.empty()) return true;
  const std::string argv0 = cmdline.substr(0, cmdline.find('\0'));
  return fs::path(argv0).filename() == fs::path(program).filename();
}

SweepRunStatus StatusFromFolder(const SweepRun& run, const std::string& dir) {
  SweepRunStatus s;
  s.name = run.name;
  std::error_code ec;
  const fs::path log = fs::path(dir) / "run.log";
  if (fs::exists(log, ec)) s.log = log.string();
  Json manifest;
  bool readable = false;
  const fs::path manifest_path = fs::path(dir) / "manifest.json";
  if (fs::exists(manifest_path, ec)) {
    try {
      manifest = ReadJsonFile(manifest_path.string());
      readable = manifest.is_object();
    } catch (const InputError&) {
      readable = false;
    }
    if (!readable) {
      s.state = SweepRunState::kFailed;
      s.detail = "manifest.json is unreadable";
      return s;
    }
  }
  const Json* status = readable ? manifest.Find("status") : nullptr;
  s.manifest = status != nullptr && status->is_string() ? status->AsString() : "";
  const std::string expected =
      run.config_hash.empty() ? ConfigHash(run.config_yaml) : run.config_hash;
  if (s.manifest == "finished") {
    if (ConfigHash(ReadFile((fs::path(dir) / "config.yaml").string())) == expected) {
      s.state = SweepRunState::kDone;
    } else {
      s.state = SweepRunState::kPending;
      s.detail = "finished with another config; runs again when resubmitted";
    }
  } else if (s.manifest == "interrupted") {
    s.state = SweepRunState::kFailed;
    s.detail = "interrupted (SIGINT / SIGTERM)";
  } else if (s.manifest == "failed") {
    s.state = SweepRunState::kFailed;
    const Json* message = manifest.Find("message");
    s.detail = message != nullptr && message->is_string() ? message->AsString() : "failed";
  } else if (s.manifest == "running") {
    const Json* host = manifest.Find("host");
    const Json* pid = manifest.Find("pid");
    const Json* frames = manifest.Find("frames_done");
    const Json* command = manifest.Find("command_line");
    const std::string where = host != nullptr && host->is_string() ? host->AsString() : "";
    const long process =
        pid != nullptr && pid->is_number() ? static_cast<long>(pid->AsNumber()) : 0;
    std::string program;
    if (command != nullptr && command->is_array() && !command->items().empty() &&
        command->items()[0].is_string())
      program = command->items()[0].AsString();
    // The manifest's frame count is as of its last rewrite (every few s).
    const std::string progress =
        frames != nullptr && frames->is_number() && frames->AsNumber() > 0
            ? FormatDouble(frames->AsNumber()) + " frames done"
            : "";
    if (where.empty() || where != ThisHost()) {
      s.state = SweepRunState::kRunning;
      s.detail = (progress.empty() ? "" : progress + ", ") + "on " +
                 (where.empty() ? "an unknown host" : where) + " (not checked from here)";
    } else if (SameProcessAlive(process, program)) {
      s.state = SweepRunState::kRunning;
      s.detail = (progress.empty() ? "" : progress + ", ") + "pid " + std::to_string(process);
    } else {
      s.state = SweepRunState::kFailed;
      s.detail = "killed: the manifest says running but its process (pid " +
                 std::to_string(process) + ") is gone" +
                 (progress.empty() ? "" : " after " + progress);
    }
  } else if (readable) {
    s.state = SweepRunState::kFailed;
    s.detail = "manifest status '" + s.manifest + "'";
  } else if (!s.log.empty()) {
    // The local backend's record of the child covers the time before the
    // run writes its manifest.
    long child = 0;
    std::string host;
    std::istringstream record(ReadFile((fs::path(dir) / "local_task.txt").string()));
    for (std::string line; std::getline(record, line);) {
      if (line.rfind("pid=", 0) == 0) child = std::atol(line.c_str() + 4);
      if (line.rfind("host=", 0) == 0) host = line.substr(5);
    }
    if (child > 0 && host == ThisHost() && SameProcessAlive(child, "")) {
      s.state = SweepRunState::kRunning;
      s.detail = "starting, pid " + std::to_string(child);
    } else {
      s.state = SweepRunState::kFailed;
      s.detail = "started but wrote no manifest";
    }
  } else {
    s.state = SweepRunState::kPending;
  }
  return s;
}

std::string SummaryStatusText(const SweepRunStatus& run) {
  switch (run.state) {
    case SweepRunState::kDone: return "finished";
    case SweepRunState::kRunning: return "running";
    case SweepRunState::kPending: return "pending";
    case SweepRunState::kFailed: return run.manifest == "interrupted" ? "interrupted" : "failed";
  }
  return "failed";
}

}  // namespace

SweepStatus SweepStatusFromOutputs(const Sweep& sweep, const std::string& out_dir) {
  SweepStatus status;
  for (const SweepRun& run : sweep.runs)
    status.runs.push_back(StatusFromFolder(run, (fs::path(out_dir) / run.name).string()));
  status.Count();
  return status;
}

std::string SummaryCsv(const Sweep& sweep, const std::string& out_dir, const SweepStatus& status) {
  if (status.runs.size() != sweep.runs.size())
    throw std::invalid_argument("SummaryCsv: the status is not of this sweep's runs");
  return SummaryCsvWith(sweep, out_dir, [&](size_t i, const std::string&) {
    return SummaryStatusText(status.runs[i]);
  });
}

std::string DescribeStatus(const SweepStatus& status) {
  size_t width = 0;
  for (const SweepRunStatus& run : status.runs) width = std::max(width, run.name.size());
  std::ostringstream out;
  for (const SweepRunStatus& run : status.runs) {
    std::string state = ToString(run.state);
    state.resize(8, ' ');
    std::string line = state + run.name;
    std::string extra = run.detail;
    if (!run.log.empty() && run.state != SweepRunState::kDone)
      extra += (extra.empty() ? "" : "; ") + std::string("log ") + run.log;
    if (!extra.empty()) line += std::string(width - run.name.size() + 2, ' ') + extra;
    out << line << '\n';
  }
  out << status.runs.size() << " run" << (status.runs.size() == 1 ? "" : "s") << ": "
      << status.done << " done, " << status.running << " running, " << status.failed
      << " failed, " << status.pending << " pending\n";
  for (const std::string& warning : status.warnings) out << "warning: " << warning << '\n';
  return out.str();
}

}  // namespace rsslam
