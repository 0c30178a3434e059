// Sweeps on Slurm: the job script, the state of each run from its outputs
// and the queue, submissions that skip complete runs, and --status /
// --collect. Two layers:
//  - without Slurm: a stand-in sbatch that runs each array task at once
//    (the script as Slurm would start it) and an empty squeue;
//  - against a real single-node Slurm (scripts/slurm_local.sh starts munged,
//    slurmctld and slurmd on localhost; skipped, with the reason, where it
//    cannot): `rsslam run` on a simulated world, compared with the local
//    backend, and array tasks killed mid-run, then resubmitted.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/run_outputs.h"
#include "rsslam/experiments/sweep.h"
#include "rsslam/experiments/sweep_slurm.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::WriteText;
using ::testing::HasSubstr;

struct Output {
  int status = -1;
  std::string text;  // stdout, then stderr when asked for
};

// Runs a shell command line; `merge`: stderr into the captured text too.
Output Shell(const std::string& command, bool merge = true) {
  Output out;
  FILE* pipe = popen((command + (merge ? " 2>&1" : "")).c_str(), "r");
  if (pipe == nullptr) return out;
  char buffer[4096];
  for (size_t n; (n = fread(buffer, 1, sizeof(buffer), pipe)) > 0;) out.text.append(buffer, n);
  const int status = pclose(pipe);
  out.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

std::string Host() {
  char name[256] = {0};
  gethostname(name, sizeof(name) - 1);
  return name;
}

// Stand-in for `rsslam run`: $1 config, $2 run folder, $3 run name, $4 a
// folder of one-shot faults. With $4/kill-NAME it writes a "running"
// manifest and dies of SIGKILL (a task killed mid-run); with $4/fail-NAME it
// fails with exit status 3. Otherwise ate_se3.rmse = filter seed / 10.
constexpr const char* kFakeRun = R"sh(#!/bin/sh
config="$1"; out="$2"; name="$3"; faults="$4"
printf '{"status": "running", "host": "%s", "pid": %d, "command_line": ["/bin/sh"]}\n' \
  "$(hostname)" $$ > "$out/manifest.json"
if [ -e "$faults/kill-$name" ]; then rm -f "$faults/kill-$name"; kill -9 $$; fi
if [ -e "$faults/fail-$name" ]; then
  rm -f "$faults/fail-$name"
  echo "failing on purpose" >&2
  echo '{"status": "failed", "message": "on purpose"}' > "$out/manifest.json"; exit 3
fi
seed=$(sed -n 's/^  filter: \([0-9]*\).*/\1/p' "$config")
printf '{"ate_se3": {"rmse": 0.%s}, "fps": 30.5}\n' "$seed" > "$out/metrics.json"
printf '{"status": "finished"}\n' > "$out/manifest.json"
)sh";

// Stand-in for sbatch --parsable SCRIPT: reads the script's #SBATCH
// --array and --output, runs every task now, one after another, with the
// variables Slurm sets, and prints the job id.
constexpr const char* kFakeSbatch = R"sh(#!/bin/bash
set -eu
[ "$1" = "--parsable" ] || { echo "expected --parsable" >&2; exit 1; }
script="$2"
counter="$(dirname "$0")/next_job"
job=$(cat "$counter" 2>/dev/null || echo 100); echo $((job + 1)) > "$counter"
range=$(sed -n 's/^#SBATCH --array=\([0-9]*-[0-9]*\).*/\1/p' "$script")
output=$(sed -n 's/^#SBATCH --output=//p' "$script")
for ((t = ${range%-*}; t <= ${range#*-}; ++t)); do
  log=${output//%A/$job}; log=${log//%a/$t}
  SLURM_ARRAY_JOB_ID=$job SLURM_ARRAY_TASK_ID=$t SLURM_JOB_ID=$((job * 1000 + t)) \
    bash "$script" > "$log" 2>&1 || true
done
echo "$job"
)sh";

class SlurmSweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteText(Path("base.yaml"),
              "dataset:\n  kind: sim\n  path: " + std::string(RSSLAM_SOURCE_DIR) +
                  "/experiments/worlds/street_erratic.yaml\nseeds:\n  noise: 5\n");
    WriteText(Path("run.sh"), kFakeRun);
    WriteText(Path("bin/sbatch"), kFakeSbatch);
    WriteText(Path("bin/squeue"), "#!/bin/sh\nexit 0\n");  // every task has left the queue
    fs::permissions(Path("bin/sbatch"), fs::perms::owner_all);
    fs::permissions(Path("bin/squeue"), fs::perms::owner_all);
    WriteText(Path("sweep.yaml"),
              "base: base.yaml\n"
              "config:\n  output: {map_ply: false}\n"
              "grid:\n"
              "  estimator.kind: [fastslam, ekf_1point]\n"
              "  seeds.filter: [1, 2, 3]\n");
    fs::create_directories(Path("faults"));
  }

  std::string Path(const std::string& name) const { return (tmp_.path() / name).string(); }

  std::vector<std::string> FakeCommand() const {
    return {"/bin/sh", Path("run.sh"), "{config}", "{out}", "{name}", Path("faults")};
  }

  SlurmOptions Options(const std::string& out) const {
    SlurmOptions o;
    o.out_dir = Path(out);
    o.command = FakeCommand();
    o.sbatch = Path("bin/sbatch");
    o.squeue = Path("bin/squeue");
    return o;
  }

  rsslam::testing::TempDir tmp_;
};

TEST_F(SlurmSweepTest, OptionsDefaultsAreValidAndBadOnesSayWhy) {
  SlurmOptions o;
  o.out_dir = "/scratch/sweep";
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  const std::vector<std::pair<std::function<void(SlurmOptions*)>, std::string>> cases = {
      {[](SlurmOptions* x) { x->out_dir.clear(); }, "out_dir"},
      {[](SlurmOptions* x) { x->out_dir = "/my sweeps/a"; }, "blanks"},
      {[](SlurmOptions* x) { x->cpus = 0; }, "cpus"},
      {[](SlurmOptions* x) { x->max_running = -1; }, "max_running"},
      {[](SlurmOptions* x) { x->max_array_size = 0; }, "max_array_size"},
      {[](SlurmOptions* x) { x->time = "2 h"; }, "no blanks"},
      {[](SlurmOptions* x) { x->sbatch_args = {"account=abc"}; }, "--account=abc"},
  };
  for (const auto& [change, word] : cases) {
    SlurmOptions bad = o;
    change(&bad);
    EXPECT_FALSE(bad.IsValid(&error)) << word;
    EXPECT_THAT(error, HasSubstr(word));
  }
}

// The script as Slurm starts it: the task's index picks its run, whose
// folder gets the outputs and the task record; the other runs are untouched.
TEST_F(SlurmSweepTest, JobScriptRunsTheRunOfItsArrayTask) {
  SlurmOptions o = Options("out");
  o.partition = "short";
  o.time = "0:30:00";
  o.mem = "2G";
  o.cpus = 2;
  o.max_running = 4;
  o.sbatch_args = {"--account=vision"};
  const std::vector<std::string> names = {"a=1", "a=2", "a=3"};
  std::string list;
  for (const std::string& name : names) {
    list += name + "\n";
    WriteText(tmp_.path() / "out" / name / "config.yaml", "seeds:\n  filter: 7\n");
  }
  WriteText(Path("out/slurm/array-1.runs"), list);
  fs::create_directories(Path("out/slurm/logs"));
  const std::string script = SlurmJobScript(o, Path("out/slurm/array-1.runs"), 3, o.command);
  for (const char* line :
       {"#SBATCH --array=0-2%4", "#SBATCH --partition=short", "#SBATCH --time=0:30:00",
        "#SBATCH --mem=2G", "#SBATCH --cpus-per-task=2", "#SBATCH --account=vision",
        "#SBATCH --job-name=rsslam-sweep"})
    EXPECT_THAT(script, HasSubstr(std::string(line) + "\n"));
  EXPECT_THAT(script, HasSubstr("#SBATCH --output=" + Path("out") + "/slurm/logs/%A_%a.log\n"));
  WriteText(Path("out/slurm/array-1.sh"), script);

  const Output r = Shell("SLURM_ARRAY_JOB_ID=9 SLURM_ARRAY_TASK_ID=1 SLURM_JOB_ID=12 bash " +
                         Path("out/slurm/array-1.sh"));
  EXPECT_EQ(r.status, 0) << r.text;
  EXPECT_THAT(r.text, HasSubstr("run a=2 as task 9_1"));
  EXPECT_THAT(ReadText(tmp_.path() / "out/a=2/manifest.json"), HasSubstr("finished"));
  EXPECT_THAT(ReadText(tmp_.path() / "out/a=2/metrics.json"), HasSubstr("0.7"));
  const std::vector<std::string> record = Lines(ReadText(tmp_.path() / "out/a=2/slurm_task.txt"));
  EXPECT_THAT(record, ::testing::Contains("task=9_1"));
  EXPECT_THAT(record, ::testing::Contains("job_id=12"));
  EXPECT_THAT(record, ::testing::Contains("log=" + Path("out") + "/slurm/logs/9_1.log"));
  EXPECT_EQ(record.back(), "exit=0");
  EXPECT_FALSE(fs::exists(tmp_.path() / "out/a=1/manifest.json"));
  EXPECT_FALSE(fs::exists(tmp_.path() / "out/a=3/manifest.json"));

  // A task past the end of its list fails loudly instead of running anything.
  const Output past =
      Shell("SLURM_ARRAY_JOB_ID=9 SLURM_ARRAY_TASK_ID=3 bash " + Path("out/slurm/array-1.sh"));
  EXPECT_EQ(past.status, 2);
  EXPECT_THAT(past.text, HasSubstr("no run on line 4"));
}

TEST_F(SlurmSweepTest, ParsesSqueueIncludingFoldedPendingElements) {
  const auto queue = ParseSqueue(
      "12_0|RUNNING|node7\n12_1|COMPLETED|node7\n12_[2-4,7%2]|PENDING|\n13_0|CANCELLED|\n\n");
  ASSERT_EQ(queue.size(), 7u);
  EXPECT_EQ(queue.at("12_0").state, "RUNNING");
  EXPECT_EQ(queue.at("12_0").node, "node7");
  for (const char* task : {"12_2", "12_3", "12_4", "12_7"})
    EXPECT_EQ(queue.at(task).state, "PENDING");
  EXPECT_EQ(queue.count("12_5"), 0u);
  EXPECT_EQ(queue.at("13_0").state, "CANCELLED");
}

// The outputs alone: each state and why.
TEST_F(SlurmSweepTest, StatusFromOutputs) {
  Sweep sweep = LoadSweep(Path("sweep.yaml"));
  WriteSweepIndex(sweep, Path("out"));
  const Sweep index = ReadSweepIndex(Path("out"));
  ASSERT_EQ(index.runs.size(), 6u);
  EXPECT_EQ(index.axes[1].path, "seeds.filter");
  EXPECT_EQ(index.runs[4].parameters[1].second, "2");
  EXPECT_EQ(index.runs[4].config_hash, ConfigHash(sweep.runs[4].config_yaml));

  const auto folder = [&](size_t i) { return tmp_.path() / "out" / sweep.runs[i].name; };
  const auto manifest = [&](size_t i, const std::string& json) {
    WriteText(folder(i) / "config.yaml", sweep.runs[i].config_yaml);
    WriteText(folder(i) / "manifest.json", json);
  };
  manifest(0, R"({"status": "finished"})");
  manifest(1, R"({"status": "finished"})");
  WriteText(folder(1) / "config.yaml", "seeds: {filter: 99}\n");  // finished with an old config
  manifest(2, R"({"status": "interrupted"})");
  // Alive: this test process; gone: a child that has been reaped.
  const pid_t child = fork();
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);
  char self[4096] = {0};
  ASSERT_GT(readlink("/proc/self/exe", self, sizeof(self) - 1), 0);
  manifest(3, R"({"status": "running", "frames_done": 40, "host": ")" + Host() + R"(", "pid": )" +
                  std::to_string(getpid()) + R"(, "command_line": [")" + self + R"("]})");
  manifest(4, R"({"status": "running", "host": ")" + Host() + R"(", "pid": )" +
                  std::to_string(child) + "}");
  // Run 5 never started.
  const SweepStatus status = SweepStatusFromOutputs(index, Path("out"));
  ASSERT_EQ(status.runs.size(), 6u);
  EXPECT_EQ(status.runs[0].state, SweepRunState::kDone);
  EXPECT_EQ(status.runs[1].state, SweepRunState::kPending);
  EXPECT_THAT(status.runs[1].detail, HasSubstr("another config"));
  EXPECT_EQ(status.runs[2].state, SweepRunState::kFailed);
  EXPECT_THAT(status.runs[2].detail, HasSubstr("interrupted"));
  EXPECT_EQ(status.runs[3].state, SweepRunState::kRunning);
  EXPECT_THAT(status.runs[3].detail, HasSubstr("40 frames done"));
  EXPECT_EQ(status.runs[4].state, SweepRunState::kFailed);
  EXPECT_THAT(status.runs[4].detail, HasSubstr("killed"));
  EXPECT_EQ(status.runs[5].state, SweepRunState::kPending);
  EXPECT_EQ(status.done, 1u);
  EXPECT_EQ(status.running, 1u);
  EXPECT_EQ(status.failed, 2u);
  EXPECT_EQ(status.pending, 2u);
  EXPECT_THAT(DescribeStatus(status), HasSubstr("6 runs: 1 done, 1 running, 2 failed, 2 pending"));
  // summary.csv takes these states; "interrupted" stays distinct from failed.
  const std::vector<std::string> rows = Lines(SummaryCsv(index, Path("out"), status));
  ASSERT_EQ(rows.size(), 7u);
  EXPECT_THAT(rows[1], HasSubstr(",finished,"));
  EXPECT_THAT(rows[2], HasSubstr(",pending,"));
  EXPECT_THAT(rows[3], HasSubstr(",interrupted,"));
  EXPECT_THAT(rows[4], HasSubstr(",running,"));
  EXPECT_THAT(rows[5], HasSubstr(",failed,"));

  // Launched by the local backend, no manifest yet: its record of the child decides.
  WriteText(folder(5) / "run.log", "");
  WriteText(folder(5) / "local_task.txt",
            "pid=" + std::to_string(getpid()) + "\nhost=" + Host() + "\n");
  EXPECT_EQ(SweepStatusFromOutputs(index, Path("out")).runs[5].state, SweepRunState::kRunning);
  WriteText(folder(5) / "local_task.txt",
            "pid=" + std::to_string(child) + "\nhost=" + Host() + "\n");
  EXPECT_EQ(SweepStatusFromOutputs(index, Path("out")).runs[5].state, SweepRunState::kFailed);

  EXPECT_THROW(ReadSweepIndex(Path("nowhere")), InputError);
}

// The queue overrides what the outputs cannot know: queued, running on
// another node, killed there.
TEST_F(SlurmSweepTest, QueueStatesOverrideTheOutputs) {
  const Sweep sweep = LoadSweep(Path("sweep.yaml"));
  WriteSweepIndex(sweep, Path("out"));
  std::string list;
  for (const SweepRun& run : sweep.runs) list += run.name + "\n";
  WriteText(Path("out/slurm/array-1.runs"), list);
  WriteText(Path("out/slurm/jobs.tsv"), "1\t40\n");
  const auto folder = [&](size_t i) { return tmp_.path() / "out" / sweep.runs[i].name; };
  for (size_t i = 0; i < 6; ++i) WriteText(folder(i) / "config.yaml", sweep.runs[i].config_yaml);
  const auto started = [&](size_t i, const std::string& manifest, const std::string& exit) {
    WriteText(folder(i) / "slurm_task.txt", "task=40_" + std::to_string(i) + "\nhost=node3\nlog=" +
                                                Path("out/slurm/logs/40_" + std::to_string(i)) +
                                                ".log\n" + exit);
    if (!manifest.empty()) WriteText(folder(i) / "manifest.json", manifest);
  };
  started(0, R"({"status": "finished"})", "exit=0\n");
  started(1, R"({"status": "running", "host": "node3", "pid": 1})", "");  // node3: not here
  started(2, R"({"status": "running", "host": "node3", "pid": 1})", "");
  started(3, "", "");  // started, no manifest yet
  started(4, "", "exit=1\n");
  // Run 5: still waiting in the queue.
  const std::map<std::string, SlurmTaskState> queue = {{"40_0", {"COMPLETED", "node3"}},
                                                       {"40_1", {"RUNNING", "node3"}},
                                                       {"40_3", {"RUNNING", "node3"}},
                                                       {"40_4", {"FAILED", "node3"}},
                                                       {"40_5", {"PENDING", ""}}};
  SweepStatus status = SweepStatusFromOutputs(sweep, Path("out"));
  // From the outputs alone, run 2 looks alive (another host, not checked).
  EXPECT_EQ(status.runs[2].state, SweepRunState::kRunning);
  ApplySlurmQueue(Path("out"), SlurmTasksOfRuns(Path("out")), queue, &status);
  EXPECT_EQ(status.runs[0].state, SweepRunState::kDone);
  EXPECT_EQ(status.runs[1].state, SweepRunState::kRunning);
  EXPECT_THAT(status.runs[1].detail, HasSubstr("task 40_1 on node3"));
  EXPECT_EQ(status.runs[2].state, SweepRunState::kFailed);
  EXPECT_THAT(status.runs[2].detail, HasSubstr("killed"));
  EXPECT_THAT(status.runs[2].detail, HasSubstr("no longer in the queue"));
  EXPECT_EQ(status.runs[2].log, Path("out/slurm/logs/40_2.log"));
  EXPECT_EQ(status.runs[3].state, SweepRunState::kRunning);
  EXPECT_EQ(status.runs[4].state, SweepRunState::kFailed);
  EXPECT_THAT(status.runs[4].detail, HasSubstr("ended FAILED, exit 1"));
  EXPECT_EQ(status.runs[5].state, SweepRunState::kPending);
  EXPECT_TRUE(status.runs[5].queued);
  EXPECT_EQ(status.runs[5].detail, "queued as 40_5");
  EXPECT_EQ(status.done, 1u);
  EXPECT_EQ(status.running, 2u);
  EXPECT_EQ(status.failed, 2u);
  EXPECT_EQ(status.pending, 1u);
}

// Submission with the stand-in sbatch: a task killed mid-run and one that
// fails leave their runs incomplete; a resubmission sends only those two,
// keeps the first attempts' logs and completes the sweep, whose summary is
// then the local backend's.
TEST_F(SlurmSweepTest, ResubmissionSendsOnlyIncompleteRunsAndKeepsLogs) {
  const Sweep sweep = LoadSweep(Path("sweep.yaml"));
  WriteText(Path("faults/kill-kind=fastslam__filter=2"), "");
  WriteText(Path("faults/fail-kind=ekf_1point__filter=3"), "");
  const SlurmSubmitResult first = SubmitSweepToSlurm(sweep, Options("out"));
  ASSERT_EQ(first.submissions.size(), 1u);
  EXPECT_EQ(first.submitted, 6u);
  const std::string job = first.submissions[0].job_id;
  EXPECT_EQ(ReadText(Path("out/slurm/jobs.tsv")), "1\t" + job + "\n");

  SweepStatus status = CheckSweep(Path("out"), nullptr, Path("bin/squeue"));
  EXPECT_TRUE(status.warnings.empty());
  EXPECT_EQ(status.done, 4u);
  EXPECT_EQ(status.failed, 2u);
  EXPECT_EQ(status.runs[1].state, SweepRunState::kFailed);
  EXPECT_THAT(status.runs[1].detail, HasSubstr("killed"));
  EXPECT_EQ(status.runs[1].log, Path("out/slurm/logs/" + job + "_1.log"));
  EXPECT_THAT(status.runs[5].detail, HasSubstr("on purpose"));
  EXPECT_THAT(ReadText(Path("out/slurm/logs/" + job + "_5.log")), HasSubstr("failing on purpose"));

  const SlurmSubmitResult again = SubmitSweepToSlurm(sweep, Options("out"));
  ASSERT_EQ(again.submissions.size(), 1u);
  EXPECT_EQ(again.done, 4u);
  EXPECT_EQ(again.submitted, 2u);
  EXPECT_EQ(Lines(ReadText(Path("out/slurm/array-2.runs"))),
            (std::vector<std::string>{"kind=fastslam__filter=2", "kind=ekf_1point__filter=3"}));
  status = CheckSweep(Path("out"), nullptr, Path("bin/squeue"));
  EXPECT_EQ(status.done, 6u);
  // The failed attempt's log is still there beside the new one.
  EXPECT_THAT(ReadText(Path("out/slurm/logs/" + job + "_5.log")), HasSubstr("failing on purpose"));
  EXPECT_TRUE(fs::exists(Path("out/slurm/logs/" + again.submissions[0].job_id + "_1.log")));
  // Nothing left: no submission at all.
  const SlurmSubmitResult none = SubmitSweepToSlurm(sweep, Options("out"));
  EXPECT_TRUE(none.submissions.empty());
  EXPECT_EQ(none.done, 6u);

  SweepOptions local;
  local.out_dir = Path("local");
  local.command = FakeCommand();
  RunSweep(sweep, local);
  EXPECT_EQ(SummaryCsv(ReadSweepIndex(Path("out")), Path("out"), status),
            ReadText(Path("local/summary.csv")));
}

TEST_F(SlurmSweepTest, LargeSweepsSplitIntoSeveralArrays) {
  SlurmOptions o = Options("out");
  o.max_array_size = 4;
  const SlurmSubmitResult r = SubmitSweepToSlurm(LoadSweep(Path("sweep.yaml")), o);
  ASSERT_EQ(r.submissions.size(), 2u);
  EXPECT_EQ(r.submissions[0].runs.size(), 4u);
  EXPECT_EQ(r.submissions[1].runs.size(), 2u);
  EXPECT_THAT(ReadText(Path("out/slurm/array-2.sh")), HasSubstr("#SBATCH --array=0-1\n"));
  EXPECT_EQ(CheckSweep(Path("out"), nullptr, Path("bin/squeue")).done, 6u);
}

// The command line with the stand-ins on PATH: the job id alone on stdout,
// then --status and --collect from the folder alone.
TEST_F(SlurmSweepTest, CommandLine) {
  const std::string env = "PATH=" + Path("bin") + ":$PATH ";
  const std::string cli = std::string(RSSLAM_CLI) + " sweep ";
  const std::string run =
      "/bin/sh " + Path("run.sh") + " \"$1\" \"$2\" \"$(basename \"$2\")\" " + Path("faults");
  WriteText(Path("faults/fail-kind=ekf_1point__filter=1"), "");
  Output r = Shell(env + cli + Path("sweep.yaml") + " --out " + Path("out") +
                       " --backend slurm --cpus 2 --time 10:00 --run-command '" + run + "'",
                   /*merge=*/false);
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.text, "100\n");  // the stand-in's first job id
  EXPECT_THAT(ReadText(Path("out/slurm/array-1.sh")), HasSubstr("#SBATCH --time=10:00\n"));

  r = Shell(env + cli + "--status " + Path("out"));
  EXPECT_EQ(r.status, 0) << r.text;
  EXPECT_THAT(r.text, HasSubstr("6 runs: 5 done, 0 running, 1 failed, 0 pending"));
  EXPECT_THAT(r.text, HasSubstr("log " + Path("out/slurm/logs/100_3.log")));
  r = Shell(env + cli + "--collect " + Path("out"));
  EXPECT_EQ(r.status, 0) << r.text;
  const std::vector<std::string> rows = Lines(ReadText(Path("out/summary.csv")));
  ASSERT_EQ(rows.size(), 7u);
  EXPECT_EQ(rows[4], "kind=ekf_1point__filter=1,ekf_1point,1,failed,,,,,,,,");
  EXPECT_EQ(rows[6], "kind=ekf_1point__filter=3,ekf_1point,3,finished,0.3,,,,,,30.5,");

  // Slurm options without the backend, and both folder modes at once, are usage errors.
  EXPECT_EQ(Shell(cli + Path("sweep.yaml") + " --out " + Path("x") + " --partition p").status, 2);
  EXPECT_NE(Shell(cli + "--status " + Path("out") + " --collect " + Path("out")).status, 0);
  r = Shell(cli + "--status " + Path("nowhere"));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.text, HasSubstr("sweep.json"));
}

// --- Against a real Slurm ----------------------------------------------------

// scripts/slurm_local.sh: started for this test, stopped after it (the
// daemons stay up while another registered user lives).
class LocalSlurm {
 public:
  LocalSlurm() {
    script_ = std::string(RSSLAM_SOURCE_DIR) + "/scripts/slurm_local.sh";
    const std::string errors =
        (fs::temp_directory_path() / ("slurm_local." + std::to_string(getpid()) + ".err")).string();
    const Output r =
        Shell("bash " + script_ + " start " + std::to_string(getpid()) + " 2>" + errors, false);
    started_ = r.status == 0;
    exit_status_ = r.status;
    message_ = ReadText(errors);
    fs::remove(errors);
    for (const std::string& line : Lines(r.text))
      if (line.rfind("SLURM_CONF=", 0) == 0) conf_ = line.substr(11);
    if (started_ && !conf_.empty()) setenv("SLURM_CONF", conf_.c_str(), 1);
  }
  ~LocalSlurm() {
    if (exit_status_ != 77) Shell("bash " + script_ + " stop " + std::to_string(getpid()));
  }
  bool started() const { return started_ && !conf_.empty(); }
  int exit_status() const { return exit_status_; }
  const std::string& message() const { return message_; }  // the script's stderr

 private:
  std::string script_, conf_, message_;
  bool started_ = false;
  int exit_status_ = -1;
};

bool WaitFor(const std::function<bool()>& done, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

bool Settled(const SweepStatus& s) {
  if (s.running > 0) return false;
  for (const SweepRunStatus& run : s.runs)
    if (run.queued) return false;
  return true;
}

// The summary without the columns that measure this machine's speed at the
// time (ms_per_frame.median, fps, peak_rss_mb), which must still be filled.
std::vector<std::string> DeterministicColumns(const std::string& csv) {
  std::vector<std::string> rows;
  std::vector<size_t> timing;
  for (const std::string& line : Lines(csv)) {
    std::vector<std::string> cells;
    std::stringstream in(line);
    for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
    if (line.size() > 0 && line.back() == ',') cells.push_back("");
    if (rows.empty()) {
      for (size_t i = 0; i < cells.size(); ++i)
        if (cells[i] == "ms_per_frame.median" || cells[i] == "fps" || cells[i] == "peak_rss_mb")
          timing.push_back(i);
    }
    std::string kept;
    for (size_t i = 0; i < cells.size(); ++i) {
      const bool is_timing = std::find(timing.begin(), timing.end(), i) != timing.end();
      if (is_timing && !rows.empty()) {
        EXPECT_FALSE(cells[i].empty()) << "column " << i << " of " << line;
        continue;
      }
      if (!is_timing) kept += cells[i] + ",";
    }
    rows.push_back(kept);
  }
  return rows;
}

// The simulator's street at feature level (no rendering): `frames` frames
// (0: all 151), `particles` particles, so that a run takes about a second.
std::string SimBase(int frames, int particles) {
  return "dataset:\n"
         "  kind: sim\n"
         "  path: " +
         std::string(RSSLAM_SOURCE_DIR) +
         "/experiments/worlds/street_erratic.yaml\n"
         "  sensor: stereo\n"
         "  max_frames: " +
         std::to_string(frames) +
         "\n"
         "  sim:\n"
         "    render: false\n"
         "    features: {layout: corridor, num_points: 2000, max_depth: 40, "
         "max_features_per_frame: 100}\n"
         "estimator:\n"
         "  kind: fastslam\n"
         "  proposal: rs_stereo_3pt\n"
         "  fastslam: {num_particles: " +
         std::to_string(particles) +
         ", num_threads: 1}\n"
         "output: {map_ply: false, progress: false}\n";
}

TEST(RealSlurm, SweepMatchesTheLocalBackendAndResumesAfterKilledTasks) {
  LocalSlurm slurm;
  if (slurm.exit_status() == 77)
    GTEST_SKIP() << "Slurm cannot be started here: " << slurm.message();
  ASSERT_TRUE(slurm.started()) << "scripts/slurm_local.sh start failed (exit "
                               << slurm.exit_status() << "): " << slurm.message();
  rsslam::testing::TempDir tmp;
  const auto path = [&](const std::string& name) { return (tmp.path() / name).string(); };
  const std::string cli = std::string(RSSLAM_CLI) + " sweep ";

  // Six runs: two proposals x three filter seeds, each also run locally.
  WriteText(path("base.yaml"), SimBase(30, 10));
  WriteText(path("sweep.yaml"),
            "base: base.yaml\n"
            "grid:\n"
            "  estimator.fastslam.num_particles: [10, 20]\n"
            "  seeds.filter: [1, 2, 3]\n");
  const Sweep sweep = LoadSweep(path("sweep.yaml"));
  ASSERT_EQ(sweep.runs.size(), 6u);
  SweepOptions local;
  local.out_dir = path("local");
  local.jobs = 2;
  // The default command is this executable, a test here, not rsslam.
  local.command = {RSSLAM_CLI, "run", "{config}", "--out", "{out}"};
  const SweepResult local_result = RunSweep(sweep, local);
  ASSERT_EQ(local_result.finished, 6u)
      << ReadText(tmp.path() / "local" / sweep.runs[0].name / "run.log");

  Output r =
      Shell(cli + path("sweep.yaml") + " --out " + path("slurm") + " --backend slurm --cpus 1",
            /*merge=*/false);
  ASSERT_EQ(r.status, 0) << r.text;
  const std::string job = r.text.substr(0, r.text.find('\n'));
  ASSERT_FALSE(job.empty());
  EXPECT_TRUE(std::all_of(job.begin(), job.end(), ::isdigit)) << r.text;
  EXPECT_EQ(ReadText(path("slurm/slurm/jobs.tsv")), "1\t" + job + "\n");
  SweepStatus status;
  ASSERT_TRUE(WaitFor([&] { return Settled(status = CheckSweep(path("slurm"))); }, 240))
      << DescribeStatus(status);
  EXPECT_TRUE(status.warnings.empty()) << DescribeStatus(status);
  EXPECT_EQ(status.done, 6u) << DescribeStatus(status);
  r = Shell(cli + "--status " + path("slurm"));
  EXPECT_THAT(r.text, HasSubstr("6 runs: 6 done, 0 running, 0 failed, 0 pending")) << r.text;
  r = Shell(cli + "--collect " + path("slurm"));
  ASSERT_EQ(r.status, 0) << r.text;
  const std::string summary = ReadText(path("slurm/summary.csv"));
  EXPECT_EQ(Lines(summary).size(), 7u) << summary;
  EXPECT_EQ(DeterministicColumns(summary),
            DeterministicColumns(ReadText(path("local/summary.csv"))))
      << summary << "\nlocal:\n"
      << ReadText(path("local/summary.csv"));
  for (size_t t = 0; t < 6; ++t)
    EXPECT_TRUE(fs::exists(path("slurm/slurm/logs/" + job + "_" + std::to_string(t) + ".log")));

  // Three longer runs, two at a time: task 0 is killed outright, task 1 is
  // cancelled the ordinary way (scancel: SIGTERM), task 2 runs to the end.
  WriteText(path("slow.yaml"), "base: slow_base.yaml\ngrid:\n  seeds.filter: [4, 5, 6]\n");
  WriteText(path("slow_base.yaml"), SimBase(0, 30));
  const Sweep slow = LoadSweep(path("slow.yaml"));
  r = Shell(cli + path("slow.yaml") + " --out " + path("slow") + " --backend slurm --cpus 1",
            /*merge=*/false);
  ASSERT_EQ(r.status, 0) << r.text;
  const std::string slow_job = r.text.substr(0, r.text.find('\n'));
  const auto running = [&](size_t i) {
    const SweepStatus s = CheckSweep(path("slow"));
    return s.runs[i].state == SweepRunState::kRunning && s.runs[i].manifest == "running";
  };
  ASSERT_TRUE(WaitFor([&] { return running(0); }, 120)) << DescribeStatus(CheckSweep(path("slow")));
  // As the OOM killer or a lost node would: SIGKILL to the run and to the
  // task's batch shell, so that neither can write another line.
  const std::string manifest = ReadText(path("slow/" + slow.runs[0].name + "/manifest.json"));
  const size_t at = manifest.find("\"pid\": ");
  ASSERT_NE(at, std::string::npos) << manifest;
  const pid_t run_pid = static_cast<pid_t>(std::stol(manifest.substr(at + 7)));
  std::string stat = ReadText("/proc/" + std::to_string(run_pid) + "/stat");
  stat = stat.substr(stat.rfind(')') + 2);  // "S PPID ..."
  const pid_t shell_pid = static_cast<pid_t>(std::stol(stat.substr(2)));
  ASSERT_GT(shell_pid, 1);
  EXPECT_EQ(kill(run_pid, SIGKILL), 0);
  EXPECT_EQ(kill(shell_pid, SIGKILL), 0);
  ASSERT_TRUE(WaitFor([&] { return running(1); }, 120)) << DescribeStatus(CheckSweep(path("slow")));
  r = Shell("scancel " + slow_job + "_1");
  EXPECT_EQ(r.status, 0) << r.text;
  ASSERT_TRUE(WaitFor([&] { return Settled(status = CheckSweep(path("slow"))); }, 240))
      << DescribeStatus(status);
  EXPECT_EQ(status.runs[0].state, SweepRunState::kFailed) << DescribeStatus(status);
  EXPECT_THAT(status.runs[0].detail, HasSubstr("killed"));
  EXPECT_EQ(status.runs[0].manifest, "running");  // the run never got to say otherwise
  EXPECT_EQ(status.runs[1].state, SweepRunState::kFailed) << DescribeStatus(status);
  EXPECT_EQ(status.runs[1].manifest, "interrupted");  // the run stopped cleanly on SIGTERM
  EXPECT_EQ(status.runs[2].state, SweepRunState::kDone) << DescribeStatus(status);
  const std::string killed_log = path("slow/slurm/logs/" + slow_job + "_0.log");
  EXPECT_EQ(status.runs[0].log, killed_log);
  EXPECT_THAT(ReadText(killed_log), HasSubstr("as task " + slow_job + "_0"));
  r = Shell(cli + "--status " + path("slow"));
  EXPECT_THAT(r.text, HasSubstr("3 runs: 1 done, 0 running, 2 failed, 0 pending")) << r.text;

  // The same command again submits the two incomplete runs only.
  r = Shell(cli + path("slow.yaml") + " --out " + path("slow") + " --backend slurm --cpus 1",
            /*merge=*/false);
  ASSERT_EQ(r.status, 0) << r.text;
  const std::string again = r.text.substr(0, r.text.find('\n'));
  EXPECT_NE(again, slow_job);
  EXPECT_EQ(Lines(ReadText(path("slow/slurm/array-2.runs"))),
            (std::vector<std::string>{slow.runs[0].name, slow.runs[1].name}));
  ASSERT_TRUE(WaitFor([&] { return Settled(status = CheckSweep(path("slow"))); }, 240))
      << DescribeStatus(status);
  EXPECT_EQ(status.done, 3u) << DescribeStatus(status);
  EXPECT_TRUE(fs::exists(killed_log));  // the failed task's log is kept
  EXPECT_TRUE(fs::exists(path("slow/slurm/logs/" + again + "_0.log")));
}

}  // namespace
}  // namespace rsslam
