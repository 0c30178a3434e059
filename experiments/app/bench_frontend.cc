// `rsslam bench frontend`: per-frame, per-stage wall time of the frontend on
// KITTI stereo (1241x376, 2000 ORB features a side) and TUM RGB-D fr1/desk
// (640x480, Shi-Tomasi + ORB descriptors as in Munoz et al., and ORB). The
// RGB-D seed paper reports, on a Core2 Duo at 640x480: Shi-Tomasi 45 ms,
// optical flow 150 ms, SURF 57 ms; the target (issue 6) is 10x under each.
// Data: $RSSLAM_SHARED_DATA, else ../shared/data from the working folder.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/hamming.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/frontend.h"

namespace rsslam::app {
namespace {

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

struct Case {
  std::string label;
  DatasetOptions dataset;
  FrontendOptions frontend;
  // stage -> the seed paper's time (ms) it is compared with
  std::map<std::string, std::pair<std::string, double>> paper;
};

std::vector<std::string> Run(bool quick) {
  const auto root = BenchSharedData("kitti_odometry/ and tum_rgbd/");
  std::vector<Case> cases;
  for (const std::string seq : {"01", "06"}) {
    Case c;
    c.label = "kitti_" + seq + " stereo orb2000";
    c.dataset.kind = DatasetKind::kKitti;
    c.dataset.path = (root / "kitti_odometry").string();
    c.dataset.sequence = seq;
    c.dataset.sensor = SensorKind::kStereo;
    c.frontend.sensor = SensorKind::kStereo;
    c.frontend.features.num_features = 2000;
    cases.push_back(c);
  }
  for (FeatureType type : {FeatureType::kShiTomasi, FeatureType::kOrb}) {
    Case c;
    c.label = std::string("tum_fr1_desk rgbd ") + ToString(type);
    c.dataset.kind = DatasetKind::kTumRgbd;
    c.dataset.path = (root / "tum_rgbd/rgbd_dataset_freiburg1_desk_head9").string();
    c.dataset.sensor = SensorKind::kRgbd;
    c.frontend = MunozRgbdOptions();
    c.frontend.features.type = type;
    if (type == FeatureType::kShiTomasi) c.paper["detect"] = {"Shi-Tomasi", 45};
    c.paper["describe"] = {"SURF", 57};
    c.paper["gate"] = {"optical flow", 150};
    cases.push_back(c);
  }

  const std::vector<std::string> stages = {"gate", "detect", "describe", "match",
                                           "filter", "stereo", "depth", "total"};
  std::vector<std::string> rows;
  std::printf("frontend: per-frame stage times (ms), median / p90; paper = Munoz et al. on a "
              "Core2 Duo at 640x480, target = paper / 10; Hamming kernel %s\n",
              ToString(HammingKernelInUse()));
  std::printf("%-32s %-9s %6s %8s %8s %-13s %8s %8s %s\n", "sequence", "stage", "frames", "median",
              "p90", "paper", "paper_ms", "target", "");
  for (const Case& c : cases) {
    const auto ds = OpenDataset(c.dataset);
    const size_t n = quick ? std::min<size_t>(ds->size(), 10) : ds->size();
    const int passes = ds->size() < 20 && !quick ? 5 : 1;  // TUM has 9 frames: repeat
    std::map<std::string, std::vector<double>> times;
    std::vector<Frame> frames;
    for (size_t i = 0; i < n; ++i) frames.push_back(ds->Load(i));  // load outside the timing
    double features = 0;
    int processed = 0;
    for (int pass = 0; pass < passes; ++pass) {
      auto frontend = Frontend::Create(c.frontend, ds->calibration());
      for (const Frame& f : frames) {
        const FrameMeasurements m = frontend->Process(f);
        for (const auto& [stage, ms] : m.timings.ms) times[stage].push_back(ms);
        if (!m.skipped) {
          features += static_cast<double>(m.features.size());
          ++processed;
        }
      }
    }
    const std::string size = std::to_string(frames.front().left.cols) + "x" +
                             std::to_string(frames.front().left.rows);
    for (const std::string& stage : stages) {
      auto it = times.find(stage);
      if (it == times.end()) continue;
      const double med = Percentile(it->second, 0.5), p90 = Percentile(it->second, 0.9);
      auto p = c.paper.find(stage);
      std::string verdict;
      std::ostringstream json;
      json << "{\"sequence\": \"" << c.label << "\", \"image\": \"" << size << "\", \"stage\": \""
           << stage << "\", \"frames\": " << it->second.size() << ", \"median_ms\": " << med
           << ", \"p90_ms\": " << p90 << ", \"features_per_frame\": "
           << (processed ? features / processed : 0);
      if (p != c.paper.end()) {
        const double target = p->second.second / 10;
        verdict = med < target ? "10x under: yes" : "10x under: NO";
        json << ", \"paper_stage\": \"" << p->second.first << "\", \"paper_ms\": "
             << p->second.second << ", \"target_ms\": " << target
             << ", \"meets_target\": " << (med < target ? "true" : "false");
        std::printf("%-32s %-9s %6zu %8.2f %8.2f %-13s %8.0f %8.1f %s\n", c.label.c_str(),
                    stage.c_str(), it->second.size(), med, p90, p->second.first.c_str(),
                    p->second.second, target, verdict.c_str());
      } else {
        std::printf("%-32s %-9s %6zu %8.2f %8.2f %-13s %8s %8s\n", c.label.c_str(), stage.c_str(),
                    it->second.size(), med, p90, "-", "-", "-");
      }
      json << "}";
      rows.push_back(json.str());
    }
    std::printf("%-32s features/frame %.0f, image %s\n", c.label.c_str(),
                processed ? features / processed : 0, size.c_str());
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"frontend", "Frontend stage times on KITTI stereo and TUM RGB-D vs the RGB-D seed paper", Run});

}  // namespace
}  // namespace rsslam::app
