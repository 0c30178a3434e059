// The state of the EKF monocular SLAM (ekf_slam.h): the camera (13 numbers,
// ekf_slam_model.h) followed by the features, anchored inverse depth (6) or
// XYZ (3), with the full covariance. Operations: prediction of the camera
// part, feature projection and innovation covariance, the batch EKF update,
// the state-only update of a 1-point RANSAC hypothesis, feature insertion,
// conversion to XYZ and deletion.
//
// The covariance is kept exactly symmetric. It is positive semi-definite,
// not definite: the 4 quaternion numbers carry 3 degrees of freedom (the
// normalisation Jacobian removes the radial one), and features initialised in
// the same frame share their anchor (Civera 2008's 6-number parameterisation
// is redundant). ErrorStateCovariance() gives the minimal camera covariance.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "rsslam/core/camera.h"
#include "rsslam/core/ekf_slam_model.h"
#include "rsslam/core/se3.h"

namespace rsslam {

enum class EkfFeatureKind : uint8_t { kInverseDepth, kXyz };
const char* ToString(EkfFeatureKind kind);  // "inverse_depth", "xyz"

struct EkfFeature {
  int64_t id = -1;  // the frontend's track id
  EkfFeatureKind kind = EkfFeatureKind::kInverseDepth;
  int offset = 0;         // index of its first number in the state
  int num_predicted = 0;  // frames it was predicted inside the image
  int num_measured = 0;   // frames its measurement was used by an update
  int first_frame = 0;    // step it was initialised at
  int Size() const { return kind == EkfFeatureKind::kInverseDepth ? 6 : 3; }
  bool inverse_depth() const { return kind == EkfFeatureKind::kInverseDepth; }
};

// One pixel measurement of a feature for an update.
struct EkfMeasurement {
  int feature = 0;  // index into EkfSlamState::features()
  Eigen::Vector2d z = Eigen::Vector2d::Zero();
  Eigen::Matrix2d R = Eigen::Matrix2d::Identity();  // px^2
};

// A new inverse-depth feature for AddInverseDepthFeatures.
struct EkfNewFeature {
  int64_t id = -1;
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  // Its own inverse-depth prior when sigma_rho > 0 (a depth measured along
  // with the pixel); otherwise the call's rho0 and sigma_rho.
  double rho0 = 0, sigma_rho = 0;
};

class EkfSlamState {
 public:
  EkfSlamState();
  // Only the camera, with its covariance.
  void Reset(const Vector13d& x_camera, const Matrix13d& P_camera);

  int size() const { return static_cast<int>(x_.size()); }
  const Eigen::VectorXd& x() const { return x_; }
  const Eigen::MatrixXd& P() const { return P_; }
  const std::vector<EkfFeature>& features() const { return features_; }
  EkfFeature& feature(int i) { return features_[i]; }
  int num_features() const { return static_cast<int>(features_.size()); }

  Eigen::Vector3d position() const { return x_.segment<3>(CameraIndex::kR); }
  Eigen::Vector4d quaternion() const { return x_.segment<4>(CameraIndex::kQ); }
  Eigen::Vector3d velocity() const { return x_.segment<3>(CameraIndex::kV); }
  Eigen::Vector3d angular_velocity() const { return x_.segment<3>(CameraIndex::kW); }
  SE3 pose() const;  // T_w_c
  Vector13d camera() const { return x_.head<CameraIndex::kSize>(); }

  // Prediction of the camera with the features static: x_c <- x_c_new,
  // P_cc <- F P_cc F^T + Q, P_cf <- F P_cf (Civera 2010 eq. 3).
  void PredictCamera(const Vector13d& x_c_new, const Matrix13d& F, const Matrix13d& Q);

  // Projection of feature i from the current state, or from another state
  // vector of the same layout (a 1-point RANSAC hypothesis).
  FeatureProjection Project(const PinholeCamera& camera, int i, bool want_jacobians = true) const;
  FeatureProjection Project(const PinholeCamera& camera, const Eigen::VectorXd& x, int i,
                            bool want_jacobians) const;
  // S = H P H^T + R of feature i's pixel (H sparse: camera and feature blocks).
  Eigen::Matrix2d InnovationCovariance(const FeatureProjection& projection, int i,
                                       const Eigen::Matrix2d& R) const;

  // The second-order term of the innovation covariance of an inverse-depth
  // feature (0 for XYZ): its measurement holds the product rho (anchor - r),
  // and while sigma_rho is not small against rho (a new feature:
  // 0.5 against ~0.05) the product of the two errors, which the first-order
  // EKF drops, outweighs the pixel noise. For jointly Gaussian errors
  // (Isserlis), Cov(d_rho d) = sigma_rho^2 C + c c^T with d = d_anchor - d_r,
  // C = Cov(d), c = Cov(d, d_rho), mapped by J_w: the bilinear term of the
  // second-order EKF (Bar-Shalom, Li, Kirubarajan 2001, sec. 10.3.2).
  Eigen::Matrix2d SecondOrderNoise(const FeatureProjection& projection, int i) const;

  // Batch EKF update with every measurement at once: K = P H^T S^-1,
  // x += K nu, P -= K S K^T (computed as B B^T with B = P H^T L^-T, S = L L^T,
  // so it stays exactly symmetric). Returns false, and leaves the state
  // unchanged, when a feature does not project or S is not positive definite.
  bool Update(const PinholeCamera& camera, const std::vector<EkfMeasurement>& measurements);
  // A Schmidt ("consider") update (Schmidt 1966; Simon, "Optimal State
  // Estimation", 2006, sec. 7.5): the same measurements, with the gain
  // restricted to the camera orientation and angular rate and to the
  // measured features' own numbers; the position, velocity and the other
  // features are considered (their uncertainty enters S) but not changed,
  // and P follows the Joseph form of that gain, so it stays consistent.
  // For features whose inverse depth is still unknown: their lever on the
  // camera position, rho, is linearised at a guess.
  bool ConsiderUpdate(const PinholeCamera& camera, const std::vector<EkfMeasurement>& measurements);
  // The state after the EKF update with one measurement, covariance
  // untouched: a 1-point RANSAC hypothesis (Civera 2010 Algorithm 1,
  // "EKF_state_update"). Returns false when the feature does not project.
  bool StateAfterSingleUpdate(const PinholeCamera& camera, const EkfMeasurement& measurement,
                              Eigen::VectorXd* x_out) const;
  // q <- q / |q| with the covariance through the normalisation Jacobian.
  void NormalizeQuaternion();

  // Appends inverse-depth features seen at pixels uv from the current
  // camera (Civera 2008 sec. III-C): y = (r, theta, phi, rho0), covariance
  // J_c P_cc J_c^T + J_uv sigma_px^2 J_uv^T + sigma_rho^2 e_6 e_6^T and the
  // cross-covariances J_c P_c. with the rest of the state.
  void AddInverseDepthFeatures(const PinholeCamera& camera, const std::vector<EkfNewFeature>& features,
                               double pixel_sigma, double rho0, double sigma_rho, int frame);
  // One relayout: features with remove[i] are dropped, those with to_xyz[i]
  // (inverse depth, rho > 0) become XYZ with the covariance through
  // J = dp_w/dy (Civera 2008 sec. IV-B). Both vectors have num_features()
  // entries.
  void Restructure(const std::vector<bool>& remove, const std::vector<bool>& to_xyz);

  // Minimal covariance of the camera pose error e = (p_true - p_est,
  // dtheta) with R_true = R_est Exp(dtheta) (6x6), via
  // OrientationErrorJacobian.
  Matrix6d PoseErrorCovariance() const;
  // The whole state's minimal covariance: the quaternion block replaced by
  // the 3-dof orientation error ((size() - 1) square).
  Eigen::MatrixXd ErrorStateCovariance() const;

 private:
  // P H^T of one measurement (n x 2).
  Eigen::Matrix<double, Eigen::Dynamic, 2> PHt(const FeatureProjection& p, int i) const;
  Eigen::VectorXd x_;
  Eigen::MatrixXd P_;
  std::vector<EkfFeature> features_;
};

}  // namespace rsslam
