// `rsslam bench ekf`: the 1-point RANSAC EKF SLAM (issue 8).
//  1. The UAV seed paper's Table I: RANSAC hypotheses for sample sizes 1, 2,
//     5, 6 at p = 0.99, eps = 0.5, from the formula (7, 16, 145, 292) and
//     measured: the mean count the adaptive loops actually ran, on data with
//     half of the correspondences wrong: 1-point RANSAC inside the EKF (a
//     frame whose ellipses hold the mismatches), and the proposals' RANSAC
//     loop over the 2-point rotation, 5-point relative pose and a 6-point
//     DLT camera resection.
//  2. Time per frame against the number of features in view n = 50, 100,
//     200, 400 (640x480, IMU, 1-point), per stage; the machine's load average
//     is printed with it.
//  3. 1-point against 5-point on the simulated UAV flight (ekf_compare.h):
//     errors, hypotheses and times over the seeds.
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "command.h"
#include "ekf_compare.h"
#include "ekf_scenario.h"
#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/rng.h"
#include "rsslam/proposals/estimators.h"
#include "rsslam/proposals/ransac.h"
#include "rsslam/proposals/ransac_iterations.h"

namespace rsslam::app {
namespace {

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

// Camera resection by the DLT from 6 points (Hartley & Zisserman, sec. 7.1):
// the 3x4 projection P with x ~ P X; 11 dof, 2 equations a point, so 6 is
// the minimal sample. Error: reprojection, px^2. Used only to measure the
// iterations of a 6-point sample in Table I.
class DltResectionEstimator {
 public:
  using Model = Eigen::Matrix<double, 3, 4>;
  static constexpr int kMinNumSamples = 6;
  DltResectionEstimator(const std::vector<Eigen::Vector3d>* X, const std::vector<Eigen::Vector2d>* uv)
      : X_(*X), uv_(*uv) {}
  int NumData() const { return static_cast<int>(X_.size()); }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const {
    Model P;
    if (Solve(sample, &P)) models->push_back(P);
  }
  void SquaredErrors(const Model& P, double, int begin, int end, double* e) const {
    for (int i = begin; i < end; ++i) {
      const Eigen::Vector3d x = P * X_[i].homogeneous();
      e[i - begin] = x.z() > 0 ? (x.hnormalized() - uv_[i]).squaredNorm() : 1e12;
    }
  }
  bool Refine(const std::vector<int>& inliers, double, int, Model* P, Eigen::MatrixXd*) const {
    return static_cast<int>(inliers.size()) >= kMinNumSamples && Solve(inliers, P);
  }
  void Distance(const Model& a, const Model& b, double* rot_deg, double* trans) const {
    const double c = std::abs(a.normalized().cwiseProduct(b.normalized()).sum());
    *rot_deg = std::acos(std::min(1.0, c)) * 180.0 / M_PI;
    *trans = *rot_deg;
  }

 private:
  // Least squares on |P| = 1: the right singular vector of the smallest value.
  bool Solve(const std::vector<int>& idx, Model* P) const {
    Eigen::MatrixXd A(2 * idx.size(), 12);
    for (size_t k = 0; k < idx.size(); ++k) {
      const Eigen::Vector4d X = X_[idx[k]].homogeneous();
      const Eigen::Vector2d& x = uv_[idx[k]];
      A.row(2 * k) << X.transpose(), Eigen::RowVector4d::Zero(), -x.x() * X.transpose();
      A.row(2 * k + 1) << Eigen::RowVector4d::Zero(), X.transpose(), -x.y() * X.transpose();
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::VectorXd p = svd.matrixV().col(11);
    for (int r = 0; r < 3; ++r) P->row(r) = p.segment<4>(4 * r).transpose();
    // Points in front: the sign of P is free.
    if ((*P * X_[idx[0]].homogeneous()).z() < 0) *P = -*P;
    return P->allFinite();
  }
  const std::vector<Eigen::Vector3d>& X_;
  const std::vector<Eigen::Vector2d>& uv_;
};

RansacOptions PlainRansac(uint64_t seed) {
  RansacOptions o;
  o.threshold_px = 1.5;
  o.confidence = 0.99;
  o.min_iterations = 1;
  o.max_iterations = 100000;
  o.local_optimization = false;
  o.second_ransac = false;
  o.max_hypotheses = 1;
  o.seed = seed;
  return o;
}

constexpr int kData = 100;
const PinholeCamera kCamera{450.0, 450.0, 319.5, 239.5, 640, 480};

// A point 5-20 m in front of the camera at a random pixel, and noise.
Eigen::Vector3d RandomPoint(CounterRng& rng) {
  const Eigen::Vector2d uv(640 * rng.Uniform(), 480 * rng.Uniform());
  return kCamera.Backproject(uv, 5.0 + 15.0 * rng.Uniform());
}
Eigen::Vector2d Noisy(const Eigen::Vector2d& uv, CounterRng& rng) {
  return uv + 0.5 * Eigen::Vector2d(rng.Normal(), rng.Normal());
}
Eigen::Vector2d RandomPixel(CounterRng& rng) { return {640 * rng.Uniform(), 480 * rng.Uniform()}; }

// Mean iterations of the proposals' RANSAC loop with sample size s on data
// with half outliers, and the mean outlier ratio its best consensus implied.
struct Measured {
  double iterations = 0, eps_found = 0;
  int trials = 0;
};

Measured MeasureTwoPoint(int trials) {
  Measured m;
  for (int t = 0; t < trials; ++t) {
    CounterRng rng(11, t, 0, RngStream::kTest);
    const Eigen::Matrix3d R = ExpSO3(0.1 * rng.NormalVector<3>());
    std::vector<Eigen::Vector3d> f1, f2;
    for (int i = 0; i < kData; ++i) {
      const Eigen::Vector3d p2 = RandomPoint(rng);
      f2.push_back(kCamera.Bearing(Noisy(kCamera.Project(p2), rng)));
      const Eigen::Vector3d p1 = R * p2;
      const Eigen::Vector2d uv1 = (i % 2 == 0 && p1.z() > 0) ? Noisy(kCamera.Project(p1), rng) : RandomPixel(rng);
      f1.push_back(kCamera.Bearing(uv1));
    }
    const RotationOnlyEstimator est(&f1, &f2, kCamera.fx);
    const RansacReport r = RunRansac(est, PlainRansac(t + 1)).report;
    m.iterations += r.iterations;
    m.eps_found += 1.0 - r.inlier_ratio;
  }
  m.trials = trials;
  m.iterations /= trials;
  m.eps_found /= trials;
  return m;
}

Measured MeasureFivePoint(int trials) {
  Measured m;
  for (int t = 0; t < trials; ++t) {
    CounterRng rng(12, t, 0, RngStream::kTest);
    const SE3 T_2_1(ExpSO3(0.05 * rng.NormalVector<3>()), Eigen::Vector3d(0.8, 0.1 * rng.Normal(), 0.2));
    std::vector<Eigen::Vector3d> f1, f2;
    for (int i = 0; i < kData; ++i) {
      Eigen::Vector3d p1 = RandomPoint(rng), p2 = T_2_1 * p1;
      while (p2.z() < 1.0) {
        p1 = RandomPoint(rng);
        p2 = T_2_1 * p1;
      }
      f1.push_back(kCamera.Bearing(Noisy(kCamera.Project(p1), rng)));
      f2.push_back(kCamera.Bearing(i % 2 == 0 ? Noisy(kCamera.Project(p2), rng) : RandomPixel(rng)));
    }
    const FivePointEstimator est(&f1, &f2, kCamera.fx);
    const RansacReport r = RunRansac(est, PlainRansac(t + 1)).report;
    m.iterations += r.iterations;
    m.eps_found += 1.0 - r.inlier_ratio;
  }
  m.trials = trials;
  m.iterations /= trials;
  m.eps_found /= trials;
  return m;
}

Measured MeasureSixPoint(int trials) {
  Measured m;
  for (int t = 0; t < trials; ++t) {
    CounterRng rng(13, t, 0, RngStream::kTest);
    const SE3 T_c_w(ExpSO3(0.2 * rng.NormalVector<3>()), rng.NormalVector<3>());
    std::vector<Eigen::Vector3d> X;
    std::vector<Eigen::Vector2d> uv;
    for (int i = 0; i < kData; ++i) {
      const Eigen::Vector3d p_c = RandomPoint(rng);
      X.push_back(T_c_w.Inverse() * p_c);
      uv.push_back(i % 2 == 0 ? Noisy(kCamera.Project(p_c), rng) : RandomPixel(rng));
    }
    const DltResectionEstimator est(&X, &uv);
    const RansacReport r = RunRansac(est, PlainRansac(t + 1)).report;
    m.iterations += r.iterations;
    m.eps_found += 1.0 - r.inlier_ratio;
  }
  m.trials = trials;
  m.iterations /= trials;
  m.eps_found /= trials;
  return m;
}

// 1-point RANSAC inside the EKF: frame 0 initialises 100 features (their
// depth given, 1% std), frame 1 moves the camera by an unknown 0.1 m and
// 1 deg and moves half of the features by 6-12 px; the constant-velocity
// prior is wide enough for those mismatches to pass the search. The outlier
// ratio RANSAC faced is counted among the compatible matches.
Measured MeasureOnePoint(int trials, double* eps_faced) {
  Measured m;
  double faced = 0;
  for (int t = 0; t < trials; ++t) {
    CounterRng rng(14, t, 0, RngStream::kTest);
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < kData; ++i) points.push_back(RandomPoint(rng));
    EkfSlamOptions o;
    o.target_visible_features = kData;
    o.feature_depth_sigma_ratio = 0.01;
    o.initial_sigma_velocity = 2.0;
    o.initial_sigma_angular_velocity = 0.2;
    o.sigma_linear_acceleration = 0.0;
    o.sigma_angular_acceleration = 0.0;
    o.seed = t + 1;
    EkfSlam slam(o, kCamera);
    FrameMeasurements f0;
    f0.pixel_sigma = 0.5;
    for (int i = 0; i < kData; ++i) {
      Feature f;
      f.track_id = i;
      f.uv = Noisy(kCamera.Project(points[i]), rng);
      f.depth = points[i].z();
      f0.features.push_back(f);
    }
    slam.Step(f0);
    const SE3 T_w_c1(ExpSO3(0.017 * rng.NormalVector<3>().normalized()), 0.1 * rng.NormalVector<3>().normalized());
    FrameMeasurements f1;
    f1.frame_index = 1;
    f1.timestamp = 0.05;
    f1.pixel_sigma = 0.5;
    std::vector<bool> outlier(kData);
    for (int i = 0; i < kData; ++i) {
      Feature f;
      f.track_id = i;
      f.uv = Noisy(kCamera.Project(T_w_c1.Inverse() * points[i]), rng);
      outlier[i] = i % 2 == 1;
      if (outlier[i]) {
        const double a = 2 * M_PI * rng.Uniform(), r = 6.0 + 6.0 * rng.Uniform();
        f.uv += r * Eigen::Vector2d(std::cos(a), std::sin(a));
      }
      f1.features.push_back(f);
    }
    const EkfStepSummary s = slam.Step(f1);
    int compatible_outliers = 0;
    for (int64_t id : s.compatible_tracks) compatible_outliers += outlier[id];
    faced += s.compatible > 0 ? double(compatible_outliers) / s.compatible : 0.0;
    m.iterations += s.hypotheses;
    m.eps_found += s.compatible > 0 ? 1.0 - double(s.low_innovation_inliers) / s.compatible : 0.0;
  }
  m.trials = trials;
  m.iterations /= trials;
  m.eps_found /= trials;
  *eps_faced = faced / trials;
  return m;
}

// The 1-point loop alone (OnePointRansac) with exact hypotheses: one from
// an inlier predicts every inlier within a pixel and every outlier 10 px
// off, one from an outlier supports itself only; half the matches inliers.
// Its count is the formula's whenever the best support is the true one.
class ExactHypotheses : public EkfHypothesisGenerator {
 public:
  explicit ExactHypotheses(const std::vector<EkfMatch>* matches) : matches_(*matches) {}
  bool PredictAfterSingleUpdate(int i, std::vector<Eigen::Vector2d>* h) const override {
    h->resize(matches_.size());
    for (size_t k = 0; k < matches_.size(); ++k) {
      const bool agree = (i % 2 == 0) ? (k % 2 == 0) : (static_cast<int>(k) == i);
      (*h)[k] = matches_[k].z + Eigen::Vector2d(agree ? 0.5 : 10.0, 0.0);
    }
    return true;
  }

 private:
  const std::vector<EkfMatch>& matches_;
};

Measured MeasureOnePointLoop(int trials) {
  std::vector<EkfMatch> matches(kData);
  for (int k = 0; k < kData; ++k) matches[k].z = Eigen::Vector2d(6.0 * k, 240.0);
  const ExactHypotheses generator(&matches);
  const OnePointRansac ransac;
  Measured m;
  for (int t = 0; t < trials; ++t) {
    EkfRejectionInput in;
    in.matches = &matches;
    in.generator = &generator;
    in.camera = &kCamera;
    in.seed = 15;
    in.step = t;
    const EkfRejectionResult r = ransac.Select(in);
    m.iterations += r.hypotheses;
    m.eps_found += 1.0 - double(r.inliers.size()) / kData;
  }
  m.trials = trials;
  m.iterations /= trials;
  m.eps_found /= trials;
  return m;
}

std::vector<std::string> TableOne(bool quick) {
  const int trials = quick ? 30 : 300;
  std::printf("Table I (p = 0.99, eps = 0.5, %d points, half of them wrong; %d trials each)\n", kData, trials);
  std::printf("%8s %12s %10s %10s %14s %12s  %s\n", "points", "formula", "rounded", "ceil", "measured mean",
              "eps found", "measured on");
  std::vector<std::string> rows;
  double eps_faced = 0;
  const Measured one = MeasureOnePoint(trials, &eps_faced), loop = MeasureOnePointLoop(10 * trials);
  const Measured two = MeasureTwoPoint(trials), five = MeasureFivePoint(trials), six = MeasureSixPoint(trials);
  const struct {
    int s;
    const Measured* m;
    const char* what;
  } table[] = {{1, &loop, "1-point loop, exact hypotheses (OnePointRansac)"},
               {1, &one, "EKF 1-point RANSAC in a frame (ekf_slam.h)"},
               {2, &two, "2-point rotation (RotationOnlyEstimator)"},
               {5, &five, "5-point relative pose (FivePointEstimator)"},
               {6, &six, "6-point DLT resection (this file)"}};
  for (const auto& r : table) {
    const double exact = RansacIterationsExact(0.99, 0.5, r.s);
    const int ceil_n = RansacIterations(0.99, 0.5, r.s, 1, 1000000);
    std::printf("%8d %12.3f %10ld %10d %14.2f %12.3f  %s\n", r.s, exact, std::lround(exact), ceil_n,
                r.m->iterations, r.m->eps_found, r.what);
    std::ostringstream json;
    json << "{\"table\": \"I\", \"sample_size\": " << r.s << ", \"measured_on\": \"" << r.what
         << "\", \"formula\": " << exact
         << ", \"rounded\": " << std::lround(exact) << ", \"ceil\": " << ceil_n
         << ", \"measured_mean\": " << r.m->iterations << ", \"eps_found\": " << r.m->eps_found
         << ", \"trials\": " << r.m->trials << "}";
    rows.push_back(json.str());
  }
  std::printf("(EKF 1-point: outlier ratio among the compatible matches %.3f; a hypothesis from one\n"
              " match leaves the prior's other 4 dof, so its support misses inliers and eps found exceeds\n"
              " it. Every loop stops at ceil(N(best eps so far)): eps found above 0.5, or the best model\n"
              " found late, means more hypotheses than the formula.)\n\n",
              eps_faced);
  return rows;
}

std::vector<std::string> Scaling(bool quick) {
  const std::vector<int> ns = {50, 100, 200, 400};
  const int warmup = 40, timed = quick ? 20 : 100;
  std::printf("time per frame vs features in view n (640x480, IMU, 1-point; frames %d-%d of the UAV "
              "flight; load average %s)\n",
              warmup, warmup + timed - 1, LoadAverage().c_str());
  std::printf("%6s %7s %10s %10s %9s %9s %9s %9s %9s %9s\n", "n", "state", "median ms", "mean ms", "predict",
              "search", "ransac", "update", "rescue", "map");
  std::vector<std::string> rows;
  for (int n : ns) {
    ekf_scenario::Options so = ekf_scenario::Uav(1, (warmup + timed) / 20.0 + 0.2);
    so.frames = warmup + timed;
    so.features.num_points = 30000 + 150 * n;
    so.features.max_features_per_frame = 2 * n + 100;
    so.features.near_outlier_ratio = 0.1;
    const ekf_scenario::Scenario sc(so);
    std::vector<FrameMeasurements> frames(sc.size());
    for (size_t i = 0; i < sc.size(); ++i) frames[i] = sc.Frame(i);
    EkfSlamOptions o = ekf_scenario::FilterOptions();
    o.target_visible_features = n;
    EkfSlam slam(o, sc.camera());
    const TrajectoryState s0 = sc.State(0);
    slam.Initialize(s0.T_w_c, s0.v_w, s0.omega_c);
    std::vector<double> total;
    double stage[6] = {0, 0, 0, 0, 0, 0}, state = 0;
    for (size_t i = 0; i < sc.size(); ++i) {
      const EkfStepSummary s = slam.Step(frames[i]);
      if (static_cast<int>(i) < warmup) continue;
      total.push_back(s.total_ms);
      const double st[6] = {s.predict_ms, s.search_ms, s.ransac_ms, s.update_ms, s.rescue_ms, s.map_ms};
      for (int k = 0; k < 6; ++k) stage[k] += st[k] / timed;
      state += double(s.state_size) / timed;
    }
    double mean = 0;
    for (double t : total) mean += t / total.size();
    std::nth_element(total.begin(), total.begin() + total.size() / 2, total.end());
    const double median = total[total.size() / 2];
    std::printf("%6d %7.0f %10.2f %10.2f %9.3f %9.3f %9.3f %9.2f %9.2f %9.2f\n", n, state, median, mean, stage[0],
                stage[1], stage[2], stage[3], stage[4], stage[5]);
    std::fflush(stdout);
    std::ostringstream json;
    json << "{\"table\": \"scaling\", \"features\": " << n << ", \"state_size\": " << state
         << ", \"median_ms\": " << median << ", \"mean_ms\": " << mean << ", \"predict_ms\": " << stage[0]
         << ", \"search_ms\": " << stage[1] << ", \"ransac_ms\": " << stage[2] << ", \"update_ms\": " << stage[3]
         << ", \"rescue_ms\": " << stage[4] << ", \"map_ms\": " << stage[5] << ", \"load\": \"" << LoadAverage()
         << "\"}";
    rows.push_back(json.str());
  }
  std::printf("\n");
  return rows;
}

std::vector<std::string> Comparison(bool quick) {
  ekf_compare::Options o;
  o.seeds = quick ? 2 : 10;
  o.duration_s = quick ? 10.0 : 30.0;
  std::printf("1-point vs 5-point RANSAC, UAV flight with IMU, %.0f s, %d seeds, 0.5 px, %.0f%% near + %.0f%% "
              "far mismatches (load average %s)\n",
              o.duration_s, o.seeds, 100 * o.near_outlier_ratio, 100 * o.far_outlier_ratio, LoadAverage().c_str());
  std::vector<ekf_compare::Row> rows;
  for (int seed = 1; seed <= o.seeds; ++seed) {
    const auto run = ekf_compare::Run(o, seed);
    rows.insert(rows.end(), run.begin(), run.end());
  }
  std::printf("%-11s %9s %15s %9s %7s %8s %8s %9s %10s %9s\n", "method", "rms pos", "final pos", "rms deg", "NEES",
              "hyp/fr", "models", "mism/fr", "ransac ms", "total ms");
  std::vector<std::string> out;
  for (const ekf_compare::Summary& s : ekf_compare::Summarise(rows)) {
    std::printf("%-11s %8.3fm %7.3f+-%5.3fm %9.4f %7.1f %8.2f %8.2f %9.3f %10.3f %9.2f\n", s.method.c_str(),
                s.rms_position, s.final_position_mean, s.final_position_std, s.rms_orientation_deg, s.mean_nees,
                s.hypotheses, s.models, s.mismatches_accepted_per_frame, s.ransac_ms, s.total_ms);
    std::ostringstream json;
    json << "{\"table\": \"comparison\", \"method\": \"" << s.method << "\", \"runs\": " << s.runs
         << ", \"duration_s\": " << o.duration_s << ", \"rms_position_m\": " << s.rms_position
         << ", \"final_position_mean_m\": " << s.final_position_mean
         << ", \"final_position_std_m\": " << s.final_position_std
         << ", \"rms_orientation_deg\": " << s.rms_orientation_deg << ", \"mean_nees\": " << s.mean_nees
         << ", \"hypotheses_per_frame\": " << s.hypotheses << ", \"models_per_frame\": " << s.models
         << ", \"accepted_mismatches_per_frame\": " << s.mismatches_accepted_per_frame
         << ", \"ransac_ms\": " << s.ransac_ms << ", \"total_ms\": " << s.total_ms << "}";
    out.push_back(json.str());
  }
  return out;
}

std::vector<std::string> Run(bool quick) {
  std::vector<std::string> rows = TableOne(quick);
  for (const std::string& r : Scaling(quick)) rows.push_back(r);
  for (const std::string& r : Comparison(quick)) rows.push_back(r);
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"ekf", "1-point RANSAC EKF SLAM: Table I, time vs features, 1-point vs 5-point on the UAV flight", Run});

}  // namespace
}  // namespace rsslam::app
