#include "rsslam/proposals/estimators.h"

#include <Eigen/SVD>
#include <cassert>
#include <cmath>
#include <limits>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/point_cloud/PointCloudAdapter.hpp>
#include <opengv/point_cloud/methods.hpp>
#include <opengv/relative_pose/CentralRelativeAdapter.hpp>
#include <opengv/relative_pose/methods.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/proposals/five_point_solver.h"
#include "rsslam/proposals/least_squares.h"

namespace rsslam {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRadToDeg = 180.0 / M_PI;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double na = a.norm(), nb = b.norm();
  if (na == 0 || nb == 0) return (na == nb) ? 0.0 : 180.0;
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

// Depths (d1, d2) with d1 f1 = d2 R f2 + t in least squares, in units of |f1|
// and |R f2| (the signs are what the cheirality tests need, so no square root);
// false when the rays are parallel.
bool TriangulateDepths(const Eigen::Vector3d& f1, const Eigen::Vector3d& Rf2,
                       const Eigen::Vector3d& t, double* d1, double* d2) {
  // Normal equations of [f1, -Rf2] (d1, d2)^T = t.
  const double aa = f1.squaredNorm(), bb = Rf2.squaredNorm(), ab = f1.dot(Rf2);
  const double det = aa * bb - ab * ab;
  if (!(det >= 1e-12 * aa * bb)) return false;
  const double at = f1.dot(t), bt = Rf2.dot(t);
  *d1 = (bb * at - ab * bt) / det;
  *d2 = (ab * at - aa * bt) / det;
  return true;
}

void SE3Distance(const SE3& a, const SE3& b, double* rot_deg, double* trans_m) {
  *rot_deg = RotationAngle(a.rotation().transpose() * b.rotation()) * kRadToDeg;
  *trans_m = (a.translation() - b.translation()).norm();
}

Eigen::Matrix3d OrthonormalRotation(const Eigen::Matrix3d& R) { return ProjectToSO3(R); }

// Gauss-Newton terms of M-dimensional reprojection residuals r_i =
// residual(i, p_i, &dr/dp) of the points p_i = T_inv (+) x_i under a right
// perturbation xi = [rho; phi] of the pose T: p_i = Exp(-xi) T_inv x_i, so
// dp_i = -drho + [p_i]x dphi. Points at or behind the camera count 0, as in
// the estimators' `residuals`.
template <int M, typename Residual>
void ReprojectionNormalEquations(const SE3& T_inv, const std::vector<Eigen::Vector3d>& x,
                                 const std::vector<int>& indices, const Residual& residual,
                                 Eigen::MatrixXd* JtJ, Eigen::VectorXd* Jtr) {
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  Eigen::Matrix<double, M, 3> Jp;
  Eigen::Matrix<double, M, 6> J;
  for (int i : indices) {
    const Eigen::Vector3d p = T_inv * x[i];
    if (!(p.z() > 1e-6)) continue;
    const Eigen::Matrix<double, M, 1> r = residual(i, p, &Jp);
    J << -Jp, Jp * Hat(p);
    H.noalias() += J.transpose() * J;
    g.noalias() += J.transpose() * r;
  }
  *JtJ = H;
  *Jtr = g;
}

}  // namespace

Eigen::Matrix3d RelativePose::Essential() const { return Hat(t_1_2) * R_1_2; }

const char* ToString(FivePointSolver solver) {
  switch (solver) {
    case FivePointSolver::kStewenius: return "stewenius";
    case FivePointSolver::kNister: return "nister";
    case FivePointSolver::kNisterSturm: return "nister_sturm";
  }
  return "?";
}

FivePointSolver FivePointSolverFromString(const std::string& name) {
  if (name == "stewenius") return FivePointSolver::kStewenius;
  if (name == "nister") return FivePointSolver::kNister;
  if (name == "nister_sturm") return FivePointSolver::kNisterSturm;
  throw InputError("", 0,
                   "unknown five-point solver '" + name +
                       "' (known: stewenius, nister, nister_sturm)");
}

// ---------------------------------------------------------------- 5-point

FivePointEstimator::FivePointEstimator(const std::vector<Eigen::Vector3d>* bearings_1,
                                       const std::vector<Eigen::Vector3d>* bearings_2,
                                       double focal_px, FivePointSolver solver,
                                       bool check_cheirality)
    : f1_(bearings_1), f2_(bearings_2), focal_px_(focal_px), solver_(solver),
      check_cheirality_(check_cheirality) {
  assert(f1_->size() == f2_->size() && focal_px > 0);
  const double tan_one_px = std::tan(1.0 / focal_px);
  tan2_one_px_ = tan_one_px * tan_one_px;
  x1_.resize(f1_->size());
  x2_.resize(f2_->size());
  for (size_t i = 0; i < f1_->size(); ++i) {
    x1_[i] = (*f1_)[i].head<2>() / (*f1_)[i].z();
    x2_[i] = (*f2_)[i].head<2>() / (*f2_)[i].z();
  }
}

int FivePointEstimator::CountInFront(const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                     const std::vector<int>& indices) const {
  int count = 0;
  for (int i : indices) {
    double d1, d2;
    if (TriangulateDepths((*f1_)[i], R * (*f2_)[i], t, &d1, &d2) && d1 > 0 && d2 > 0) ++count;
  }
  return count;
}

void FivePointEstimator::Estimate(const std::vector<int>& sample,
                                  std::vector<Model>* models) const {
  assert(sample.size() == 5);
  std::vector<Eigen::Matrix3d> essentials;
  if (solver_ == FivePointSolver::kNisterSturm) {
    Eigen::Vector3d b1[5], b2[5];
    for (int k = 0; k < 5; ++k) {
      b1[k] = (*f1_)[sample[k]];
      b2[k] = (*f2_)[sample[k]];
    }
    SolveFivePointNister(b1, b2, &essentials);
  } else {
    opengv::bearingVectors_t b1, b2;
    for (int i : sample) {
      b1.push_back((*f1_)[i]);
      b2.push_back((*f2_)[i]);
    }
    opengv::relative_pose::CentralRelativeAdapter adapter(b1, b2);
    if (solver_ == FivePointSolver::kStewenius) {
      const opengv::complexEssentials_t complex = opengv::relative_pose::fivept_stewenius(adapter);
      for (const auto& Ec : complex) {
        // Complex roots are not motions; real ones come with a zero imaginary part.
        if (Ec.imag().norm() > 1e-6 * Ec.real().norm()) continue;
        essentials.push_back(Ec.real());
      }
    } else {
      for (const auto& E : opengv::relative_pose::fivept_nister(adapter)) essentials.push_back(E);
    }
  }
  const Eigen::Matrix3d W = (Eigen::Matrix3d() << 0, -1, 0, 1, 0, 0, 0, 0, 1).finished();
  std::vector<int> all(sample.size());
  for (size_t k = 0; k < sample.size(); ++k) all[k] = sample[k];
  for (const Eigen::Matrix3d& E : essentials) {
    if (!E.allFinite() || E.norm() == 0) continue;
    // E = [t]x R: the four (R, t) of Hartley & Zisserman Result 9.19.
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
    if (U.determinant() < 0) U.col(2) *= -1;
    if (V.determinant() < 0) V.col(2) *= -1;
    const Eigen::Matrix3d Ra = U * W * V.transpose(), Rb = U * W.transpose() * V.transpose();
    const Eigen::Vector3d t = U.col(2);
    const Eigen::Matrix3d Rs[4] = {Ra, Ra, Rb, Rb};
    const Eigen::Vector3d ts[4] = {t, -t, t, -t};
    int best = -1, best_count = 0;
    for (int c = 0; c < 4; ++c) {
      const int count = CountInFront(Rs[c], ts[c], all);
      if (count > best_count) {
        best_count = count;
        best = c;
      }
    }
    if (best < 0) continue;
    RelativePose m;
    m.R_1_2 = Rs[best];
    m.t_1_2 = ts[best].normalized();
    models->push_back(m);
  }
}

// Written out with x = (x, y, 1): the scoring loop's inner kernel, 16
// multiplications instead of the 25 of two 3x3 products and the dot.
inline void FivePointEstimator::SampsonTerms(const Eigen::Matrix3d& E, int i, double* num,
                                             double* den) const {
  const double a = x1_[i].x(), b = x1_[i].y(), c = x2_[i].x(), d = x2_[i].y();
  const double u0 = E(0, 0) * c + E(0, 1) * d + E(0, 2);  // E x2
  const double u1 = E(1, 0) * c + E(1, 1) * d + E(1, 2);
  const double u2 = E(2, 0) * c + E(2, 1) * d + E(2, 2);
  const double v0 = E(0, 0) * a + E(1, 0) * b + E(2, 0);  // (E^T x1)_12
  const double v1 = E(0, 1) * a + E(1, 1) * b + E(2, 1);
  *num = a * u0 + b * u1 + u2;
  *den = u0 * u0 + u1 * u1 + v0 * v0 + v1 * v1;
}

double FivePointEstimator::SampsonResidual(const Eigen::Matrix3d& E, int i) const {
  double num, den;
  SampsonTerms(E, i, &num, &den);
  if (den <= 0) return kInf;
  return focal_px_ * num / std::sqrt(den);
}

double FivePointEstimator::SquaredError(const Model& m, int i) const {
  double e;
  SquaredErrors(m, kInf, i, i + 1, &e);
  return e;
}

void FivePointEstimator::SquaredErrors(const Model& m, double max_error, int begin, int end,
                                       double* e) const {
  const Eigen::Matrix3d E = m.Essential();
  const double f2 = focal_px_ * focal_px_;
  // The squared Sampson distance, f^2 num^2 / den: no square root. A loop of
  // its own, without the branchy cheirality test, so that it vectorises.
  for (int i = begin; i < end; ++i) {
    double num, den;
    SampsonTerms(E, i, &num, &den);
    e[i - begin] = den > 0 ? f2 * num * num / den : kInf;
  }
  // The cheirality test only where it can change the verdict.
  if (!check_cheirality_) return;
  for (int i = begin; i < end; ++i)
    if (e[i - begin] < max_error && !InFrontOrFar(m, i)) e[i - begin] = kInf;
}

bool FivePointEstimator::InFrontOrFar(const Model& m, int i) const {
  const Eigen::Vector3d& f1 = (*f1_)[i];
  const Eigen::Vector3d Rf2 = m.R_1_2 * (*f2_)[i];
  // A point with under one pixel of parallax (angle below 1/f rad) fits any
  // translation direction: tan(angle) = |f1 x Rf2| / f1.Rf2 < tan(1/f).
  const double c = f1.dot(Rf2);
  if (c > 0 && f1.cross(Rf2).squaredNorm() < tan2_one_px_ * c * c) return true;
  // TriangulateDepths' signs without its divisions (its determinant is positive).
  const Eigen::Vector3d& t = m.t_1_2;
  const double aa = f1.squaredNorm(), bb = Rf2.squaredNorm();
  if (!(aa * bb - c * c >= 1e-12 * aa * bb)) return false;
  const double at = f1.dot(t), bt = Rf2.dot(t);
  return bb * at - c * bt > 0 && c * at - aa * bt > 0;
}

bool FivePointEstimator::Refine(const std::vector<int>& inliers, double sigma_px,
                                int max_iterations, Model* m, Eigen::MatrixXd* covariance) const {
  if (static_cast<int>(inliers.size()) < kMinNumSamples) return false;
  Eigen::Matrix3d R = m->R_1_2;
  Eigen::Vector3d t = m->t_1_2.normalized();
  Eigen::Matrix<double, 3, 2> B = TangentBasisS2(t);
  auto moved = [&](const Eigen::VectorXd& d, Eigen::Matrix3d* Rn, Eigen::Vector3d* tn) {
    *Rn = R * ExpSO3(d.tail<3>());
    *tn = (t + B * d.head<2>()).normalized();
  };
  LeastSquaresProblem problem;
  problem.dim = 5;
  problem.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    Eigen::Matrix3d Rn;
    Eigen::Vector3d tn;
    moved(d, &Rn, &tn);
    const Eigen::Matrix3d E = Hat(tn) * Rn;
    r->resize(inliers.size());
    for (size_t k = 0; k < inliers.size(); ++k) {
      const double v = SampsonResidual(E, inliers[k]);
      (*r)[k] = std::isfinite(v) ? v : 0.0;
    }
  };
  problem.apply = [&](const Eigen::VectorXd& d) {
    moved(d, &R, &t);
    R = OrthonormalRotation(R);
    B = TangentBasisS2(t);
  };
  // Analytic Jacobian of the Sampson residual r = f n / sqrt(D), n = x1^T E x2,
  // D = |P u|^2 + |P v|^2 with u = E x2, v = E^T x1 and P keeping the first two
  // entries, by the chain rule through E: dr/dE = f / sqrt(D) G with
  // G = x1 x2^T - (n / D) (P u x2^T + x1 (P v)^T), and dr/dtheta_j = <dr/dE,
  // dE/dtheta_j>. Along `moved`, dE/d(dt_j) = [b_j]x R and dE/d(dphi_k) =
  // E [e_k]x: five 3x3 matrices, the same for every correspondence.
  problem.normal_equations = [&](Eigen::MatrixXd* JtJ, Eigen::VectorXd* Jtr) {
    const Eigen::Matrix3d E = Hat(t) * R;
    Eigen::Matrix<double, 5, 9> dE;  // row j: dE/dtheta_j, row-major
    for (int j = 0; j < 5; ++j) {
      const Eigen::Matrix3d D_j = j < 2 ? Eigen::Matrix3d(Hat(B.col(j)) * R)
                                        : Eigen::Matrix3d(E * Hat(Eigen::Vector3d::Unit(j - 2)));
      for (int k = 0; k < 9; ++k) dE(j, k) = D_j(k / 3, k % 3);
    }
    Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    Eigen::Matrix<double, 9, 1> G;
    for (int i : inliers) {
      const double x1a = x1_[i].x(), x1b = x1_[i].y(), x2a = x2_[i].x(), x2b = x2_[i].y();
      const double u0 = E(0, 0) * x2a + E(0, 1) * x2b + E(0, 2);
      const double u1 = E(1, 0) * x2a + E(1, 1) * x2b + E(1, 2);
      const double u2 = E(2, 0) * x2a + E(2, 1) * x2b + E(2, 2);
      const double v0 = E(0, 0) * x1a + E(1, 0) * x1b + E(2, 0);
      const double v1 = E(0, 1) * x1a + E(1, 1) * x1b + E(2, 1);
      const double n = x1a * u0 + x1b * u1 + u2;
      const double D = u0 * u0 + u1 * u1 + v0 * v0 + v1 * v1;
      if (!(D > 0)) continue;  // `residuals` sets such a residual to 0
      const double s = std::sqrt(D);
      const double r = focal_px_ * n / s;
      if (!std::isfinite(r)) continue;
      const double k = n / D, c = focal_px_ / s;
      // G_ab = p_a x2_b - x1_a q_b with p = x1 - k P u, q = k P v (x_3 = 1).
      const double p0 = x1a - k * u0, p1 = x1b - k * u1, q0 = k * v0, q1 = k * v1;
      G << p0 * x2a - x1a * q0, p0 * x2b - x1a * q1, p0,  //
          p1 * x2a - x1b * q0, p1 * x2b - x1b * q1, p1,   //
          x2a - q0, x2b - q1, 1.0;
      const Eigen::Matrix<double, 5, 1> J = c * (dE * G);
      H.noalias() += J * J.transpose();  // Eigen's rankUpdate measured slower
      g.noalias() += r * J;
    }
    *JtJ = H;
    *Jtr = g;
  };
  const LeastSquaresSummary s = SolveLeastSquares(problem, max_iterations, sigma_px, covariance);
  if (!R.allFinite() || !t.allFinite()) return false;
  m->R_1_2 = R;
  m->t_1_2 = t;
  return s.success;
}

void FivePointEstimator::Distance(const Model& a, const Model& b, double* rot_deg,
                                  double* trans_deg) const {
  *rot_deg = RotationAngle(a.R_1_2.transpose() * b.R_1_2) * kRadToDeg;
  *trans_deg = AngleDeg(a.t_1_2, b.t_1_2);
}

// ---------------------------------------------------------- rotation only

RotationOnlyEstimator::RotationOnlyEstimator(const std::vector<Eigen::Vector3d>* bearings_1,
                                             const std::vector<Eigen::Vector3d>* bearings_2,
                                             double focal_px)
    : f1_(bearings_1), f2_(bearings_2), focal_px_(focal_px) {}

void RotationOnlyEstimator::Estimate(const std::vector<int>& sample,
                                     std::vector<Model>* models) const {
  opengv::bearingVectors_t b1, b2;
  for (int i : sample) {
    b1.push_back((*f1_)[i]);
    b2.push_back((*f2_)[i]);
  }
  opengv::relative_pose::CentralRelativeAdapter adapter(b1, b2);
  const Eigen::Matrix3d R = opengv::relative_pose::twopt_rotationOnly(adapter, 0, 1);
  if (R.allFinite() && IsRotation(R, 1e-6)) models->push_back(R);
}

Eigen::Vector2d RotationOnlyEstimator::Residual(const Eigen::Matrix3d& R_1_2, int i) const {
  const Eigen::Vector3d p = R_1_2 * (*f2_)[i];
  const Eigen::Vector3d& f1 = (*f1_)[i];
  if (p.z() <= 0) return Eigen::Vector2d::Constant(kInf);
  return focal_px_ * (p.head<2>() / p.z() - f1.head<2>() / f1.z());
}

double RotationOnlyEstimator::SquaredError(const Model& R_1_2, int i) const {
  return Residual(R_1_2, i).squaredNorm();
}

void RotationOnlyEstimator::SquaredErrors(const Model& R_1_2, double, int begin, int end,
                                          double* e) const {
  for (int i = begin; i < end; ++i) e[i - begin] = SquaredError(R_1_2, i);
}

bool RotationOnlyEstimator::Refine(const std::vector<int>& inliers, double sigma_px,
                                   int max_iterations, Model* m,
                                   Eigen::MatrixXd* covariance) const {
  if (static_cast<int>(inliers.size()) < kMinNumSamples) return false;
  Eigen::Matrix3d R = *m;
  LeastSquaresProblem problem;
  problem.dim = 3;
  problem.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    const Eigen::Matrix3d Rn = R * ExpSO3(d);
    r->resize(2 * inliers.size());
    for (size_t k = 0; k < inliers.size(); ++k) {
      const Eigen::Vector2d e = Residual(Rn, inliers[k]);
      r->segment<2>(2 * k) = e.allFinite() ? e : Eigen::Vector2d::Zero();
    }
  };
  problem.apply = [&](const Eigen::VectorXd& d) { R = ProjectToSO3(R * ExpSO3(d)); };
  const LeastSquaresSummary s = SolveLeastSquares(problem, max_iterations, sigma_px, covariance);
  *m = R;
  return s.success;
}

void RotationOnlyEstimator::Distance(const Model& a, const Model& b, double* rot_deg,
                                     double* trans) const {
  *rot_deg = RotationAngle(a.transpose() * b) * kRadToDeg;
  *trans = 0;
}

// ------------------------------------------------------- stereo 3-point

StereoThreePointEstimator::StereoThreePointEstimator(const std::vector<Eigen::Vector3d>* points_1,
                                                     const std::vector<Eigen::Vector3d>* points_2,
                                                     const std::vector<Eigen::Vector3d>* z_2,
                                                     const StereoRig& rig)
    : p1_(points_1), p2_(points_2), z2_(z_2), rig_(rig) {
  assert(p1_->size() == p2_->size() && p1_->size() == z2_->size());
}

void StereoThreePointEstimator::Estimate(const std::vector<int>& sample,
                                         std::vector<Model>* models) const {
  opengv::points_t a, b;
  for (int i : sample) {
    a.push_back((*p1_)[i]);
    b.push_back((*p2_)[i]);
  }
  opengv::point_cloud::PointCloudAdapter adapter(a, b);
  const opengv::transformation_t T = opengv::point_cloud::threept_arun(adapter);
  if (!T.allFinite() || !IsRotation(T.leftCols<3>(), 1e-6)) return;
  SE3 model(T.leftCols<3>(), T.col(3));
  // Arun aligns two noisy triangulations; a few steps on the sample's own
  // reprojection errors make the model the one its images support.
  Refine(sample, 1.0, kMinimalRefineIterations, &model, nullptr);
  models->push_back(model);
}

double StereoThreePointEstimator::SquaredError(const Model& T_1_2, int i) const {
  const Eigen::Vector3d p_2 = T_1_2.Inverse() * (*p1_)[i];
  if (p_2.z() <= 1e-6) return kInf;
  return (rig_.Project(p_2) - (*z2_)[i]).squaredNorm();
}

void StereoThreePointEstimator::SquaredErrors(const Model& T_1_2, double, int begin, int end,
                                              double* e) const {
  const SE3 T_2_1 = T_1_2.Inverse();
  for (int i = begin; i < end; ++i) {
    const Eigen::Vector3d p_2 = T_2_1 * (*p1_)[i];
    e[i - begin] = p_2.z() <= 1e-6 ? kInf : (rig_.Project(p_2) - (*z2_)[i]).squaredNorm();
  }
}

bool StereoThreePointEstimator::Refine(const std::vector<int>& inliers, double sigma_px,
                                       int max_iterations, Model* m,
                                       Eigen::MatrixXd* covariance) const {
  if (static_cast<int>(inliers.size()) < kMinNumSamples) return false;
  SE3 T = *m;
  LeastSquaresProblem problem;
  problem.dim = 6;
  problem.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    const SE3 T_2_1 = (T * SE3::Exp(d)).Inverse();
    r->resize(3 * inliers.size());
    for (size_t k = 0; k < inliers.size(); ++k) {
      const Eigen::Vector3d p_2 = T_2_1 * (*p1_)[inliers[k]];
      r->segment<3>(3 * k) = p_2.z() > 1e-6 ? Eigen::Vector3d(rig_.Project(p_2) - (*z2_)[inliers[k]])
                                            : Eigen::Vector3d::Zero();
    }
  };
  problem.apply = [&](const Eigen::VectorXd& d) {
    T = T * SE3::Exp(d);
    T.Normalize();
  };
  problem.normal_equations = [&](Eigen::MatrixXd* JtJ, Eigen::VectorXd* Jtr) {
    ReprojectionNormalEquations<3>(
        T.Inverse(), *p1_, inliers,
        [&](int i, const Eigen::Vector3d& p_2, Eigen::Matrix3d* Jp) {
          return Eigen::Vector3d(rig_.Project(p_2, Jp) - (*z2_)[i]);
        },
        JtJ, Jtr);
  };
  const LeastSquaresSummary s = SolveLeastSquares(problem, max_iterations, sigma_px, covariance);
  *m = T;
  return s.success;
}

void StereoThreePointEstimator::Distance(const Model& a, const Model& b, double* rot_deg,
                                         double* trans_m) const {
  SE3Distance(a, b, rot_deg, trans_m);
}

// ------------------------------------------------------------------ P3P

P3PEstimator::P3PEstimator(const std::vector<Eigen::Vector3d>* points_w,
                           const std::vector<Eigen::Vector2d>* uv, const PinholeCamera& camera)
    : p_w_(points_w), uv_(uv), camera_(camera) {
  assert(p_w_->size() == uv_->size());
  bearings_.reserve(uv_->size());
  for (const auto& x : *uv_) bearings_.push_back(camera_.Bearing(x));
}

void P3PEstimator::Estimate(const std::vector<int>& sample, std::vector<Model>* models) const {
  opengv::bearingVectors_t f;
  opengv::points_t p;
  for (int i : sample) {
    f.push_back(bearings_[i]);
    p.push_back((*p_w_)[i]);
  }
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(f, p);
  for (const auto& T : opengv::absolute_pose::p3p_kneip(adapter, 0, 1, 2)) {
    if (!T.allFinite() || !IsRotation(T.leftCols<3>(), 1e-6)) continue;
    models->push_back(SE3(T.leftCols<3>(), T.col(3)));
  }
}

double P3PEstimator::SquaredError(const Model& T_w_c, int i) const {
  const Eigen::Vector3d p_c = T_w_c.Inverse() * (*p_w_)[i];
  if (p_c.z() <= 1e-6) return kInf;
  return (camera_.Project(p_c) - (*uv_)[i]).squaredNorm();
}

void P3PEstimator::SquaredErrors(const Model& T_w_c, double, int begin, int end,
                                 double* e) const {
  const SE3 T_c_w = T_w_c.Inverse();
  for (int i = begin; i < end; ++i) {
    const Eigen::Vector3d p_c = T_c_w * (*p_w_)[i];
    e[i - begin] = p_c.z() <= 1e-6 ? kInf : (camera_.Project(p_c) - (*uv_)[i]).squaredNorm();
  }
}

bool P3PEstimator::Refine(const std::vector<int>& inliers, double sigma_px, int max_iterations,
                          Model* m, Eigen::MatrixXd* covariance) const {
  if (static_cast<int>(inliers.size()) < kMinNumSamples) return false;
  SE3 T = *m;
  LeastSquaresProblem problem;
  problem.dim = 6;
  problem.residuals = [&](const Eigen::VectorXd& d, Eigen::VectorXd* r) {
    const SE3 T_c_w = (T * SE3::Exp(d)).Inverse();
    r->resize(2 * inliers.size());
    for (size_t k = 0; k < inliers.size(); ++k) {
      const Eigen::Vector3d p_c = T_c_w * (*p_w_)[inliers[k]];
      r->segment<2>(2 * k) = p_c.z() > 1e-6
                                 ? Eigen::Vector2d(camera_.Project(p_c) - (*uv_)[inliers[k]])
                                 : Eigen::Vector2d::Zero();
    }
  };
  problem.apply = [&](const Eigen::VectorXd& d) {
    T = T * SE3::Exp(d);
    T.Normalize();
  };
  problem.normal_equations = [&](Eigen::MatrixXd* JtJ, Eigen::VectorXd* Jtr) {
    ReprojectionNormalEquations<2>(
        T.Inverse(), *p_w_, inliers,
        [&](int i, const Eigen::Vector3d& p_c, Eigen::Matrix<double, 2, 3>* Jp) {
          return Eigen::Vector2d(camera_.Project(p_c, Jp) - (*uv_)[i]);
        },
        JtJ, Jtr);
  };
  const LeastSquaresSummary s = SolveLeastSquares(problem, max_iterations, sigma_px, covariance);
  *m = T;
  return s.success;
}

void P3PEstimator::Distance(const Model& a, const Model& b, double* rot_deg,
                            double* trans_m) const {
  SE3Distance(a, b, rot_deg, trans_m);
}

}  // namespace rsslam
