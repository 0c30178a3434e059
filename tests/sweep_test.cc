// Sweeps: grid expansion, path errors before any run, parallel runs with the
// same summary, restarts that skip finished runs, failures recorded. The
// "run" is a small shell script standing in for `rsslam run`: it writes a
// manifest and a metrics.json derived from the config it is given.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "rsslam/core/errors.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/sweep.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::WriteText;

// $1 config, $2 run folder, $3 run name, $4 calls log, $5 folder of active runs.
// Fails (exit 3, manifest "failed") for kind=ekf_1point with filter seed 2;
// otherwise ate_se3.rmse = filter seed / 10 read from the config it was given.
constexpr const char* kFakeRun = R"(#!/bin/sh
config="$1"; out="$2"; name="$3"
echo "$name" >> "$4"
mkdir -p "$5"; touch "$5/$name"
active=$(ls "$5" | wc -l); echo "$active" >> "$4.active"
sleep 0.2
rm -f "$5/$name"
case "$name" in
  *kind=ekf_1point__filter=2*)
    echo '{"status": "failed"}' > "$out/manifest.json"; exit 3 ;;
esac
seed=$(sed -n 's/^  filter: \([0-9]*\).*/\1/p' "$config")
printf '{"ate_se3": {"rmse": 0.%s, "mean": 1}, "fps": 30.5, "path_length": 42.5, "ms_per_frame": {"median": 12.25}}\n' "$seed" > "$out/metrics.json"
printf '{"status": "finished"}\n' > "$out/manifest.json"
)";

class SweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteText(tmp_.path() / "base.yaml", "dataset:\n  kind: sim\nseeds:\n  noise: 5\n");
    WriteText(tmp_.path() / "run.sh", kFakeRun);
    WriteText(tmp_.path() / "sweep.yaml",
              "base: base.yaml\n"
              "config:\n  output: {map_ply: false}\n"
              "grid:\n"
              "  estimator.kind: [fastslam, ekf_1point]\n"
              "  seeds.filter: [1, 2, 3]\n");
  }

  SweepOptions Options(const std::string& out, int jobs) const {
    SweepOptions o;
    o.out_dir = (tmp_.path() / out).string();
    o.jobs = jobs;
    o.command = {"/bin/sh", (tmp_.path() / "run.sh").string(), "{config}", "{out}", "{name}",
                 (tmp_.path() / (out + ".calls")).string(), (tmp_.path() / (out + ".active")).string()};
    return o;
  }

  std::string Path(const std::string& name) const { return (tmp_.path() / name).string(); }

  rsslam::testing::TempDir tmp_;
};

TEST_F(SweepTest, ExpandsTheGridInFileOrderLastAxisFastest) {
  const Sweep sweep = LoadSweep(Path("sweep.yaml"));
  ASSERT_EQ(sweep.runs.size(), 6u);
  const std::vector<std::string> names = {
      "kind=fastslam__filter=1",   "kind=fastslam__filter=2",   "kind=fastslam__filter=3",
      "kind=ekf_1point__filter=1", "kind=ekf_1point__filter=2", "kind=ekf_1point__filter=3"};
  for (size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(sweep.runs[i].name, names[i]);
    ASSERT_EQ(sweep.runs[i].parameters.size(), 2u);
    EXPECT_EQ(sweep.runs[i].parameters[0].first, "estimator.kind");
    EXPECT_EQ(sweep.runs[i].parameters[1].first, "seeds.filter");
    // The effective config holds base, inline overrides and the grid values.
    const ExperimentConfig c = ParseExperimentConfig(sweep.runs[i].config_yaml, names[i]);
    EXPECT_EQ(c.dataset.kind, DatasetSource::kSim);
    EXPECT_EQ(c.seeds.noise, 5u);
    EXPECT_FALSE(c.output.map_ply);
    EXPECT_EQ(c.estimator.kind, i < 3 ? EstimatorKind::kFastSlam : EstimatorKind::kEkf1Point);
    EXPECT_EQ(c.seeds.filter, i % 3 + 1);
  }
  EXPECT_EQ(LoadSweep(Path("sweep.yaml")).runs[4].config_yaml, sweep.runs[4].config_yaml);
}

TEST_F(SweepTest, AmbiguousAxisNamesUseMoreOfThePath) {
  WriteText(tmp_.path() / "names.yaml",
            "base: base.yaml\ngrid:\n  dataset.kind: [sim]\n  estimator.kind: [fastslam]\n"
            "  dataset.tum.camera: [fr1]\n  dataset.tum.custom_camera.width: [640]\n");
  const Sweep sweep = LoadSweep(Path("names.yaml"));
  ASSERT_EQ(sweep.runs.size(), 1u);
  EXPECT_EQ(sweep.runs[0].name,
            "dataset.kind=sim__estimator.kind=fastslam__camera=fr1__width=640");
}

TEST_F(SweepTest, UnknownPathsAndBadValuesFailBeforeAnyRun) {
  struct Case {
    std::string grid;
    int line;
    std::vector<std::string> words;
  };
  const std::vector<Case> cases = {
      {"  estimator.propsal: [rs_mono_5pt]\n", 3,
       {"estimator.propsal", "'propsal'", "valid keys: kind, proposal"}},
      {"  seeds.filtre: [1]\n", 3, {"seeds.filtre", "valid keys: simulation, noise, filter"}},
      {"  seeds.filter.x: [1]\n", 3, {"'seeds.filter' is a value"}},
      {"  seeds.filter: [1, two]\n", 3, {"'seeds.filter'", "a non-negative integer", "two"}},
      {"  estimator.kind: [fastslam, fastslam2]\n", 3, {"'estimator.kind'", "one of:"}},
      {"  seeds.filter: 3\n", 3, {"non-empty list"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.grid);
    WriteText(tmp_.path() / "bad.yaml", "base: base.yaml\ngrid:\n" + c.grid);
    try {
      LoadSweep(Path("bad.yaml"));
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.file(), HasSubstr("bad.yaml"));
      EXPECT_EQ(e.line(), c.line);
      for (const std::string& word : c.words) EXPECT_THAT(e.detail(), HasSubstr(word));
    }
  }
  WriteText(tmp_.path() / "bad.yaml", "base: base.yaml\ngird:\n  seeds.filter: [1]\n");
  EXPECT_THROW(LoadSweep(Path("bad.yaml")), InputError);
  // An invalid combination (a KITTI run without its path) is caught too.
  WriteText(tmp_.path() / "bad.yaml", "base: base.yaml\ngrid:\n  dataset.kind: [sim, kitti]\n");
  try {
    LoadSweep(Path("bad.yaml"));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.detail(), HasSubstr("kind=kitti"));
    EXPECT_THAT(e.detail(), HasSubstr("path"));
  }
  EXPECT_FALSE(fs::exists(tmp_.path() / "out"));
}

TEST_F(SweepTest, DryRunListsRunsAndParameters) {
  const std::string text = DescribeRuns(LoadSweep(Path("sweep.yaml")));
  EXPECT_THAT(text, HasSubstr("kind=ekf_1point__filter=3  estimator.kind=ekf_1point  seeds.filter=3"));
  EXPECT_THAT(text, HasSubstr("6 runs"));
  EXPECT_EQ(Lines(text).size(), 7u);
}

TEST_F(SweepTest, OneAndTwoJobsGiveTheSameSummaryAndFailuresAreRecorded) {
  const Sweep sweep = LoadSweep(Path("sweep.yaml"));
  const SweepResult one = RunSweep(sweep, Options("out1", 1));
  const SweepResult two = RunSweep(sweep, Options("out2", 2));
  for (const SweepResult* r : {&one, &two}) {
    EXPECT_EQ(r->launched, 6u);
    EXPECT_EQ(r->finished, 5u);
    EXPECT_EQ(r->failed, 1u);
    EXPECT_FALSE(r->interrupted);
    EXPECT_EQ(r->runs[4].status, "failed");
    EXPECT_EQ(r->runs[4].exit_status, 3);
    EXPECT_EQ(r->runs[5].status, "finished");  // the failure did not stop the sweep
  }
  const std::string summary = ReadText(tmp_.path() / "out1" / "summary.csv");
  EXPECT_EQ(summary, ReadText(tmp_.path() / "out2" / "summary.csv"));
  const std::vector<std::string> lines = Lines(summary);
  ASSERT_EQ(lines.size(), 7u);
  EXPECT_EQ(lines[0],
            "run,estimator.kind,seeds.filter,status,ate_se3.rmse,ate_sim3.rmse,rpe_frame.rmse,"
            "drift_percent,path_length,ms_per_frame.median,fps,peak_rss_mb");
  EXPECT_EQ(lines[2], "kind=fastslam__filter=2,fastslam,2,finished,0.2,,,,42.5,12.25,30.5,");
  EXPECT_EQ(lines[5], "kind=ekf_1point__filter=2,ekf_1point,2,failed,,,,,,,,");
  // At most N at once; with two jobs, two did overlap.
  const auto max_active = [&](const std::string& out) {
    int most = 0;
    for (const std::string& line : Lines(ReadText(tmp_.path() / (out + ".calls.active"))))
      most = std::max(most, std::stoi(line));
    return most;
  };
  EXPECT_EQ(max_active("out1"), 1);
  EXPECT_EQ(max_active("out2"), 2);
  // The run's own config file is the effective config.
  EXPECT_EQ(ReadText(tmp_.path() / "out2" / "kind=fastslam__filter=3" / "config.yaml"),
            sweep.runs[2].config_yaml);
}

TEST_F(SweepTest, RestartSkipsFinishedRunsAndRetriesFailedOnes) {
  const Sweep sweep = LoadSweep(Path("sweep.yaml"));
  RunSweep(sweep, Options("out", 2));
  const std::string first = ReadText(tmp_.path() / "out" / "summary.csv");
  EXPECT_EQ(Lines(ReadText(tmp_.path() / "out.calls")).size(), 6u);

  const SweepResult again = RunSweep(sweep, Options("out", 2));
  EXPECT_EQ(again.skipped, 5u);
  EXPECT_EQ(again.launched, 1u);
  EXPECT_TRUE(again.runs[4].launched);
  const std::vector<std::string> calls = Lines(ReadText(tmp_.path() / "out.calls"));
  ASSERT_EQ(calls.size(), 7u);
  EXPECT_EQ(calls.back(), "kind=ekf_1point__filter=2");
  EXPECT_EQ(ReadText(tmp_.path() / "out" / "summary.csv"), first);

  // A changed base config makes the old results stale: everything reruns.
  WriteText(tmp_.path() / "base.yaml", "dataset:\n  kind: sim\nseeds:\n  noise: 6\n");
  const SweepResult changed = RunSweep(LoadSweep(Path("sweep.yaml")), Options("out", 2));
  EXPECT_EQ(changed.skipped, 0u);
  EXPECT_EQ(changed.launched, 6u);
}

TEST_F(SweepTest, AKilledOrSilentRunIsFailedNotFinished) {
  WriteText(tmp_.path() / "crash.sh", "#!/bin/sh\nkill -9 $$\n");
  WriteText(tmp_.path() / "one.yaml", "base: base.yaml\ngrid:\n  seeds.filter: [1]\n");
  SweepOptions o;
  o.out_dir = Path("crash");
  o.command = {"/bin/sh", Path("crash.sh")};
  const SweepResult r = RunSweep(LoadSweep(Path("one.yaml")), o);
  EXPECT_EQ(r.failed, 1u);
  EXPECT_EQ(r.runs[0].exit_status, 128 + 9);
  EXPECT_THAT(ReadText(tmp_.path() / "crash" / "summary.csv"), HasSubstr("filter=1,1,failed"));
}

// The CLI: --dry-run lists, an unknown path is exit status 2 with the
// message, --run-command drives a real sweep.
TEST_F(SweepTest, CommandLine) {
  const auto run = [](const std::string& args, std::string* output) {
    const std::string command = std::string(RSSLAM_CLI) + " sweep " + args + " 2>&1";
    FILE* pipe = popen(command.c_str(), "r");
    char buffer[4096];
    output->clear();
    for (size_t n; (n = fread(buffer, 1, sizeof(buffer), pipe)) > 0;) output->append(buffer, n);
    const int status = pclose(pipe);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  std::string output;
  EXPECT_EQ(run(Path("sweep.yaml") + " --dry-run", &output), 0);
  EXPECT_THAT(output, HasSubstr("kind=fastslam__filter=1  estimator.kind=fastslam  seeds.filter=1"));
  EXPECT_FALSE(fs::exists(tmp_.path() / "cli"));

  WriteText(tmp_.path() / "bad.yaml", "base: base.yaml\ngrid:\n  estimator.propsal: [a]\n");
  EXPECT_EQ(run(Path("bad.yaml") + " --out " + Path("cli"), &output), 2);
  EXPECT_THAT(output, HasSubstr("bad.yaml:3"));
  EXPECT_THAT(output, HasSubstr("valid keys: kind, proposal"));

  const std::string script = "/bin/sh " + Path("run.sh") + " \"$1\" \"$2\" \"$(basename \"$2\")\" " +
                             Path("cli.calls") + " " + Path("cli.active");
  EXPECT_EQ(run(Path("sweep.yaml") + " --out " + Path("cli") + " -j 2 --run-command '" + script + "'",
                &output),
            1)
      << output;  // one run fails
  EXPECT_THAT(output, HasSubstr("6 runs: 5 finished"));
  EXPECT_EQ(Lines(ReadText(tmp_.path() / "cli" / "summary.csv")).size(), 7u);
}

}  // namespace
}  // namespace rsslam
