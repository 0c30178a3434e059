// Small symmetric positive definite matrices (D <= 3, measurement
// covariances) inverted through a written-out Cholesky factor.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace rsslam {

// S = L L^T for a D x D symmetric S (D <= 3), written out: Eigen's LLT at
// fixed size still goes through runtime-sized blocks and a general
// triangular solve for a matrix right-hand side, and FastSLAM makes one of
// these per particle and measured feature, tens of thousands a KITTI frame
// (the landmark EKF update and FastSLAM 2.0's pose update).
// False when a pivot is not positive (S not positive definite), as Eigen's
// LLT, and also when it is NaN or infinite, where Eigen reports success. The inverse and
// log det follow from L; det L as one product is fine for pixel-unit S (it
// would underflow only with pivots near 1e-100).
template <int D>
inline bool CholeskyInverse(const Eigen::Matrix<double, D, D>& S, Eigen::Matrix<double, D, D>* S_inv,
                            double* log_det) {
  Eigen::Matrix<double, D, D> L = Eigen::Matrix<double, D, D>::Zero();
  double det_L = 1;
  for (int j = 0; j < D; ++j) {
    double d = S(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > 0) || !std::isfinite(d)) return false;
    L(j, j) = std::sqrt(d);
    det_L *= L(j, j);
    for (int i = j + 1; i < D; ++i) {
      double v = S(i, j);
      for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
      L(i, j) = v / L(j, j);
    }
  }
  // L^-1 by forward substitution (lower triangular), then S^-1 = L^-T L^-1.
  Eigen::Matrix<double, D, D> Li = Eigen::Matrix<double, D, D>::Zero();
  for (int j = 0; j < D; ++j) {
    Li(j, j) = 1 / L(j, j);
    for (int i = j + 1; i < D; ++i) {
      double v = 0;
      for (int k = j; k < i; ++k) v -= L(i, k) * Li(k, j);
      Li(i, j) = v / L(i, i);
    }
  }
  *S_inv = Li.transpose() * Li;
  *log_det = 2 * std::log(det_L);
  return true;
}

// r^T S^-1 r through the same factor by forward substitution (L y = r, the
// result |y|^2), without the inverse: a gate test. False as CholeskyInverse.
template <int D>
inline bool CholeskyMahalanobis(const Eigen::Matrix<double, D, D>& S, const Eigen::Matrix<double, D, 1>& r,
                                double* m2) {
  Eigen::Matrix<double, D, D> L = Eigen::Matrix<double, D, D>::Zero();
  Eigen::Matrix<double, D, 1> y;
  for (int j = 0; j < D; ++j) {
    double d = S(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > 0) || !std::isfinite(d)) return false;
    L(j, j) = std::sqrt(d);
    for (int i = j + 1; i < D; ++i) {
      double v = S(i, j);
      for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
      L(i, j) = v / L(j, j);
    }
    double v = r(j);
    for (int k = 0; k < j; ++k) v -= L(j, k) * y(k);
    y(j) = v / L(j, j);
  }
  *m2 = y.squaredNorm();
  return true;
}

}  // namespace rsslam
