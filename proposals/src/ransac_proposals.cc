#include "rsslam/proposals/ransac_proposals.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "rsslam/proposals/least_squares.h"

namespace rsslam {

RansacProposalOptions::RansacProposalOptions() {
  // Inlier thresholds at about the 95% chi-square quantile for 1 px noise:
  // Sampson distance 1 dof (2 px), stereo reprojection 3 dof (sqrt(7.8)),
  // P3P reprojection 2 dof (sqrt(6.0)).
  mono.ransac.threshold_px = 2.0;
  mono.ransac.max_iterations = 1000;
  // No parallax in units of the noise measured on each frame pair.
  mono.min_parallax_sigmas = 2.5;
  mono.min_parallax_p90_sigmas = 4.5;
  mono.measure_noise = true;
  stereo.threshold_px = 2.8;
  // 99% confidence at 17% inliers (half the features wrong in each of two
  // frames) takes 940 iterations; 500 missed about one frame in 12.
  stereo.max_iterations = 1000;
  p3p.threshold_px = 2.5;
  p3p.max_iterations = 200;  // per particle
  p3p.second_ransac = false;
  p3p.max_hypotheses = 4;
}

bool RansacProposalOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!mono.IsValid(error) || !stereo.IsValid(error) || !p3p.IsValid(error)) return false;
  if (!scale.IsValid(error) || !fallback.IsValid(error)) return false;
  if (!(covariance_scale > 0)) return fail("ransac proposal: covariance_scale must be positive");
  if (!(min_sigma_translation > 0) || !(min_sigma_rotation > 0))
    return fail("ransac proposal: min_sigma_translation and min_sigma_rotation must be positive");
  if (min_correspondences < 3) return fail("ransac proposal: min_correspondences must be at least 3");
  if (!(degenerate_inflation >= 1)) return fail("ransac proposal: degenerate_inflation must be >= 1");
  if (!(standstill_rotation_deg >= 0) || !(standstill_sigma_translation > 0))
    return fail("ransac proposal: standstill_rotation_deg >= 0, standstill_sigma_translation > 0");
  if (!(init_min_parallax_sigmas >= 0))
    return fail("ransac proposal: init_min_parallax_sigmas must be >= 0");
  if (!(p3p_max_relative_depth_sigma > 0))
    return fail("ransac proposal: p3p_max_relative_depth_sigma must be positive");
  if (two_view.max_iterations < 0 || !(two_view.huber_px > 0))
    return fail("ransac proposal: two_view.max_iterations >= 0 and two_view.huber_px > 0");
  return pose_update.IsValid(error);
}

namespace {

uint64_t PrepareSeed(const ProposalContext& context) {
  CounterRng rng(context.seed, static_cast<uint64_t>(context.step), 0, RngStream::kProposalPrepare);
  return rng.NextU64();
}

Vector6d FloorStd(const RansacProposalOptions& o, double translation_unit = 1.0) {
  Vector6d f;
  f << Eigen::Vector3d::Constant(o.min_sigma_translation * translation_unit),
      Eigen::Vector3d::Constant(o.min_sigma_rotation);
  return f;
}

// Too few matches or no supported model: the constant-velocity prediction,
// sampled wider (issue 5, item 6); `mean` the prediction.
SE3GaussianMixture WidenedFallback(const SE3& mean, const RansacProposalOptions& o, double dt) {
  SE3GaussianMixture q;
  const double k = o.degenerate_inflation * o.degenerate_inflation;
  q.Add(mean, k * ConstantVelocityCovariance(o.fallback, dt), 1.0);
  return q;
}

SE3GaussianMixture Fallback(const Particle& particle, const RansacProposalOptions& o, double dt) {
  return WidenedFallback(PredictConstantVelocity(particle, dt), o, dt);
}

PoseSample SampleFrom(const SE3GaussianMixture& q, CounterRng& rng) {
  PoseSample s;
  s.T_w_c = q.Sample(rng);
  s.log_q = q.LogDensity(s.T_w_c);
  return s;
}

ProposalStats MakeStats(const RansacProposalReport& r) {
  ProposalStats s;
  s.num_hypotheses = r.hypotheses_used;
  s.inlier_ratio = r.ransac.inlier_ratio;
  if (r.ransac.noise_measured) s.noise_px = r.ransac.noise_px;  // the 5-point engine's
  if (r.degeneracy != ProposalDegeneracy::kNone) s.degeneracy = ToString(r.degeneracy);
  return s;
}

ProposalDegeneracy FromRansac(const RansacReport& report) {
  return report.degeneracy == RansacDegeneracy::kTooFewCorrespondences
             ? ProposalDegeneracy::kTooFewMatches
             : ProposalDegeneracy::kLowInlierRatio;
}

bool IsFailure(ProposalDegeneracy d) {
  return d == ProposalDegeneracy::kTooFewMatches || d == ProposalDegeneracy::kLowInlierRatio;
}

template <class Model>
size_t NumUsed(const RansacResult<Model>& r, bool multi) {
  return multi ? r.hypotheses.size() : std::min<size_t>(1, r.hypotheses.size());
}

// RANSAC may "succeed" with hypotheses that carry no weight (no support, as
// when every match is an outlier): that is no model either.
template <class Model>
bool AnySupported(const RansacResult<Model>& r) {
  for (const auto& h : r.hypotheses)
    if (h.weight > 0) return true;
  return false;
}

}  // namespace

// ---------------------------------------------------------------------------
// Monocular 5-point.

RsMono5ptProposal::RsMono5ptProposal(const RansacProposalOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
}

std::string RsMono5ptProposal::name() const {
  return options_.multi_hypothesis ? "rs_mono_5pt" : "rs_mono_5pt_single";
}

ProposalStats RsMono5ptProposal::stats() const { return MakeStats(report_); }

void RsMono5ptProposal::Prepare(const ProposalContext& context) {
  context_ = context;
  report_ = RansacProposalReport();
  result_ = RansacResult<RelativePose>();
  scale_rays_ = ScaleRays();
  if (context.step <= last_step_) {  // a new sequence
    initialised_ = false;
    hold_ = false;
  }
  last_step_ = context.step;
  // The frames held since the filter last stepped one (InitialiseOrHold counts them).
  if (!hold_) held_frames_ = 0;
  hold_ = false;

  // Correspondences: features tracked from the previous frame (by track id).
  std::unordered_map<int64_t, size_t> previous;
  for (size_t k = 0; k < context.previous_frame->features.size(); ++k)
    previous.emplace(context.previous_frame->features[k].track_id, k);
  std::vector<Eigen::Vector3d> f1, f2;
  std::vector<int64_t> ids;  // landmark ids, for the scale against each particle's map
  for (size_t k = 0; k < context.frame->features.size(); ++k) {
    const Feature& f = context.frame->features[k];
    const auto it = previous.find(f.track_id);
    if (it == previous.end()) continue;
    f1.push_back(context.previous_frame->features[it->second].bearing);
    f2.push_back(f.bearing);
    ids.push_back(LandmarkIdOf(context, k));
  }
  report_.correspondences = static_cast<int>(f1.size());
  if (static_cast<int>(f1.size()) < std::max(options_.min_correspondences, FivePointEstimator::kMinNumSamples)) {
    report_.degeneracy = ProposalDegeneracy::kTooFewMatches;
    report_.ransac.num_data = report_.correspondences;
    return;
  }
  RelativePoseEngineOptions engine = options_.mono;
  engine.ransac.seed = PrepareSeed(context);
  if (context.frame->pixel_sigma > 0) engine.ransac.sigma_px = context.frame->pixel_sigma;
  const double focal = context.sensor->camera.fx;
  const double sigma_rad = engine.ransac.sigma_px / focal;
  scale_options_ = options_.scale;
  scale_options_.sigma_angle = sigma_rad;
  result_ = EstimateRelativePose(f1, f2, focal, engine);
  report_.ransac = result_.report;
  if (!result_.report.success || result_.hypotheses.empty() || !AnySupported(result_)) {
    report_.degeneracy = result_.report.success ? ProposalDegeneracy::kLowInlierRatio
                                                : FromRansac(result_.report);
    result_.hypotheses.clear();
    return;
  }
  if (result_.report.degeneracy != RansacDegeneracy::kLowParallax) {
    // The engine measures parallax with the essential matrix's rotation,
    // which under a pure rotation is itself fitted to noise; measure it
    // again with a rotation-only model (threshold scaled from 1 to 2 dof,
    // sqrt(5.99 / 3.84)) over the essential matrix's inliers, at the median
    // and at the 90th percentile, against the engine's thresholds. A
    // rotation fitted this way also absorbs most of a slow sideways motion's
    // flow, so GRIC must prefer it to the essential matrix as well
    // (pure_rotation_gric).
    const RotationOnlyEstimator rotation(&f1, &f2, focal);
    RansacOptions ro = engine.ransac;
    ro.threshold_px *= std::sqrt(5.99 / 3.84);
    ro.min_translation_diff = 1.0;
    ro.max_iterations = std::min(ro.max_iterations, 200);
    const RansacResult<Eigen::Matrix3d> rot = RunRansac(rotation, ro);
    const ParallaxQuantiles thresholds = NoParallaxThresholds(engine, result_.report.noise_px, focal);
    const bool no_parallax =
        rot.report.success && !rot.hypotheses.empty() &&
        NoParallax(MeasureParallax(f1, f2, rot.best().model, result_.best().inliers), thresholds);
    MotionModelGric gric;  // both 0: no preference when switched off
    if (no_parallax && options_.pure_rotation_gric) {
      const FivePointEstimator five(&f1, &f2, focal, engine.solver, engine.check_cheirality);
      gric = EssentialAgainstRotationGric(five, result_.best().model.Essential(), rotation,
                                          rot.best().model, result_.best().inliers,
                                          result_.report.noise_px);
    }
    if (no_parallax && gric.rotation <= gric.essential) {
      RansacResult<RelativePose> degenerate;
      degenerate.report = rot.report;
      degenerate.report.noise_px = result_.report.noise_px;
      degenerate.report.noise_measured = result_.report.noise_measured;
      degenerate.report.degeneracy = RansacDegeneracy::kLowParallax;
      degenerate.report.degeneracy_reason =
          "rotation-only parallax: median below " + std::to_string(thresholds.median_deg) +
          " deg, 90th percentile below " + std::to_string(thresholds.p90_deg) + " deg (noise " +
          std::to_string(result_.report.noise_px) + " px)" +
          (options_.pure_rotation_gric ? ", GRIC rotation " + std::to_string(gric.rotation) +
                                             " against essential " + std::to_string(gric.essential)
                                       : std::string());
      for (const auto& h : rot.hypotheses) {
        Hypothesis<RelativePose> r;
        r.model.R_1_2 = h.model;
        r.model.t_1_2.setZero();
        r.inliers = h.inliers;
        r.score = h.score;
        r.weight = h.weight;
        r.covariance = h.covariance;
        degenerate.hypotheses.push_back(std::move(r));
      }
      result_ = std::move(degenerate);
      report_.ransac = result_.report;
    }
  }
  report_.hypotheses_used = static_cast<int>(NumUsed(result_, options_.multi_hypothesis));
  if (result_.report.degeneracy == RansacDegeneracy::kLowParallax) {
    const double angle_deg = RotationAngle(result_.best().model.R_1_2) * 180.0 / M_PI;
    report_.degeneracy = angle_deg < options_.standstill_rotation_deg ? ProposalDegeneracy::kStandstill
                                                                      : ProposalDegeneracy::kPureRotation;
    return;
  }
  if (!initialised_) {
    InitialiseOrHold(f1, f2);
    if (HoldsFrame()) return;
  }
  // Each hypothesis's scale from its own triangulation (monocular_scale.h).
  scale_rays_ = MakeScaleRays(f1, ids);
  for (size_t k = 0; k < static_cast<size_t>(report_.hypotheses_used); ++k) {
    const auto& h = result_.hypotheses[k];
    AddScaleHypothesis(&scale_rays_, f2, h.model.R_1_2, h.model.t_1_2, h.inliers);
  }
}

void RsMono5ptProposal::InitialiseOrHold(const std::vector<Eigen::Vector3d>& f1,
                                         const std::vector<Eigen::Vector3d>& f2) {
  const auto& best = result_.best();
  const double min_parallax_deg = options_.init_min_parallax_sigmas * scale_options_.sigma_angle * 180.0 / M_PI;
  const double parallax_deg = MeasureParallax(f1, f2, best.model.R_1_2, best.inliers).median_deg;
  if (parallax_deg >= min_parallax_deg) {
    initialised_ = true;
    // The first baseline is a length per frame interval; this pair spans the
    // frames held and itself. With one baseline over the demo street's first
    // 3 frames the map's unit was a third, and its scale then grew by 70%
    // over the 151 frames (ATE Sim(3) 1.30 m; 0.18 so).
    scale_options_.initial_baseline *= held_frames_ + 1;
    // Over held frames it is not spread as an estimate either: the first
    // baseline defines the unit, and the landmarks' prior depth pulls a
    // step with that much parallax. At fallback_relative_sigma (0.3) the
    // weights drew the street's first step to 0.11 of its 0.15 (ATE 0.36 m).
    // A first step from the previous frame keeps the spread (with the 2%
    // spread there too, KITTI 01's median ATE went from 0.36 to 0.41 m).
    if (held_frames_ > 0) scale_options_.fallback_relative_sigma = scale_options_.min_relative_sigma;
    return;
  }
  ++held_frames_;
  hold_ = true;
  report_.degeneracy = ProposalDegeneracy::kInitialising;
  result_.report.degeneracy_reason = "initialising: median parallax " + std::to_string(parallax_deg) +
                                     " deg, below " + std::to_string(min_parallax_deg) + " deg (" +
                                     std::to_string(held_frames_) + " frames held)";
  report_.ransac = result_.report;
  // Density (not sampled by the filter, which holds the frame): the
  // rotations, no translation.
  for (auto& h : result_.hypotheses) {
    h.model.t_1_2.setZero();
    if (h.covariance.rows() == 5 && h.covariance.cols() == 5)
      h.covariance = Eigen::Matrix3d(h.covariance.bottomRightCorner<3, 3>());
  }
}

SE3GaussianMixture RsMono5ptProposal::HypothesisDensity(const Particle& particle, ScaleEstimate* scale_out) const {
  const double dt = context_.dt;
  if (IsFailure(report_.degeneracy) || result_.hypotheses.empty())
    return Fallback(particle, options_, dt);
  const size_t used = NumUsed(result_, options_.multi_hypothesis);
  SE3GaussianMixture q;
  const bool no_parallax = report_.degeneracy == ProposalDegeneracy::kStandstill ||
                           report_.degeneracy == ProposalDegeneracy::kPureRotation ||
                           report_.degeneracy == ProposalDegeneracy::kInitialising;
  if (no_parallax) {
    // Rotation-only hypotheses. A pure rotation's translation, which the
    // images do not show, comes from the particle's velocity, sampled with
    // at least half its length as std. A standstill shows no motion at all:
    // its translation is zero, sampled with standstill_sigma_translation,
    // and so is the new velocity (Sample). With the velocity instead, each
    // frame's sampled step became the next frame's mean, and a hovering
    // camera random-walked with momentum (EuRoC V1_01's first 95 frames,
    // rs_mono_5pt: 5-16 cm, 5 seeds).
    const bool standstill = report_.degeneracy == ProposalDegeneracy::kStandstill ||
                            report_.degeneracy == ProposalDegeneracy::kInitialising;
    // Before the map's unit is set (init_min_parallax_sigmas) no translation
    // can be seen: the particles keep their position, to the translation
    // floor in the unit the first baseline will set. With the standstill's
    // 5 mm a frame there they random-walked (EuRoC V1_01 hovering: 1.4-4.0
    // cm over 95 frames, 5 seeds).
    const bool before_unit = !initialised_ && options_.init_min_parallax_sigmas > 0;
    const double unit = before_unit ? options_.scale.initial_baseline : 1.0;
    const SE3 T_cv = SE3::Exp(particle.velocity * dt);
    const Eigen::Vector3d t_mean = standstill ? Eigen::Vector3d::Zero() : T_cv.translation();
    const double sigma_t = before_unit  ? options_.min_sigma_translation * unit
                           : standstill ? options_.standstill_sigma_translation
                                        : std::max(options_.standstill_sigma_translation, 0.5 * t_mean.norm());
    for (size_t k = 0; k < used; ++k) {
      const auto& h = result_.hypotheses[k];
      Matrix6d S = Matrix6d::Zero();
      S.topLeftCorner<3, 3>() = sigma_t * sigma_t * Eigen::Matrix3d::Identity();
      if (h.covariance.rows() == 3 && h.covariance.cols() == 3)
        S.bottomRightCorner<3, 3>() = options_.covariance_scale * h.covariance;
      q.Add(particle.T_w_c * SE3(h.model.R_1_2, t_mean),
            RegularizeCovariance(S, FloorStd(options_, unit)), options_.multi_hypothesis ? h.weight : 1.0);
    }
    if (scale_out) *scale_out = ScaleEstimate();
    if (!q.empty()) return q;
    // Every hypothesis weightless: the widened motion model, which at a
    // standstill predicts no motion (Sample sets the velocity to zero).
    return standstill ? WidenedFallback(particle.T_w_c, options_, dt) : Fallback(particle, options_, dt);
  }
  const std::vector<ScaleEstimate> scales = EstimateParticleScales(particle, scale_rays_, dt, scale_options_);
  if (scale_out) *scale_out = scales.front();
  for (size_t k = 0; k < used; ++k) {
    const auto& h = result_.hypotheses[k];
    const ScaleEstimate& scale = scales[k];
    const Eigen::Matrix3d& R = h.model.R_1_2;
    const Eigen::Vector3d t = h.model.t_1_2.normalized();
    // Parameters p = [a (2, on S^2 at t); phi (3); ds] with covariance
    // blkdiag(Sigma_h, sigma_s^2); T_1_2 = (R Exp(phi), (s + ds) (t + B a)/|.|).
    // To first order the right perturbation of T_1_2 is rho = R^T (s B a +
    // ds t), phi: xi = J p, Sigma_xi = J Sigma_p J^T.
    Eigen::Matrix<double, 6, 6> Sp = Eigen::Matrix<double, 6, 6>::Zero();
    if (h.covariance.rows() == 5 && h.covariance.cols() == 5)
      Sp.topLeftCorner<5, 5>() = options_.covariance_scale * h.covariance;
    Sp(5, 5) = scale.sigma * scale.sigma;
    Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Zero();
    J.block<3, 2>(0, 0) = R.transpose() * scale.scale * TangentBasisS2(t);
    J.block<3, 1>(0, 5) = R.transpose() * t;
    J.block<3, 3>(3, 2).setIdentity();
    const Matrix6d S = J * Sp * J.transpose();
    q.Add(particle.T_w_c * SE3(R, scale.scale * t),
          RegularizeCovariance(S, FloorStd(options_, scale.scale)),
          options_.multi_hypothesis ? h.weight : 1.0);
  }
  // Every hypothesis weightless (no support): nothing to sample from.
  return q.empty() ? Fallback(particle, options_, dt) : q;
}

SE3GaussianMixture RsMono5ptProposal::Density(const Particle& particle, ScaleEstimate* scale) const {
  SE3GaussianMixture q = HypothesisDensity(particle, scale);
  if (!options_.map_update) return q;
  return UpdatePoseWithLandmarks(particle, q, context_, options_.pose_update);
}

std::shared_ptr<const ParticleDensity> RsMono5ptProposal::PrepareParticle(const ParticleView& view) const {
  auto d = std::make_shared<MixtureDensity>();
  d->q = Density(*view.particle);
  return d;
}

PoseSample RsMono5ptProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  const Particle& particle = *view.particle;
  const MixtureDensity* shared = SharedMixture(view);
  PoseSample s = shared ? SampleFrom(shared->q, rng) : SampleFrom(Density(particle), rng);
  if (report_.degeneracy == ProposalDegeneracy::kStandstill ||
      report_.degeneracy == ProposalDegeneracy::kInitialising) {
    s.velocity = Vector6d::Zero();
  } else if (!initialised_ && options_.init_min_parallax_sigmas > 0 && context_.dt > 0) {
    // Before the unit is set, the translation a rotation or a lost frame's
    // fallback samples is noise, no speed (it would set the unit instead of
    // the first baseline).
    Vector6d v = (particle.T_w_c.Inverse() * s.T_w_c).Log() / context_.dt;
    v.head<3>().setZero();
    s.velocity = v;
  }
  return s;
}

// ---------------------------------------------------------------------------
// Stereo 3-point.

RsStereo3ptProposal::RsStereo3ptProposal(const RansacProposalOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
}

std::string RsStereo3ptProposal::name() const {
  return options_.multi_hypothesis ? "rs_stereo_3pt" : "rs_stereo_3pt_single";
}

ProposalStats RsStereo3ptProposal::stats() const { return MakeStats(report_); }

void RsStereo3ptProposal::Prepare(const ProposalContext& context) {
  context_ = context;
  report_ = RansacProposalReport();
  result_ = RansacResult<SE3>();
  std::unordered_map<int64_t, size_t> previous;
  for (size_t k = 0; k < context.previous_frame->features.size(); ++k)
    if (context.previous_frame->features[k].p_c)
      previous.emplace(context.previous_frame->features[k].track_id, k);
  std::vector<Eigen::Vector3d> p1, p2, z1, z2;
  for (const Feature& f : context.frame->features) {
    if (!f.p_c || !f.HasStereo()) continue;
    const auto it = previous.find(f.track_id);
    if (it == previous.end()) continue;
    const Feature& f1 = context.previous_frame->features[it->second];
    // The two-view refinement needs the previous frame's pixels too; a point
    // without a right column (no current frontend makes one) is left out.
    if (options_.stereo_two_view && !f1.HasStereo()) continue;
    p1.push_back(*f1.p_c);
    z1.emplace_back(f1.uv.x(), f1.u_right, f1.uv.y());
    p2.push_back(*f.p_c);
    z2.emplace_back(f.uv.x(), f.u_right, f.uv.y());
  }
  report_.correspondences = static_cast<int>(p1.size());
  report_.ransac.num_data = report_.correspondences;
  if (static_cast<int>(p1.size()) < std::max(options_.min_correspondences, StereoThreePointEstimator::kMinNumSamples) ||
      !(context.sensor->baseline > 0)) {
    report_.degeneracy = ProposalDegeneracy::kTooFewMatches;
    return;
  }
  const StereoRig rig{context.sensor->camera, context.sensor->baseline};
  const StereoThreePointEstimator estimator(&p1, &p2, &z2, rig);
  RansacOptions ransac = options_.stereo;
  ransac.seed = PrepareSeed(context);
  if (context.frame->pixel_sigma > 0) ransac.sigma_px = context.frame->pixel_sigma;
  result_ = RunRansac(estimator, ransac);
  report_.ransac = result_.report;
  if (!result_.report.success || result_.hypotheses.empty() || !AnySupported(result_)) {
    report_.degeneracy = result_.report.success ? ProposalDegeneracy::kLowInlierRatio
                                                : FromRansac(result_.report);
    result_.hypotheses.clear();
    return;
  }
  report_.hypotheses_used = static_cast<int>(NumUsed(result_, options_.multi_hypothesis));
  if (!options_.stereo_two_view) return;
  // One frontend made both frames: this frame's noise model stands for both.
  const Eigen::Matrix3d cov_z =
      StereoMeasurementCovariance(ransac.sigma_px, context.frame->disparity_sigma);
  for (int k = 0; k < report_.hypotheses_used; ++k) {
    auto& h = result_.hypotheses[k];
    SE3 T = h.model;
    Matrix6d cov;
    if (!RefineStereoTwoView(z1, z2, p1, h.inliers, rig, cov_z, ransac.sigma_px, options_.two_view,
                             &T, &cov)
             .success)
      continue;  // the 3-point refinement's pose and covariance stay
    h.model = T;
    h.covariance = cov;
  }
}

SE3GaussianMixture RsStereo3ptProposal::HypothesisDensity(const Particle& particle) const {
  if (IsFailure(report_.degeneracy) || result_.hypotheses.empty())
    return Fallback(particle, options_, context_.dt);
  SE3GaussianMixture q;
  const size_t used = NumUsed(result_, options_.multi_hypothesis);
  for (size_t k = 0; k < used; ++k) {
    const auto& h = result_.hypotheses[k];
    Matrix6d S = Matrix6d::Zero();
    if (h.covariance.rows() == 6 && h.covariance.cols() == 6) S = options_.covariance_scale * h.covariance;
    // T_w_c = T_w_c1 T_1_2 Exp(xi): the right perturbation of T_1_2 is that of T_w_c.
    q.Add(particle.T_w_c * h.model, RegularizeCovariance(S, FloorStd(options_)),
          options_.multi_hypothesis ? h.weight : 1.0);
  }
  return q.empty() ? Fallback(particle, options_, context_.dt) : q;
}

SE3GaussianMixture RsStereo3ptProposal::Density(const Particle& particle) const {
  SE3GaussianMixture q = HypothesisDensity(particle);
  if (!options_.map_update) return q;
  return UpdatePoseWithLandmarks(particle, q, context_, options_.pose_update);
}

std::shared_ptr<const ParticleDensity> RsStereo3ptProposal::PrepareParticle(const ParticleView& view) const {
  auto d = std::make_shared<MixtureDensity>();
  d->q = Density(*view.particle);
  return d;
}

PoseSample RsStereo3ptProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  const MixtureDensity* shared = SharedMixture(view);
  return shared ? SampleFrom(shared->q, rng) : SampleFrom(Density(*view.particle), rng);
}

// ---------------------------------------------------------------------------
// P3P against the particle's map.

P3PMapProposal::P3PMapProposal(const RansacProposalOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
}

ProposalStats P3PMapProposal::stats() const { return stats_; }

void P3PMapProposal::Prepare(const ProposalContext& context) {
  context_ = context;
  stats_ = ProposalStats();
  // The figures of the best particle's RANSAC stand for the frame.
  if (context.best_particle) {
    ProposalDegeneracy d = ProposalDegeneracy::kNone;
    const SE3GaussianMixture q = Density(*context.best_particle, PrepareSeed(context), &d);
    stats_.num_hypotheses = d == ProposalDegeneracy::kNone ? static_cast<int>(q.size()) : 0;
    if (d != ProposalDegeneracy::kNone) stats_.degeneracy = ToString(d);
  }
}

SE3GaussianMixture P3PMapProposal::Density(const Particle& particle, uint64_t seed,
                                           ProposalDegeneracy* degeneracy) const {
  std::vector<Eigen::Vector3d> p_w;
  std::vector<Eigen::Vector2d> uv;
  const Eigen::Vector3d centre_w = particle.T_w_c.translation();
  ParticleLandmarks landmarks(particle);
  for (size_t k = 0; k < context_.frame->features.size(); ++k) {
    const Feature& f = context_.frame->features[k];
    const Landmark* l = landmarks.Find(LandmarkIdOf(context_, k));
    if (!l) continue;
    double relative_sigma;
    if (l->kind == LandmarkKind::kInverseDepth) {
      if (!(l->x[2] > 0)) continue;
      relative_sigma = std::sqrt(std::max(l->P(2, 2), 0.0)) / l->x[2];
    } else {
      const double d = (l->x - centre_w).norm();
      relative_sigma = d > 0 ? std::sqrt(std::max(l->P.trace(), 0.0)) / d : 1e9;
    }
    if (!(relative_sigma < options_.p3p_max_relative_depth_sigma)) continue;
    p_w.push_back(l->PointWorld());
    uv.push_back(f.uv);
  }
  auto fallback = [&](ProposalDegeneracy d) {
    if (degeneracy) *degeneracy = d;
    return Fallback(particle, options_, context_.dt);
  };
  if (static_cast<int>(p_w.size()) < std::max(options_.min_correspondences, 4))
    return fallback(ProposalDegeneracy::kTooFewMatches);
  const P3PEstimator estimator(&p_w, &uv, context_.sensor->camera);
  RansacOptions ransac = options_.p3p;
  ransac.seed = seed;
  if (context_.frame->pixel_sigma > 0) ransac.sigma_px = context_.frame->pixel_sigma;
  const RansacResult<SE3> result = RunRansac(estimator, ransac);
  if (!result.report.success || result.hypotheses.empty()) return fallback(FromRansac(result.report));
  if (degeneracy) *degeneracy = ProposalDegeneracy::kNone;
  SE3GaussianMixture q;
  const size_t used = NumUsed(result, options_.multi_hypothesis);
  for (size_t k = 0; k < used; ++k) {
    const auto& h = result.hypotheses[k];
    Matrix6d S = Matrix6d::Zero();
    if (h.covariance.rows() == 6 && h.covariance.cols() == 6) S = options_.covariance_scale * h.covariance;
    q.Add(h.model, RegularizeCovariance(S, FloorStd(options_)), options_.multi_hypothesis ? h.weight : 1.0);
  }
  return q.empty() ? fallback(ProposalDegeneracy::kLowInlierRatio) : q;
}

PoseSample P3PMapProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  const uint64_t seed = rng.NextU64();
  return SampleFrom(Density(*view.particle, seed), rng);
}

}  // namespace rsslam
