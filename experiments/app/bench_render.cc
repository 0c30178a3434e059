// `rsslam bench render`: time to render one 640x480 stereo frame with depth
// (left grey + exact depth, right grey) in a room of crates and in a street
// canyon, with rows split over threads and on one thread (issue 3: the target
// is < 10 ms a stereo frame on the 2-core reference machine).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <string>
#include <time.h>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "command.h"
#include "rsslam/frontends/sim/renderer.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam::app {
namespace {

struct Scene {
  std::string name;
  World world;
  TrajectoryOptions trajectory;
};

std::vector<Scene> Scenes() {
  std::vector<Scene> scenes(2);
  scenes[0].name = "room";
  scenes[0].world.seed = 1;
  PresetOptions room;
  room.preset = WorldPreset::kRoom;
  room.objects = 12;
  scenes[0].world.AddPreset(room);
  scenes[0].trajectory.profile = TrajectoryProfile::kLoop;
  scenes[0].trajectory.radius = 1.8;
  scenes[0].trajectory.speed = 1.0;
  scenes[0].trajectory.T_w_start = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, -1.8, 1.4));
  scenes[1].name = "street";
  scenes[1].world.seed = 2;
  PresetOptions street;
  street.preset = WorldPreset::kStreetCanyon;
  street.texture.texel_size = 0.03;
  scenes[1].world.AddPreset(street);
  scenes[1].trajectory.profile = TrajectoryProfile::kErratic;
  scenes[1].trajectory.speed = 5.0;
  scenes[1].trajectory.T_w_start = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-50, -2, 1.6));
  return scenes;
}

// CPU time of this thread: on a loaded machine wall time overstates the cost
// of the single-threaded render.
double ThreadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

std::vector<std::string> Run(bool quick) {
  const PinholeCamera camera{500, 500, 319.5, 239.5, 640, 480};
  const double baseline = 0.12;
  const int frames = quick ? 20 : 200;
  std::printf("render: 640x480 stereo frame = left grey + depth + right grey, %d frames, "
              "%d OpenCV threads\n", frames, cv::getNumThreads());
  std::printf("%-8s %6s %8s %10s %10s %10s %12s %10s\n", "scene", "faces", "threads", "median ms",
              "p90 ms", "mean ms", "cpu ms (1t)", "atlas s");
  std::vector<std::string> rows;
  for (Scene& scene : Scenes()) {
    scene.trajectory.duration_s = frames / scene.trajectory.rate_hz;
    const ContinuousTrajectory trajectory(scene.trajectory);
    const Trajectory poses = trajectory.Sample();
    for (bool parallel : {true, false}) {
      RenderOptions options;
      options.parallel = parallel;
      const auto b0 = std::chrono::steady_clock::now();
      const Renderer renderer(scene.world, options);
      const double atlas_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count();
      RenderedView left, right;
      std::vector<double> ms, cpu;
      for (int i = 0; i < frames; ++i) {
        const SE3& T_w_l = poses[std::min<size_t>(i, poses.size() - 1)].T_w_c;
        const SE3 T_w_r = T_w_l * SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(baseline, 0, 0));
        const double c0 = ThreadCpuMs();
        const auto t0 = std::chrono::steady_clock::now();
        renderer.Render(camera, T_w_l, &left, true, false);
        renderer.Render(camera, T_w_r, &right, false, false);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                         .count());
        cpu.push_back(ThreadCpuMs() - c0);
      }
      double mean = 0;
      for (double m : ms) mean += m / ms.size();
      const int threads = parallel ? cv::getNumThreads() : 1;
      // The thread's CPU time only counts all the work when it renders alone.
      const double cpu_ms = parallel ? -1 : Percentile(cpu, 0.5);
      std::printf("%-8s %6zu %8d %10.2f %10.2f %10.2f %12.2f %10.2f\n", scene.name.c_str(),
                  renderer.faces().size(), threads, Percentile(ms, 0.5), Percentile(ms, 0.9),
                  mean, cpu_ms, atlas_s);
      std::fflush(stdout);
      std::ostringstream json;
      json << "{\"scene\": \"" << scene.name << "\", \"faces\": " << renderer.faces().size()
           << ", \"width\": 640, \"height\": 480, \"threads\": " << threads
           << ", \"frames\": " << frames << ", \"median_ms\": " << Percentile(ms, 0.5)
           << ", \"p90_ms\": " << Percentile(ms, 0.9) << ", \"mean_ms\": " << mean << ", \"cpu_ms_single_thread\": " << cpu_ms
           << ", \"atlas_s\": " << atlas_s << "}";
      rows.push_back(json.str());
    }
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"render", "Simulator: 640x480 stereo frame with depth, render time", Run});

}  // namespace
}  // namespace rsslam::app
