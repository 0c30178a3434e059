// Feature-level simulator: exact noise-free projections, noise and outlier
// statistics, stereo / RGB-D point uncertainty, determinism and visibility.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"

namespace rsslam {
namespace {

Trajectory SmoothTruth(double duration = 25, uint64_t seed = 2) {
  TrajectoryOptions o;
  o.profile = TrajectoryProfile::kSmooth;
  o.duration_s = duration;
  o.seed = seed;
  return ContinuousTrajectory(o).Sample();
}

Eigen::Vector2d TrueUv(const FeatureSimulator& sim, size_t i, int64_t id) {
  return sim.options().camera.Project(sim.truth()[i].T_w_c.Inverse() * sim.points_w()[id]);
}

bool SameFrame(const FrameMeasurements& a, const FrameMeasurements& b) {
  if (a.features.size() != b.features.size() || a.timestamp != b.timestamp) return false;
  for (size_t k = 0; k < a.features.size(); ++k) {
    const Feature &f = a.features[k], &g = b.features[k];
    if (f.track_id != g.track_id || f.true_point_id != g.true_point_id || f.uv != g.uv) return false;
    if (f.HasStereo() != g.HasStereo() || (f.HasStereo() && f.u_right != g.u_right)) return false;
    if (f.HasDepth() != g.HasDepth() || (f.HasDepth() && f.depth != g.depth)) return false;
    if (f.p_c.has_value() != g.p_c.has_value() || (f.p_c && *f.p_c != *g.p_c)) return false;
  }
  return true;
}

TEST(FeatureSimulatorTest, NamesAndOptions) {
  for (PointLayout l : {PointLayout::kFrustum, PointLayout::kBox, PointLayout::kRoomWalls, PointLayout::kCorridor})
    EXPECT_EQ(PointLayoutFromString(ToString(l)), l);
  EXPECT_EQ(OutlierKindFromString(ToString(OutlierKind::kFreshTrack)), OutlierKind::kFreshTrack);
  EXPECT_THROW(PointLayoutFromString("sphere"), std::invalid_argument);
  std::string error;
  EXPECT_TRUE(FeatureSimOptions().IsValid(&error)) << error;
  FeatureSimOptions o;
  o.sensor = SensorKind::kStereo;
  o.baseline = -0.1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("baseline"), std::string::npos);
  o = FeatureSimOptions();
  o.outlier_ratio = 1.0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("outlier_ratio"), std::string::npos);
  EXPECT_THROW(FeatureSimulator(o, SmoothTruth(2)), std::invalid_argument);
  EXPECT_THROW(FeatureSimulator(FeatureSimOptions(), Trajectory{}), std::invalid_argument);
}

TEST(FeatureSimulatorTest, DeterministicAndIndependentOfCallOrder) {
  FeatureSimOptions o;
  o.sensor = SensorKind::kStereo;
  o.outlier_ratio = 0.2;
  o.seed = 17;
  const Trajectory truth = SmoothTruth(5);
  const FeatureSimulator a(o, truth), b(o, truth);
  std::vector<FrameMeasurements> forward;
  for (size_t i = 0; i < a.num_frames(); ++i) forward.push_back(a.Frame(i));
  for (size_t i = b.num_frames(); i-- > 0;) EXPECT_TRUE(SameFrame(forward[i], b.Frame(i))) << i;
  EXPECT_TRUE(a.points_w() == b.points_w());
  o.seed = 18;
  const FeatureSimulator c(o, truth);
  EXPECT_FALSE(SameFrame(forward[3], c.Frame(3)));
}

TEST(FeatureSimulatorTest, NoiseFreeProjectionsAreExact) {
  for (SensorKind sensor : {SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd}) {
    FeatureSimOptions o;
    o.sensor = sensor;
    o.pixel_sigma = 0;
    o.depth_noise.sigma_0 = o.depth_noise.k_quadratic = 0;
    const FeatureSimulator sim(o, SmoothTruth(5));
    size_t checked = 0;
    for (size_t i = 0; i < sim.num_frames(); i += 7) {
      const SE3 T_c_w = sim.truth()[i].T_w_c.Inverse();
      for (const Feature& f : sim.Frame(i).features) {
        ASSERT_GE(f.true_point_id, 0);
        ASSERT_EQ(f.track_id, f.true_point_id);
        const Eigen::Vector3d p_c = T_c_w * sim.points_w()[f.true_point_id];
        EXPECT_LT((f.uv - o.camera.Project(p_c)).norm(), 1e-9);
        EXPECT_LT((f.bearing - p_c.normalized()).norm(), 1e-9);
        if (sensor != SensorKind::kMono) {
          ASSERT_TRUE(f.p_c.has_value());
          EXPECT_LT((*f.p_c - p_c).norm(), 1e-9 * p_c.norm());
        }
        if (sensor == SensorKind::kRgbd) {
          EXPECT_NEAR(f.depth, p_c.z(), 1e-12);
        }
        if (sensor == SensorKind::kStereo) {
          EXPECT_NEAR(f.u_right, f.uv.x() - o.camera.fx * o.baseline / p_c.z(), 1e-9);
        }
        ++checked;
      }
    }
    EXPECT_GT(checked, 1000u) << ToString(sensor);
  }
}

TEST(FeatureSimulatorTest, PixelNoiseStdMatchesSigma) {
  FeatureSimOptions o;
  o.pixel_sigma = 1.5;
  const FeatureSimulator sim(o, SmoothTruth(10));
  double sum = 0, sum2 = 0;
  size_t n = 0;
  for (size_t i = 0; i < sim.num_frames(); ++i)
    for (const Feature& f : sim.Frame(i).features) {
      const Eigen::Vector2d e = f.uv - TrueUv(sim, i, f.true_point_id);
      sum += e.x() + e.y();
      sum2 += e.squaredNorm();
      n += 2;
    }
  ASSERT_GT(n, 20000u);
  EXPECT_NEAR(sum / n, 0.0, 0.05);
  // Features whose noisy pixel left the image are dropped, which trims the
  // tails a little; 2 % covers that and the sampling error.
  EXPECT_NEAR(std::sqrt(sum2 / n) / o.pixel_sigma, 1.0, 0.02);
}

TEST(FeatureSimulatorTest, OutlierFractionMatchesEpsilon) {
  for (OutlierKind kind : {OutlierKind::kMismatch, OutlierKind::kFreshTrack}) {
    FeatureSimOptions o;
    o.sensor = SensorKind::kRgbd;
    o.outlier_ratio = 0.3;
    o.outlier_kind = kind;
    const FeatureSimulator sim(o, SmoothTruth(10));
    size_t outliers = 0, total = 0;
    std::set<int64_t> fresh_ids;
    for (size_t i = 0; i < sim.num_frames(); ++i)
      for (const Feature& f : sim.Frame(i).features) {
        ++total;
        if (f.true_point_id >= 0) {
          EXPECT_EQ(f.track_id, f.true_point_id);
          continue;
        }
        ++outliers;
        EXPECT_TRUE(o.camera.InImage(f.uv));
        if (kind == OutlierKind::kMismatch) {
          EXPECT_LT(f.track_id, o.num_points);
          // A wrong pixel for a real landmark: far from its projection, mostly.
          EXPECT_GE(f.track_id, 0);
        } else {
          EXPECT_GE(f.track_id, o.num_points);
          EXPECT_TRUE(fresh_ids.insert(f.track_id).second) << "fresh id repeated";
        }
      }
    ASSERT_GT(total, 10000u);
    const double ratio = static_cast<double>(outliers) / total;
    EXPECT_NEAR(ratio, o.outlier_ratio, 0.015) << ToString(kind);
  }
}


// Near mismatches: the chosen fraction, moved 3-8 px off the true projection
// with the track kept; stereo keeps its disparity; every other feature is
// exactly what the simulator gives without them.
TEST(FeatureSimulatorTest, NearMismatchesAreShiftedFewPixelsAndLeaveTheRestAlone) {
  FeatureSimOptions o;
  o.sensor = SensorKind::kStereo;
  o.pixel_sigma = 0;
  const Trajectory truth = SmoothTruth(10);
  const FeatureSimulator clean(o, truth);
  o.near_outlier_ratio = 0.2;
  const FeatureSimulator near(o, truth);
  size_t moved = 0, total = 0;
  for (size_t i = 0; i < near.num_frames(); i += 5) {
    const FrameMeasurements a = clean.Frame(i), b = near.Frame(i);
    ASSERT_EQ(a.features.size(), b.features.size());
    for (size_t k = 0; k < a.features.size(); ++k) {
      const Feature &f = a.features[k], &g = b.features[k];
      ++total;
      EXPECT_EQ(f.track_id, g.track_id);
      if (g.true_point_id >= 0) {
        EXPECT_EQ(f.uv, g.uv);
        continue;
      }
      ++moved;
      const double shift = (g.uv - TrueUv(clean, i, g.track_id)).norm();
      EXPECT_GE(shift, o.near_outlier_min_px - 1e-9);
      EXPECT_LE(shift, o.near_outlier_max_px + 1e-9);
      if (f.HasStereo()) {
        EXPECT_NEAR(g.uv.x() - g.u_right, f.uv.x() - f.u_right, 1e-9);
      }
    }
  }
  ASSERT_GT(total, 2000u);
  EXPECT_NEAR(static_cast<double>(moved) / total, o.near_outlier_ratio, 0.03);
  o.near_outlier_max_px = 1.0;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("near_outlier"), std::string::npos);
}
// Stereo depth error grows as z^2 / (f b) (first order: dz = z^2 / (f b) dd);
// the covariance from the triangulation Jacobian is consistent (NEES ~ 3).
TEST(FeatureSimulatorTest, StereoPointErrorGrowsWithDepthSquared) {
  FeatureSimOptions o;
  o.sensor = SensorKind::kStereo;
  o.pixel_sigma = 0.3;
  o.max_features_per_frame = 0;
  o.max_depth = 16;
  const FeatureSimulator sim(o, SmoothTruth(10));
  // Depth bins [2, 3) and [8, 12): compare the rms z error, normalised by z^2.
  double e_near = 0, e_far = 0, z_near = 0, z_far = 0, nees = 0;
  size_t n_near = 0, n_far = 0, n_nees = 0;
  for (size_t i = 0; i < sim.num_frames(); i += 3) {
    const SE3 T_c_w = sim.truth()[i].T_w_c.Inverse();
    for (const Feature& f : sim.Frame(i).features) {
      if (!f.p_c) continue;
      const Eigen::Vector3d p_c = T_c_w * sim.points_w()[f.true_point_id];
      const Eigen::Vector3d e = *f.p_c - p_c;
      if (p_c.z() >= 2 && p_c.z() < 3) {
        e_near += e.z() * e.z();
        z_near += p_c.z() * p_c.z();
        ++n_near;
      } else if (p_c.z() >= 8 && p_c.z() < 12) {
        e_far += e.z() * e.z();
        z_far += p_c.z() * p_c.z();
        ++n_far;
      }
      if (p_c.z() < 8) {  // first-order covariance is good where disparity >> sigma
        nees += e.dot(f.cov_p_c.inverse() * e);
        ++n_nees;
      }
    }
  }
  ASSERT_GT(n_near, 300u);
  ASSERT_GT(n_far, 300u);
  const double rms_near = std::sqrt(e_near / n_near), rms_far = std::sqrt(e_far / n_far);
  // Growth exponent from the two bins (mean z^2 stands for z^2).
  const double exponent = 2 * std::log(rms_far / rms_near) / std::log(z_far / n_far / (z_near / n_near));
  EXPECT_NEAR(exponent, 2.0, 0.25) << "rms near " << rms_near << " far " << rms_far;
  // And the scale: sigma_z = z^2 sigma_d / (f b), sigma_d = sqrt(2) sigma.
  const double predicted_near = (z_near / n_near) * std::sqrt(2.0) * o.pixel_sigma / (o.camera.fx * o.baseline);
  EXPECT_NEAR(rms_near / predicted_near, 1.0, 0.1);
  EXPECT_NEAR(nees / n_nees, 3.0, 0.3);
}

TEST(FeatureSimulatorTest, RgbdDepthNoiseFollowsTheModel) {
  FeatureSimOptions o;
  o.sensor = SensorKind::kRgbd;
  o.max_depth = 8;
  o.max_features_per_frame = 0;
  const FeatureSimulator sim(o, SmoothTruth(10));
  double chi2 = 0;
  size_t n = 0;
  for (size_t i = 0; i < sim.num_frames(); i += 2) {
    const SE3 T_c_w = sim.truth()[i].T_w_c.Inverse();
    for (const Feature& f : sim.Frame(i).features) {
      if (!f.HasDepth()) continue;
      const double z = (T_c_w * sim.points_w()[f.true_point_id]).z();
      const double s = o.depth_noise.Sigma(z);
      chi2 += (f.depth - z) * (f.depth - z) / (s * s);
      ++n;
      ASSERT_TRUE(f.p_c.has_value());
      EXPECT_NEAR(f.p_c->z(), f.depth, 1e-12);
    }
  }
  ASSERT_GT(n, 5000u);
  EXPECT_NEAR(chi2 / n, 1.0, 0.05);
}

TEST(FeatureSimulatorTest, EnoughFeaturesEveryFrameAndTracksPersist) {
  const FeatureSimOptions o;  // defaults
  const FeatureSimulator sim(o, SmoothTruth(25));
  ASSERT_GE(sim.num_frames(), 500u);
  size_t fewest = 1u << 30;
  std::map<int64_t, int> track_length;
  for (size_t i = 0; i < sim.num_frames(); ++i) {
    const FrameMeasurements m = sim.Frame(i);
    EXPECT_LE(m.features.size(), static_cast<size_t>(o.max_features_per_frame));
    fewest = std::min(fewest, m.features.size());
    for (const Feature& f : m.features) ++track_length[f.track_id];
  }
  EXPECT_GE(fewest, 50u);
  std::vector<int> lengths;
  for (const auto& kv : track_length) lengths.push_back(kv.second);
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  EXPECT_GE(lengths[lengths.size() / 2], 10) << "median track length";
  RecordProperty("fewest_features", static_cast<int>(fewest));
}

TEST(FeatureSimulatorTest, EveryLayoutIsSeenFromItsTrajectory) {
  for (PointLayout layout : {PointLayout::kFrustum, PointLayout::kBox, PointLayout::kRoomWalls,
                             PointLayout::kCorridor}) {
    FeatureSimOptions o;
    o.layout = layout;
    o.num_points = 6000;
    if (layout == PointLayout::kBox) o.box_margin = 10;  // room to see ahead
    const FeatureSimulator sim(o, SmoothTruth(25));
    size_t fewest = 1u << 30;
    for (size_t i = 0; i < sim.num_frames(); i += 5) fewest = std::min(fewest, sim.Frame(i).features.size());
    EXPECT_GE(fewest, 20u) << ToString(layout);
  }
}

}  // namespace
}  // namespace rsslam
