// `rsslam run` end to end on simulated worlds: every output of DESIGN.md,
// metrics against the ground truth, byte-identical repeats whatever the
// thread count, Ctrl-C leaving a valid prefix, and bad configs failing
// before anything is written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/config.h"
#include "rsslam/experiments/json.h"
#include "rsslam/experiments/runner.h"
#include "test_data.h"

namespace rsslam {
namespace {

namespace fs = std::filesystem;
using ::rsslam::testing::Lines;
using ::rsslam::testing::ReadText;
using ::rsslam::testing::TempDir;
using ::rsslam::testing::WriteText;
using ::testing::HasSubstr;

// A street canyon driven erratically, 10 Hz, KITTI-like stereo.
std::string StreetWorld(int frames) {
  return "seed: 5\n"
         "camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}\n"
         "stereo: {baseline: 0.54}\n"
         "image_noise: {sigma: 1.0}\n"
         "preset: {name: street_canyon, size: [160, 16, 12], texture: {kind: mixed, scale: 0.8, "
         "texel_size: 0.03}}\n"
         "trajectory: {profile: erratic, duration: 10, speed: 4.0, jerk: 0.5, start: [-70, 0, 1.6], "
         "seed: 22}\n"
         "frames: " +
         std::to_string(frames) + "\n";
}

class RunnerTest : public ::testing::Test {
 protected:
  void SetUp() override { WriteText(tmp_.path() / "street.yaml", StreetWorld(40)); }

  // Feature-level stereo run, quick.
  std::string FeatureConfig(int threads) const {
    return "dataset:\n  kind: sim\n  path: " + (tmp_.path() / "street.yaml").string() +
           "\n  sensor: stereo\n  sim: {render: false, features: {layout: corridor, "
           "num_points: 3000, outlier_ratio: 0.1}}\n"
           "estimator:\n  proposal: rs_stereo_3pt\n  fastslam: {num_particles: 30, num_threads: " +
           std::to_string(threads) + "}\nseeds: {filter: 3, noise: 2}\noutput: {progress: false}\n";
  }

  RunResult Run(const std::string& config_text, const fs::path& out) const {
    const ExperimentConfig config = ParseExperimentConfig(config_text, "run.yaml");
    RunOptions options;
    options.out_dir = out.string();
    options.handle_signals = false;
    return RunExperiment(config, options);
  }

  TempDir tmp_;
};

TEST_F(RunnerTest, FeatureLevelStereoRunWritesEveryOutput) {
  const fs::path out = tmp_.path() / "run";
  const RunResult r = Run(FeatureConfig(1), out);
  EXPECT_EQ(r.status, RunStatus::kFinished);
  EXPECT_EQ(r.frames, 40u);
  for (const char* name :
       {"config.yaml", "manifest.json", "steps.csv", "timings.csv", "metrics.json",
        "trajectory.tum", "map.ply"})
    EXPECT_TRUE(fs::exists(out / name)) << name;
  EXPECT_FALSE(fs::exists(out / "trajectory.kitti")) << "the simulator's own format is TUM";

  const Json manifest = ReadJsonFile((out / "manifest.json").string());
  EXPECT_EQ(manifest.Find("status")->AsString(), "finished");
  EXPECT_EQ(manifest.Find("dataset")->AsString(), "sim_street");
  EXPECT_EQ(manifest.Find("proposal")->AsString(), "rs_stereo_3pt");

  const auto steps = Lines(ReadText(out / "steps.csv"));
  ASSERT_EQ(steps.size(), 41u);  // header + one row a frame
  EXPECT_THAT(steps[0], HasSubstr("frame,timestamp,features,failed,step,"));
  EXPECT_THAT(steps[0], HasSubstr(",tx,ty,tz,qx,qy,qz,qw"));
  EXPECT_THAT(steps[0], ::testing::Not(HasSubstr("_ms"))) << "wall times go to timings.csv";
  const auto timings = Lines(ReadText(out / "timings.csv"));
  ASSERT_EQ(timings.size(), 41u);
  EXPECT_THAT(timings[0], HasSubstr("frame_ms"));

  const Trajectory traj = ReadTumTrajectory((out / "trajectory.tum").string());
  ASSERT_EQ(traj.size(), 40u);
  EXPECT_DOUBLE_EQ(traj[1].timestamp - traj[0].timestamp, 0.1);

  // The metrics are those of the written trajectory against the truth.
  const Json metrics = ReadJsonFile((out / "metrics.json").string());
  ASSERT_NE(metrics.FindPath("ate_se3.rmse"), nullptr);
  const double ate = metrics.FindPath("ate_se3.rmse")->AsNumber();
  const double path = metrics.Find("path_length")->AsNumber();
  EXPECT_GT(path, 5.0);
  EXPECT_LT(ate, 0.02 * path) << "stereo RS-SLAM on clean features: under 2% of the path";
  EXPECT_GT(ate, 0.0);
  EXPECT_EQ(metrics.Find("frames")->AsInteger(), 40);
  EXPECT_NE(metrics.FindPath("ms_per_frame.median"), nullptr);
  EXPECT_GT(metrics.Find("peak_rss_mb")->AsNumber(), 1.0);
  // CPU a frame over the frames, in ms: at most what the machine's cores
  // give in a frame's wall time (1 / fps), and at least a good part of one
  // core's (the estimator's thread computes most of the time).
  ASSERT_NE(metrics.Find("cpu_ms_per_frame"), nullptr);
  const double cpu = metrics.Find("cpu_ms_per_frame")->AsNumber();
  const double cores = std::max(1u, std::thread::hardware_concurrency());
  const double wall_ms = 1000.0 / metrics.Find("fps")->AsNumber();
  EXPECT_GT(cpu, 0.2 * wall_ms);
  EXPECT_LT(cpu, 1.1 * cores * wall_ms);

  // The effective config reads back to the same config.
  const ExperimentConfig written = LoadExperimentConfig((out / "config.yaml").string());
  EXPECT_TRUE(SameConfig(written, ParseExperimentConfig(FeatureConfig(1), "run.yaml")));
}

TEST_F(RunnerTest, SameSeedGivesByteIdenticalOutputsWhateverTheThreads) {
  Run(FeatureConfig(1), tmp_.path() / "a");
  Run(FeatureConfig(2), tmp_.path() / "b");
  Run(FeatureConfig(1), tmp_.path() / "c");
  for (const char* name : {"trajectory.tum", "steps.csv", "map.ply"}) {
    const std::string a = ReadText(tmp_.path() / "a" / name);
    ASSERT_FALSE(a.empty()) << name;
    EXPECT_EQ(a, ReadText(tmp_.path() / "b" / name)) << name << ": 1 vs 2 threads";
    EXPECT_EQ(a, ReadText(tmp_.path() / "c" / name)) << name << ": second run";
  }
  // A different filter seed is a different run.
  std::string other = FeatureConfig(1);
  other.replace(other.find("filter: 3"), 9, "filter: 4");
  Run(other, tmp_.path() / "d");
  EXPECT_NE(ReadText(tmp_.path() / "a" / "trajectory.tum"),
            ReadText(tmp_.path() / "d" / "trajectory.tum"));
}

TEST_F(RunnerTest, RenderedStereoThroughTheFrontend) {
  WriteText(tmp_.path() / "street20.yaml", StreetWorld(20));
  const std::string config =
      "dataset: {kind: sim, path: " + (tmp_.path() / "street20.yaml").string() +
      ", sensor: stereo}\n"
      "estimator: {proposal: rs_stereo_3pt, fastslam: {num_particles: 20}}\n"
      "output: {progress: false}\n";
  const fs::path out = tmp_.path() / "rendered";
  const RunResult r = Run(config, out);
  EXPECT_EQ(r.status, RunStatus::kFinished);
  const Json metrics = ReadJsonFile((out / "metrics.json").string());
  ASSERT_NE(metrics.FindPath("ate_se3.rmse"), nullptr);
  EXPECT_LT(metrics.FindPath("ate_se3.rmse")->AsNumber(),
            0.03 * metrics.Find("path_length")->AsNumber());
  const auto timings = Lines(ReadText(out / "timings.csv"));
  ASSERT_GE(timings.size(), 2u);
  EXPECT_THAT(timings[0], HasSubstr("detect_ms"));
  EXPECT_THAT(timings[0], HasSubstr("stereo_ms"));
  // Images too give the same bytes again (the default descriptor index is
  // exact; FLANN's LSH would not repeat).
  Run(config, tmp_.path() / "rendered_again");
  for (const char* name : {"trajectory.tum", "steps.csv"})
    EXPECT_EQ(ReadText(out / name), ReadText(tmp_.path() / "rendered_again" / name)) << name;
}

// dataset.sim.duration flies the world's trajectory for longer or shorter;
// timings.csv carries the resident memory of every frame.
TEST_F(RunnerTest, SimDurationReplacesTheWorldsAndMemoryIsLoggedPerFrame) {
  WriteText(tmp_.path() / "street_all.yaml", StreetWorld(0));  // 10 s at 10 Hz
  std::string config = FeatureConfig(1);
  config.replace(config.find("street.yaml"), 11, "street_all.yaml");
  config.replace(config.find("sim: {render: false,"), 20, "sim: {render: false, duration: 2,");
  const fs::path out = tmp_.path() / "short";
  const RunResult r = Run(config, out);
  EXPECT_EQ(r.frames, 21u);
  const auto timings = Lines(ReadText(out / "timings.csv"));
  ASSERT_EQ(timings.size(), 22u);
  EXPECT_THAT(timings[0], HasSubstr(",rss_mb"));
  const double rss = std::stod(timings.back().substr(timings.back().rfind(',') + 1));
  EXPECT_GT(rss, 1.0);
  // statm and getrusage count a little differently (measured 58.53 vs 58.51).
  EXPECT_LE(rss, 1.05 * r.metrics.Find("peak_rss_mb")->AsNumber());
  config.replace(config.find("duration: 2"), 11, "duration: -1");
  EXPECT_THROW(ParseExperimentConfig(config, "run.yaml"), InputError);
}

TEST_F(RunnerTest, MissingWorldFileFailsBeforeTheFolderIsMade) {
  const fs::path out = tmp_.path() / "never";
  try {
    Run("dataset: {kind: sim, path: /nonexistent/world.yaml}\n", out);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/world.yaml"));
  }
  try {
    Run("dataset: {kind: sim}\n", out);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("dataset.path"));
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(RunConfig, StereoProposalOnMonoSensorNamesTheChoices) {
  try {
    ParseExperimentConfig(
        "dataset: {kind: sim, path: w.yaml, sensor: mono}\nestimator: {proposal: rs_stereo_3pt}\n",
        "run.yaml");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("rs_stereo_3pt needs 3D points"));
    EXPECT_THAT(e.what(), HasSubstr("rs_mono_5pt"));
  }
}

TEST(RunConfig, EveryLibraryOptionIsBoundByName) {
  const ExperimentConfig c = ParseExperimentConfig(
      "dataset: {kind: sim, path: w.yaml}\n"
      "frontend: {features: {type: shi_tomasi, num_features: 321}, tracker: {matcher: {ratio: "
      "0.7}, filters: {dispersion: false}}, gate: {enabled: false}, stereo: {subpixel: false, noise_model: "
      "independent}}\n"
      "estimator: {proposal: fastslam2, fastslam: {num_particles: 7, resampling: {scheme: "
      "residual}}, proposals: {ransac: {stereo: {threshold_px: 2.5, second_ransac: false}, mono: "
      "{solver: nister}, stereo_two_view: false, two_view: {huber_px: 4.5}}, fastslam2: "
      "{iterations: 5}}}\n",
      "run.yaml");
  EXPECT_EQ(c.frontend.features.type, FeatureType::kShiTomasi);
  EXPECT_EQ(c.frontend.features.num_features, 321);
  EXPECT_DOUBLE_EQ(c.frontend.tracker.matcher.ratio, 0.7);
  EXPECT_FALSE(c.frontend.tracker.filters.dispersion);
  EXPECT_FALSE(c.frontend.gate.enabled);
  EXPECT_FALSE(c.frontend.stereo.subpixel);
  EXPECT_EQ(c.frontend.stereo.noise_model, StereoNoiseModel::kIndependent);
  EXPECT_EQ(c.estimator.proposal, ProposalType::kFastSlam2);
  EXPECT_EQ(c.estimator.fastslam.num_particles, 7);
  EXPECT_EQ(c.estimator.fastslam.resampling.scheme, ResamplingScheme::kResidual);
  EXPECT_DOUBLE_EQ(c.estimator.proposals.ransac.stereo.threshold_px, 2.5);
  EXPECT_FALSE(c.estimator.proposals.ransac.stereo.second_ransac);
  EXPECT_EQ(c.estimator.proposals.ransac.mono.solver, FivePointSolver::kNister);
  EXPECT_FALSE(c.estimator.proposals.ransac.stereo_two_view);
  EXPECT_DOUBLE_EQ(c.estimator.proposals.ransac.two_view.huber_px, 4.5);
  EXPECT_EQ(c.estimator.proposals.fastslam2.iterations, 5);
  // And an invalid value inside them is caught with its section's message.
  try {
    ParseExperimentConfig(
        "dataset: {kind: sim, path: w.yaml}\nestimator: {fastslam: {num_particles: 0}}\n",
        "run.yaml");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("num_particles"));
  }
  // The shared-keypoint noise model describes the sub-pixel search's right
  // column; without the search it would be a wrong model, so it is an error.
  try {
    ParseExperimentConfig(
        "dataset: {kind: sim, path: w.yaml}\nfrontend: {stereo: {subpixel: false}}\n", "run.yaml");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("noise_model"));
    EXPECT_THAT(e.what(), HasSubstr("independent"));
  }
  // An unknown model names the known ones.
  try {
    ParseExperimentConfig(
        "dataset: {kind: sim, path: w.yaml}\nfrontend: {stereo: {noise_model: gaussian}}\n",
        "run.yaml");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("shared_keypoint"));
  }
}

// The CLI: exit status and message for bad configs, Ctrl-C for a long run.
int RunCli(const std::string& args, std::string* output) {
  const std::string command = std::string(RSSLAM_CLI) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return -1;
  char buffer[4096];
  output->clear();
  while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) output->append(buffer, n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

TEST(RunCli, BadConfigsFailBeforeAnyWorkNamingTheKey) {
  TempDir tmp;
  struct Case {
    std::string config, expect;
  } cases[] = {
      {"dataset: {kind: sim, path: w.yaml}\nestimator: {propsal: rs_mono_5pt}\n", "propsal"},
      {"dataset: {kind: sim, path: w.yaml}\nestimator: {proposal: rs_magic}\n", "rs_mono_5pt"},
      {"dataset: {kind: kitti, sequence: \"06\"}\n", "path"},
      {"dataset: {kind: sim, path: w.yaml}\nestimator: {fastslam: {num_particles: many}}\n",
       "num_particles"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const fs::path config = tmp.path() / ("bad" + std::to_string(i) + ".yaml");
    const fs::path out = tmp.path() / ("out" + std::to_string(i++));
    WriteText(config, c.config);
    std::string output;
    EXPECT_EQ(RunCli("run " + config.string() + " --out " + out.string(), &output), 2) << output;
    EXPECT_THAT(output, HasSubstr(c.expect)) << c.config;
    EXPECT_THAT(output, HasSubstr(config.filename().string())) << "names the file: " << output;
    EXPECT_FALSE(fs::exists(out)) << "nothing written for " << c.config;
  }
  // The unknown key's message lists the valid ones.
  std::string output;
  RunCli("run " + (tmp.path() / "bad0.yaml").string() + " --out " + (tmp.path() / "x").string(),
         &output);
  EXPECT_THAT(output, HasSubstr("proposal"));
  EXPECT_THAT(output, HasSubstr("fastslam"));
}

TEST(RunCli, SetOverridesAnOptionByPath) {
  TempDir tmp;
  WriteText(tmp.path() / "street.yaml", StreetWorld(8));
  WriteText(tmp.path() / "run.yaml",
            "dataset: {kind: sim, path: " + (tmp.path() / "street.yaml").string() +
                ", sim: {render: false}}\noutput: {progress: false}\n");
  std::string output;
  ASSERT_EQ(RunCli("run " + (tmp.path() / "run.yaml").string() + " --out " +
                       (tmp.path() / "o").string() +
                       " --set estimator.fastslam.num_particles=9 --set seeds.filter=5",
                   &output),
            0)
      << output;
  const ExperimentConfig c = LoadExperimentConfig((tmp.path() / "o" / "config.yaml").string());
  EXPECT_EQ(c.estimator.fastslam.num_particles, 9);
  EXPECT_EQ(c.seeds.filter, 5u);
  EXPECT_EQ(RunCli("run " + (tmp.path() / "run.yaml").string() + " --out " +
                       (tmp.path() / "p").string() + " --set estimator.fastslam.particles=9",
                   &output),
            2);
  EXPECT_THAT(output, HasSubstr("num_particles")) << "lists the valid keys: " << output;
}

TEST(RunCli, InterruptLeavesAValidPrefixAndSaysSo) {
  TempDir tmp;
  WriteText(tmp.path() / "street.yaml", StreetWorld(0));  // the whole 10 s, 100 frames
  WriteText(tmp.path() / "run.yaml",
            "dataset: {kind: sim, path: " + (tmp.path() / "street.yaml").string() +
                ", sim: {render: false}}\n"
                "estimator: {fastslam: {num_particles: 400}}\noutput: {progress: false}\n");
  const fs::path out = tmp.path() / "o";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(RSSLAM_CLI, RSSLAM_CLI, "run", (tmp.path() / "run.yaml").c_str(), "--out", out.c_str(),
          "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait for a few rows, then Ctrl-C.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline &&
         Lines(ReadText(out / "steps.csv")).size() < 6)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const Json manifest = ReadJsonFile((out / "manifest.json").string());
  EXPECT_EQ(manifest.Find("status")->AsString(), "interrupted");
  const size_t rows = Lines(ReadText(out / "steps.csv")).size() - 1;
  EXPECT_GE(rows, 5u);
  EXPECT_LT(rows, 100u) << "the run should have stopped early";
  const Trajectory traj = ReadTumTrajectory((out / "trajectory.tum").string());
  EXPECT_EQ(traj.size(), rows) << "the trajectory covers the frames done";
  EXPECT_TRUE(fs::exists(out / "metrics.json"));
}

}  // namespace
}  // namespace rsslam
