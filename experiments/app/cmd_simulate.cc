// `rsslam simulate WORLD.yaml --out DIR [--format auto|kitti|tum|euroc]
// [--frames N]`: renders a world file (experiments/worlds/) into a dataset
// in the standard layout, with ground truth, and copies the world file next
// to it (DIR/world.yaml) so the data can be regenerated.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/frontends/sim/sim_writers.h"
#include "rsslam/frontends/sim/simulation.h"

namespace rsslam::app {
namespace {

struct SimulateArgs {
  std::string world;
  std::string out;
  std::string format = "auto";
  int frames = 0;
  bool quiet = false;
};

// "[#########.........]  45/100 frames  12.3 fps" on one line of stderr.
void Progress(size_t done, size_t total, std::chrono::steady_clock::time_point start) {
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(kWidth * done / std::max<size_t>(total, 1));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr, "\r[%s%s] %zu/%zu frames %6.1f fps", std::string(filled, '#').c_str(),
               std::string(kWidth - filled, '.').c_str(), done, total, s > 0 ? done / s : 0.0);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

const bool kRegistered = RegisterCommand(
    {"simulate", "Render a simulated world into a KITTI / TUM RGB-D / EuRoC dataset",
     [](CLI::App* sub) -> std::function<int()> {
       auto args = std::make_shared<SimulateArgs>();
       sub->add_option("world", args->world, "world file (YAML), e.g. experiments/worlds/room_loop.yaml")
           ->required();
       sub->add_option("--out", args->out, "output folder")->required();
       sub->add_option("--format", args->format,
                       "auto (rgbd: tum, with imu: euroc, else kitti), kitti, tum, euroc");
       sub->add_option("--frames", args->frames, "render only the first N frames (0: all)");
       sub->add_flag("--quiet", args->quiet, "no progress bar");
       return [args] {
         SimDatasetFormat format;
         try {
           format = SimDatasetFormatFromString(args->format);
         } catch (const std::invalid_argument& e) {
           throw InputError("--format", 0, e.what());
         }
         SimulationOptions options = LoadSimulationOptions(args->world);
         if (args->frames < 0) throw InputError("--frames", 0, "expected a number >= 0");
         if (args->frames > 0) options.frames = args->frames;
         SimDatasetFormat resolved;
         try {
           resolved = ResolveFormat(format, options.sensor, options.imu.has_value());
         } catch (const std::invalid_argument& e) {
           throw InputError(args->world, 0, e.what());
         }
         const auto t0 = std::chrono::steady_clock::now();
         const Simulation simulation(options);
         std::filesystem::create_directories(args->out);
         std::filesystem::copy_file(args->world, std::filesystem::path(args->out) / "world.yaml",
                                    std::filesystem::copy_options::overwrite_existing);
         const auto start = std::chrono::steady_clock::now();
         const SimWriteSummary summary = WriteSimulation(
             simulation, resolved, args->out, 0, [&](size_t done, size_t total) {
               if (!args->quiet) Progress(done, total, start);
             });
         const double total_s =
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
         std::cout << "wrote " << summary.frames << " " << ToString(options.sensor) << " frames ("
                   << ToString(summary.format) << " layout"
                   << (simulation.imu() ? ", with IMU" : "") << ") to " << args->out << " in "
                   << total_s << " s\n";
         return 0;
       };
     }});

}  // namespace
}  // namespace rsslam::app
