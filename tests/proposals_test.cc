// Proposals by name (issue 5, items 4-6): one parameterised suite over every
// proposal name, checking what the filter relies on (finite samples, a
// log_q that is the density the samples come from, determinism given the
// rng), and unit tests of the monocular scale, the IMU prediction and the
// degenerate cases.
#include <gtest/gtest.h>

#include <random>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <optional>

#include "noisy_odometry_proposal.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/frontends/sim/imu_simulator.h"
#include "rsslam/frontends/sim/trajectory_profiles.h"
#include "rsslam/proposals/proposal_factory.h"

namespace rsslam {
namespace {

struct Scene {
  TrajectoryOptions traj;
  Trajectory truth;
  std::unique_ptr<FeatureSimulator> sim;
  std::unique_ptr<ImuSimulator> imu;
  SensorModel sensor;
  std::vector<FrameMeasurements> frames;
};

// The world's points from `points_seed` (0: seed + 100).
Scene MakeScene(SensorKind kind, TrajectoryProfile profile, int frames, uint64_t seed,
                double outlier_ratio = 0.0, double max_depth = 15.0, uint64_t points_seed = 0) {
  Scene s;
  s.traj.profile = profile;
  s.traj.rate_hz = 20.0;
  s.traj.duration_s = (frames - 1) / s.traj.rate_hz + 0.5;
  s.traj.speed = 1.5;
  s.traj.seed = seed;
  const ContinuousTrajectory curve(s.traj);
  s.truth = curve.Sample();
  s.truth.resize(frames);
  FeatureSimOptions fo;
  fo.sensor = kind;
  fo.num_points = 6000;
  fo.max_depth = max_depth;
  fo.max_features_per_frame = 150;
  fo.outlier_ratio = outlier_ratio;
  fo.seed = points_seed ? points_seed : seed + 100;
  s.sim = std::make_unique<FeatureSimulator>(fo, s.truth);
  ImuOptions io;
  io.seed = seed + 200;
  s.imu = std::make_unique<ImuSimulator>(io, curve);
  s.sensor.kind = kind;
  s.sensor.camera = fo.camera;
  s.sensor.baseline = fo.baseline;
  s.sensor.min_depth = fo.min_depth;
  s.sensor.max_depth = fo.max_depth;
  for (int i = 0; i < frames; ++i) {
    FrameMeasurements m = s.sim->Frame(i);
    if (i > 0) m.imu = s.imu->Between(s.truth[i - 1].timestamp, s.truth[i].timestamp);
    s.frames.push_back(std::move(m));
  }
  return s;
}

SensorKind SensorFor(ProposalType type) {
  return type == ProposalType::kRsMono5pt || type == ProposalType::kRsMono5ptSingle
             ? SensorKind::kMono
             : SensorKind::kStereo;
}

ProposalOptions TestOptions(const Scene& scene) {
  ProposalOptions o;
  o.imu.gravity_w = scene.imu->gravity_w();
  // The tests give a new proposal a filter warmed up by another, whose map
  // has its unit already: no monocular initialisation to wait for.
  o.ransac.init_min_parallax_sigmas = 0;
  return o;
}

// Runs FastSLAM with noisy odometry over frames [0, k) so that particles
// have maps and velocities, and returns it ready for frame k.
std::unique_ptr<FastSlam> WarmUp(const Scene& scene, int k) {
  FastSlamOptions fo;
  fo.num_particles = 8;
  fo.seed = 5;
  auto odometry = std::make_shared<testing::NoisyOdometryProposal>(scene.truth, 0.003, 0.001);
  auto slam = std::make_unique<FastSlam>(fo, scene.sensor, odometry);
  slam->Initialize(scene.truth[0].T_w_c);
  for (int i = 0; i < k; ++i) slam->Step(scene.frames[i]);
  return slam;
}

ProposalContext ContextFor(const Scene& scene, const FastSlam& slam, int k) {
  ProposalContext c;
  c.frame = &scene.frames[k];
  c.previous_frame = &scene.frames[k - 1];
  c.dt = scene.frames[k].timestamp - scene.frames[k - 1].timestamp;
  c.step = k;
  c.seed = 77;
  c.sensor = &scene.sensor;
  c.best_particle = &slam.particles()[slam.best_particle()];
  c.T_w_c_mean_previous = slam.MeanPose();
  return c;
}

bool SameBits(const SE3& a, const SE3& b) {
  return std::memcmp(a.rotation().data(), b.rotation().data(), 9 * sizeof(double)) == 0 &&
         std::memcmp(a.translation().data(), b.translation().data(), 3 * sizeof(double)) == 0;
}

TEST(ProposalNames, RoundTripAndUnknownNameListsTheKnownOnes) {
  EXPECT_EQ(AllProposalTypes().size(), 8u);
  for (ProposalType t : AllProposalTypes()) EXPECT_EQ(ProposalTypeFromString(ToString(t)), t);
  try {
    ProposalTypeFromString("rs_mono_4pt");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("rs_mono_4pt"), std::string::npos);
    for (ProposalType t : AllProposalTypes()) EXPECT_NE(what.find(ToString(t)), std::string::npos) << what;
  }
}

TEST(ProposalOptions, DefaultsAreValidAndBadValuesAreRejected) {
  ProposalOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.constant_velocity.sigma_accel_linear = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("sigma_accel_linear"), std::string::npos);
  EXPECT_THROW(CreateProposal(ProposalType::kConstantVelocity, o), std::invalid_argument);
  o = ProposalOptions();
  o.ransac.scale.initial_baseline = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("initial_baseline"), std::string::npos);
}

class EveryProposal : public ::testing::TestWithParam<ProposalType> {};

// The properties the filter relies on, for every proposal by name.
// Samples finite and deterministic, log_q their density, near the truth.
void CheckSamplesAndDensity(ProposalType type, bool map_update) {
  const int k = 12;
  const Scene scene = MakeScene(SensorFor(type), TrajectoryProfile::kSmooth, k + 1, 3);
  const auto slam = WarmUp(scene, k);
  ProposalOptions options = TestOptions(scene);
  options.ransac.map_update = map_update;
  const auto proposal = CreateProposal(type, options);
  EXPECT_EQ(proposal->name(), ToString(type));
  const ProposalContext context = ContextFor(scene, *slam, k);
  proposal->Prepare(context);
  EXPECT_EQ(proposal->stats().degeneracy, "") << "a well-conditioned frame";
  const ParticleView view{0, &slam->particles()[0]};

  // Deterministic given the rng.
  {
    CounterRng a(9, k, 0, RngStream::kProposal), b(9, k, 0, RngStream::kProposal);
    const PoseSample sa = proposal->Sample(view, a), sb = proposal->Sample(view, b);
    EXPECT_TRUE(SameBits(sa.T_w_c, sb.T_w_c));
    EXPECT_EQ(std::memcmp(&sa.log_q, &sb.log_q, sizeof(double)), 0);
  }
  // The filter's shared per-state work (PrepareParticle) gives the same draw
  // as Sample's own; the mixture proposals have it.
  {
    const std::shared_ptr<const ParticleDensity> density = proposal->PrepareParticle(view);
    const bool mixture_proposal = type != ProposalType::kConstantVelocity && type != ProposalType::kP3PMap &&
                                  type != ProposalType::kImu;
    EXPECT_EQ(density != nullptr, mixture_proposal) << ToString(type);
    const ParticleView shared{0, view.particle, density.get()};
    CounterRng a(9, k, 0, RngStream::kProposal), b(9, k, 0, RngStream::kProposal);
    const PoseSample sa = proposal->Sample(view, a), sb = proposal->Sample(shared, b);
    EXPECT_TRUE(SameBits(sa.T_w_c, sb.T_w_c)) << ToString(type);
    EXPECT_EQ(std::memcmp(&sa.log_q, &sb.log_q, sizeof(double)), 0) << ToString(type);
    ASSERT_EQ(sa.velocity.has_value(), sb.velocity.has_value());
    if (sa.velocity) {
      EXPECT_EQ(std::memcmp(sa.velocity->data(), sb.velocity->data(), 6 * sizeof(double)), 0);
    }
    ASSERT_EQ(sa.log_prior.has_value(), sb.log_prior.has_value());
    if (sa.log_prior) {
      EXPECT_EQ(std::memcmp(&*sa.log_prior, &*sb.log_prior, sizeof(double)), 0);
    }
  }

  // Samples, the tangent at their mean.
  const int n = type == ProposalType::kP3PMap ? 1500 : 4000;
  std::vector<PoseSample> samples;
  for (int j = 0; j < n; ++j) {
    CounterRng rng(11, k, static_cast<uint64_t>(j), RngStream::kTest);
    samples.push_back(proposal->Sample(view, rng));
    const PoseSample& s = samples.back();
    ASSERT_TRUE(s.T_w_c.rotation().allFinite() && s.T_w_c.translation().allFinite()) << j;
    ASSERT_TRUE(IsRotation(s.T_w_c.rotation(), 1e-6));
    ASSERT_TRUE(std::isfinite(s.log_q)) << j;
    if (s.log_prior) {
      ASSERT_TRUE(std::isfinite(*s.log_prior));
    }
  }
  std::vector<SE3> poses;
  for (const auto& s : samples) poses.push_back(s.T_w_c);
  const SE3 mean = AveragePoses(poses);
  std::vector<Vector6d> xi;
  Matrix6d C = Matrix6d::Zero();
  Vector6d m = Vector6d::Zero();
  for (const auto& p : poses) {
    xi.push_back((mean.Inverse() * p).Log());
    m += xi.back() / n;
  }
  for (const auto& x : xi) C += (x - m) * (x - m).transpose() / (n - 1);

  // log_q against an independent density: for any density g that q covers,
  // E_q[g(x) / q(x)] = integral of g = 1. g = N(m, C / 2) in the tangent at
  // the mean (g/q is then bounded for a near-Gaussian q: the estimator's
  // std is ~0.02 at n = 4000). A log_q off by any constant or with a wrong
  // covariance moves this mean away from 1.
  // For a mixture with separated components a single g would sit in the
  // gaps (g/q unbounded): there g is the mixture's own components with half
  // their covariance, evaluated here by a direct formula.
  struct GComponent {
    SE3 centre;
    Vector6d offset;
    Matrix6d inv;
    double log_norm;
  };
  std::vector<GComponent> g;
  auto add_g = [&](const SE3& centre, const Vector6d& offset, const Matrix6d& S, double w) {
    const Matrix6d G = 0.5 * S;
    ASSERT_EQ(Eigen::LLT<Matrix6d>(G).info(), Eigen::Success);
    g.push_back({centre, offset, G.inverse(), std::log(w) - 0.5 * std::log(G.determinant()) - 3.0 * std::log(2.0 * M_PI)});
  };
  std::optional<SE3GaussianMixture> mixture, hypotheses;
  if (const auto* mono = dynamic_cast<const RsMono5ptProposal*>(proposal.get())) {
    mixture = mono->Density(*view.particle);
    hypotheses = mono->HypothesisDensity(*view.particle);
  }
  if (const auto* stereo = dynamic_cast<const RsStereo3ptProposal*>(proposal.get())) {
    mixture = stereo->Density(*view.particle);
    hypotheses = stereo->HypothesisDensity(*view.particle);
  }
  if (map_update) {
    // What is sampled is the hypotheses' mixture narrowed by the map: its
    // heaviest component is at least twice as tight as the hypotheses'.
    ASSERT_TRUE(mixture && hypotheses && !mixture->empty()) << ToString(type);
    auto heaviest_trace = [](const SE3GaussianMixture& q) {
      size_t h = 0;
      for (size_t j = 1; j < q.size(); ++j)
        if (q.weight(j) > q.weight(h)) h = j;
      return q.covariance(h).trace();
    };
    EXPECT_LT(heaviest_trace(*mixture), 0.5 * heaviest_trace(*hypotheses)) << ToString(type);
  }
  if (mixture && mixture->size() > 1) {
    double wsum = 0;
    for (size_t c = 0; c < mixture->size(); ++c) wsum += mixture->weight(c);
    for (size_t c = 0; c < mixture->size(); ++c)
      add_g(mixture->mean(c), Vector6d::Zero(), mixture->covariance(c), mixture->weight(c) / wsum);
  } else {
    add_g(mean, m, C, 1.0);
  }
  double sum = 0;
  for (int j = 0; j < n; ++j) {
    double gj = 0;
    for (const GComponent& c : g) {
      const Vector6d d = (c.centre.Inverse() * poses[j]).Log() - c.offset;
      gj += std::exp(c.log_norm - 0.5 * d.dot(c.inv * d));
    }
    sum += gj / std::exp(samples[j].log_q);
  }
  const double integral = sum / n;
  EXPECT_NEAR(integral, 1.0, type == ProposalType::kP3PMap ? 0.15 : 0.1) << ToString(type);

  // Informative: the samples are near the true pose of frame k (the smooth
  // trajectory moves 7.5 cm and about a degree a frame).
  const SE3& truth = scene.truth[k].T_w_c;
  std::vector<double> et, er;
  for (const auto& p : poses) {
    et.push_back((p.translation() - truth.translation()).norm());
    er.push_back(RotationAngle(p.rotation().transpose() * truth.rotation()) * 180 / M_PI);
  }
  std::nth_element(et.begin(), et.begin() + n / 2, et.end());
  std::nth_element(er.begin(), er.begin() + n / 2, er.end());
  std::cout << ToString(type) << (map_update ? " (map_update)" : "") << ": integral of g " << integral
            << ", median error " << et[n / 2] << " m, " << er[n / 2] << " deg, hypotheses "
            << proposal->stats().num_hypotheses << ", mixture components "
            << (mixture ? mixture->size() : 1) << "\n";
  // The baseline is as wide as its acceleration noise (MonoSLAM's 6 rad/s^2:
  // 0.9 deg a frame per axis).
  const bool baseline = type == ProposalType::kConstantVelocity;
  EXPECT_LT(et[n / 2], baseline ? 0.05 : 0.03) << ToString(type);
  EXPECT_LT(er[n / 2], baseline ? 3.0 : 0.5) << ToString(type);
}

TEST_P(EveryProposal, SamplesFiniteDeterministicAndLogQIsTheirDensity) {
  CheckSamplesAndDensity(GetParam(), /*map_update=*/false);
}

INSTANTIATE_TEST_SUITE_P(ByName, EveryProposal, ::testing::ValuesIn(AllProposalTypes()),
                         [](const ::testing::TestParamInfo<ProposalType>& info) {
                           return std::string(ToString(info.param));
                         });

// The same with map_update: the hypotheses' mixture updated by the
// particle's landmarks is what is sampled (narrower than the hypotheses'),
// and log_q is its density.
class EveryRansacProposalWithMapUpdate : public ::testing::TestWithParam<ProposalType> {};

TEST_P(EveryRansacProposalWithMapUpdate, SamplesFiniteDeterministicAndLogQIsTheirDensity) {
  CheckSamplesAndDensity(GetParam(), /*map_update=*/true);
}

INSTANTIATE_TEST_SUITE_P(ByName, EveryRansacProposalWithMapUpdate,
                         ::testing::Values(ProposalType::kRsMono5pt, ProposalType::kRsMono5ptSingle,
                                           ProposalType::kRsStereo3pt, ProposalType::kRsStereo3ptSingle),
                         [](const ::testing::TestParamInfo<ProposalType>& info) {
                           return std::string(ToString(info.param));
                         });

// Mixture density: a sum of the components' Gaussians, checked against a
// direct evaluation.
TEST(SE3GaussianMixture, DensityIsTheWeightedSumOfComponents) {
  SE3GaussianMixture q;
  Matrix6d A = Matrix6d::Identity() * 1e-4;
  A(0, 1) = A(1, 0) = 5e-5;
  const SE3 T1 = SE3::Exp((Vector6d() << 0.1, 0, 0, 0, 0.01, 0).finished());
  const SE3 T2 = SE3::Exp((Vector6d() << 0.11, 0.01, 0, 0, 0.012, 0).finished());
  q.Add(T1, A, 3.0);
  q.Add(T2, 2.0 * A, 1.0);
  const SE3 T = SE3::Exp((Vector6d() << 0.105, 0.004, 0.002, 0.001, 0.011, -0.001).finished());
  auto gauss = [](const Vector6d& e, const Matrix6d& S) {
    return std::exp(-0.5 * e.dot(S.inverse() * e)) / std::sqrt(std::pow(2 * M_PI, 6) * S.determinant());
  };
  const double expected = 0.75 * gauss((T1.Inverse() * T).Log(), A) + 0.25 * gauss((T2.Inverse() * T).Log(), 2.0 * A);
  EXPECT_NEAR(q.LogDensity(T), std::log(expected), 1e-9);
}

// The rays of every feature tracked from frame 0 to frame 1 of `scene`,
// with the true rotation and translation direction.
ScaleRays TrueMotionScaleRays(const Scene& scene, SE3* T_1_2) {
  const FrameMeasurements &a = scene.frames[0], &b = scene.frames[1];
  *T_1_2 = scene.truth[0].T_w_c.Inverse() * scene.truth[1].T_w_c;
  std::vector<Eigen::Vector3d> f1, f2;
  std::vector<int64_t> ids;
  for (const Feature& fb : b.features)
    for (const Feature& fa : a.features)
      if (fa.track_id == fb.track_id) {
        f1.push_back(fa.bearing);
        f2.push_back(fb.bearing);
        ids.push_back(fb.track_id);
      }
  std::vector<int> all(f1.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  ScaleRays rays = MakeScaleRays(f1, ids);
  AddScaleHypothesis(&rays, f2, T_1_2->rotation(), T_1_2->translation().normalized(), all);
  return rays;
}

// A particle at frame 0's true pose whose map holds the true points of `rays`.
Particle ParticleWithTrueMap(const Scene& scene, const ScaleRays& rays) {
  Particle p;
  p.T_w_c = scene.truth[0].T_w_c;
  for (int64_t id : rays.landmark_ids) {
    Landmark l;
    l.x = scene.sim->points_w()[id];
    l.P = Eigen::Matrix3d::Identity() * 1e-4;
    p.map.Set(id, l);
  }
  return p;
}

// The scale of the single hypothesis in `rays`.
ScaleEstimate EstimateParticleScale(const Particle& p, const ScaleRays& rays, double dt,
                                    const MonocularScaleOptions& o) {
  const std::vector<ScaleEstimate> e = EstimateParticleScales(p, rays, dt, o);
  EXPECT_EQ(e.size(), 1u);
  return e.front();
}

// Monocular scale: a particle whose map holds the true points resolves |t|
// of the true motion; without map depths it falls back to its speed, then
// to the first baseline.
TEST(MonocularScale, MapRatioGivesTheTrueBaseline) {
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, 2, 4);
  SE3 T_1_2;
  const ScaleRays depths = TrueMotionScaleRays(scene, &T_1_2);
  ASSERT_GT(depths.landmark_ids.size(), 10u);
  const Particle p = ParticleWithTrueMap(scene, depths);
  MonocularScaleOptions o;
  o.sigma_angle = 1.0 / scene.sensor.camera.fx;
  const ScaleEstimate e = EstimateParticleScale(p, depths, 0.05, o);
  EXPECT_EQ(e.source, ScaleSource::kMap);
  const double truth = T_1_2.translation().norm();
  std::cout << "scale " << e.scale << " +- " << e.sigma << " from " << e.num_points << " points, true " << truth << "\n";
  EXPECT_NEAR(e.scale, truth, 0.05 * truth);
  EXPECT_NEAR(e.scale, truth, 4 * e.sigma) << "sigma consistent with the error";
  EXPECT_GT(e.sigma, 0);

  Particle empty;
  empty.velocity << 1.0, 0, 0, 0, 0, 0;
  EXPECT_EQ(EstimateParticleScale(empty, depths, 0.05, o).source, ScaleSource::kVelocity);
  EXPECT_NEAR(EstimateParticleScale(empty, depths, 0.05, o).scale, 0.05, 1e-12);
  empty.velocity.setZero();
  EXPECT_EQ(EstimateParticleScale(empty, depths, 0.05, o).source, ScaleSource::kInitialBaseline);
  EXPECT_EQ(EstimateParticleScale(empty, depths, 0.05, o).scale, o.initial_baseline);
}

// A mixture may hold a hypothesis that is not a noise variant of the best
// one (on KITTI's forward motion: a sideways translation with 10 deg of
// yaw). Each hypothesis is scaled by its own triangulation, so the true one
// keeps the true scale when a wrong one ranks first, and the wrong one gets
// the scale its own rays give (here a direction 20 deg off).
TEST(MonocularScale, EachHypothesisIsScaledByItsOwnTriangulation) {
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, 2, 4);
  SE3 T_1_2;
  const ScaleRays truth_rays = TrueMotionScaleRays(scene, &T_1_2);
  const size_t n = truth_rays.landmark_ids.size();
  ASSERT_GT(n, 10u);
  // f_2 back from the true hypothesis's rays.
  std::vector<Eigen::Vector3d> f2;
  for (const Eigen::Vector3d& b : truth_rays.hypotheses[0].rays_2) f2.push_back(T_1_2.rotation().transpose() * b);
  std::vector<int> all(n);
  for (size_t i = 0; i < n; ++i) all[i] = static_cast<int>(i);
  ScaleRays rays = MakeScaleRays(truth_rays.bearings_1, truth_rays.landmark_ids);
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(20.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d t_wrong = tilt * T_1_2.translation().normalized();
  AddScaleHypothesis(&rays, f2, T_1_2.rotation(), t_wrong, all);  // wrong, first
  AddScaleHypothesis(&rays, f2, T_1_2.rotation(), T_1_2.translation().normalized(), all);
  const Particle p = ParticleWithTrueMap(scene, rays);
  MonocularScaleOptions o;
  o.sigma_angle = 1.0 / scene.sensor.camera.fx;
  const std::vector<ScaleEstimate> e = EstimateParticleScales(p, rays, 0.05, o);
  ASSERT_EQ(e.size(), 2u);
  const double truth = T_1_2.translation().norm();
  std::cout << "wrong hypothesis " << e[0].scale << " (" << ToString(e[0].source) << "), true one "
            << e[1].scale << ", truth " << truth << "\n";
  EXPECT_EQ(e[1].source, ScaleSource::kMap);
  EXPECT_NEAR(e[1].scale, truth, 0.05 * truth);
  EXPECT_NEAR(e[1].scale, EstimateParticleScale(p, truth_rays, 0.05, o).scale, 1e-12);
  EXPECT_EQ(e[0].source, ScaleSource::kMap) << "the wrong hypothesis's own triangulation";
  EXPECT_GT(std::abs(e[0].scale - truth), 0.05 * truth);
}

// Map depths with a symmetric relative error (15%, as the map says): the
// weighted median of the per-point scales stays near the one the exact map
// gives (which carries the bearing noise's own 1%). Weighting each point by
// its own s_i (the depth term relative_sigma^2 s_i^2 of var(s_i)) favoured
// the small ones: 4.5% below the exact map's. With the depth term at a first
// estimate, 1.6% below under least squares' weights 1 / var(s_i), and 0.3%
// under the weighted median's own, 1 / sigma_i: the angular term still grows
// with each point's own distance. Evaluating that term at the first estimate
// too overshoots (+3.3%, measured with 1 / var), so it stays.
TEST(MonocularScale, DepthNoiseInTheMapDoesNotBiasTheScaleLow) {
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, 2, 4);
  SE3 T_1_2;
  const ScaleRays rays = TrueMotionScaleRays(scene, &T_1_2);
  ASSERT_GT(rays.landmark_ids.size(), 30u);
  MonocularScaleOptions o;
  o.sigma_angle = 1.0 / scene.sensor.camera.fx;
  const double relative_sigma = 0.15, truth = T_1_2.translation().norm();
  const Eigen::Vector3d centre = scene.truth[0].T_w_c.translation();
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  // A particle whose map puts every point at `noise` times its depth error
  // from the truth and claims relative_sigma there; its scale over the truth.
  auto scale_ratio = [&](auto noise) {
    Particle p;
    p.T_w_c = scene.truth[0].T_w_c;
    for (int64_t id : rays.landmark_ids) {
      const Eigen::Vector3d ray = scene.sim->points_w()[id] - centre;
      Landmark l;
      l.x = centre + ray * (1.0 + relative_sigma * noise());
      l.P = Eigen::Matrix3d::Identity() * std::pow(relative_sigma * (l.x - centre).norm(), 2);
      p.map.Set(id, l);
    }
    const ScaleEstimate e = EstimateParticleScale(p, rays, 0.05, o);
    EXPECT_EQ(e.source, ScaleSource::kMap);
    return e.scale / truth;
  };
  const double exact = scale_ratio([] { return 0.0; });
  double sum_ratio = 0;
  const int draws = 200;
  for (int d = 0; d < draws; ++d) sum_ratio += scale_ratio([&] { return n01(rng); });
  const double mean_ratio = sum_ratio / draws;
  std::cout << "scale / truth: exact map " << exact << ", mean over " << draws
            << " noisy maps " << mean_ratio << "\n";
  EXPECT_NEAR(exact, 1.0, 0.03);
  EXPECT_NEAR(mean_ratio / exact, 1.0, 0.025);
}

// Map points far too near (features on a moving car, bad triangulations)
// weigh more the nearer the map puts them. With least squares' weights,
// 1 / var(s_i), one such point alone decided the weighted median; with
// 1 / sigma_i it takes several, and with the weights bounded at
// max_weight_ratio times the median point's the others keep the true scale.
TEST(MonocularScale, MapPointsFarTooNearDoNotDecideTheScale) {
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, 2, 4);
  SE3 T_1_2;
  const ScaleRays rays = TrueMotionScaleRays(scene, &T_1_2);
  ASSERT_GT(rays.landmark_ids.size(), 30u);
  // The points with the longest levers |b x t| (the largest weights for
  // their distance), moved to 2% of their distance along their rays.
  const Eigen::Vector3d centre = scene.truth[0].T_w_c.translation();
  const Eigen::Vector3d t = T_1_2.translation().normalized();
  std::vector<size_t> by_lever(rays.landmark_ids.size());
  for (size_t k = 0; k < by_lever.size(); ++k) by_lever[k] = k;
  std::sort(by_lever.begin(), by_lever.end(), [&](size_t a, size_t b) {
    return rays.hypotheses[0].rays_2[a].cross(t).norm() > rays.hypotheses[0].rays_2[b].cross(t).norm();
  });
  MonocularScaleOptions o;
  o.sigma_angle = 1.0 / scene.sensor.camera.fx;
  MonocularScaleOptions unbounded_options = o;
  unbounded_options.max_weight_ratio = 1e300;
  const double truth = T_1_2.translation().norm();
  auto ratios = [&](int num_near) {
    Particle p = ParticleWithTrueMap(scene, rays);
    for (int j = 0; j < num_near; ++j) {
      const int64_t id = rays.landmark_ids[by_lever[j]];
      Landmark near = *ParticleLandmarks(p).Find(id);
      near.x = centre + 0.02 * (near.x - centre);
      near.P = Eigen::Matrix3d::Identity() * 1e-8;
      p.map.Set(id, near);
    }
    return std::make_pair(EstimateParticleScale(p, rays, 0.05, o).scale / truth,
                          EstimateParticleScale(p, rays, 0.05, unbounded_options).scale / truth);
  };
  // Measured: unbounded, 2 such points of 147 already give 0.02 of the
  // truth; bounded, 4 give 0.91, 6 give 0.63 and 8 take over (0.03).
  const auto [bounded, unbounded] = ratios(3);
  std::cout << "scale / truth with 3 points at 2% of their distance: bounded " << bounded
            << ", unbounded " << unbounded << "\n";
  EXPECT_NEAR(bounded, 1.0, 0.1);
  EXPECT_LT(unbounded, 0.5) << "the near points decide without the bound";
  std::string error;
  o.max_weight_ratio = 0.5;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_weight_ratio"), std::string::npos) << error;
}

// The mono proposal composes the relative pose with the particle's pose and
// its own scale: a particle at the true pose with the true map samples
// around the true pose of the next frame.
TEST(RsMono5pt, ParticleWithTrueMapSamplesAroundTheTruePose) {
  const int k = 5;
  // Points near enough (<= 5 m) for parallax well above the noise at 7.5 cm a frame.
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, k + 1, 6, 0.0, 5.0);
  Particle p;
  p.T_w_c = scene.truth[k - 1].T_w_c;
  for (const Feature& f : scene.frames[k - 1].features) {
    if (f.true_point_id < 0) continue;
    Landmark l;
    l.x = scene.sim->points_w()[f.true_point_id];
    l.P = Eigen::Matrix3d::Identity() * 1e-4;
    p.map.Set(f.track_id, l);
  }
  FastSlam dummy(FastSlamOptions(), scene.sensor, std::make_shared<ConstantVelocityProposal>(ConstantVelocityOptions()));
  ProposalContext c = ContextFor(scene, dummy, k);
  c.best_particle = &p;
  RsMono5ptProposal proposal(RansacProposalOptions{});
  proposal.Prepare(c);
  ScaleEstimate scale;
  const SE3GaussianMixture q = proposal.Density(p, &scale);
  EXPECT_EQ(scale.source, ScaleSource::kMap);
  const SE3& truth = scene.truth[k].T_w_c;
  const double step = (truth.translation() - p.T_w_c.translation()).norm();
  EXPECT_LT((q.mean(0).translation() - truth.translation()).norm(), 0.1 * step);
  EXPECT_LT(RotationAngle(q.mean(0).rotation().transpose() * truth.rotation()), 0.002);
}

// Degeneracy, monocular (item 6): standstill and pure rotation are detected
// and give rotation-only hypotheses, a standstill with no translation and a
// zero velocity, a pure rotation with the velocity's translation; too few
// matches the widened constant-velocity prediction.
TEST(RsMono5pt, DegenerateMotionIsDetectedAndSampledSafely) {
  struct Case {
    TrajectoryProfile profile;
    ProposalDegeneracy expected;
  };
  for (const Case& c : {Case{TrajectoryProfile::kStatic, ProposalDegeneracy::kStandstill},
                        Case{TrajectoryProfile::kPureRotation, ProposalDegeneracy::kPureRotation}}) {
    const int k = 10;
    const Scene scene = MakeScene(SensorKind::kMono, c.profile, k + 1, 8);
    const auto slam = WarmUp(scene, k);
    RsMono5ptProposal proposal(RansacProposalOptions{});
    proposal.Prepare(ContextFor(scene, *slam, k));
    EXPECT_EQ(proposal.report().degeneracy, c.expected) << ToString(c.profile);
    EXPECT_EQ(proposal.stats().degeneracy, ToString(c.expected));
    const Particle& p = slam->particles()[0];
    const SE3GaussianMixture q = proposal.Density(p);
    const double dt = scene.frames[k].timestamp - scene.frames[k - 1].timestamp;
    std::cout << ToString(c.profile) << ": " << proposal.report().ransac.degeneracy_reason
              << "; true step " << (scene.truth[k].T_w_c.translation() - scene.truth[k - 1].T_w_c.translation()).norm()
              << " m, " << RotationAngle(scene.truth[k - 1].T_w_c.rotation().transpose() * scene.truth[k].T_w_c.rotation()) * 180 / M_PI
              << " deg\n";
    // A standstill does not move and stops the particle; a pure rotation
    // moves as the motion model says.
    const bool standstill = c.expected == ProposalDegeneracy::kStandstill;
    const Eigen::Vector3d t_expected =
        standstill ? p.T_w_c.translation() : PredictConstantVelocity(p, dt).translation();
    for (size_t h = 0; h < q.size(); ++h)
      EXPECT_LT((q.mean(h).translation() - t_expected).norm(), 1e-9) << ToString(c.profile);
    CounterRng rng(1, 2, 3, RngStream::kTest);
    const PoseSample sample = proposal.Sample(ParticleView{0, &p}, rng);
    // Neither scene has ever translated, so the map has no unit yet
    // (init_min_parallax_sigmas): a rotation's velocity keeps no translation.
    EXPECT_FALSE(proposal.initialised());
    ASSERT_TRUE(sample.velocity.has_value()) << ToString(c.profile);
    EXPECT_EQ(Eigen::Vector3d(sample.velocity->head<3>()), Eigen::Vector3d::Zero());
    if (standstill) {
      EXPECT_EQ(*sample.velocity, Vector6d::Zero());
    } else {
      EXPECT_GT(sample.velocity->tail<3>().norm(), 0.0);
    }
    // The rotation is still measured.
    const SE3 R_true = scene.truth[k - 1].T_w_c.Inverse() * scene.truth[k].T_w_c;
    const SE3 R_est = p.T_w_c.Inverse() * q.mean(0);
    EXPECT_LT(RotationAngle(R_true.rotation().transpose() * R_est.rotation()) * 180 / M_PI, 0.1);
  }
  // Too few matches: three features.
  const int k = 4;
  Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, k + 1, 9);
  const auto slam = WarmUp(scene, k);
  scene.frames[k].features.resize(3);
  RsMono5ptProposal proposal(RansacProposalOptions{});
  proposal.Prepare(ContextFor(scene, *slam, k));
  EXPECT_EQ(proposal.report().degeneracy, ProposalDegeneracy::kTooFewMatches);
  EXPECT_EQ(proposal.stats().degeneracy, "too_few_matches");
  const Particle& p = slam->particles()[0];
  const SE3GaussianMixture q = proposal.Density(p);
  ASSERT_EQ(q.size(), 1u);
  const double dt = scene.frames[k].timestamp - scene.frames[k - 1].timestamp;
  const Matrix6d cv = ConstantVelocityCovariance(RansacProposalOptions().fallback, dt);
  EXPECT_NEAR(q.covariance(0).trace(), 16.0 * cv.trace(), 1e-9 * cv.trace()) << "4x wider";
  EXPECT_TRUE(SameBits(q.mean(0), PredictConstantVelocity(p, dt)));
}

// The erratic trajectory's start: 7.5 cm a frame sideways among points 2-15 m
// away at 1 px, 10% mismatches (`rsslam bench proposals`' seed 7). The
// proposal's rotation-only fit absorbs most of the flow and its parallax
// reads as noise; GRIC (pure_rotation_gric) sees that the translation
// explains the points better: 7 of frames 1-16 are rotation-only with it, 13
// without. With the initialisation's hold off (init_min_parallax_sigmas 0,
// so the rule alone decides which frames move), FastSLAM's path over the 16
// frames is 12.7 degrees off without GRIC (170 when a standstill still moved
// by the particle's velocity) and 1.8 with it, at 0.12 and 0.27 of the true
// length (the first baseline, 5 cm, is 2/3 of the true step). With the
// defaults, GRIC's path is 3.8 degrees off.
TEST(RsMono5pt, SlowSidewaysStartIsNotAStandstill) {
  const int frames = 17;
  // The bench's 150 frames: the trajectory's knots follow its duration.
  const Scene scene =
      MakeScene(SensorKind::kMono, TrajectoryProfile::kErratic, 150, 7, 0.1, 15.0, 1007);
  const auto warm = WarmUp(scene, 1);
  struct Outcome {
    int degenerate = 0;              // standstill or pure rotation, frames 1-16
    double direction_error_deg = 0;  // of the displacement over frames 0-16
    double length_ratio = 0;         // its length over the true one
  };
  auto run = [&](bool gric, bool hold) {
    ProposalOptions po = TestOptions(scene);
    po.ransac.pure_rotation_gric = gric;
    po.ransac.init_min_parallax_sigmas = hold ? RansacProposalOptions().init_min_parallax_sigmas : 0.0;
    Outcome out;
    RsMono5ptProposal labels(po.ransac);
    for (int k = 1; k < frames; ++k) {
      labels.Prepare(ContextFor(scene, *warm, k));
      const ProposalDegeneracy d = labels.report().degeneracy;
      out.degenerate += d == ProposalDegeneracy::kStandstill || d == ProposalDegeneracy::kPureRotation;
    }
    FastSlamOptions fo;
    fo.num_particles = 50;
    fo.seed = 7;
    FastSlam slam(fo, scene.sensor, std::shared_ptr<Proposal>(CreateProposal(ProposalType::kRsMono5pt, po)));
    slam.Initialize(scene.truth[0].T_w_c);
    SE3 last;
    for (int k = 0; k < frames; ++k) last = slam.Step(scene.frames[k]).T_w_c_mean;
    const Eigen::Vector3d est = last.translation() - scene.truth[0].T_w_c.translation();
    const Eigen::Vector3d truth = scene.truth[frames - 1].T_w_c.translation() - scene.truth[0].T_w_c.translation();
    out.direction_error_deg = std::acos(std::clamp(est.normalized().dot(truth.normalized()), -1.0, 1.0)) * 180 / M_PI;
    out.length_ratio = est.norm() / truth.norm();
    return out;
  };
  const Outcome with_gric = run(true, false), without = run(false, false), defaults = run(true, true);
  std::cout << "frames 1-" << frames - 1 << " rotation-only: " << with_gric.degenerate
            << " with GRIC, " << without.degenerate << " without; no hold, direction of the path: "
            << with_gric.direction_error_deg << " and " << without.direction_error_deg
            << " deg off, length " << with_gric.length_ratio << " and " << without.length_ratio
            << " of the true one; defaults " << defaults.direction_error_deg << " deg, "
            << defaults.length_ratio << "\n";
  EXPECT_GE(without.degenerate, 10) << "the scene no longer tests the rule";
  EXPECT_LE(with_gric.degenerate, without.degenerate - 3);
  EXPECT_GT(without.direction_error_deg, with_gric.direction_error_deg + 5);
  EXPECT_GT(with_gric.length_ratio, 2 * without.length_ratio);
  EXPECT_LT(with_gric.direction_error_deg, 10.0);
  EXPECT_LT(defaults.direction_error_deg, 10.0);
}

TEST(RsStereo3pt, TooFewMatchesFallsBackToTheWidenedMotionModel) {
  const int k = 4;
  Scene scene = MakeScene(SensorKind::kStereo, TrajectoryProfile::kSmooth, k + 1, 10);
  const auto slam = WarmUp(scene, k);
  scene.frames[k].features.resize(2);
  RsStereo3ptProposal proposal(RansacProposalOptions{});
  proposal.Prepare(ContextFor(scene, *slam, k));
  EXPECT_EQ(proposal.stats().degeneracy, "too_few_matches");
  CounterRng rng(1, 2, 3, RngStream::kTest);
  const PoseSample s = proposal.Sample(ParticleView{0, &slam->particles()[0]}, rng);
  EXPECT_TRUE(std::isfinite(s.log_q));
}

// stereo_two_view: the mixture's hypotheses are the two-view maximum
// likelihood (stereo_two_view.h) started from the 3-point refinement, on the
// same inliers, with its covariance; off, the 3-point refinement's.
TEST(RsStereo3pt, TheHypothesesAreTheTwoViewRefinementOfTheRansacs) {
  const int k = 6;
  const Scene scene = MakeScene(SensorKind::kStereo, TrajectoryProfile::kSmooth, k + 1, 11, 0.2);
  const auto slam = WarmUp(scene, k);
  RansacProposalOptions off;
  off.stereo_two_view = false;
  RsStereo3ptProposal forward(off), two_view{RansacProposalOptions{}};
  forward.Prepare(ContextFor(scene, *slam, k));
  two_view.Prepare(ContextFor(scene, *slam, k));
  ASSERT_GE(two_view.report().hypotheses_used, 1);
  ASSERT_EQ(forward.hypotheses().hypotheses.size(), two_view.hypotheses().hypotheses.size());

  // The correspondences as the proposal gathers them: tracks in both frames.
  const FrameMeasurements &f1 = scene.frames[k - 1], &f2 = scene.frames[k];
  std::map<int64_t, const Feature*> previous;
  for (const Feature& f : f1.features)
    if (f.p_c && f.HasStereo()) previous[f.track_id] = &f;
  std::vector<Eigen::Vector3d> z1, z2, p1;
  for (const Feature& f : f2.features) {
    if (!f.p_c || !f.HasStereo() || !previous.count(f.track_id)) continue;
    const Feature& a = *previous[f.track_id];
    z1.emplace_back(a.uv.x(), a.u_right, a.uv.y());
    z2.emplace_back(f.uv.x(), f.u_right, f.uv.y());
    p1.push_back(*a.p_c);
  }
  const StereoRig rig{scene.sensor.camera, scene.sensor.baseline};
  const SE3 truth = scene.truth[k - 1].T_w_c.Inverse() * scene.truth[k].T_w_c;
  for (int h = 0; h < two_view.report().hypotheses_used; ++h) {
    const auto& a = forward.hypotheses().hypotheses[h];
    const auto& b = two_view.hypotheses().hypotheses[h];
    ASSERT_EQ(a.inliers, b.inliers);
    SE3 T = a.model;
    Matrix6d cov;
    ASSERT_TRUE(RefineStereoTwoView(z1, z2, p1, a.inliers, rig,
                                    StereoMeasurementCovariance(f2.pixel_sigma, f2.disparity_sigma),
                                    f2.pixel_sigma, StereoTwoViewOptions(), &T, &cov)
                    .success);
    EXPECT_TRUE(SameBits(b.model, T)) << "hypothesis " << h;
    EXPECT_EQ((b.covariance - cov).norm(), 0.0);
    if (h == 0)
      std::cout << "best hypothesis' error against the true motion: 3-point refinement "
                << 1000 * (a.model.translation() - truth.translation()).norm() << " mm, two-view "
                << 1000 * (b.model.translation() - truth.translation()).norm() << " mm\n";
  }
}

// IMU prediction (UAV seed paper eq. 4): with noise-free samples and the
// particle at the true pose and velocity, the prediction is the true pose.
TEST(ImuProposal, NoiseFreeImuPredictsTheTruePose) {
  TrajectoryOptions t;
  t.profile = TrajectoryProfile::kSmooth;
  t.duration_s = 2.0;
  t.seed = 12;
  const ContinuousTrajectory curve(t);
  ImuOptions io;
  io.gyro_noise_density = io.accel_noise_density = 0;
  io.gyro_bias_random_walk = io.accel_bias_random_walk = 0;
  io.T_b_c = SE3(ExpSO3(Eigen::Vector3d(0.1, -0.2, 0.05)), Eigen::Vector3d(0.05, 0.02, -0.01));
  const ImuSimulator imu(io, curve);
  const double dt = 0.05, t0 = 1.0;
  FrameMeasurements prev, cur;
  prev.timestamp = t0;
  cur.timestamp = t0 + dt;
  prev.imu = imu.Between(t0 - dt, t0);
  cur.imu = imu.Between(t0, t0 + dt);
  Particle p;
  p.T_w_c = curve.Pose(t0);
  p.velocity = (curve.Pose(t0 - dt).Inverse() * curve.Pose(t0)).Log() / dt;
  ImuProposalOptions o;
  o.gravity_w = imu.gravity_w();
  o.T_b_c = io.T_b_c;
  ImuProposal proposal(o);
  SensorModel sensor;
  ProposalContext c;
  c.frame = &cur;
  c.previous_frame = &prev;
  c.dt = dt;
  c.sensor = &sensor;
  proposal.Prepare(c);
  EXPECT_EQ(proposal.stats().degeneracy, "");
  const SE3GaussianMixture q = proposal.Density(p);
  const SE3 truth = curve.Pose(t0 + dt);
  const double motion = (truth.translation() - p.T_w_c.translation()).norm();
  std::cout << "imu prediction error " << (q.mean(0).translation() - truth.translation()).norm()
            << " m over a " << motion << " m step\n";
  EXPECT_LT((q.mean(0).translation() - truth.translation()).norm(), 0.02 * motion);
  EXPECT_LT(RotationAngle(q.mean(0).rotation().transpose() * truth.rotation()), 1e-4);
  // The constant-velocity prediction is worse (the trajectory accelerates).
  const SE3 cv = PredictConstantVelocity(p, dt);
  EXPECT_LT((q.mean(0).translation() - truth.translation()).norm(),
            (cv.translation() - truth.translation()).norm());

  cur.imu.clear();
  proposal.Prepare(c);
  EXPECT_EQ(proposal.stats().degeneracy, "no_imu");
  EXPECT_TRUE(SameBits(proposal.Density(p).mean(0), cv));
}

// Frame k of a smooth stereo scene, with FastSLAM warmed up on the frames
// before it (particle 0 has a map). Not copyable: the context points into it.
struct WarmedUpFrame {
  static constexpr int k = 6;
  Scene scene = MakeScene(SensorKind::kStereo, TrajectoryProfile::kSmooth, k + 1, 12);
  std::unique_ptr<FastSlam> slam = WarmUp(scene, k);
  ProposalContext context = ContextFor(scene, *slam, k);
  WarmedUpFrame() = default;
  WarmedUpFrame(const WarmedUpFrame&) = delete;
  const Particle& particle() const { return slam->particles()[0]; }
  const SE3& truth() const { return scene.truth[k].T_w_c; }
};

// The update of a mixture prior (map_update): a hypothesis 5 degrees off,
// heavier than the right one, neither sets the linearisation nor keeps its
// weight; the right one's posterior is the one-component update's, bit for
// bit.
TEST(UpdatePoseWithLandmarks, MixturePosteriorFollowsTheMapNotThePriorWeights) {
  const WarmedUpFrame w;
  const Particle& p = w.particle();
  const ProposalContext& c = w.context;
  const SE3& truth = w.truth();
  Vector6d near_offset, far_offset, prior_std;
  near_offset << 0.02, -0.015, 0.01, 0.0005, -0.0004, 0.0003;
  far_offset << 0.0, 0.0, 0.0, 0.0, 5.0 * M_PI / 180, 0.0;
  prior_std << 0.03, 0.03, 0.03, 0.002, 0.002, 0.002;
  const Matrix6d S = prior_std.cwiseAbs2().asDiagonal();
  const SE3 T_near = truth * SE3::Exp(near_offset), T_far = truth * SE3::Exp(far_offset);
  SE3GaussianMixture prior, near_only;
  prior.Add(T_far, S, 0.6);
  prior.Add(T_near, S, 0.4);
  near_only.Add(T_near, S, 1.0);
  const PoseUpdateOptions options;
  int used = 0, used_near = 0;
  const SE3GaussianMixture q = UpdatePoseWithLandmarks(p, prior, c, options, &used);
  const SE3GaussianMixture q_near = UpdatePoseWithLandmarks(p, near_only, c, options, &used_near);
  EXPECT_GT(used, 50);
  EXPECT_EQ(used, used_near) << "the same linearisation, so the same gate";
  ASSERT_GE(q.size(), 1u);
  // The component near the truth carries the weight.
  double total = 0, near_weight = 0;
  size_t near_index = 0;
  for (size_t j = 0; j < q.size(); ++j) {
    total += q.weight(j);
    if (RotationAngle(q.mean(j).rotation().transpose() * truth.rotation()) < M_PI / 180) {
      near_weight += q.weight(j);
      near_index = j;
    }
  }
  EXPECT_GT(near_weight / total, 0.999);
  EXPECT_TRUE(SameBits(q.mean(near_index), q_near.mean(0)));
  EXPECT_EQ(q.covariance(near_index), q_near.covariance(0));
  // The update moved it towards the truth, and narrowed it.
  EXPECT_LT((q_near.mean(0).translation() - truth.translation()).norm(),
            0.5 * (T_near.translation() - truth.translation()).norm());
  EXPECT_LT(q_near.covariance(0).trace(), 0.5 * S.trace());
  // No landmarks found: the prior, floored, and used = 0.
  ProposalContext none = c;
  const std::vector<int64_t> unknown_ids(w.scene.frames[w.k].features.size(), -5);
  none.landmark_ids = &unknown_ids;
  const SE3GaussianMixture q_none = UpdatePoseWithLandmarks(p, prior, none, options, &used);
  EXPECT_EQ(used, 0);
  ASSERT_EQ(q_none.size(), 2u);
  EXPECT_TRUE(SameBits(q_none.mean(0), T_far));
  EXPECT_DOUBLE_EQ(q_none.weight(0), 0.6);
  EXPECT_THROW(UpdatePoseWithLandmarks(p, SE3GaussianMixture(), c, options), std::invalid_argument);
}

// The components' posterior weights are their marginal likelihoods: against
// an independent route, the maximum-likelihood pose and its covariance C
// from a broad prior, log w'_1 / w'_2 = log w_1 / w_2 + log N(d_1; 0, S_1 + C)
// - log N(d_2; 0, S_2 + C), d_j the component's offset from that pose. A
// duplicated component keeps half the weight and the same posterior.
TEST(UpdatePoseWithLandmarks, MixtureWeightsAreTheComponentsMarginalLikelihoods) {
  const WarmedUpFrame w;
  const Particle& p = w.particle();
  const ProposalContext& c = w.context;
  const SE3& truth = w.truth();
  Vector6d o1, o2, std1, std2, broad;
  o1 << 0.004, 0.0, 0.002, 0.001, 0.0, 0.0;
  o2 << -0.003, 0.004, 0.0, 0.0, -0.001, 0.0005;
  std1 << 0.006, 0.006, 0.006, 0.0015, 0.0015, 0.0015;
  std2 << 0.012, 0.004, 0.008, 0.001, 0.002, 0.001;
  broad << 1.0, 1.0, 1.0, 0.1, 0.1, 0.1;
  const Matrix6d S1 = std1.cwiseAbs2().asDiagonal(), S2 = std2.cwiseAbs2().asDiagonal();
  const SE3 T1 = truth * SE3::Exp(o1), T2 = truth * SE3::Exp(o2);
  const PoseUpdateOptions options;
  SE3GaussianMixture prior, ml_prior;
  prior.Add(T1, S1, 0.3);
  prior.Add(T2, S2, 0.7);
  ml_prior.Add(truth, Matrix6d(broad.cwiseAbs2().asDiagonal()), 1.0);
  int used = 0, used_ml = 0;
  const SE3GaussianMixture q = UpdatePoseWithLandmarks(p, prior, c, options, &used);
  const SE3GaussianMixture ml = UpdatePoseWithLandmarks(p, ml_prior, c, options, &used_ml);
  ASSERT_EQ(q.size(), 2u);
  EXPECT_GT(used, 50);
  EXPECT_EQ(used, used_ml) << "no outliers in the scene: the same measurements";
  auto log_n = [&](const SE3& T, const Matrix6d& S) {
    const Vector6d d = (ml.mean(0).Inverse() * T).Log();
    const Matrix6d C = S + ml.covariance(0);
    return -0.5 * (d.dot(C.inverse() * d) + std::log(C.determinant()));
  };
  // The posteriors' order follows the prior's (T1 first).
  const double expected = std::log(0.3 / 0.7) + log_n(T1, S1) - log_n(T2, S2);
  const double got = std::log(q.weight(0) / q.weight(1));
  std::cout << "log weight ratio " << got << ", expected " << expected << "\n";
  EXPECT_NEAR(got, expected, 0.01 + 0.01 * std::abs(expected));
  // Both posteriors near the maximum-likelihood pose, narrower than their priors.
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_LT((q.mean(j).translation() - ml.mean(0).translation()).norm(), 0.003) << j;
    EXPECT_LT(q.covariance(j).trace(), 0.5 * (j == 0 ? S1 : S2).trace()) << j;
  }

  SE3GaussianMixture twice, once;
  twice.Add(T1, S1, 0.5);
  twice.Add(T1, S1, 0.5);
  once.Add(T1, S1, 1.0);
  const SE3GaussianMixture q2 = UpdatePoseWithLandmarks(p, twice, c, options);
  const SE3GaussianMixture q1 = UpdatePoseWithLandmarks(p, once, c, options);
  ASSERT_EQ(q2.size(), 2u);
  EXPECT_NEAR(q2.weight(0), q2.weight(1), 1e-9 * q2.weight(0));
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_LT((q2.mean(j).translation() - q1.mean(0).translation()).norm(), 1e-9) << j;
    EXPECT_LT((q2.covariance(j) - q1.covariance(0)).norm(), 1e-9 * q1.covariance(0).norm()) << j;
  }
}

// A monocular landmark seen once has the prior's depth, so its measurement
// says nothing about the step length: with epipolar_first_sightings the
// update by such landmarks alone leaves the prior's variance along the
// motion (and uses all of them); their full 2-dof terms, linearised at the
// prior depth, shrink it as if the depth were known.
TEST(UpdatePoseWithLandmarks, MonocularFirstSightingsDoNotMeasureTheStepLength) {
  const int k = 1;  // after frame 0 alone, whose tracks are all seen once
  const Scene scene = MakeScene(SensorKind::kMono, TrajectoryProfile::kSmooth, k + 1, 21, 0.0, 4.0);
  const auto slam = WarmUp(scene, k);
  ProposalContext c = ContextFor(scene, *slam, k);
  const Particle& p = slam->particles()[0];
  ParticleLandmarks landmarks(p);
  const FrameMeasurements& frame = scene.frames[k];
  std::vector<int64_t> first_sightings(frame.features.size(), -5);  // -5: no landmark
  int n = 0;
  for (size_t j = 0; j < frame.features.size(); ++j) {
    const Landmark* l = landmarks.Find(frame.features[j].track_id);
    if (l && l->kind == LandmarkKind::kInverseDepth && l->num_observed == 1) {
      first_sightings[j] = frame.features[j].track_id;
      ++n;
    }
  }
  ASSERT_GT(n, 10);
  c.landmark_ids = &first_sightings;
  const SE3& truth = scene.truth[k].T_w_c;
  Vector6d prior_std;
  prior_std << 0.03, 0.03, 0.03, 0.003, 0.003, 0.003;
  SE3GaussianMixture prior;
  prior.Add(truth, Matrix6d(prior_std.cwiseAbs2().asDiagonal()), 1.0);
  // The motion's direction in the tangent of the pose (right perturbation: body frame).
  const Eigen::Vector3d d =
      (truth.rotation().transpose() * (truth.translation() - scene.truth[k - 1].T_w_c.translation())).normalized();
  auto variance_along = [&](const Matrix6d& S) { return d.dot(S.topLeftCorner<3, 3>() * d); };
  PoseUpdateOptions on, off;
  on.epipolar_first_sightings = true;
  off.epipolar_first_sightings = false;
  int used_on = 0, used_off = 0;
  const SE3GaussianMixture q_on = UpdatePoseWithLandmarks(p, prior, c, on, &used_on);
  const SE3GaussianMixture q_off = UpdatePoseWithLandmarks(p, prior, c, off, &used_off);
  EXPECT_EQ(used_on, n);
  ASSERT_GT(used_off, 0);
  const double v0 = prior_std[0] * prior_std[0];
  const double ratio_on = variance_along(q_on.covariance(0)) / v0;
  const double ratio_off = variance_along(q_off.covariance(0)) / v0;
  std::cout << "[proposals numbers] " << n << " first sightings (" << used_on << " / " << used_off
            << " used): posterior variance along the motion / prior's, epipolar " << ratio_on
            << ", 2-dof at the prior depth " << ratio_off << "\n";
  EXPECT_GT(ratio_on, 0.99);
  EXPECT_LT(ratio_off, 0.8);  // 0.69 measured
  // Across the motion and in rotation the epipolar terms do inform.
  const double rotation_trace = q_on.covariance(0).bottomRightCorner<3, 3>().trace();
  EXPECT_LT(rotation_trace, 0.5 * 3 * prior_std[3] * prior_std[3]);
}

// FastSLAM 2.0 updates its prior with the frame's measurements of the
// particle's landmarks, found through the filter's landmark ids (after a loop
// closure a track updates an old landmark, not the one of its own id).
TEST(FastSlam2, MeasurementUpdateNarrowsThePriorAndFollowsTheLandmarkIds) {
  const int k = 6;
  const Scene scene = MakeScene(SensorKind::kStereo, TrajectoryProfile::kSmooth, k + 1, 12);
  const auto slam = WarmUp(scene, k);
  const Particle& p = slam->particles()[0];
  FastSlam2Proposal proposal{FastSlam2Options()};
  ProposalContext c = ContextFor(scene, *slam, k);
  proposal.Prepare(c);
  int used = 0;
  const SE3GaussianMixture q = proposal.Density(p, &used);
  ASSERT_EQ(q.size(), 1u);
  EXPECT_GT(used, 50);
  const SE3 prior_mean = PredictConstantVelocity(p, c.dt);
  const Matrix6d prior_cov = ConstantVelocityCovariance(FastSlam2Options().prior, c.dt);
  EXPECT_LT(q.covariance(0).trace(), 0.1 * prior_cov.trace());
  const SE3& truth = scene.truth[k].T_w_c;
  EXPECT_LT((q.mean(0).translation() - truth.translation()).norm(),
            (prior_mean.translation() - truth.translation()).norm());

  // The same landmarks under other ids, handed in through landmark_ids.
  Particle moved = p;
  moved.map = LandmarkMap();
  std::vector<int64_t> ids;
  for (const Feature& f : scene.frames[k].features) {
    ids.push_back(f.track_id + 1000000);
    if (const Landmark* l = p.map.Find(f.track_id)) moved.map.Set(ids.back(), *l);
  }
  c.landmark_ids = &ids;
  proposal.Prepare(c);
  int used_moved = 0;
  const SE3GaussianMixture q_moved = proposal.Density(moved, &used_moved);
  EXPECT_EQ(used_moved, used);
  EXPECT_TRUE(SameBits(q_moved.mean(0), q.mean(0)));
  // Without them, no landmark is found: the prior.
  c.landmark_ids = nullptr;
  proposal.Prepare(c);
  int used_none = -1;
  const SE3GaussianMixture q_none = proposal.Density(moved, &used_none);
  EXPECT_EQ(used_none, 0);
  EXPECT_TRUE(SameBits(q_none.mean(0), prior_mean));
}

}  // namespace
}  // namespace rsslam
