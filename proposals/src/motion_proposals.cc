#include "rsslam/proposals/motion_proposals.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "rsslam/core/small_cholesky.h"

namespace rsslam {

const char* ToString(ProposalDegeneracy degeneracy) {
  switch (degeneracy) {
    case ProposalDegeneracy::kNone: return "none";
    case ProposalDegeneracy::kTooFewMatches: return "too_few_matches";
    case ProposalDegeneracy::kStandstill: return "standstill";
    case ProposalDegeneracy::kPureRotation: return "pure_rotation";
    case ProposalDegeneracy::kInitialising: return "initialising";
    case ProposalDegeneracy::kLowInlierRatio: return "low_inlier_ratio";
    case ProposalDegeneracy::kNoImu: return "no_imu";
  }
  return "?";
}

double LogGaussian(const Eigen::VectorXd& x, const Eigen::LLT<Eigen::MatrixXd>& llt) {
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  const Eigen::VectorXd y = llt.matrixL().solve(x);
  const Eigen::MatrixXd L = llt.matrixL();
  double log_det = 0;
  for (int k = 0; k < L.rows(); ++k) log_det += 2.0 * std::log(L(k, k));
  return -0.5 * y.squaredNorm() - 0.5 * log_det - 0.5 * x.size() * std::log(2.0 * M_PI);
}

Matrix6d RegularizeCovariance(const Matrix6d& S, const Vector6d& floor_std) {
  Matrix6d floor = floor_std.cwiseAbs2().asDiagonal();
  if (!S.allFinite()) return floor;
  const Matrix6d sym = 0.5 * (S + S.transpose());
  Eigen::SelfAdjointEigenSolver<Matrix6d> eig(sym);
  const Vector6d lambda = eig.eigenvalues().cwiseMax(0.0);
  return eig.eigenvectors() * lambda.asDiagonal() * eig.eigenvectors().transpose() + floor;
}

// ---------------------------------------------------------------------------

void SE3GaussianMixture::Add(const SE3& T_mean, const Matrix6d& S, double weight) {
  if (!(weight > 0)) return;
  Component c;
  c.T_mean = T_mean;
  c.S = 0.5 * (S + S.transpose());
  c.llt.compute(Eigen::MatrixXd(c.S));
  if (c.llt.info() != Eigen::Success) throw std::invalid_argument("SE3GaussianMixture: covariance not positive definite");
  c.L = Eigen::MatrixXd(c.llt.matrixL());
  c.weight = weight;
  total_weight_ += weight;
  components_.push_back(std::move(c));
}

SE3 SE3GaussianMixture::Sample(CounterRng& rng, size_t* component) const {
  if (components_.empty()) throw std::logic_error("SE3GaussianMixture::Sample: no components");
  // The component by inverse CDF of the weights; one uniform draw always, so
  // the normal draws that follow do not depend on the number of components.
  const double u = rng.Uniform() * total_weight_;
  size_t k = 0;
  double acc = components_[0].weight;
  while (k + 1 < components_.size() && u >= acc) acc += components_[++k].weight;
  if (component) *component = k;
  const Vector6d xi = components_[k].L * rng.NormalVector<6>();
  return components_[k].T_mean * SE3::Exp(xi);
}

double SE3GaussianMixture::LogDensity(const SE3& T) const {
  std::vector<double> terms;
  terms.reserve(components_.size());
  double max_term = -std::numeric_limits<double>::infinity();
  for (const Component& c : components_) {
    const Vector6d e = (c.T_mean.Inverse() * T).Log();
    const double t = std::log(c.weight / total_weight_) + LogGaussian(e, c.llt);
    terms.push_back(t);
    max_term = std::max(max_term, t);
  }
  if (!std::isfinite(max_term)) return max_term;
  double sum = 0;
  for (double t : terms) sum += std::exp(t - max_term);
  return max_term + std::log(sum);
}

const MixtureDensity* SharedMixture(const ParticleView& view) {
  if (!view.density) return nullptr;
  const auto* d = dynamic_cast<const MixtureDensity*>(view.density);
  if (!d) throw std::logic_error("SharedMixture: the particle's density is not this proposal's");
  return d;
}

// ---------------------------------------------------------------------------

bool ConstantVelocityOptions::IsValid(std::string* error) const {
  if (!(sigma_accel_linear > 0) || !(sigma_accel_angular > 0)) {
    if (error) *error = "constant velocity: sigma_accel_linear and sigma_accel_angular must be positive";
    return false;
  }
  return true;
}

SE3 PredictConstantVelocity(const Particle& particle, double dt) {
  return particle.T_w_c * SE3::Exp(particle.velocity * dt);
}

Matrix6d ConstantVelocityCovariance(const ConstantVelocityOptions& options, double dt) {
  const double d2 = std::max(dt, 1e-3) * std::max(dt, 1e-3);
  Vector6d s;
  s << Eigen::Vector3d::Constant(options.sigma_accel_linear * d2),
      Eigen::Vector3d::Constant(options.sigma_accel_angular * d2);
  return s.cwiseAbs2().asDiagonal();
}

ConstantVelocityProposal::ConstantVelocityProposal(const ConstantVelocityOptions& options)
    : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
}

void ConstantVelocityProposal::Prepare(const ProposalContext& context) {
  dt_ = context.dt;
  S_ = ConstantVelocityCovariance(options_, dt_);
}

SE3GaussianMixture ConstantVelocityProposal::Density(const Particle& particle) const {
  SE3GaussianMixture q;
  q.Add(PredictConstantVelocity(particle, dt_), S_, 1.0);
  return q;
}

PoseSample ConstantVelocityProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  const SE3GaussianMixture q = Density(*view.particle);
  PoseSample s;
  s.T_w_c = q.Sample(rng);
  s.log_q = q.LogDensity(s.T_w_c);
  s.log_prior = s.log_q;  // the proposal is the motion model
  return s;
}

// ---------------------------------------------------------------------------

bool PoseUpdateOptions::IsValid(std::string* error) const {
  if (iterations < 1 || min_measurements < 1 || !(gate_chi2_1dof > 0) || !(gate_chi2_2dof > 0) ||
      !(gate_chi2_3dof > 0)) {
    if (error) *error = "pose update: iterations and min_measurements must be >= 1, gates positive";
    return false;
  }
  return true;
}

bool FastSlam2Options::IsValid(std::string* error) const {
  return prior.IsValid(error) && PoseUpdateOptions::IsValid(error);
}

MotionPrior ConstantVelocityPrior(const ConstantVelocityOptions& options) {
  return [options](const Particle& particle, const ProposalContext& context) {
    return GaussianPosePrior{PredictConstantVelocity(particle, context.dt),
                             ConstantVelocityCovariance(options, context.dt)};
  };
}

FastSlam2Proposal::FastSlam2Proposal(const FastSlam2Options& options, MotionPrior prior)
    : options_(options), prior_(std::move(prior)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
  if (!prior_) prior_ = ConstantVelocityPrior(options_.prior);
}

void FastSlam2Proposal::Prepare(const ProposalContext& context) {
  context_ = context;
  stats_ = ProposalStats();
  if (context.best_particle) {
    int used = 0;
    Density(*context.best_particle, &used);
    stats_.num_hypotheses = 1;
    if (used < options_.min_measurements) stats_.degeneracy = ToString(ProposalDegeneracy::kTooFewMatches);
    const size_t n = context.frame->features.size();
    stats_.inlier_ratio = n ? double(used) / n : 0.0;
  }
}

namespace {

SE3GaussianMixture OneComponent(const GaussianPosePrior& p) {
  SE3GaussianMixture q;
  q.Add(p.T_mean, p.S, 1.0);
  return q;
}

}  // namespace

SE3GaussianMixture FastSlam2Proposal::Density(const Particle& particle, int* used_out) const {
  return UpdatePoseWithLandmarks(particle, OneComponent(prior_(particle, context_)), context_, options_,
                                 used_out);
}

namespace {

// A measurement of one of the particle's landmarks, looked up once for all
// the Gauss-Newton iterations.
struct PoseMeasurement {
  const Landmark* landmark;
  Eigen::Vector3d z;
  bool epipolar = false;  // PoseUpdateOptions::epipolar_first_sightings
};

// One measurement's terms at a pose: residual r, pose Jacobian H and
// covariance Q = H_l P H_l^T + R.
// An epipolar measurement (mono, D = 2) is the distance to the epipolar line
// (measurement_models.h EpipolarDistanceOf), predicted at the depth
// triangulated from its anchor ray and z at this pose, so that the pose
// Jacobian has the sensitivity of the point z shows (at the prior's depth
// it is a fraction of it for a near point, and Gauss-Newton overshoots).
// It is written in the basis (n, u) of the image, n normal to dz/drho and u
// along it, with its u row emptied: r_u = 0, H_u = 0, Q = diag(var_n, 1).
// The u row then adds nothing to the update, the distance or the log det,
// and the n row is the 1-dof distance to the epipolar line.
template <int D>
struct PoseTerms {
  bool valid = false;
  Eigen::Matrix<double, D, 1> r;
  Eigen::Matrix<double, D, 6> H;
  Eigen::Matrix<double, D, D> Q;
  int dof = D;
};

template <int D>
PoseTerms<D> TermsAt(const SensorModel& sensor, const FrameMeasurements& frame,
                     const PoseMeasurement& m, const SE3& T, bool want_pose_jacobian) {
  PoseTerms<D> t;
  const Landmark* l = m.landmark;
  const Eigen::Matrix<double, D, D> R =
      sensor.Noise(m.z, frame.pixel_sigma, frame.disparity_sigma).topLeftCorner<D, D>();
  if constexpr (D == 2) {
    if (m.epipolar) {
      const EpipolarDistance e = EpipolarDistanceOf(sensor, *l, T, m.z.head<2>(), R, want_pose_jacobian);
      if (!e.valid) return t;
      t.valid = true;
      t.r = Eigen::Vector2d(e.residual, 0.0);
      if (want_pose_jacobian) {
        t.H.row(0) = e.n.transpose() * e.H_pose;
        t.H.row(1).setZero();
      }
      t.Q << e.variance, 0, 0, 1;
      t.dof = 1;
      return t;
    }
  }
  const Prediction pred = Predict(sensor, *l, T, want_pose_jacobian);
  if (!pred.valid) return t;
  t.valid = true;
  const Eigen::Matrix<double, D, 3> Hl = pred.H_landmark.topRows<D>();
  t.r = (m.z - pred.z).head<D>();
  if (want_pose_jacobian) t.H = pred.H_pose.topRows<D>();
  t.Q = Hl * l->P * Hl.transpose() + R;
  return t;
}

// One Gauss-Newton pass of the FastSLAM 2.0 pose update (eq. 11-13) at T_k,
// with D-dimensional measurements in fixed-size matrices: adds
// H^T Q^-1 H to *A and H^T Q^-1 r to *b for every measurement inside the
// gate; returns how many were.
template <int D>
int AddPoseTerms(const SensorModel& sensor, const FrameMeasurements& frame,
                 const std::vector<PoseMeasurement>& measurements, const SE3& T_k,
                 const Matrix6d& Sigma, double gate, double gate_1dof, Matrix6d* A, Vector6d* b) {
  using MatD = Eigen::Matrix<double, D, D>;
  int used = 0;
  for (const PoseMeasurement& m : measurements) {
    const PoseTerms<D> t = TermsAt<D>(sensor, frame, m, T_k, /*want_pose_jacobian=*/true);
    if (!t.valid) continue;
    const Eigen::Matrix<double, D, 6>& H = t.H;
    const MatD& Q = t.Q;
    const Eigen::Matrix<double, D, 1>& r = t.r;
    const MatD S = Q + H * Sigma * H.transpose();
    double m2;
    if (!CholeskyMahalanobis<D>(S, r, &m2)) continue;
    if (!(m2 <= (t.dof == 1 ? gate_1dof : gate))) continue;  // outlier against the current pose belief
    MatD Q_inv;
    double log_det;
    if (!CholeskyInverse<D>(Q, &Q_inv, &log_det)) continue;
    const Eigen::Matrix<double, D, 6> Qinv_H = Q_inv * H;
    A->noalias() += H.transpose() * Qinv_H;
    b->noalias() += Qinv_H.transpose() * r;
    ++used;
  }
  return used;
}

// The robust log-likelihood of the measurements at pose T, for comparing
// poses: log N(r; 0, Q), Q = H_l P H_l^T + R, with the squared distance
// capped at the gate as in FastSLAM's weights; a landmark behind the camera
// at T (no prediction) costs the cap alone.
template <int D>
double RobustLogLikelihood(const SensorModel& sensor, const FrameMeasurements& frame,
                           const std::vector<PoseMeasurement>& measurements, const SE3& T, double gate,
                           double gate_1dof) {
  using MatD = Eigen::Matrix<double, D, D>;
  double sum = 0;
  for (const PoseMeasurement& m : measurements) {
    const PoseTerms<D> t = TermsAt<D>(sensor, frame, m, T, /*want_pose_jacobian=*/false);
    const double cap = D == 2 && m.epipolar ? gate_1dof : gate;
    if (!t.valid) {
      sum -= 0.5 * cap;
      continue;
    }
    MatD Q_inv;
    double log_det;
    if (!CholeskyInverse<D>(t.Q, &Q_inv, &log_det)) continue;
    sum -= 0.5 * (std::min(t.r.dot(Q_inv * t.r), cap) + log_det + t.dof * std::log(2 * M_PI));
  }
  return sum;
}

// Where the update linearises a mixture, and so which measurements pass the
// gate. The components are grouped, heaviest first: a group is a component
// and those within 1 degree and a fifth of the step (previous pose to it) of
// it. Of the groups' first components, the one with the highest robust
// likelihood plus the log of its group's weight wins. Why: on KITTI 06 the
// 5-point mixture has held hypotheses in two groups 6 degrees apart with
// equal weights; linearised in the wrong group, the gate kept the wrong
// measurements and the wrong group won (ATE Sim3 5.3 m against 2.1).
template <int D>
size_t LinearisationComponent(const SE3GaussianMixture& q, const Particle& particle,
                              const SensorModel& sensor, const FrameMeasurements& frame,
                              const std::vector<PoseMeasurement>& measurements, double gate,
                              double gate_1dof) {
  if (q.size() == 1) return 0;
  std::vector<size_t> order(q.size());
  for (size_t j = 0; j < q.size(); ++j) order[j] = j;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return q.weight(a) > q.weight(b); });
  std::vector<size_t> firsts;
  std::vector<double> mass;
  for (size_t j : order) {
    bool placed = false;
    for (size_t g = 0; g < firsts.size() && !placed; ++g) {
      const SE3& T_g = q.mean(firsts[g]);
      const Vector6d d = (T_g.Inverse() * q.mean(j)).Log();
      const double step = (particle.T_w_c.Inverse() * T_g).translation().norm();
      if (d.tail<3>().norm() < M_PI / 180 && d.head<3>().norm() <= 0.2 * step + 1e-3) {
        mass[g] += q.weight(j);
        placed = true;
      }
    }
    if (!placed) {
      firsts.push_back(j);
      mass.push_back(q.weight(j));
    }
  }
  if (firsts.size() == 1) return firsts[0];
  size_t best = firsts[0];
  double best_score = -std::numeric_limits<double>::infinity();
  for (size_t g = 0; g < firsts.size(); ++g) {
    const double score = std::log(mass[g]) +
                         RobustLogLikelihood<D>(sensor, frame, measurements, q.mean(firsts[g]), gate,
                                                gate_1dof);
    if (score > best_score) {
      best = firsts[g];
      best_score = score;
    }
  }
  return best;
}

}  // namespace

SE3GaussianMixture UpdatePoseWithLandmarks(const Particle& particle, const SE3GaussianMixture& prior,
                                           const ProposalContext& context,
                                           const PoseUpdateOptions& options, int* used_out) {
  if (prior.empty()) throw std::invalid_argument("UpdatePoseWithLandmarks: empty prior");
  std::string invalid;
  if (!options.IsValid(&invalid)) throw std::invalid_argument("UpdatePoseWithLandmarks: " + invalid);
  const SensorModel& sensor = *context.sensor;
  const FrameMeasurements& frame = *context.frame;
  const int dim = sensor.Dim();
  const double gate = dim == 2 ? options.gate_chi2_2dof : options.gate_chi2_3dof;
  const Vector6d floor = (Vector6d() << Eigen::Vector3d::Constant(1e-5), Eigen::Vector3d::Constant(1e-6)).finished();
  std::vector<PoseMeasurement> measurements;
  measurements.reserve(frame.features.size());
  ParticleLandmarks landmarks(particle);  // outlives the pointers in measurements
  for (size_t k = 0; k < frame.features.size(); ++k) {
    const Landmark* l = landmarks.Find(LandmarkIdOf(context, k));
    if (!l) continue;
    PoseMeasurement m{l, Eigen::Vector3d::Zero()};
    m.epipolar = options.epipolar_first_sightings && sensor.kind == SensorKind::kMono &&
                 l->kind == LandmarkKind::kInverseDepth && l->num_observed <= 1;
    if (sensor.MeasurementOf(frame.features[k], &m.z)) measurements.push_back(m);
  }
  // Gauss-Newton on one component r, in its tangent: T = T_r Exp(delta).
  const double gate_1dof = options.gate_chi2_1dof;
  const size_t r = dim == 2 ? LinearisationComponent<2>(prior, particle, sensor, frame, measurements,
                                                        gate, gate_1dof)
                            : LinearisationComponent<3>(prior, particle, sensor, frame, measurements,
                                                        gate, gate_1dof);
  const SE3& T_r = prior.mean(r);
  const Matrix6d prior_info = prior.covariance(r).inverse();
  Vector6d delta = Vector6d::Zero();
  Matrix6d Sigma = prior.covariance(r);
  // The measurement terms of the last pass, linearised at T_r Exp(delta_lin).
  Matrix6d A_m = Matrix6d::Zero();
  Vector6d b_m = Vector6d::Zero();
  Vector6d delta_lin = Vector6d::Zero();
  int used = 0;
  for (int it = 0; it < options.iterations; ++it) {
    const SE3 T_k = T_r * SE3::Exp(delta);
    A_m.setZero();
    b_m.setZero();
    used = dim == 2 ? AddPoseTerms<2>(sensor, frame, measurements, T_k, Sigma, gate, gate_1dof, &A_m, &b_m)
                    : AddPoseTerms<3>(sensor, frame, measurements, T_k, Sigma, gate, gate_1dof, &A_m, &b_m);
    if (used < options.min_measurements) break;
    delta_lin = delta;
    Eigen::LDLT<Matrix6d> A_ldlt(prior_info + A_m);
    delta += A_ldlt.solve(b_m - prior_info * delta);
    Sigma = A_ldlt.solve(Matrix6d::Identity());
  }
  // Too few measurements, or (below) no finite weight: the prior, floored.
  auto floored_prior = [&] {
    if (used_out) *used_out = 0;
    SE3GaussianMixture p;
    for (size_t j = 0; j < prior.size(); ++j)
      p.Add(prior.mean(j), RegularizeCovariance(prior.covariance(j), floor), prior.weight(j));
    return p;
  };
  if (used < options.min_measurements) return floored_prior();
  if (used_out) *used_out = used;
  // A mixture prior (one component is the same with w = 1): the posterior of each component under the same
  // linearised measurements (information A_m, and b = b_m + A_m delta_lin in
  // r's tangent: the terms were linearised at delta_lin), with its weight
  // times its marginal likelihood:
  //   Lambda_j = S_j^-1 + A_m, eta_j = S_j^-1 d_j + b, delta_j = Lambda_j^-1 eta_j,
  //   log w'_j = log w_j - (log|S_j| + log|Lambda_j| - eta_j^T delta_j + d_j^T S_j^-1 d_j) / 2,
  // d_j = Log(T_r^-1 T_j). S_j is used as if given in r's tangent (exact to
  // first order within r's group, 1 degree). For r itself this is the
  // Gauss-Newton step above: delta_lin + Lambda^-1 (b_m - S^-1 delta_lin) =
  // Lambda^-1 (b_m + A_m delta_lin). Components outside r's group are
  // measured by the terms linearised at r, far from them, and their weights
  // vanish: in effect the choice of r is a hard choice per particle.
  const Vector6d b = b_m + A_m * delta_lin;
  std::vector<double> log_w(prior.size());
  std::vector<Vector6d> means(prior.size());
  std::vector<Matrix6d> covs(prior.size());
  double max_log_w = -std::numeric_limits<double>::infinity();
  for (size_t j = 0; j < prior.size(); ++j) {
    const Eigen::LDLT<Matrix6d> S_ldlt(prior.covariance(j));
    const Vector6d d = j == r ? Vector6d::Zero() : Vector6d((T_r.Inverse() * prior.mean(j)).Log());
    const Matrix6d S_inv = S_ldlt.solve(Matrix6d::Identity());
    const Eigen::LDLT<Matrix6d> L_ldlt(S_inv + A_m);
    const Vector6d eta = S_inv * d + b;
    means[j] = L_ldlt.solve(eta);
    covs[j] = L_ldlt.solve(Matrix6d::Identity());
    const double log_det_S = S_ldlt.vectorD().array().log().sum();
    const double log_det_L = L_ldlt.vectorD().array().log().sum();
    log_w[j] = std::log(prior.weight(j)) -
               0.5 * (log_det_S + log_det_L - eta.dot(means[j]) + d.dot(S_inv * d));
    if (std::isfinite(log_w[j])) max_log_w = std::max(max_log_w, log_w[j]);
  }
  SE3GaussianMixture q;
  for (size_t j = 0; j < prior.size(); ++j) {
    if (!std::isfinite(log_w[j])) continue;
    const Vector6d& mean = j == r ? delta : means[j];
    const Matrix6d& cov = j == r ? Sigma : covs[j];
    q.Add(T_r * SE3::Exp(mean), RegularizeCovariance(cov, floor), std::exp(log_w[j] - max_log_w));
  }
  return q.empty() ? floored_prior() : q;
}

std::shared_ptr<const ParticleDensity> FastSlam2Proposal::PrepareParticle(const ParticleView& view) const {
  auto d = std::make_shared<MixtureDensity>();
  d->prior = OneComponent(prior_(*view.particle, context_));
  d->q = UpdatePoseWithLandmarks(*view.particle, d->prior, context_, options_);
  return d;
}

PoseSample FastSlam2Proposal::Sample(const ParticleView& view, CounterRng& rng) const {
  std::shared_ptr<const ParticleDensity> own;
  const MixtureDensity* d = SharedMixture(view);
  if (!d) {
    own = PrepareParticle(view);
    d = static_cast<const MixtureDensity*>(own.get());
  }
  PoseSample s;
  s.T_w_c = d->q.Sample(rng);
  s.log_q = d->q.LogDensity(s.T_w_c);
  s.log_prior = d->prior.LogDensity(s.T_w_c);
  return s;
}

}  // namespace rsslam
