#include "rsslam/proposals/imu_proposal.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rsslam {

bool ImuProposalOptions::IsValid(std::string* error) const {
  if (!gravity_w.allFinite()) {
    if (error) *error = "imu: gravity_w must be finite";
    return false;
  }
  if (!(sigma_accel > 0) || !(sigma_gyro > 0) || !(sigma_velocity > 0)) {
    if (error) *error = "imu: sigma_accel, sigma_gyro and sigma_velocity must be positive";
    return false;
  }
  return fallback.IsValid(error);
}

void IntegrateImu(const std::vector<ImuSample>& imu, double t_prev, double t_curr,
                  const Eigen::Vector3d& g_w, SE3* T_w_b, Eigen::Vector3d* v_w_b) {
  Eigen::Matrix3d R = T_w_b->rotation();
  Eigen::Vector3d p = T_w_b->translation();
  Eigen::Vector3d v = *v_w_b;
  double t = t_prev;
  auto step = [&](const ImuSample& s, double dt) {
    // UAV seed paper eq. 4: constant acceleration over the sample interval.
    const Eigen::Vector3d a_w = R * s.accel + g_w;
    p += v * dt + 0.5 * a_w * dt * dt;
    v += a_w * dt;
    R = ProjectToSO3(R * ExpSO3(s.gyro * dt));
  };
  const ImuSample* last = nullptr;
  for (const ImuSample& s : imu) {
    if (s.timestamp <= t_prev) continue;
    const double end = std::min(s.timestamp, t_curr);
    if (end > t) step(s, end - t);
    t = std::max(t, end);
    last = &s;
  }
  if (last && t < t_curr) step(*last, t_curr - t);
  *T_w_b = SE3(R, p);
  *v_w_b = v;
}

namespace {

// The stored velocity is the body twist xi with Exp(xi dt) the motion of the
// last interval (particle.h); the world velocity of the camera at its end is
// R_w_c R_rel^T t_rel / dt with (R_rel, t_rel) = Exp(xi dt).
Eigen::Vector3d WorldVelocity(const Vector6d& xi, const Eigen::Matrix3d& R_w_c, double dt) {
  const SE3 rel = SE3::Exp(xi * dt);
  return R_w_c * rel.rotation().transpose() * rel.translation() / dt;
}
}  // namespace

ImuProposal::ImuProposal(const ImuProposalOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
}

void ImuProposal::Prepare(const ProposalContext& context) {
  context_ = context;
  stats_ = ProposalStats();
  stats_.num_hypotheses = 1;
  if (context.frame->imu.empty()) stats_.degeneracy = ToString(ProposalDegeneracy::kNoImu);
}

SE3GaussianMixture ImuProposal::Density(const Particle& particle, Eigen::Vector3d* v_w_c_out) const {
  const double dt = std::max(context_.dt, 1e-3);
  SE3GaussianMixture q;
  if (context_.frame->imu.empty()) {
    q.Add(PredictConstantVelocity(particle, context_.dt),
          ConstantVelocityCovariance(options_.fallback, context_.dt), 1.0);
    if (v_w_c_out) *v_w_c_out = WorldVelocity(particle.velocity, particle.T_w_c.rotation(), dt);
    return q;
  }
  const SE3 T_c_b = options_.T_b_c.Inverse();
  const Eigen::Vector3d p_c_b = T_c_b.translation();  // IMU origin in the camera frame
  const Eigen::Vector3d omega_c0 = particle.velocity.tail<3>();
  const Eigen::Vector3d v_w_c0 = WorldVelocity(particle.velocity, particle.T_w_c.rotation(), dt);
  // Rigid lever arm: v_b = v_c + R_w_c (omega_c x p_c_b).
  Eigen::Vector3d v_w_b = v_w_c0 + particle.T_w_c.rotation() * omega_c0.cross(p_c_b);
  SE3 T_w_b = particle.T_w_c * T_c_b;
  // The stored velocity is the mean over the last interval, half an interval
  // old: advance it with that interval's mean acceleration.
  const std::vector<ImuSample>& last_imu = context_.previous_frame->imu;
  if (!last_imu.empty()) {
    Eigen::Vector3d f_b = Eigen::Vector3d::Zero();
    for (const ImuSample& s : last_imu) f_b += s.accel;
    f_b /= static_cast<double>(last_imu.size());
    v_w_b += (T_w_b.rotation() * f_b + options_.gravity_w) * (0.5 * dt);
  }
  IntegrateImu(context_.frame->imu, context_.previous_frame->timestamp, context_.frame->timestamp,
               options_.gravity_w, &T_w_b, &v_w_b);
  const SE3 T_w_c = T_w_b * options_.T_b_c;
  const Eigen::Vector3d omega_c = T_c_b.rotation() * context_.frame->imu.back().gyro;
  if (v_w_c_out) *v_w_c_out = v_w_b - T_w_c.rotation() * omega_c.cross(p_c_b);
  const double st2 = std::pow(options_.sigma_velocity * dt, 2) + std::pow(0.5 * options_.sigma_accel * dt * dt, 2);
  const double sr2 = std::pow(options_.sigma_gyro * dt, 2);
  Vector6d diag;
  diag << Eigen::Vector3d::Constant(st2), Eigen::Vector3d::Constant(sr2);
  q.Add(T_w_c, diag.asDiagonal(), 1.0);
  return q;
}

PoseSample ImuProposal::Sample(const ParticleView& view, CounterRng& rng) const {
  Eigen::Vector3d v_w_c;
  const SE3GaussianMixture q = Density(*view.particle, &v_w_c);
  PoseSample s;
  s.T_w_c = q.Sample(rng);
  s.log_q = q.LogDensity(s.T_w_c);
  s.log_prior = s.log_q;  // the IMU prediction is the motion model
  // The velocity is left to the filter (Log(T_prev^-1 T) / dt of the sampled
  // pose): the weighting then corrects it with the images, where carrying
  // the integrated velocity would keep its initial error for ever.
  return s;
}

}  // namespace rsslam
