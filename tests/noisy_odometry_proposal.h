// A test proposal: the true relative motion between the previous and the
// current frame (from the simulator's ground truth) with Gaussian noise on
// the right, T = T_prev * T_rel_true * Exp(xi), xi ~ N(0, diag(s_t^2 I, s_r^2 I)).
// It is noisy odometry: the proposal is the motion model, so log_prior =
// log_q. The real proposals are in proposals/ (issue 5).
#pragma once

#include <cmath>
#include <string>

#include "rsslam/core/proposal.h"
#include "rsslam/core/trajectory.h"
#include "rsslam/proposals/motion_proposals.h"

namespace rsslam::testing {

class NoisyOdometryProposal : public Proposal {
 public:
  NoisyOdometryProposal(Trajectory truth, double sigma_translation, double sigma_rotation)
      : truth_(std::move(truth)), sigma_t_(sigma_translation), sigma_r_(sigma_rotation) {}

  std::string name() const override { return "noisy_odometry"; }

  void Prepare(const ProposalContext& context) override {
    const SE3& a = truth_.at(static_cast<size_t>(context.previous_frame->frame_index)).T_w_c;
    const SE3& b = truth_.at(static_cast<size_t>(context.frame->frame_index)).T_w_c;
    T_prev_cur_ = a.Inverse() * b;
  }

  PoseSample Sample(const ParticleView& view, CounterRng& rng) const override {
    Vector6d xi;
    double log_q = -3.0 * std::log(2.0 * M_PI);
    for (int k = 0; k < 6; ++k) {
      const double s = k < 3 ? sigma_t_ : sigma_r_;
      const double n = rng.Normal();
      xi[k] = s * n;
      log_q += -0.5 * n * n - std::log(s);
    }
    PoseSample sample;
    sample.T_w_c = view.particle->T_w_c * T_prev_cur_ * SE3::Exp(xi);
    sample.log_q = log_q;
    sample.log_prior = log_q;
    return sample;
  }

 private:
  Trajectory truth_;
  double sigma_t_, sigma_r_;
  SE3 T_prev_cur_;
};

// The same noisy odometry as a Gaussian motion prior, for FastSLAM 2.0
// (FastSlam2Proposal updates it with the frame's measurements).
inline MotionPrior NoisyOdometryPrior(Trajectory truth, double sigma_translation,
                                      double sigma_rotation) {
  Vector6d s;
  s << Eigen::Vector3d::Constant(sigma_translation), Eigen::Vector3d::Constant(sigma_rotation);
  const Matrix6d S = s.cwiseAbs2().asDiagonal();
  return [truth = std::move(truth), S](const Particle& particle, const ProposalContext& context) {
    const SE3& a = truth.at(static_cast<size_t>(context.previous_frame->frame_index)).T_w_c;
    const SE3& b = truth.at(static_cast<size_t>(context.frame->frame_index)).T_w_c;
    return GaussianPosePrior{particle.T_w_c * (a.Inverse() * b), S};
  };
}

}  // namespace rsslam::testing
