// Small dense Levenberg-Marquardt over a model's tangent space, for refining a
// RANSAC hypothesis on its inliers (a handful of parameters, hundreds of
// residuals: Ceres' problem set-up would cost more than the solve). The
// Jacobian is by forward differences of the residual at model (+) delta, unless
// the problem gives its normal equations analytically.
// At the optimum, the first-order covariance of the parameters under
// independent residual noise sigma is sigma^2 (J^T J)^-1 (Hartley & Zisserman,
// 2nd ed., Result 5.10: the inverse Hessian of the Gauss-Newton cost).
#pragma once

#include <Eigen/Core>
#include <functional>

namespace rsslam {

struct LeastSquaresProblem {
  int dim = 0;
  // Residuals (px) at the current model moved by delta (size dim).
  std::function<void(const Eigen::VectorXd& delta, Eigen::VectorXd* r)> residuals;
  // Moves the current model by delta (the (+) of the tangent space).
  std::function<void(const Eigen::VectorXd& delta)> apply;
  // Optional: the Gauss-Newton terms at the current model (delta = 0) from an
  // analytic Jacobian, JtJ = J^T J and Jtr = J^T r, for the same residuals as
  // `residuals` (which still prices the trial steps). Unset: forward differences,
  // dim + 1 residual evaluations a step.
  std::function<void(Eigen::MatrixXd* JtJ, Eigen::VectorXd* Jtr)> normal_equations;
};

struct LeastSquaresSummary {
  bool success = false;   // false when the normal equations are singular
  int iterations = 0;
  double initial_cost = 0;  // 0.5 sum r^2
  double final_cost = 0;
};

// Runs up to max_iterations LM steps (0: none), then, if covariance is not
// null, sets it to sigma^2 (J^T J)^-1 at the final model.
LeastSquaresSummary SolveLeastSquares(const LeastSquaresProblem& problem, int max_iterations,
                                      double sigma, Eigen::MatrixXd* covariance);

// Orthonormal 3x2 basis of the plane orthogonal to the unit vector v: the
// tangent space of S^2 at v.
Eigen::Matrix<double, 3, 2> TangentBasisS2(const Eigen::Vector3d& v);

}  // namespace rsslam
