#include "rsslam/core/ekf_slam_state.h"

#include <Eigen/Cholesky>
#include <cassert>
#include <cmath>

namespace rsslam {

const char* ToString(EkfFeatureKind kind) {
  return kind == EkfFeatureKind::kInverseDepth ? "inverse_depth" : "xyz";
}

EkfSlamState::EkfSlamState() {
  Vector13d x = Vector13d::Zero();
  x[CameraIndex::kQ] = 1.0;
  Reset(x, Matrix13d::Zero());
}

void EkfSlamState::Reset(const Vector13d& x_camera, const Matrix13d& P_camera) {
  x_ = x_camera;
  P_ = 0.5 * (P_camera + P_camera.transpose());
  features_.clear();
}

SE3 EkfSlamState::pose() const { return SE3(QuatToRotation(quaternion()), position()); }

void EkfSlamState::PredictCamera(const Vector13d& x_c_new, const Matrix13d& F, const Matrix13d& Q) {
  constexpr int c = CameraIndex::kSize;
  const int m = size() - c;
  x_.head<c>() = x_c_new;
  const Matrix13d P_cc = P_.topLeftCorner<c, c>();
  P_.topLeftCorner<c, c>() = F * P_cc * F.transpose() + Q;
  P_.topLeftCorner<c, c>() = 0.5 * (P_.topLeftCorner<c, c>() + P_.topLeftCorner<c, c>().transpose()).eval();
  if (m > 0) {
    const Eigen::MatrixXd P_cf = F * P_.topRightCorner(c, m);
    P_.topRightCorner(c, m) = P_cf;
    P_.bottomLeftCorner(m, c) = P_cf.transpose();
  }
}

FeatureProjection EkfSlamState::Project(const PinholeCamera& camera, int i, bool want_jacobians) const {
  return Project(camera, x_, i, want_jacobians);
}

FeatureProjection EkfSlamState::Project(const PinholeCamera& camera, const Eigen::VectorXd& x, int i,
                                        bool want_jacobians) const {
  const EkfFeature& f = features_[i];
  return ProjectFeature(camera, x.segment<3>(CameraIndex::kR), x.segment<4>(CameraIndex::kQ),
                        x.data() + f.offset, f.inverse_depth(), want_jacobians);
}

Eigen::Matrix<double, Eigen::Dynamic, 2> EkfSlamState::PHt(const FeatureProjection& p, int i) const {
  const EkfFeature& f = features_[i];
  const int d = f.Size();
  return P_.leftCols<7>() * p.H_camera.transpose() +
         P_.middleCols(f.offset, d) * p.H_feature.leftCols(d).transpose();
}

Eigen::Matrix2d EkfSlamState::InnovationCovariance(const FeatureProjection& p, int i,
                                                   const Eigen::Matrix2d& R) const {
  const EkfFeature& f = features_[i];
  const int d = f.Size(), o = f.offset;
  const auto Hf = p.H_feature.leftCols(d);
  const Eigen::Matrix<double, 2, 7> HcPcc = p.H_camera * P_.topLeftCorner<7, 7>();
  Eigen::Matrix2d S = HcPcc * p.H_camera.transpose() +
                      p.H_camera * P_.block(0, o, 7, d) * Hf.transpose() +
                      Hf * P_.block(o, 0, d, 7) * p.H_camera.transpose() +
                      Hf * P_.block(o, o, d, d) * Hf.transpose() + R;
  return 0.5 * (S + S.transpose());
}

Eigen::Matrix2d EkfSlamState::SecondOrderNoise(const FeatureProjection& p, int i) const {
  const EkfFeature& f = features_[i];
  if (!f.inverse_depth()) return Eigen::Matrix2d::Zero();
  constexpr int r = CameraIndex::kR;
  const int a = f.offset, rho = f.offset + 5;
  const Eigen::Matrix3d C = P_.block<3, 3>(a, a) + P_.block<3, 3>(r, r) - P_.block<3, 3>(a, r) -
                            P_.block<3, 3>(r, a);
  const Eigen::Vector3d c = P_.block<3, 1>(a, rho) - P_.block<3, 1>(r, rho);
  const Eigen::Matrix3d M = P_(rho, rho) * C + c * c.transpose();
  const Eigen::Matrix2d S = p.J_w * M * p.J_w.transpose();
  return 0.5 * (S + S.transpose());
}

bool EkfSlamState::Update(const PinholeCamera& camera, const std::vector<EkfMeasurement>& ms) {
  const int m = static_cast<int>(ms.size());
  if (m == 0) return true;
  const int n = size(), rows = 2 * m;
  Eigen::MatrixXd PHt_all(n, rows);
  Eigen::VectorXd nu(rows);
  std::vector<FeatureProjection> proj(m);
  for (int j = 0; j < m; ++j) {
    proj[j] = Project(camera, ms[j].feature, true);
    if (!proj[j].valid) return false;
    PHt_all.middleCols<2>(2 * j) = PHt(proj[j], ms[j].feature);
    nu.segment<2>(2 * j) = ms[j].z - proj[j].uv;
  }
  // S = H P H^T + R, one block row per measurement (H has 7 + d non-zero columns).
  Eigen::MatrixXd S(rows, rows);
  for (int j = 0; j < m; ++j) {
    const EkfFeature& f = features_[ms[j].feature];
    const int d = f.Size();
    S.middleRows<2>(2 * j) = proj[j].H_camera * PHt_all.topRows<7>() +
                             proj[j].H_feature.leftCols(d) * PHt_all.middleRows(f.offset, d);
    S.block<2, 2>(2 * j, 2 * j) += ms[j].R;
  }
  S = 0.5 * (S + S.transpose()).eval();
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) return false;
  // B^T = L^-1 (P H^T)^T: then K nu = B L^-1 nu and K S K^T = B B^T.
  const Eigen::MatrixXd Bt = llt.matrixL().solve(PHt_all.transpose());
  const Eigen::VectorXd w = llt.matrixL().solve(nu);
  x_.noalias() += Bt.transpose() * w;
  P_.selfadjointView<Eigen::Lower>().rankUpdate(Bt.transpose(), -1.0);
  P_.triangularView<Eigen::StrictlyUpper>() = P_.transpose();
  return true;
}

bool EkfSlamState::ConsiderUpdate(const PinholeCamera& camera, const std::vector<EkfMeasurement>& ms) {
  const int m = static_cast<int>(ms.size());
  if (m == 0) return true;
  const int n = size(), rows = 2 * m;
  Eigen::MatrixXd G(n, rows);  // P H^T
  Eigen::VectorXd nu(rows);
  std::vector<FeatureProjection> proj(m);
  std::vector<bool> update(n, false);
  for (int k = CameraIndex::kQ; k < CameraIndex::kQ + 4; ++k) update[k] = true;
  for (int k = CameraIndex::kW; k < CameraIndex::kW + 3; ++k) update[k] = true;
  for (int j = 0; j < m; ++j) {
    const EkfFeature& f = features_[ms[j].feature];
    proj[j] = Project(camera, ms[j].feature, true);
    if (!proj[j].valid) return false;
    G.middleCols<2>(2 * j) = PHt(proj[j], ms[j].feature);
    nu.segment<2>(2 * j) = ms[j].z - proj[j].uv;
    for (int k = 0; k < f.Size(); ++k) update[f.offset + k] = true;
  }
  Eigen::MatrixXd S(rows, rows);
  for (int j = 0; j < m; ++j) {
    const EkfFeature& f = features_[ms[j].feature];
    const int d = f.Size();
    S.middleRows<2>(2 * j) = proj[j].H_camera * G.topRows<7>() +
                             proj[j].H_feature.leftCols(d) * G.middleRows(f.offset, d);
    S.block<2, 2>(2 * j, 2 * j) += ms[j].R;
  }
  S = 0.5 * (S + S.transpose()).eval();
  const Eigen::LLT<Eigen::MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) return false;
  std::vector<int> U;
  for (int k = 0; k < n; ++k)
    if (update[k]) U.push_back(k);
  // K_U = (P H^T)_U S^-1; Joseph form of the restricted gain:
  // P <- P - K H P - P H^T K^T + K S K^T, where K H P = K_U G^T on rows U and
  // K S K^T = (K_U G^T)(:, U) on the block U x U.
  const Eigen::MatrixXd G_U = G(U, Eigen::all);
  const Eigen::MatrixXd K_U = llt.solve(G_U.transpose()).transpose();
  const Eigen::MatrixXd A = K_U * G.transpose();  // |U| x n
  const Eigen::VectorXd dx = K_U * nu;
  for (size_t a = 0; a < U.size(); ++a) x_[U[a]] += dx[a];
  const Eigen::MatrixXd A_UU = A(Eigen::all, U);
  P_(U, Eigen::all) -= A;
  P_(Eigen::all, U) -= A.transpose();
  P_(U, U) += A_UU;
  P_ = 0.5 * (P_ + P_.transpose()).eval();
  return true;
}

bool EkfSlamState::StateAfterSingleUpdate(const PinholeCamera& camera, const EkfMeasurement& m,
                                          Eigen::VectorXd* x_out) const {
  const FeatureProjection p = Project(camera, m.feature, true);
  if (!p.valid) return false;
  const Eigen::Matrix<double, Eigen::Dynamic, 2> K = PHt(p, m.feature);
  const Eigen::Matrix2d S = InnovationCovariance(p, m.feature, m.R);
  const Eigen::LLT<Eigen::Matrix2d> llt(S);
  if (llt.info() != Eigen::Success) return false;
  *x_out = x_ + K * llt.solve(m.z - p.uv);
  return true;
}

void EkfSlamState::NormalizeQuaternion() {
  constexpr int o = CameraIndex::kQ;
  const Eigen::Vector4d q = quaternion();
  const Eigen::Matrix4d J = QuatNormalizationJacobian(q);
  x_.segment<4>(o) = q.normalized();
  // Rows J P_q., columns their transpose, the block J P_qq J^T: exactly symmetric.
  const Eigen::MatrixXd rows = J * P_.middleRows<4>(o);
  const Eigen::Matrix4d qq = rows.middleCols<4>(o) * J.transpose();
  P_.middleRows<4>(o) = rows;
  P_.middleCols<4>(o) = rows.transpose();
  P_.block<4, 4>(o, o) = 0.5 * (qq + qq.transpose());
}

void EkfSlamState::AddInverseDepthFeatures(const PinholeCamera& camera,
                                           const std::vector<EkfNewFeature>& added, double pixel_sigma,
                                           double rho0, double sigma_rho, int frame) {
  const int k = static_cast<int>(added.size());
  if (k == 0) return;
  const int n = size(), a = 6 * k;
  Eigen::VectorXd y(a);
  Eigen::MatrixXd Jc(a, 7);
  Eigen::MatrixXd P_new = Eigen::MatrixXd::Zero(a, a);
  const double s2 = pixel_sigma * pixel_sigma;
  for (int j = 0; j < k; ++j) {
    Eigen::Matrix<double, 6, 7> J_cam;
    Eigen::Matrix<double, 6, 2> J_uv;
    const bool own = added[j].sigma_rho > 0;
    const double r0 = own ? added[j].rho0 : rho0, sr = own ? added[j].sigma_rho : sigma_rho;
    y.segment<6>(6 * j) = InitInverseDepth(camera, position(), quaternion(), added[j].uv, r0, &J_cam, &J_uv);
    Jc.middleRows<6>(6 * j) = J_cam;
    P_new.block<6, 6>(6 * j, 6 * j) = s2 * J_uv * J_uv.transpose();
    P_new(6 * j + 5, 6 * j + 5) += sr * sr;
  }
  const Eigen::MatrixXd P_new_old = Jc * P_.topRows<7>();  // a x n
  P_new.noalias() += P_new_old.leftCols<7>() * Jc.transpose();
  P_new = 0.5 * (P_new + P_new.transpose()).eval();
  x_.conservativeResize(n + a);
  x_.tail(a) = y;
  P_.conservativeResize(n + a, n + a);
  P_.bottomLeftCorner(a, n) = P_new_old;
  P_.topRightCorner(n, a) = P_new_old.transpose();
  P_.bottomRightCorner(a, a) = P_new;
  for (int j = 0; j < k; ++j) {
    EkfFeature f;
    f.id = added[j].id;
    f.kind = EkfFeatureKind::kInverseDepth;
    f.offset = n + 6 * j;
    f.first_frame = frame;
    features_.push_back(f);
  }
}

void EkfSlamState::Restructure(const std::vector<bool>& remove, const std::vector<bool>& to_xyz) {
  assert(static_cast<int>(remove.size()) == num_features() &&
         static_cast<int>(to_xyz.size()) == num_features());
  // Convert in place (rows o..o+2 and columns o..o+2 become the point's; the
  // last three numbers of the block are dropped below): T P T^T with T block
  // diagonal, one block at a time.
  for (int i = 0; i < num_features(); ++i) {
    EkfFeature& f = features_[i];
    if (remove[i] || !to_xyz[i] || !f.inverse_depth() || !(x_[f.offset + 5] > 0)) continue;
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Vector3d p = InverseDepthToPoint(x_.data() + f.offset, &J);
    const Eigen::MatrixXd rows = J * P_.middleRows<6>(f.offset);
    P_.middleRows<3>(f.offset) = rows;
    const Eigen::MatrixXd cols = P_.middleCols<6>(f.offset) * J.transpose();
    P_.middleCols<3>(f.offset) = cols;
    x_.segment<3>(f.offset) = p;
    f.kind = EkfFeatureKind::kXyz;
  }
  // Compact: keep the camera, the kept features' numbers, in order.
  std::vector<int> keep;
  keep.reserve(size());
  for (int k = 0; k < CameraIndex::kSize; ++k) keep.push_back(k);
  std::vector<EkfFeature> kept;
  for (int i = 0; i < num_features(); ++i) {
    if (remove[i]) continue;
    EkfFeature f = features_[i];
    const int old = f.offset;
    f.offset = static_cast<int>(keep.size());
    for (int k = 0; k < f.Size(); ++k) keep.push_back(old + k);
    kept.push_back(f);
  }
  if (static_cast<int>(keep.size()) != size() || kept.size() != features_.size()) {
    Eigen::VectorXd x = x_(keep);
    Eigen::MatrixXd P = P_(keep, keep);
    x_.swap(x);
    P_.swap(P);
  }
  features_.swap(kept);
  P_.triangularView<Eigen::StrictlyUpper>() = P_.transpose();
}

Matrix6d EkfSlamState::PoseErrorCovariance() const {
  Eigen::Matrix<double, 6, 7> T = Eigen::Matrix<double, 6, 7>::Zero();
  T.topLeftCorner<3, 3>().setIdentity();
  T.bottomRightCorner<3, 4>() = OrientationErrorJacobian(quaternion());
  return T * P_.topLeftCorner<7, 7>() * T.transpose();
}

Eigen::MatrixXd EkfSlamState::ErrorStateCovariance() const {
  const int n = size();
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(n - 1, n);
  T.topLeftCorner<3, 3>().setIdentity();
  T.block<3, 4>(3, 3) = OrientationErrorJacobian(quaternion());
  T.bottomRightCorner(n - 7, n - 7).setIdentity();
  return T * P_ * T.transpose();
}

}  // namespace rsslam
