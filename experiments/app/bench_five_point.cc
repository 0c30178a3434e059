// `rsslam bench five_point`: the minimal 5-point solvers alone, on noise-free
// synthetic samples: time per call and how often the true essential matrix is
// among the solutions. Ours (SolveFivePointNister, the engine's default)
// against OpenGV's Stewenius and Nister. No shared data needed.
#include <chrono>
#include <iomanip>
#include <iostream>
#include <opengv/relative_pose/CentralRelativeAdapter.hpp>
#include <opengv/relative_pose/methods.hpp>
#include <random>
#include <sstream>

#include "command.h"
#include "rsslam/core/se3.h"
#include "rsslam/proposals/five_point_solver.h"

namespace rsslam::app {
namespace {

struct Sample {
  Eigen::Vector3d f1[5], f2[5];
  Eigen::Matrix3d E;  // the truth, unit norm
};

// Five points 4-12 m in front of camera 1 within a 90 deg field of view, in
// front of camera 2 as well. `forward`: a car's motion (along z, a few
// degrees of rotation); otherwise any direction and up to 30 degrees.
std::vector<Sample> MakeSamples(int n, bool forward, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<Sample> samples;
  while (static_cast<int>(samples.size()) < n) {
    const Eigen::Vector3d axis = Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized();
    Eigen::Vector3d t(n01(rng), n01(rng), n01(rng));
    double max_rot = 0.5;
    if (forward) {
      t = Eigen::Vector3d(0.05 * n01(rng), 0.02 * n01(rng), 1.0);
      max_rot = 0.04;
    }
    const SE3 T_1_2(ExpSO3(axis * max_rot * u01(rng)), t.normalized() * (0.2 + 0.8 * u01(rng)));
    const SE3 T_2_1 = T_1_2.Inverse();
    Sample s;
    int k = 0;
    while (k < 5) {
      const Eigen::Vector3d p1 =
          Eigen::Vector3d(2 * u01(rng) - 1, 2 * u01(rng) - 1, 1) * (4 + 8 * u01(rng));
      const Eigen::Vector3d p2 = T_2_1 * p1;
      if (p2.z() < 1) continue;
      s.f1[k] = p1.normalized();
      s.f2[k] = p2.normalized();
      ++k;
    }
    s.E = (Hat(T_1_2.translation()) * T_1_2.rotation()).normalized();
    samples.push_back(s);
  }
  return samples;
}

bool Recovered(std::vector<Eigen::Matrix3d> Es, const Eigen::Matrix3d& truth) {
  for (Eigen::Matrix3d& E : Es) {
    E.normalize();
    if (std::min((E - truth).norm(), (E + truth).norm()) < 1e-6) return true;
  }
  return false;
}

std::vector<std::string> RunBench(bool quick) {
  const int n = quick ? 2000 : 20000;
  using Clock = std::chrono::steady_clock;
  const char* names[] = {"rsslam_nister_sturm", "opengv_stewenius", "opengv_nister"};
  std::vector<std::string> rows;
  std::cout << std::left << std::setw(9) << "motion" << std::setw(22) << "solver" << std::right
            << std::setw(8) << "samples" << std::setw(10) << "us_call" << std::setw(11)
            << "recovered" << std::setw(11) << "solutions" << "\n";
  for (const bool forward : {true, false}) {
    const std::vector<Sample> samples = MakeSamples(n, forward, forward ? 1 : 2);
    for (int solver = 0; solver < 3; ++solver) {
      int recovered = 0;
      size_t solutions = 0;
      double seconds = 0;
      std::vector<Eigen::Matrix3d> Es;
      for (const Sample& s : samples) {
        Es.clear();
        const auto t0 = Clock::now();
        if (solver == 0) {
          SolveFivePointNister(s.f1, s.f2, &Es);
        } else {
          // The adapter's set-up is part of an OpenGV call, as in the engine.
          const opengv::bearingVectors_t b1(s.f1, s.f1 + 5), b2(s.f2, s.f2 + 5);
          const opengv::relative_pose::CentralRelativeAdapter adapter(b1, b2);
          if (solver == 1) {
            for (const auto& Ec : opengv::relative_pose::fivept_stewenius(adapter))
              if (Ec.imag().norm() <= 1e-6 * Ec.real().norm()) Es.push_back(Ec.real());
          } else {
            for (const auto& E : opengv::relative_pose::fivept_nister(adapter)) Es.push_back(E);
          }
        }
        seconds += std::chrono::duration<double>(Clock::now() - t0).count();
        recovered += Recovered(Es, s.E);
        solutions += Es.size();
      }
      const double us = 1e6 * seconds / n, rate = double(recovered) / n,
                   per = double(solutions) / n;
      const char* motion = forward ? "forward" : "general";
      std::cout << std::left << std::setw(9) << motion << std::setw(22) << names[solver]
                << std::right << std::setw(8) << n << std::setw(10) << std::fixed
                << std::setprecision(2) << us << std::setw(11) << std::setprecision(4) << rate
                << std::setw(11) << std::setprecision(3) << per << "\n";
      std::ostringstream j;
      j << "{\"motion\": \"" << motion << "\", \"solver\": \"" << names[solver]
        << "\", \"samples\": " << n << ", \"us_per_call\": " << us
        << ", \"recovered\": " << rate << ", \"solutions_per_call\": " << per << "}";
      rows.push_back(j.str());
    }
  }
  return rows;
}

const bool kRegistered = RegisterBenchmark(
    {"five_point",
     "the 5-point minimal solvers alone (ours, OpenGV Stewenius and Nister): time and recovery",
     RunBench});

}  // namespace
}  // namespace rsslam::app
