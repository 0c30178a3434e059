// Motion-model proposals (issue 5, item 5) and the pieces every proposal of
// proposals/ shares: Gaussian (mixture) densities on SE(3) and the names of
// the degenerate cases.
//
//  constant_velocity  the baseline RS-SLAM replaces (Davison et al.,
//                     MonoSLAM, PAMI 2007, sec. 3.2: constant velocity with
//                     white acceleration noise): T = T_prev Exp(v dt) Exp(e),
//                     e ~ N(0, diag(s_a^2 I, s_w^2 I) dt^4), i.e. the impulse
//                     a dt acting for dt.
//  fastslam2          Montemerlo et al., "FastSLAM 2.0", IJCAI 2003, eq. 11-13:
//                     a Gaussian motion prior (constant velocity unless one
//                     is handed in) updated by the frame's
//                     measurements of the particle's own landmarks,
//                     Sigma = (Sigma_p^-1 + sum H^T Q^-1 H)^-1 with
//                     Q = H_l P H_l^T + R, the mean found by a few Gauss-Newton
//                     iterations; the pose is drawn from N(mean, Sigma).
//
// Densities are over the right-perturbation tangent of se3.h: a Gaussian
// "at" T_mean with covariance S is T = T_mean Exp(xi), xi ~ N(0, S), and its
// log density at T is log N(Log(T_mean^-1 T); 0, S) (the Jacobian of Log is
// 1 + O(|xi|^2), neglected).
#pragma once

#include <Eigen/Cholesky>
#include <functional>
#include <string>
#include <vector>

#include "rsslam/core/proposal.h"

namespace rsslam {

// What made a frame degenerate for a proposal (issue 5, item 6).
enum class ProposalDegeneracy {
  kNone,
  kTooFewMatches,   // fewer correspondences / map points than the solver needs
  kStandstill,      // no parallax and (nearly) no rotation
  kPureRotation,    // no parallax, but rotation
  kLowInlierRatio,  // RANSAC found no model with enough support
  kNoImu,           // imu: no samples between the frames
  kInitialising,    // monocular: too little parallax yet to set the map's unit
};
// "none" (ToString gives "" for kNone in ProposalStats::degeneracy),
// "too_few_matches", "standstill", "pure_rotation", "low_inlier_ratio", "no_imu",
// "initialising".
const char* ToString(ProposalDegeneracy degeneracy);

// log N(x; 0, S) from the Cholesky factor of S; -inf when S is not positive definite.
double LogGaussian(const Eigen::VectorXd& x, const Eigen::LLT<Eigen::MatrixXd>& llt);
// A covariance made safe to factor: symmetrised, NaN-free, eigenvalues
// floored at floor^2 per axis (floor: 6 stds, 3 translation then 3 rotation).
Matrix6d RegularizeCovariance(const Matrix6d& S, const Vector6d& floor_std);

// A weighted mixture of Gaussians on SE(3); with one component, a Gaussian.
class SE3GaussianMixture {
 public:
  // weight > 0 (need not be normalised); S symmetric positive definite.
  void Add(const SE3& T_mean, const Matrix6d& S, double weight);
  bool empty() const { return components_.empty(); }
  size_t size() const { return components_.size(); }
  const SE3& mean(size_t k) const { return components_[k].T_mean; }
  const Matrix6d& covariance(size_t k) const { return components_[k].S; }
  double weight(size_t k) const { return components_[k].weight; }

  // Picks a component by weight, then draws from it. *component, if given,
  // receives its index.
  SE3 Sample(CounterRng& rng, size_t* component = nullptr) const;
  // log q(T) = log sum_k w_k N(Log(T_k^-1 T); 0, S_k).
  double LogDensity(const SE3& T) const;

 private:
  struct Component {
    SE3 T_mean;
    Matrix6d S;
    Matrix6d L;  // lower Cholesky factor
    Eigen::LLT<Eigen::MatrixXd> llt;
    double weight = 0;
  };
  std::vector<Component> components_;
  double total_weight_ = 0;
};

// PrepareParticle's result for the proposals that draw from a mixture: the
// mixture, and (fastslam2) the prior whose density the weight needs.
struct MixtureDensity : ParticleDensity {
  SE3GaussianMixture q;
  SE3GaussianMixture prior;  // empty when the filter's own prior is used
};
// view.density as a MixtureDensity, or nullptr when the filter handed none.
// std::logic_error when it is of another type.
const MixtureDensity* SharedMixture(const ParticleView& view);

// Constant-velocity prediction T_prev Exp(v dt) and its covariance.
struct ConstantVelocityOptions {
  // MonoSLAM's hand-held values (Davison et al. 2007, sec. 3.2 / their code:
  // 4 m/s^2, 6 rad/s^2): std of the white linear and angular acceleration.
  double sigma_accel_linear = 4.0;   // m/s^2
  double sigma_accel_angular = 6.0;  // rad/s^2
  bool IsValid(std::string* error) const;
};
SE3 PredictConstantVelocity(const Particle& particle, double dt);
// diag(s_a^2 I, s_w^2 I) dt^4, dt floored at 1 ms.
Matrix6d ConstantVelocityCovariance(const ConstantVelocityOptions& options, double dt);

class ConstantVelocityProposal : public Proposal {
 public:
  explicit ConstantVelocityProposal(const ConstantVelocityOptions& options);
  std::string name() const override { return "constant_velocity"; }
  void Prepare(const ProposalContext& context) override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  // The density of Sample for `particle` (the particle's state at the
  // previous frame): a one-component mixture.
  SE3GaussianMixture Density(const Particle& particle) const;

 private:
  ConstantVelocityOptions options_;
  double dt_ = 0;
  Matrix6d S_ = Matrix6d::Identity();
};

// FastSLAM 2.0's measurement update of a Gaussian pose prior (eq. 11-13):
// what fastslam2 does to the constant-velocity prior and what the RANSAC
// proposals' map_update does to each hypothesis.
struct PoseUpdateOptions {
  int iterations = 3;  // Gauss-Newton iterations of prior + reprojection terms
  // A measurement whose squared Mahalanobis distance against Q + H Sigma H^T
  // exceeds the chi-square 99.9% quantile is left out (outliers, mismatches).
  double gate_chi2_1dof = 10.83;  // epipolar terms (below)
  double gate_chi2_2dof = 13.82;
  double gate_chi2_3dof = 16.27;
  int min_measurements = 3;  // fewer: sample the prior
  // A monocular landmark seen once (inverse depth, its depth still the
  // prior's) enters as its pixel's distance to the epipolar line, 1 dof:
  // residual and pose Jacobian along the normal to dz/drho, predicted at the
  // depth triangulated at the pose, its variance without the depth's.
  // Linearised at the prior depth, its full 2-dof term pulls the pose
  // towards that depth: on KITTI 06, where a parked car passes close,
  // towards shorter steps. Off by default: rs_mono_5pt with map_update, ATE
  // Sim3, 5 seeds, off -> on (session 16): KITTI 06 0.528 -> 0.184 m, but 01 0.293 ->
  // 0.549 m and the demo street 0.70 -> 1.15 m (the prior depth also holds
  // their scale); fastslam2 01 0.62 -> 1.28 m, 06 fails either way (9.4 /
  // 3.1).
  bool epipolar_first_sightings = false;
  bool IsValid(std::string* error) const;
};

struct FastSlam2Options : PoseUpdateOptions {
  ConstantVelocityOptions prior;
  bool IsValid(std::string* error) const;
};

// A particle's Gaussian motion prior at this frame: T = T_mean Exp(xi),
// xi ~ N(0, S).
struct GaussianPosePrior {
  SE3 T_mean;
  Matrix6d S = Matrix6d::Identity();
};
// Called from Sample() on several threads at once: must not modify shared state.
using MotionPrior = std::function<GaussianPosePrior(const Particle&, const ProposalContext&)>;
// The constant-velocity prior of `options` (PredictConstantVelocity,
// ConstantVelocityCovariance).
MotionPrior ConstantVelocityPrior(const ConstantVelocityOptions& options);

// `prior` updated by the frame's measurements of the particle's own
// landmarks (context: the frame, the sensor and the landmark ids): the
// FastSLAM 2.0 update above. A mixture prior gives the mixture posterior:
// Gauss-Newton at one component, chosen by the measurements among groups of
// nearby components, then every component updated by the same linearised
// measurements and reweighted by its marginal likelihood (the Gaussian-sum
// filter's update, Alspach and Sorenson 1972). Covariances are floored at
// 1e-5 m / 1e-6 rad. *used, if given: the measurements inside the gate;
// below options.min_measurements the prior itself is returned (floored) and
// *used is 0. Throws std::invalid_argument on an empty prior or invalid
// options.
SE3GaussianMixture UpdatePoseWithLandmarks(const Particle& particle, const SE3GaussianMixture& prior,
                                           const ProposalContext& context,
                                           const PoseUpdateOptions& options, int* used = nullptr);

class FastSlam2Proposal : public Proposal {
 public:
  // `prior` empty: the constant-velocity prior of options.prior.
  explicit FastSlam2Proposal(const FastSlam2Options& options, MotionPrior prior = {});
  std::string name() const override { return "fastslam2"; }
  void Prepare(const ProposalContext& context) override;
  std::shared_ptr<const ParticleDensity> PrepareParticle(const ParticleView& particle) const override;
  PoseSample Sample(const ParticleView& particle, CounterRng& rng) const override;
  ProposalStats stats() const override { return stats_; }
  // The measurement-updated Gaussian of `particle`; *used, if given, the
  // number of measurements that entered it.
  SE3GaussianMixture Density(const Particle& particle, int* used = nullptr) const;

 private:
  FastSlam2Options options_;
  MotionPrior prior_;
  ProposalContext context_;
  ProposalStats stats_;
};

}  // namespace rsslam
