#include "rsslam/proposals/stereo_two_view.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cassert>
#include <cmath>
#include <limits>

namespace rsslam {
namespace {

constexpr double kMinDepth = 1e-6;

// Huber weight and cost of a whitened residual of squared norm e2.
double HuberWeight(double e2, double k) { return e2 <= k * k ? 1.0 : k / std::sqrt(e2); }
double HuberCost(double e2, double k) {
  return e2 <= k * k ? 0.5 * e2 : k * std::sqrt(e2) - 0.5 * k * k;
}

// One point's Gauss-Newton blocks: U (its own 3x3), C (motion x point) and
// its gradient g; the motion's V and g_T are summed by the caller.
struct PointBlocks {
  Eigen::Matrix3d U_inv = Eigen::Matrix3d::Zero();  // the damped U's inverse, for the step
  Eigen::Matrix<double, 6, 3> C = Eigen::Matrix<double, 6, 3>::Zero();  // motion x point
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  Eigen::Matrix3d U = Eigen::Matrix3d::Zero();
  bool valid = false;
};

class TwoViewProblem {
 public:
  TwoViewProblem(const std::vector<Eigen::Vector3d>& z_1, const std::vector<Eigen::Vector3d>& z_2,
                 const std::vector<int>& inliers, const StereoRig& rig, const Eigen::Matrix3d& whiten,
                 double huber)
      : z1_(z_1), z2_(z_2), inliers_(inliers), rig_(rig), whiten_(whiten), huber_(huber) {}

  // Robust cost of (T, X); infinite when a point is not in front of both rigs.
  double Cost(const SE3& T, const std::vector<Eigen::Vector3d>& X) const {
    const SE3 T_2_1 = T.Inverse();
    double cost = 0;
    for (size_t k = 0; k < inliers_.size(); ++k) {
      const int i = inliers_[k];
      const Eigen::Vector3d p_2 = T_2_1 * X[k];
      if (!(X[k].z() > kMinDepth) || !(p_2.z() > kMinDepth))
        return std::numeric_limits<double>::infinity();
      cost += HuberCost((whiten_ * (rig_.Project(X[k]) - z1_[i])).squaredNorm(), huber_);
      cost += HuberCost((whiten_ * (rig_.Project(p_2) - z2_[i])).squaredNorm(), huber_);
    }
    return cost;
  }

  // The blocks at (T, X): V and g_T for the motion, per point U, W, g.
  void Linearise(const SE3& T, const std::vector<Eigen::Vector3d>& X, Matrix6d* V, Vector6d* g_T,
                 std::vector<PointBlocks>* points) const {
    const SE3 T_2_1 = T.Inverse();
    const Eigen::Matrix3d R_2_1 = T_2_1.rotation();
    V->setZero();
    g_T->setZero();
    points->assign(inliers_.size(), PointBlocks());
    Eigen::Matrix3d J1, J2;
    Eigen::Matrix<double, 3, 6> C2;
    for (size_t k = 0; k < inliers_.size(); ++k) {
      const int i = inliers_[k];
      const Eigen::Vector3d p_2 = T_2_1 * X[k];
      if (!(X[k].z() > kMinDepth) || !(p_2.z() > kMinDepth)) continue;
      const Eigen::Vector3d r1 = whiten_ * (rig_.Project(X[k], &J1) - z1_[i]);
      const Eigen::Vector3d r2 = whiten_ * (rig_.Project(p_2, &J2) - z2_[i]);
      const double w1 = HuberWeight(r1.squaredNorm(), huber_);
      const double w2 = HuberWeight(r2.squaredNorm(), huber_);
      const Eigen::Matrix3d A1 = whiten_ * J1;        // dr1/dX
      const Eigen::Matrix3d A2 = whiten_ * J2;        // dr2/dp_2
      const Eigen::Matrix3d B2 = A2 * R_2_1;          // dr2/dX
      // p_2 = Exp(-xi) T^-1 X: dp_2 = -drho + [p_2]x dphi.
      C2 << -A2, A2 * Hat(p_2);
      PointBlocks& b = (*points)[k];
      b.valid = true;
      b.U = w1 * A1.transpose() * A1 + w2 * B2.transpose() * B2;
      b.C = w2 * C2.transpose() * B2;
      b.g = w1 * A1.transpose() * r1 + w2 * B2.transpose() * r2;
      V->noalias() += w2 * C2.transpose() * C2;
      g_T->noalias() += w2 * C2.transpose() * r2;
    }
  }

 private:
  const std::vector<Eigen::Vector3d>& z1_;
  const std::vector<Eigen::Vector3d>& z2_;
  const std::vector<int>& inliers_;
  const StereoRig& rig_;
  Eigen::Matrix3d whiten_;
  double huber_;
};

// The motion's Schur complement S = V - sum C U^-1 C^T and right-hand side
// b = -g_T + sum C U^-1 g (C: a point's motion x point block), each diagonal scaled by
// 1 + lambda (Marquardt's damping: a far point's depth, whose curvature
// goes as 1/z^4, moves as freely as a near one's); fills U_inv.
void ReducedSystem(const Matrix6d& V, const Vector6d& g_T, double lambda,
                   std::vector<PointBlocks>* points, Matrix6d* S, Vector6d* b) {
  *S = V;
  S->diagonal() *= 1 + lambda;
  *b = -g_T;
  for (PointBlocks& p : *points) {
    if (!p.valid) continue;
    Eigen::Matrix3d U = p.U;
    U.diagonal() *= 1 + lambda;
    p.U_inv = U.inverse();
    const Eigen::Matrix<double, 6, 3> CU = p.C * p.U_inv;
    S->noalias() -= CU * p.C.transpose();
    b->noalias() += CU * p.g;
  }
}

}  // namespace

StereoTwoViewResult RefineStereoTwoView(const std::vector<Eigen::Vector3d>& z_1,
                                        const std::vector<Eigen::Vector3d>& z_2,
                                        const std::vector<Eigen::Vector3d>& points_1,
                                        const std::vector<int>& inliers, const StereoRig& rig,
                                        const Eigen::Matrix3d& cov_z, double pixel_sigma,
                                        const StereoTwoViewOptions& options, SE3* T_1_2,
                                        Matrix6d* covariance) {
  assert(z_1.size() == z_2.size() && z_1.size() == points_1.size() && pixel_sigma > 0);
  StereoTwoViewResult result;
  if (inliers.size() < 3) return result;
  const Eigen::LLT<Eigen::Matrix3d> llt(cov_z);
  if (llt.info() != Eigen::Success) return result;
  // whiten = s L^-1 with cov_z = L L^T: |whiten r|^2 = s^2 r^T cov_z^-1 r, px^2.
  const Eigen::Matrix3d whiten = pixel_sigma * llt.matrixL().solve(Eigen::Matrix3d::Identity());
  const TwoViewProblem problem(z_1, z_2, inliers, rig, whiten, options.huber_px);

  SE3 T = *T_1_2;
  std::vector<Eigen::Vector3d> X(inliers.size());
  for (size_t k = 0; k < inliers.size(); ++k) X[k] = points_1[inliers[k]];
  double cost = problem.Cost(T, X);
  result.initial_cost = cost;
  if (!std::isfinite(cost)) return result;

  Matrix6d V, S;
  Vector6d g_T, b;
  std::vector<PointBlocks> points;
  double lambda = 1e-4;  // Marquardt's: relative to each diagonal entry
  bool relinearise = true;
  std::vector<Eigen::Vector3d> X_new(X.size());
  for (int it = 0; it < options.max_iterations; ++it) {
    if (relinearise) {
      problem.Linearise(T, X, &V, &g_T, &points);
      relinearise = false;
    }
    ReducedSystem(V, g_T, lambda, &points, &S, &b);
    const Vector6d step = S.ldlt().solve(b);
    if (!step.allFinite()) return result;  // T_1_2 untouched
    for (size_t k = 0; k < X.size(); ++k)
      X_new[k] = points[k].valid ? Eigen::Vector3d(X[k] - points[k].U_inv * (points[k].g +
                                                                              points[k].C.transpose() * step))
                                 : X[k];
    const SE3 T_new = T * SE3::Exp(step);
    const double new_cost = problem.Cost(T_new, X_new);
    ++result.iterations;
    if (new_cost < cost) {
      const double gain = cost - new_cost;
      T = T_new;
      T.Normalize();
      X.swap(X_new);
      cost = new_cost;
      lambda = std::max(lambda / 10, 1e-12);
      relinearise = true;
      // A relative decrease below 1e-6 is far below the noise. (A gain below
      // 1e-3 sigma^2, SolveLeastSquares' test since session 21, stopped the
      // Huber-weighted runs of many wrong matches here, which converge
      // linearly, too early.)
      if (gain < 1e-6 * cost || step.norm() < 1e-10) break;
    } else {
      lambda *= 10;
      if (lambda > 1e12) break;
    }
  }
  result.final_cost = cost;
  problem.Linearise(T, X, &V, &g_T, &points);
  ReducedSystem(V, g_T, 0.0, &points, &S, &b);
  // A motion the points do not fix (too few, or all on one ray) has a
  // near-singular S: an eigenvalue ratio below 1e-12 is a failure, not a
  // covariance of kilometres.
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(0.5 * (S + S.transpose()));
  if (eig.info() != Eigen::Success || !(eig.eigenvalues()(0) > 1e-12 * eig.eigenvalues()(5)) ||
      !T.Matrix().allFinite())
    return result;
  const Matrix6d cov = pixel_sigma * pixel_sigma * eig.eigenvectors() *
                       eig.eigenvalues().cwiseInverse().asDiagonal() *
                       eig.eigenvectors().transpose();
  if (!cov.allFinite()) return result;
  if (covariance) *covariance = cov;
  *T_1_2 = T;
  result.success = true;
  return result;
}

}  // namespace rsslam
