// IMU proposal (issue 5, item 5; the UAV seed paper's eq. 4): the pose
// predicted by integrating the frame's accelerometer and gyro samples from
// the particle's previous pose and velocity,
//   p <- p + v dt + (R a + g) dt^2 / 2,  v <- v + (R a + g) dt,  R <- R Exp(w dt),
// one step per sample (zero-order hold), in the IMU frame b with
// T_w_b = T_w_c T_b_c^-1, with Gaussian noise on the result.
#pragma once

#include <string>

#include "rsslam/proposals/motion_proposals.h"

namespace rsslam {

struct ImuProposalOptions {
  Eigen::Vector3d gravity_w = Eigen::Vector3d(0, 0, -9.81);  // m/s^2, world frame
  SE3 T_b_c;  // the camera in the IMU frame (EuRoC: T_b_c of the dataset)
  // Noise of the prediction: std of the mean specific force error over a
  // frame (bias, noise), of the mean angular rate error, and of the
  // velocity the particle starts from.
  double sigma_accel = 0.1;     // m/s^2 (n_a)
  double sigma_gyro = 0.005;    // rad/s (n_w)
  double sigma_velocity = 0.05;  // m/s
  // Frames without IMU samples: the constant-velocity proposal.
  ConstantVelocityOptions fallback;
  bool IsValid(std::string* error) const;
};

class ImuProposal : public Proposal {
 public:
  explicit ImuProposal(const ImuProposalOptions& options);
  std::string name() const override { return "imu"; }
  void Prepare(const ProposalContext& context) override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override { return stats_; }
  // The Gaussian Sample draws from, and the world velocity of the camera it
  // predicts at this frame.
  SE3GaussianMixture Density(const Particle& particle, Eigen::Vector3d* v_w_c = nullptr) const;

 private:
  ImuProposalOptions options_;
  ProposalContext context_;
  ProposalStats stats_;
};

// Integrates `frame_imu` (timestamps in (t_prev, t_curr]) from the IMU
// state (T_w_b, v_w_b) at t_prev to t_curr; the last sample is held to
// t_curr. Returns the state at t_curr.
void IntegrateImu(const std::vector<ImuSample>& frame_imu, double t_prev, double t_curr,
                  const Eigen::Vector3d& gravity_w, SE3* T_w_b, Eigen::Vector3d* v_w_b);

}  // namespace rsslam
