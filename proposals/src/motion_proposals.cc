#include "rsslam/proposals/motion_proposals.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rsslam {

const char* ToString(ProposalDegeneracy degeneracy) {
  switch (degeneracy) {
    case ProposalDegeneracy::kNone: return "none";
    case ProposalDegeneracy::kTooFewMatches: return "too_few_matches";
    case ProposalDegeneracy::kStandstill: return "standstill";
    case ProposalDegeneracy::kPureRotation: return "pure_rotation";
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

bool FastSlam2Options::IsValid(std::string* error) const {
  if (!prior.IsValid(error)) return false;
  if (iterations < 1 || min_measurements < 1 || !(gate_chi2_2dof > 0) || !(gate_chi2_3dof > 0)) {
    if (error) *error = "fastslam2: iterations and min_measurements must be >= 1, gates positive";
    return false;
  }
  return true;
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

SE3GaussianMixture FastSlam2Proposal::Density(const Particle& particle, int* used_out) const {
  return Update(particle, prior_(particle, context_), used_out);
}

namespace {

// A measurement of one of the particle's landmarks, looked up once for all
// the Gauss-Newton iterations.
struct PoseMeasurement {
  const Landmark* landmark;
  Eigen::Vector3d z;
};

// One Gauss-Newton pass of the FastSLAM 2.0 pose update (eq. 11-13) at T_k,
// with D-dimensional measurements in fixed-size matrices: adds
// H^T Q^-1 H to *A and H^T Q^-1 r to *b for every measurement inside the
// gate; returns how many were.
template <int D>
int AddPoseTerms(const SensorModel& sensor, double pixel_sigma,
                 const std::vector<PoseMeasurement>& measurements, const SE3& T_k,
                 const Matrix6d& Sigma, double gate, Matrix6d* A, Vector6d* b) {
  using MatD = Eigen::Matrix<double, D, D>;
  using VecD = Eigen::Matrix<double, D, 1>;
  int used = 0;
  for (const PoseMeasurement& m : measurements) {
    const Prediction pred = Predict(sensor, *m.landmark, T_k, /*want_pose_jacobian=*/true);
    if (!pred.valid) continue;
    const Eigen::Matrix<double, D, 6> H = pred.H_pose.topRows<D>();
    const Eigen::Matrix<double, D, 3> Hl = pred.H_landmark.topRows<D>();
    const VecD r = (m.z - pred.z).head<D>();
    const MatD R = sensor.Noise(m.z, pixel_sigma).topLeftCorner<D, D>();
    const MatD Q = Hl * m.landmark->P * Hl.transpose() + R;
    const MatD S = Q + H * Sigma * H.transpose();
    const Eigen::LDLT<MatD> S_ldlt(S);
    if (S_ldlt.info() != Eigen::Success) continue;
    const double m2 = r.dot(S_ldlt.solve(r));
    if (!(m2 <= gate)) continue;  // outlier against the current pose belief
    // Q is D x D symmetric positive definite: the closed-form inverse, where
    // an LDLT solve with a 6-column right-hand side took Eigen's blocked path.
    const Eigen::Matrix<double, D, 6> Qinv_H = Q.inverse() * H;
    A->noalias() += H.transpose() * Qinv_H;
    b->noalias() += Qinv_H.transpose() * r;
    ++used;
  }
  return used;
}

}  // namespace

SE3GaussianMixture FastSlam2Proposal::Update(const Particle& particle, const GaussianPosePrior& prior,
                                             int* used_out) const {
  const SensorModel& sensor = *context_.sensor;
  const FrameMeasurements& frame = *context_.frame;
  const int dim = sensor.Dim();
  const double gate = dim == 2 ? options_.gate_chi2_2dof : options_.gate_chi2_3dof;
  std::vector<PoseMeasurement> measurements;
  measurements.reserve(frame.features.size());
  ParticleLandmarks landmarks(particle);  // outlives the pointers in measurements
  for (size_t k = 0; k < frame.features.size(); ++k) {
    const Landmark* l = landmarks.Find(LandmarkIdOf(context_, k));
    if (!l) continue;
    PoseMeasurement m{l, Eigen::Vector3d::Zero()};
    if (sensor.MeasurementOf(frame.features[k], &m.z)) measurements.push_back(m);
  }
  const Matrix6d prior_info = prior.S.inverse();
  Vector6d delta = Vector6d::Zero();
  Matrix6d Sigma = prior.S;
  int used = 0;
  for (int it = 0; it < options_.iterations; ++it) {
    const SE3 T_k = prior.T_mean * SE3::Exp(delta);
    Matrix6d A = prior_info;
    Vector6d b = -prior_info * delta;
    const double s = frame.pixel_sigma;
    used = dim == 2 ? AddPoseTerms<2>(sensor, s, measurements, T_k, Sigma, gate, &A, &b)
                    : AddPoseTerms<3>(sensor, s, measurements, T_k, Sigma, gate, &A, &b);
    if (used < options_.min_measurements) {
      used = 0;
      delta.setZero();
      Sigma = prior.S;
      break;
    }
    Eigen::LDLT<Matrix6d> A_ldlt(A);
    delta += A_ldlt.solve(b);
    Sigma = A_ldlt.solve(Matrix6d::Identity());
  }
  if (used_out) *used_out = used;
  SE3GaussianMixture q;
  const Vector6d floor = (Vector6d() << Eigen::Vector3d::Constant(1e-5), Eigen::Vector3d::Constant(1e-6)).finished();
  q.Add(prior.T_mean * SE3::Exp(delta), RegularizeCovariance(Sigma, floor), 1.0);
  return q;
}

PoseSample FastSlam2Proposal::Sample(const ParticleView& view, CounterRng& rng) const {
  const GaussianPosePrior p = prior_(*view.particle, context_);
  const SE3GaussianMixture q = Update(*view.particle, p, nullptr);
  PoseSample s;
  s.T_w_c = q.Sample(rng);
  s.log_q = q.LogDensity(s.T_w_c);
  SE3GaussianMixture prior;
  prior.Add(p.T_mean, p.S, 1.0);
  s.log_prior = prior.LogDensity(s.T_w_c);
  return s;
}

}  // namespace rsslam
