#include "rsslam/proposals/five_point_solver.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>

#include "synthetic_pair.h"
#include "test_data.h"

namespace rsslam {
namespace {

using testing::MakeSyntheticPair;

// Distance between essential matrices up to sign (both of unit norm).
double EssentialDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return std::min((a - b).norm(), (a + b).norm());
}

// A random motion: translation in a random direction of length 0.2-1, and a
// rotation of up to `max_rot` rad about a random axis.
SE3 RandomMotion(std::mt19937_64* rng, double max_rot, bool forward) {
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u01(0, 1);
  Eigen::Vector3d axis(n01(*rng), n01(*rng), n01(*rng));
  Eigen::Vector3d t(n01(*rng), n01(*rng), n01(*rng));
  if (forward) t = Eigen::Vector3d(0.05 * n01(*rng), 0.02 * n01(*rng), 1.0);
  return SE3(ExpSO3(axis.normalized() * max_rot * u01(*rng)),
             t.normalized() * (0.2 + 0.8 * u01(*rng)));
}

struct Trial {
  int recovered = 0, trials = 0, solutions = 0;
  int loose = 0;  // solutions whose constraints hold to worse than 1e-10
  double worst_epipolar = 0, worst_trace = 0, worst_det = 0;
};

Trial RunTrials(int trials, double max_rot, bool forward, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Trial out;
  for (int k = 0; k < trials; ++k) {
    const SE3 T = RandomMotion(&rng, max_rot, forward);
    const auto pair = MakeSyntheticPair(T, 5, 0.0, 0.0, seed * 1000 + k);
    Eigen::Vector3d f1[5], f2[5];
    for (int i = 0; i < 5; ++i) {
      f1[i] = pair.f_1[i];
      f2[i] = pair.f_2[i];
    }
    std::vector<Eigen::Matrix3d> Es;
    const int n = SolveFivePointNister(f1, f2, &Es);
    EXPECT_EQ(n, static_cast<int>(Es.size()));
    const Eigen::Matrix3d truth = (Hat(T.translation()) * T.rotation()).normalized();
    double best = 1e9;
    for (const Eigen::Matrix3d& E : Es) {
      EXPECT_TRUE(E.allFinite());
      EXPECT_NEAR(E.norm(), 1.0, 1e-12);
      best = std::min(best, EssentialDistance(E, truth));
      for (int i = 0; i < 5; ++i)
        out.worst_epipolar = std::max(out.worst_epipolar, std::abs(f1[i].dot(E * f2[i])));
      const Eigen::Matrix3d EEt = E * E.transpose();
      out.worst_trace =
          std::max(out.worst_trace, (2 * EEt * E - EEt.trace() * E).cwiseAbs().maxCoeff());
      out.worst_det = std::max(out.worst_det, std::abs(E.determinant()));
      out.loose += std::max((2 * EEt * E - EEt.trace() * E).cwiseAbs().maxCoeff(),
                            std::abs(E.determinant())) > 1e-10;
    }
    out.recovered += best < 1e-6;
    out.solutions += n;
    ++out.trials;
  }
  return out;
}

// The solver's promise (1e-6), and machine precision for nearly all.
void ExpectEssential(const Trial& t) {
  EXPECT_LT(t.worst_epipolar, 1e-8);
  EXPECT_LT(t.worst_trace, 1e-6);
  EXPECT_LT(t.worst_det, 1e-6);
  EXPECT_LT(t.loose, 0.002 * t.solutions) << t.loose << " of " << t.solutions;
}

TEST(FivePointNister, RecoversTheTrueEssentialGeneralMotion) {
  const Trial t = RunTrials(2000, 0.5, /*forward=*/false, 1);
  // The true solution among the roots nearly always: the few misses are
  // samples whose elimination is ill-conditioned.
  EXPECT_GE(t.recovered, 0.995 * t.trials) << t.recovered << " of " << t.trials;
  ExpectEssential(t);
}

TEST(FivePointNister, RecoversTheTrueEssentialForwardMotion) {
  // The motion of a car: forward, a degree or two of rotation.
  const Trial t = RunTrials(2000, 0.04, /*forward=*/true, 2);
  EXPECT_GE(t.recovered, 0.995 * t.trials) << t.recovered << " of " << t.trials;
  ExpectEssential(t);
}

// Degenerate samples: the solver must return (no hang, no crash) and append
// only matrices that are finite and essential.
TEST(FivePointNister, DegenerateSamplesGiveNothingNonFinite) {
  const auto pair = MakeSyntheticPair(testing::TestMotion(), 5, 0.0, 0.0, 7);
  Eigen::Vector3d f1[5], f2[5];
  // The same correspondence five times: a 1-dimensional constraint set.
  for (int i = 0; i < 5; ++i) {
    f1[i] = pair.f_1[0];
    f2[i] = pair.f_2[0];
  }
  const auto expect_essential = [](const std::vector<Eigen::Matrix3d>& Es) {
    for (const auto& E : Es) {
      ASSERT_TRUE(E.allFinite());
      const Eigen::Matrix3d EEt = E * E.transpose();
      EXPECT_LE((2 * EEt * E - EEt.trace() * E).cwiseAbs().maxCoeff(), 1e-6);
      EXPECT_LE(std::abs(E.determinant()), 1e-6);
    }
  };
  std::vector<Eigen::Matrix3d> Es;
  SolveFivePointNister(f1, f2, &Es);
  expect_essential(Es);
  // No motion at all: every bearing pair identical, E = [t]x for any t.
  for (int i = 0; i < 5; ++i) f2[i] = f1[i] = pair.f_1[i];
  Es.clear();
  SolveFivePointNister(f1, f2, &Es);
  expect_essential(Es);
}

// `rsslam bench five_point --quick` runs and reports, for our solver, the
// recovery rate the tests above require.
TEST(FivePointNister, BenchReportsEverySolverAndOursRecovers) {
  const ::rsslam::testing::TempDir dir;
  const std::string json = (dir.path() / "rows.json").string();
  const std::string command = std::string(RSSLAM_CLI) + " bench five_point --quick --json '" +
                              json + "' > /dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream in(json);
  std::stringstream text;
  text << in.rdbuf();
  const std::string rows = text.str();
  const std::regex row("\\{\"motion\": \"(\\w+)\", \"solver\": \"(\\w+)\", \"samples\": (\\d+), "
                       "\"us_per_call\": ([0-9.e+-]+), \"recovered\": ([0-9.e+-]+)");
  int ours = 0, total = 0;
  for (auto it = std::sregex_iterator(rows.begin(), rows.end(), row); it != std::sregex_iterator();
       ++it) {
    ++total;
    EXPECT_GT(std::stod((*it)[4]), 0.0);
    if ((*it)[2] == "rsslam_nister_sturm") {
      ++ours;
      EXPECT_GE(std::stod((*it)[5]), 0.99) << (*it)[1];
    }
  }
  EXPECT_EQ(total, 6) << rows;
  EXPECT_EQ(ours, 2);
}

}  // namespace
}  // namespace rsslam
