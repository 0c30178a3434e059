// `rsslam bench rgbd` and `rsslam bench rgbd_loop` (issue 9): Munoz et al.'s
// RGB-D graph SLAM (experiments/rgbd_graph_slam.h).
//
// rgbd: the TUM fr1/desk excerpt (9 frames, 640x480). Ours against OpenCV
//   contrib's odometries chained frame to frame (cv::rgbd::ICPOdometry,
//   RgbdICPOdometry, RgbdOdometry, default parameters, the dataset's
//   undistorted images and intrinsics): time a frame (the whole sequence's
//   wall time over the 8 motions, median of 5 passes) and ATE, SE(3)-aligned
//   and unaligned from the true first pose. Then our time a frame by stage in
//   the paper's categories against its Core2 Duo figures (Shi-Tomasi 45,
//   optical flow 150, descriptor (SURF) 57, RANSAC 30, pose graph (TORO) 100
//   ms); the target is 10x under each. Data: $RSSLAM_SHARED_DATA, else
//   ../shared/data.
// rgbd_loop: the rendered loop world experiments/worlds/room_loop_rgbd.yaml
//   (or $RSSLAM_WORLD) over 10 world seeds (--quick: 2): ATE of the pose
//   graph with loop closure against the chained odometry of the same run, the
//   loops found, and the optimisation time. The vocabulary of the tree loop
//   detector is trained on frames of another seed of the same world. The
//   first seed's trajectories and voxel maps (before = odometry poses, after
//   = optimised poses) go to $RSSLAM_BENCH_OUT (default ./bench_rgbd_loop)
//   for experiments/plots/plot_rgbd_graph.py.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#ifdef RSSLAM_HAVE_OPENCV_RGBD
#include <opencv2/rgbd.hpp>
#endif

#include <opencv2/imgproc.hpp>

#include "command.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/trajectory_io.h"
#include "rsslam/experiments/metrics.h"
#include "rsslam/experiments/rgbd_graph_slam.h"
#include "rsslam/experiments/vocabulary_training.h"
#include "rsslam/frontends/dataset.h"
#include "rsslam/frontends/features.h"
#include "rsslam/frontends/shi_tomasi.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam::app {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::vector<SE3> Poses(const Trajectory& t) {
  std::vector<SE3> out;
  for (const auto& p : t) out.push_back(p.T_w_c);
  return out;
}

struct Method {
  std::string name;
  double ms_per_frame = 0;
  double ate_se3_mm = 0, ate_none_mm = 0;
  bool ok = true;
  std::string note;
};

std::string MethodJson(const Method& m) {
  std::ostringstream j;
  j << "{\"benchmark\": \"rgbd\", \"sequence\": \"tum_fr1_desk_head9\", \"method\": \"" << m.name
    << "\", \"ms_per_frame\": " << m.ms_per_frame << ", \"ate_se3_mm\": " << m.ate_se3_mm
    << ", \"ate_unaligned_mm\": " << m.ate_none_mm << ", \"ok\": " << (m.ok ? "true" : "false")
    << "}";
  return j.str();
}

// Ours on the frames; per-stage times of every pass appended to *stages.
Method RunOurs(const std::string& name, const RgbdGraphSlamOptions& options,
               const DatasetCalibration& calibration, const std::vector<Frame>& frames,
               const std::vector<SE3>& truth, int passes,
               std::vector<std::vector<RgbdSlamStep>>* steps, std::vector<double>* finish_ms) {
  Method m;
  m.name = name;
  std::vector<double> per_frame;
  for (int pass = 0; pass < passes; ++pass) {
    RgbdGraphSlam slam(options, calibration);
    slam.SetInitialPose(truth.front());
    std::vector<RgbdSlamStep> pass_steps;
    const auto t0 = Clock::now();
    for (const Frame& f : frames) pass_steps.push_back(slam.Process(f));
    const PoseGraphSummary fin = slam.Finish();
    per_frame.push_back(MsSince(t0) / (frames.size() - 1));
    if (finish_ms) finish_ms->push_back(fin.time_ms);
    for (const auto& s : pass_steps) m.ok = m.ok && !s.failed;
    if (steps) steps->push_back(std::move(pass_steps));
    if (pass == 0) {
      const auto est = Poses(slam.EstimatedTrajectory());
      m.ate_se3_mm = ComputeAte(truth, est, Alignment::kSE3).stats.rmse * 1e3;
      m.ate_none_mm = ComputeAte(truth, est, Alignment::kNone).stats.rmse * 1e3;
    }
  }
  m.ms_per_frame = BenchMedian(per_frame);
  return m;
}

#ifdef RSSLAM_HAVE_OPENCV_RGBD
// OpenCV's odometry chained: Rt of compute(src = frame k, dst = frame k-1)
// maps frame k's points into frame k-1 (dst_p = Rt src_p), so
// T_w_k = T_w_k-1 Rt (as opencv_contrib's rgbd odometry_evaluation sample).
Method RunOpenCv(const std::string& type, const DatasetCalibration& calibration,
                 const std::vector<Frame>& frames, const std::vector<SE3>& truth, int passes) {
  Method m;
  m.name = "OpenCV " + type;
  const PinholeCamera& c = calibration.camera;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  std::vector<double> per_frame;
  for (int pass = 0; pass < passes; ++pass) {
    cv::Ptr<cv::rgbd::Odometry> odometry = cv::rgbd::Odometry::create(type);
    odometry->setCameraMatrix(K);
    std::vector<SE3> est{truth.front()};
    const auto t0 = Clock::now();
    cv::Ptr<cv::rgbd::OdometryFrame> prev =
        cv::rgbd::OdometryFrame::create(frames[0].left, frames[0].depth);
    odometry->prepareFrameCache(prev, cv::rgbd::OdometryFrame::CACHE_ALL);
    for (size_t i = 1; i < frames.size(); ++i) {
      cv::Ptr<cv::rgbd::OdometryFrame> cur =
          cv::rgbd::OdometryFrame::create(frames[i].left, frames[i].depth);
      cv::Mat Rt;
      const bool ok = odometry->compute(cur, prev, Rt) && Rt.type() == CV_64FC1;
      m.ok = m.ok && ok;
      Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
      if (ok)
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) M(r, c) = Rt.at<double>(r, c);
      est.push_back(est.back() * SE3::FromMatrix(M));
      prev = cur;
    }
    per_frame.push_back(MsSince(t0) / (frames.size() - 1));
    if (pass == 0) {
      m.ate_se3_mm = ComputeAte(truth, est, Alignment::kSE3).stats.rmse * 1e3;
      m.ate_none_mm = ComputeAte(truth, est, Alignment::kNone).stats.rmse * 1e3;
    }
  }
  m.ms_per_frame = BenchMedian(per_frame);
  if (!m.ok) m.note = "a frame failed (identity used)";
  return m;
}
#endif

std::vector<std::string> RunTum(bool quick) {
  const auto root = BenchSharedData("tum_rgbd/") / "tum_rgbd/rgbd_dataset_freiburg1_desk_head9";
  DatasetOptions o;
  o.kind = DatasetKind::kTumRgbd;
  o.path = root.string();
  o.sensor = SensorKind::kRgbd;
  const auto ds = OpenDataset(o);
  std::vector<Frame> frames;
  std::vector<SE3> truth;
  for (size_t i = 0; i < ds->size(); ++i) {
    frames.push_back(ds->Load(i));  // loaded outside the timing
    if (!frames.back().T_w_c) throw InputError(o.path, 0, "frame without ground truth");
    truth.push_back(*frames.back().T_w_c);
  }
  const int passes = quick ? 1 : 5;
  std::vector<Method> methods;
  std::vector<std::vector<RgbdSlamStep>> steps;
  std::vector<double> finish_ms;
  const RgbdGraphSlamOptions ours;
  methods.push_back(RunOurs("ours (Munoz et al. + dense refinement)", ours, ds->calibration(),
                            frames, truth, passes, &steps, &finish_ms));
  RgbdGraphSlamOptions sparse = ours;
  sparse.dense_refinement = false;
  methods.push_back(RunOurs("ours, sparse only (the paper's egomotion)", sparse, ds->calibration(),
                            frames, truth, passes, nullptr, nullptr));
#ifdef RSSLAM_HAVE_OPENCV_RGBD
  for (const char* type : {"ICPOdometry", "RgbdICPOdometry", "RgbdOdometry"})
    methods.push_back(RunOpenCv(type, ds->calibration(), frames, truth, passes));
#endif
  std::printf("rgbd: TUM fr1/desk, first 9 frames (640x480), %d pass(es); time = wall time of "
              "the sequence / 8 motions (median over passes); ATE rmse\n", passes);
  std::printf("%-44s %12s %14s %18s %s\n", "method", "ms/frame", "ATE SE3 (mm)",
              "ATE unaligned (mm)", "");
  std::vector<std::string> rows;
  for (const Method& m : methods) {
    std::printf("%-44s %12.1f %14.3f %18.3f %s\n", m.name.c_str(), m.ms_per_frame, m.ate_se3_mm,
                m.ate_none_mm, m.note.c_str());
    rows.push_back(MethodJson(m));
  }
#ifndef RSSLAM_HAVE_OPENCV_RGBD
  std::printf("(OpenCV contrib's rgbd module was not found at build time: no OpenCV rows)\n");
#endif
  const Method& o0 = methods.front();
  std::printf("targets: ATE SE3 <= 1.5 mm: %s; unaligned <= 8 mm: %s", o0.ate_se3_mm <= 1.5 ? "yes" : "NO",
              o0.ate_none_mm <= 8 ? "yes" : "NO");
#ifdef RSSLAM_HAVE_OPENCV_RGBD
  std::printf("; time <= RgbdOdometry's: %s", o0.ms_per_frame <= methods.back().ms_per_frame ? "yes" : "NO");
#endif
  std::printf("\n\n");

  // Stages in the paper's categories, over the frames after the first.
  struct Stage {
    const char* name;
    double paper_ms;  // < 0: no figure in the paper
    double RgbdSlamTimings::*field;
  };
  const Stage stages[] = {{"Shi-Tomasi", 45, &RgbdSlamTimings::shi_tomasi},
                          {"optical flow", 150, &RgbdSlamTimings::optical_flow},
                          {"descriptor", 57, &RgbdSlamTimings::descriptor},
                          {"RANSAC", 30, &RgbdSlamTimings::ransac},
                          {"matching + filters", -1, &RgbdSlamTimings::matching},
                          {"depth lookup", -1, &RgbdSlamTimings::depth},
                          {"dense refinement", -1, &RgbdSlamTimings::dense},
                          {"local/loop edges", -1, &RgbdSlamTimings::loop},
                          {"pose graph (per frame)", -1, &RgbdSlamTimings::pose_graph},
                          {"voxel cloud", -1, &RgbdSlamTimings::map},
                          {"total", -1, &RgbdSlamTimings::total}};
  std::printf("rgbd: our time a frame by stage (ms, median over %zu frames), against Munoz et al. "
              "on a Core2 Duo at 640x480; target = paper / 10\n",
              steps.size() * (frames.size() - 1));
  std::printf("%-24s %10s %10s %10s %s\n", "stage", "median", "paper", "target", "");
  auto print = [&](const std::string& name, double med, double paper) {
    std::ostringstream j;
    j << "{\"benchmark\": \"rgbd_stages\", \"stage\": \"" << name << "\", \"median_ms\": " << med;
    if (paper > 0) {
      const bool meets = med < paper / 10;
      std::printf("%-24s %10.2f %10.0f %10.1f %s\n", name.c_str(), med, paper, paper / 10,
                  meets ? "10x under: yes" : "10x under: NO");
      j << ", \"paper_ms\": " << paper << ", \"target_ms\": " << paper / 10
        << ", \"meets_target\": " << (meets ? "true" : "false");
    } else {
      std::printf("%-24s %10.2f %10s %10s\n", name.c_str(), med, "-", "-");
    }
    j << "}";
    rows.push_back(j.str());
  };
  for (const Stage& st : stages) {
    std::vector<double> v;
    for (const auto& pass : steps)
      for (size_t i = 1; i < pass.size(); ++i) v.push_back(pass[i].ms.*st.field);
    print(st.name, BenchMedian(v), st.paper_ms);
  }
  print("pose graph (optimisation)", BenchMedian(finish_ms), 100);
  std::printf("(the pose-graph optimisation here is the final one over 9 nodes; rgbd_loop times "
              "the loop-closure optimisations of a 300-node graph)\n");

  // The detector alone against OpenCV's, same options, same frames.
  const FeatureOptions fo = ours.frontend.features;
  const ShiTomasiOptions so{static_cast<int>(fo.num_features * fo.oversample),
                            fo.shi_tomasi_quality, fo.shi_tomasi_min_distance,
                            fo.shi_tomasi_block_size};
  std::vector<double> ours_ms, opencv_ms;
  size_t ours_n = 0, opencv_n = 0;
  for (int pass = 0; pass < (quick ? 3 : 20); ++pass) {
    for (const Frame& f : frames) {
      const cv::Mat& gray = f.left;
      std::vector<cv::Point2f> corners;
      std::vector<float> quality;
      auto t0 = std::chrono::steady_clock::now();
      DetectShiTomasiCorners(gray, so, &corners, &quality);
      auto t1 = std::chrono::steady_clock::now();
      ours_n += corners.size();
      ours_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      t0 = std::chrono::steady_clock::now();
      cv::goodFeaturesToTrack(gray, corners, so.max_corners, so.quality, so.min_distance,
                              cv::noArray(), so.block_size, false);
      t1 = std::chrono::steady_clock::now();
      opencv_n += corners.size();
      opencv_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
  }
  std::printf("Shi-Tomasi detector alone (median ms, corners a frame): ours %.2f (%zu), "
              "cv::goodFeaturesToTrack %.2f (%zu)\n",
              BenchMedian(ours_ms), ours_n / ours_ms.size(), BenchMedian(opencv_ms),
              opencv_n / opencv_ms.size());
  std::ostringstream j;
  j << "{\"benchmark\": \"shi_tomasi_detector\", \"ours_ms\": " << BenchMedian(ours_ms)
    << ", \"opencv_ms\": " << BenchMedian(opencv_ms) << "}";
  rows.push_back(j.str());
  return rows;
}

// ------------------------------------------------------------------ loop world

std::string FindWorld() {
  if (const char* env = std::getenv("RSSLAM_WORLD"); env && *env) return env;
  for (const char* c : {"experiments/worlds/room_loop_rgbd.yaml", "../experiments/worlds/room_loop_rgbd.yaml",
                        "../../experiments/worlds/room_loop_rgbd.yaml",
                        "../main/experiments/worlds/room_loop_rgbd.yaml"})
    if (std::filesystem::exists(c)) return c;
  throw InputError("experiments/worlds/room_loop_rgbd.yaml", 0,
                   "loop world not found from the working folder (run from the project root or "
                   "set RSSLAM_WORLD)");
}

SimulationOptions WorldWithSeed(const std::string& path, uint64_t seed) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open the world file");
  std::stringstream text;
  text << in.rdbuf();
  const std::string yaml = std::regex_replace(text.str(), std::regex("(^|\n)seed: *[0-9]+"),
                                              "$1seed: " + std::to_string(seed));
  return ParseSimulationOptions(yaml, path);
}

// A small vocabulary from every 6th frame of the world under another seed.
std::shared_ptr<const Vocabulary> TrainVocabulary(const std::string& world, uint64_t seed) {
  const SimulationOptions so = WorldWithSeed(world, seed);
  VocabularyOptions vo;
  vo.k = 8;
  vo.L = 4;
  vo.seed = seed;
  return std::make_shared<const Vocabulary>(TrainOnSimulation(
      Simulation(so), RgbdGraphSlamOptions::DefaultFrontend().features, 6, vo));
}

struct LoopRow {
  uint64_t seed = 0;
  int frames = 0, failed = 0, loops = 0, neighbourhood = 0, vocabulary = 0, optimizations = 0;
  double odo_se3 = 0, odo_none = 0, graph_se3 = 0, graph_none = 0;  // cm
  double ms_per_frame = 0, optimize_ms = 0, graph_ms_per_frame = 0, voxels = 0;
};

std::vector<std::string> RunLoop(bool quick) {
  const std::string world = FindWorld();
  const int seeds = quick ? 2 : 10;
  const char* out_env = std::getenv("RSSLAM_BENCH_OUT");
  const std::filesystem::path out = out_env && *out_env ? out_env : "bench_rgbd_loop";
  std::filesystem::create_directories(out);
  std::printf("rgbd_loop: %s, %d seeds; vocabulary trained on seed 1000 of the world\n",
              world.c_str(), seeds);
  const auto vocabulary = TrainVocabulary(world, 1000);
  std::printf("%6s %7s %7s %6s %5s %5s %5s %10s %10s %10s %10s %9s %9s %9s\n", "seed", "frames",
              "failed", "loops", "nbhd", "voc", "opt", "odo SE3", "graph SE3", "odo unal",
              "graph unal", "ms/frame", "opt ms", "pg/frame");
  std::vector<std::string> rows;
  std::vector<LoopRow> all;
  for (int k = 0; k < seeds; ++k) {
    LoopRow r;
    r.seed = 21 + k;
    const SimulationOptions so = WorldWithSeed(world, r.seed);
    const Simulation sim(so);
    RgbdGraphSlam slam(RgbdGraphSlamOptions(), SimulationCalibration(so), vocabulary);
    slam.SetInitialPose(sim.ground_truth().front().T_w_c);
    std::vector<SE3> truth;
    std::vector<double> opt_ms;
    double slam_ms = 0, graph_ms = 0;
    for (size_t i = 0; i < sim.size(); ++i) {
      const Frame f = ToDatasetFrame(sim.Render(i));
      truth.push_back(*f.T_w_c);
      const auto t0 = Clock::now();
      const RgbdSlamStep s = slam.Process(f);
      slam_ms += MsSince(t0);
      graph_ms += s.ms.pose_graph;
      if (s.optimized) opt_ms.push_back(s.optimization.time_ms);
    }
    const auto t0 = Clock::now();
    const PoseGraphSummary fin = slam.Finish();
    slam_ms += MsSince(t0);
    opt_ms.push_back(fin.time_ms);
    const auto odo = Poses(slam.OdometryTrajectory()), est = Poses(slam.EstimatedTrajectory());
    const RgbdSlamStats st = slam.Stats();
    r.frames = static_cast<int>(truth.size());
    r.failed = st.failed;
    r.loops = st.loop_closures;
    r.neighbourhood = st.neighbourhood_loops;
    r.vocabulary = st.vocabulary_loops;
    r.optimizations = st.optimizations;
    r.odo_se3 = ComputeAte(truth, odo, Alignment::kSE3).stats.rmse * 100;
    r.odo_none = ComputeAte(truth, odo, Alignment::kNone).stats.rmse * 100;
    r.graph_se3 = ComputeAte(truth, est, Alignment::kSE3).stats.rmse * 100;
    r.graph_none = ComputeAte(truth, est, Alignment::kNone).stats.rmse * 100;
    r.ms_per_frame = slam_ms / truth.size();
    r.optimize_ms = BenchMedian(opt_ms);
    r.graph_ms_per_frame = (graph_ms + fin.time_ms) / truth.size();
    if (k == 0) {
      Trajectory gt;
      for (size_t i = 0; i < truth.size(); ++i) gt.push_back({sim.timestamp(i), truth[i]});
      WriteTumTrajectory((out / "groundtruth.tum").string(), gt);
      WriteTumTrajectory((out / "odometry.tum").string(), slam.OdometryTrajectory());
      WriteTumTrajectory((out / "graph.tum").string(), slam.EstimatedTrajectory());
      const VoxelMap before = slam.BuildMap(slam.OdometryNodePoses());
      const VoxelMap after = slam.BuildMap();
      before.WritePly((out / "map_odometry.ply").string());
      after.WritePly((out / "map_graph.ply").string());
      r.voxels = static_cast<double>(after.size());
      std::ofstream edges(out / "loop_edges.csv");
      edges << "from_frame,to_frame,kind\n";
      const auto E = slam.graph().edges();
      for (const auto& e : E)
        if (e.kind == PoseEdgeKind::kLoop && e.to - e.from >= RgbdGraphSlamOptions().loop_separation)
          edges << slam.node_frame(e.from) << "," << slam.node_frame(e.to) << ",loop\n";
    }
    std::printf("%6llu %7d %7d %6d %5d %5d %5d %10.2f %10.2f %10.2f %10.2f %9.1f %9.1f %9.2f\n",
                static_cast<unsigned long long>(r.seed), r.frames, r.failed, r.loops,
                r.neighbourhood, r.vocabulary, r.optimizations, r.odo_se3, r.graph_se3, r.odo_none,
                r.graph_none, r.ms_per_frame, r.optimize_ms, r.graph_ms_per_frame);
    std::fflush(stdout);
    std::ostringstream j;
    j << "{\"benchmark\": \"rgbd_loop\", \"world\": \"" << world << "\", \"seed\": " << r.seed
      << ", \"frames\": " << r.frames << ", \"failed\": " << r.failed
      << ", \"loop_closures\": " << r.loops << ", \"neighbourhood_loops\": " << r.neighbourhood
      << ", \"vocabulary_loops\": " << r.vocabulary << ", \"optimizations\": " << r.optimizations
      << ", \"ate_se3_odometry_cm\": " << r.odo_se3 << ", \"ate_se3_graph_cm\": " << r.graph_se3
      << ", \"ate_unaligned_odometry_cm\": " << r.odo_none
      << ", \"ate_unaligned_graph_cm\": " << r.graph_none << ", \"ms_per_frame\": " << r.ms_per_frame
      << ", \"optimize_ms_median\": " << r.optimize_ms
      << ", \"pose_graph_ms_per_frame\": " << r.graph_ms_per_frame << "}";
    rows.push_back(j.str());
    all.push_back(r);
  }
  double so = 0, sg = 0, uo = 0, ug = 0;
  int better = 0;
  for (const LoopRow& r : all) {
    so += r.odo_se3;
    sg += r.graph_se3;
    uo += r.odo_none;
    ug += r.graph_none;
    better += r.graph_se3 < r.odo_se3;
  }
  const double n = static_cast<double>(all.size());
  std::printf("%6s %7s %7s %6s %5s %5s %5s %10.2f %10.2f %10.2f %10.2f   (ATE in cm; graph better "
              "in %d of %d seeds)\n",
              "mean", "", "", "", "", "", "", so / n, sg / n, uo / n, ug / n, better, seeds);
  std::printf("opt ms: median wall time of one optimisation (loop closures and the final one); "
              "pg/frame: pose-graph time of the run over its frames (paper: TORO 100 ms)\n");
  std::printf("artefacts of seed 21 in %s (plot: /usr/bin/python3 "
              "experiments/plots/plot_rgbd_graph.py %s)\n",
              out.string().c_str(), out.string().c_str());
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"rgbd", "RGB-D graph SLAM on TUM fr1/desk vs OpenCV's odometries; stage times vs the paper",
     RunTum});
const bool kRegisteredLoop = RegisterBenchmark(
    {"rgbd_loop", "RGB-D graph SLAM on a rendered loop world: loop closure vs odometry, 10 seeds",
     RunLoop});

}  // namespace
}  // namespace rsslam::app
