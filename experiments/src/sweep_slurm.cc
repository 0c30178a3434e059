#include "rsslam/experiments/sweep_slurm.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rsslam/experiments/run_outputs.h"

extern char** environ;

namespace rsslam {

namespace fs = std::filesystem;

namespace {

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  return text.substr(begin, text.find_last_not_of(" \t\r\n") - begin + 1);
}

// `text` as one POSIX shell word.
std::string ShellQuote(const std::string& text) {
  std::string out = "'";
  for (const char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// One element of the run's argv as a shell word, with {config}, {out} and
// {name} becoming the script's variables.
std::string ShellWord(const std::string& arg) {
  static const std::vector<std::pair<std::string, std::string>> kFields = {
      {"{config}", "\"$dir/config.yaml\""}, {"{out}", "\"$dir\""}, {"{name}", "\"$name\""}};
  std::string word, literal;
  for (size_t i = 0; i < arg.size();) {
    bool matched = false;
    for (const auto& [key, variable] : kFields) {
      if (arg.compare(i, key.size(), key) == 0) {
        if (!literal.empty()) word += ShellQuote(literal);
        literal.clear();
        word += variable;
        i += key.size();
        matched = true;
        break;
      }
    }
    if (!matched) literal += arg[i++];
  }
  if (!literal.empty() || word.empty()) word += ShellQuote(literal);
  return word;
}

struct ProgramResult {
  int exit_status = -1;  // 128 + signal when killed; -1 when it could not start
  std::string out, err;
};

// Runs argv (looked up on PATH) with this process's environment and
// collects its stdout and stderr.
ProgramResult RunProgram(const std::vector<std::string>& argv) {
  ProgramResult result;
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) {
    result.err = std::strerror(errno);
    return result;
  }
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    result.err = std::strerror(errno);
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    return result;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (rc != 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    result.err = "cannot start " + argv[0] + ": " + std::strerror(rc);
    return result;
  }
  // Both pipes at once: a program filling one while we wait on the other
  // would never finish.
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&result.out, &result.err};
  for (int open_pipes = 2; open_pipes > 0;) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int k = 0; k < 2; ++k) {
      if (fds[k].fd < 0 || fds[k].revents == 0) continue;
      char buffer[4096];
      const ssize_t n = ::read(fds[k].fd, buffer, sizeof(buffer));
      if (n > 0) {
        sinks[k]->append(buffer, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[k].fd);
        fds[k].fd = -1;
        --open_pipes;
      }
    }
  }
  for (const pollfd& fd : fds)
    if (fd.fd >= 0) ::close(fd.fd);
  int wait_status = 0;
  while (::waitpid(pid, &wait_status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(wait_status))
    result.exit_status = WEXITSTATUS(wait_status);
  else if (WIFSIGNALED(wait_status))
    result.exit_status = 128 + WTERMSIG(wait_status);
  return result;
}

std::string Describe(const std::vector<std::string>& argv, const ProgramResult& r) {
  std::string text = argv[0];
  text +=
      r.exit_status < 0 ? " could not run" : " exited with status " + std::to_string(r.exit_status);
  const std::string message = Trim(r.err.empty() ? r.out : r.err);
  if (!message.empty()) text += ": " + message;
  return text;
}

// key=value lines (DIR/NAME/slurm_task.txt, written by the job script).
std::map<std::string, std::string> ReadRecord(const fs::path& path) {
  std::map<std::string, std::string> record;
  for (const std::string& line : Lines(ReadFile(path))) {
    const size_t eq = line.find('=');
    if (eq != std::string::npos) record[line.substr(0, eq)] = line.substr(eq + 1);
  }
  return record;
}

// Waiting in the queue (held ones too): it starts without being submitted again.
bool IsQueued(const std::string& state) {
  static const std::set<std::string> kQueued = {"PENDING",      "REQUEUED",      "REQUEUE_FED",
                                                "REQUEUE_HOLD", "RESV_DEL_HOLD", "SPECIAL_EXIT"};
  return kQueued.count(state) > 0;
}

// Holding an allocation: the run is, or is about to be, executing.
bool IsActive(const std::string& state) {
  static const std::set<std::string> kActive = {"RUNNING",   "CONFIGURING", "COMPLETING",
                                                "SIGNALING", "STAGE_OUT",   "RESIZING",
                                                "SUSPENDED", "STOPPED"};
  return kActive.count(state) > 0;
}

// The largest K of the DIR/slurm/array-K.sh files; 0 when there are none.
int LastSubmissionNumber(const fs::path& slurm_dir) {
  int last = 0;
  std::error_code ec;
  for (fs::directory_iterator it(slurm_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("array-", 0) != 0 || it->path().extension() != ".sh") continue;
    const std::string digits = name.substr(6, name.size() - 6 - 3);
    if (!digits.empty() && std::all_of(digits.begin(), digits.end(), ::isdigit))
      last = std::max(last, std::stoi(digits));
  }
  return last;
}

}  // namespace

bool SlurmOptions::IsValid(std::string* error) const {
  const auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (out_dir.empty()) return fail("out_dir: expected the sweep's output folder");
  // #SBATCH lines are split at blanks; quotes in them are sbatch's business.
  for (const char c : out_dir) {
    if (std::isspace(static_cast<unsigned char>(c)) || c == '"' || c == '\'' || c == '%')
      return fail("out_dir: a folder for Slurm without blanks, quotes or '%': " + out_dir);
  }
  if (cpus < 1) return fail("cpus: expected at least 1");
  if (max_running < 0) return fail("max_running: expected 0 (no limit) or more");
  if (max_array_size < 1) return fail("max_array_size: expected at least 1");
  if (job_name.empty()) return fail("job_name: expected a name");
  for (const std::string* value : {&partition, &time, &mem, &job_name}) {
    for (const char c : *value)
      if (std::isspace(static_cast<unsigned char>(c)))
        return fail("partition / time / mem / job_name: no blanks allowed: '" + *value + "'");
  }
  for (const std::string& arg : sbatch_args) {
    if (arg.rfind("-", 0) != 0 || arg.find('\n') != std::string::npos)
      return fail("sbatch_args: expected options such as --account=abc, got '" + arg + "'");
  }
  if (sbatch.empty() || squeue.empty()) return fail("sbatch / squeue: expected program names");
  return true;
}

std::string SlurmJobScript(const SlurmOptions& options, const std::string& runs_file, size_t runs,
                           const std::vector<std::string>& command) {
  if (runs == 0 || command.empty())
    throw std::invalid_argument("SlurmJobScript: expected runs and a command");
  const std::string out = options.out_dir;
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by `rsslam sweep --backend slurm`: one array task a run. Task i runs\n"
    << "# the run named on line i + 1 of the run list; its folder under the sweep folder\n"
    << "# holds its config.yaml and receives its outputs. To resume a sweep, run the same\n"
    << "# `rsslam sweep` command again: it submits only the runs that are not complete.\n";
  s << "#SBATCH --job-name=" << options.job_name << '\n';
  s << "#SBATCH --array=0-" << runs - 1;
  if (options.max_running > 0) s << '%' << options.max_running;
  s << '\n';
  s << "#SBATCH --output=" << out << "/slurm/logs/%A_%a.log\n";
  s << "#SBATCH --chdir=" << out << '\n';
  s << "#SBATCH --cpus-per-task=" << options.cpus << '\n';
  if (!options.partition.empty()) s << "#SBATCH --partition=" << options.partition << '\n';
  if (!options.time.empty()) s << "#SBATCH --time=" << options.time << '\n';
  if (!options.mem.empty()) s << "#SBATCH --mem=" << options.mem << '\n';
  for (const std::string& arg : options.sbatch_args) s << "#SBATCH " << arg << '\n';
  s << "set -u\n"
    << "out=" << ShellQuote(out) << '\n'
    << "runs=" << ShellQuote(runs_file) << '\n'
    << "task=\"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n"
    << "line=$((SLURM_ARRAY_TASK_ID + 1))\n"
    << "name=$(sed -n \"${line}p\" \"$runs\")\n"
    << "dir=\"$out/$name\"\n"
    << "if [ -z \"$name\" ] || [ ! -f \"$dir/config.yaml\" ]; then\n"
    << "  echo \"rsslam sweep: task $task: no run on line $line of $runs, or no config.yaml\" >&2\n"
    << "  exit 2\n"
    << "fi\n"
    << "# The task's record: --status matches it with the queue and finds this log.\n"
    << "printf 'task=%s\\njob_id=%s\\nhost=%s\\nlog=%s\\nstart=%s\\n' \"$task\" "
       "\"${SLURM_JOB_ID:-}\" "
       "\"$(hostname)\" \\\n"
    << "  \"$out/slurm/logs/$task.log\" \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\" > "
       "\"$dir/slurm_task.txt.tmp\"\n"
    << "mv -f \"$dir/slurm_task.txt.tmp\" \"$dir/slurm_task.txt\"\n"
    << "echo \"rsslam sweep: run $name as task $task on $(hostname)\"\n";
  for (size_t i = 0; i < command.size(); ++i) s << (i ? " " : "") << ShellWord(command[i]);
  s << "\n"
    << "status=$?\n"
    << "echo \"exit=$status\" >> \"$dir/slurm_task.txt\"\n"
    << "echo \"rsslam sweep: run $name ended with exit status $status\"\n"
    << "exit $status\n";
  return s.str();
}

std::map<std::string, SlurmTaskState> ParseSqueue(const std::string& text) {
  std::map<std::string, SlurmTaskState> queue;
  for (const std::string& line : Lines(text)) {
    std::vector<std::string> fields;
    std::stringstream in(line);
    for (std::string field; std::getline(in, field, '|');) fields.push_back(Trim(field));
    if (fields.size() < 2 || fields[0].empty()) continue;
    const SlurmTaskState state{fields[1], fields.size() > 2 ? fields[2] : ""};
    const std::string& id = fields[0];
    const size_t underscore = id.find('_');
    // Pending elements may come folded: "12_[3-5,8%2]".
    if (underscore != std::string::npos && id.compare(underscore + 1, 1, "[") == 0) {
      const std::string job = id.substr(0, underscore);
      std::string ranges = id.substr(underscore + 2);
      ranges = ranges.substr(0, ranges.find_first_of("%]"));
      std::stringstream parts(ranges);
      for (std::string part; std::getline(parts, part, ',');) {
        const size_t dash = part.find('-');
        try {
          const long first = std::stol(part.substr(0, dash));
          const long last = dash == std::string::npos ? first : std::stol(part.substr(dash + 1));
          for (long t = first; t <= last; ++t) queue[job + "_" + std::to_string(t)] = state;
        } catch (const std::exception&) {
          // Not a range we know: nothing to learn from this line.
        }
      }
      continue;
    }
    queue[id] = state;
  }
  return queue;
}

std::map<std::string, std::string> SlurmTasksOfRuns(const std::string& out_dir) {
  std::map<std::string, std::string> tasks;
  const fs::path slurm = fs::path(out_dir) / "slurm";
  for (const std::string& line : Lines(ReadFile(slurm / "jobs.tsv"))) {
    const size_t tab = line.find('\t');
    if (tab == std::string::npos) continue;
    const std::string number = line.substr(0, tab), job = Trim(line.substr(tab + 1));
    const std::vector<std::string> names = Lines(ReadFile(slurm / ("array-" + number + ".runs")));
    for (size_t i = 0; i < names.size(); ++i)
      if (!names[i].empty()) tasks[names[i]] = job + "_" + std::to_string(i);
  }
  return tasks;
}

void ApplySlurmQueue(const std::string& out_dir, const std::map<std::string, std::string>& tasks,
                     const std::map<std::string, SlurmTaskState>& queue, SweepStatus* status) {
  for (SweepRunStatus& run : status->runs) {
    const auto task_it = tasks.find(run.name);
    if (task_it == tasks.end()) continue;  // never submitted to Slurm: the outputs' view stands
    const std::string& task = task_it->second;
    run.task = task;
    const auto record = ReadRecord(fs::path(out_dir) / run.name / "slurm_task.txt");
    const auto field = [&](const std::string& key) {
      const auto it = record.find(key);
      return it == record.end() ? std::string() : it->second;
    };
    const bool started = field("task") == task;  // the record is this submission's
    if (started && !field("log").empty()) run.log = field("log");
    const std::string exit = started ? field("exit") : "";
    const auto q = queue.find(task);
    const std::string state = q == queue.end() ? "" : q->second.state;
    if (IsQueued(state) && run.state != SweepRunState::kDone) {
      run.state = SweepRunState::kPending;
      run.queued = true;
      run.detail = "queued as " + task + (state == "PENDING" ? "" : " (" + state + ")");
      continue;
    }
    if (IsActive(state) && run.state != SweepRunState::kDone) {
      run.state = SweepRunState::kRunning;
      run.detail = "task " + task + " on " + (q->second.node.empty() ? "?" : q->second.node) +
                   (state == "RUNNING" ? "" : " (" + state + ")");
      continue;
    }
    // The task has ended (or left the queue): the outputs say how.
    const std::string ended = state.empty() ? "no longer in the queue" : state;
    const std::string how = "task " + task + " " + (state.empty() ? ended : "ended " + ended) +
                            (exit.empty() ? "" : ", exit " + exit);
    switch (run.state) {
      case SweepRunState::kDone:
        break;
      case SweepRunState::kRunning:
        // The manifest still says running: the task was killed under it.
        run.state = SweepRunState::kFailed;
        run.detail = "killed: " + how + " while the manifest says running";
        break;
      case SweepRunState::kFailed:
        run.detail += (run.detail.empty() ? "" : "; ") + how;
        break;
      case SweepRunState::kPending:
        if (!run.manifest.empty()) break;  // finished with another config
        if (started) {
          run.state = SweepRunState::kFailed;
          run.detail = how + " before its run wrote a manifest";
        } else if (!state.empty()) {
          run.detail = "task " + task + " ended " + state + " before it started";
        }
        break;
    }
  }
  status->Count();
}

SweepStatus CheckSweep(const std::string& out_dir, const Sweep* sweep, const std::string& squeue) {
  const Sweep index = sweep != nullptr ? *sweep : ReadSweepIndex(out_dir);
  const std::map<std::string, std::string> tasks = SlurmTasksOfRuns(out_dir);
  if (tasks.empty()) return SweepStatusFromOutputs(index, out_dir);
  // The queue first, the outputs after: a task that ends in between is then
  // seen finished, never killed.
  std::set<std::string> jobs;
  for (const auto& entry : tasks) jobs.insert(entry.second.substr(0, entry.second.find('_')));
  std::string job_list;
  for (const std::string& job : jobs) job_list += (job_list.empty() ? "" : ",") + job;
  const std::vector<std::string> argv = {squeue, "-h",       "-r", "-t",    "all",
                                         "-o",   "%i|%T|%N", "-j", job_list};
  const ProgramResult r = RunProgram(argv);
  std::map<std::string, SlurmTaskState> queue;
  const bool asked = r.exit_status == 0 || r.err.find("Invalid job id") != std::string::npos;
  if (r.exit_status == 0) queue = ParseSqueue(r.out);
  SweepStatus status = SweepStatusFromOutputs(index, out_dir);
  if (!asked) {
    // Jobs the controller has forgotten are "invalid"; anything else means
    // the queue could not be read, and the outputs' view must do.
    status.warnings.push_back(Describe(argv, r) +
                              "; the states of runs submitted to Slurm come from their outputs");
    return status;
  }
  ApplySlurmQueue(out_dir, tasks, queue, &status);
  return status;
}

SlurmSubmitResult SubmitSweepToSlurm(const Sweep& sweep, const SlurmOptions& given) {
  std::string error;
  if (!given.IsValid(&error)) throw std::invalid_argument("SlurmOptions: " + error);
  SlurmOptions options = given;
  std::error_code ec;
  // The compute nodes see the same paths, not this process's working folder.
  options.out_dir = fs::absolute(given.out_dir, ec).lexically_normal().string();
  if (!options.out_dir.empty() && options.out_dir.back() == '/' && options.out_dir.size() > 1)
    options.out_dir.pop_back();
  if (!options.IsValid(&error)) throw std::invalid_argument("SlurmOptions: " + error);
  const fs::path out = options.out_dir;
  const fs::path slurm = out / "slurm";
  fs::create_directories(slurm / "logs", ec);
  if (ec)
    throw std::runtime_error("cannot create " + (slurm / "logs").string() + ": " + ec.message());
  std::vector<std::string> command = options.command;
  // The runs share one cache: a pass that only depends on the dataset and
  // frontend (the stereo self-calibration) runs once per sequence.
  if (command.empty())
    command = {SelfExecutable(), "run", "{config}", "--out", "{out}", "--cache",
               (fs::path(options.out_dir) / "cache").string()};

  SlurmSubmitResult result;
  const SweepStatus status = CheckSweep(options.out_dir, &sweep, options.squeue);
  if (options.log) {
    for (const std::string& warning : status.warnings)
      *options.log << "warning: " << warning << '\n';
  }
  std::vector<size_t> todo;
  for (size_t i = 0; i < sweep.runs.size(); ++i) {
    const SweepRunStatus& run = status.runs[i];
    if (run.state == SweepRunState::kDone) {
      ++result.done;
    } else if (run.state == SweepRunState::kRunning || run.queued) {
      ++result.active;
    } else {
      todo.push_back(i);
    }
  }
  WriteSweepIndex(sweep, options.out_dir);
  if (options.log) {
    *options.log << sweep.runs.size() << " runs: " << result.done << " done, " << result.active
                 << " running or queued, " << todo.size() << " to submit\n";
  }

  for (const size_t i : todo) {
    const SweepRun& run = sweep.runs[i];
    const fs::path dir = out / run.name;
    fs::create_directories(dir, ec);
    if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
    // An earlier attempt's outputs must not be taken for this one's; its
    // log stays under slurm/logs.
    for (const char* stale : {"manifest.json", "metrics.json", "slurm_task.txt"})
      fs::remove(dir / stale, ec);
    WriteFileAtomically((dir / "config.yaml").string(), run.config_yaml);
  }

  int number = LastSubmissionNumber(slurm);
  for (size_t begin = 0; begin < todo.size(); begin += options.max_array_size) {
    const size_t end = std::min(todo.size(), begin + options.max_array_size);
    SlurmSubmission submission;
    submission.number = ++number;
    const std::string stem = "array-" + std::to_string(submission.number);
    const fs::path runs_file = slurm / (stem + ".runs");
    submission.script = (slurm / (stem + ".sh")).string();
    std::string names;
    for (size_t k = begin; k < end; ++k) {
      submission.runs.push_back(sweep.runs[todo[k]].name);
      names += sweep.runs[todo[k]].name + '\n';
    }
    WriteFileAtomically(runs_file.string(), names);
    WriteFileAtomically(submission.script,
                        SlurmJobScript(options, runs_file.string(), end - begin, command));
    ::chmod(submission.script.c_str(), 0755);
    const std::vector<std::string> argv = {options.sbatch, "--parsable", submission.script};
    const ProgramResult r = RunProgram(argv);
    // --parsable: "JOB_ID" or "JOB_ID;CLUSTER".
    const std::string job = Trim(r.out.substr(0, r.out.find(';')));
    if (r.exit_status != 0 || job.empty() || !std::all_of(job.begin(), job.end(), ::isdigit))
      throw std::runtime_error("submitting " + submission.script + ": " + Describe(argv, r));
    submission.job_id = job;
    std::ofstream jobs(slurm / "jobs.tsv", std::ios::app);
    jobs << submission.number << '\t' << job << '\n';
    jobs.close();
    if (!jobs) throw std::runtime_error("cannot write " + (slurm / "jobs.tsv").string());
    if (options.log) {
      *options.log << "submitted " << submission.runs.size() << " runs as job array " << job << " ("
                   << submission.script << ")\n";
    }
    result.submitted += submission.runs.size();
    result.submissions.push_back(std::move(submission));
  }
  return result;
}

}  // namespace rsslam
