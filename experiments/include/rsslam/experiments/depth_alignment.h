// Dense refinement of an RGB-D egomotion: point-to-plane ICP (Chen & Medioni
// 1992) between the depth images of two frames with projective data
// association (Blais & Levine 1995, as in KinectFusion), started from the
// sparse 3-point RANSAC estimate. This is the RGBD-ICP scheme of Henry et
// al. ("RGB-D mapping", IJRR 2012): sparse features give a robust estimate
// under large motion, the dense depth then makes it precise. It is an
// addition to Munoz et al.'s pipeline (issue 9): on TUM fr1 the colour and
// depth images are ~14 ms apart and the colour camera has a rolling shutter,
// so 3D points built from colour corners and depth disagree with each other
// by a few tenths of a degree a frame; the depth alone is self-consistent.
//
// Each dense residual is n_a^T (T_a_b p_b - q_a) / sigma_z(z_a), q_a and n_a
// the vertex and normal of frame a at the pixel where T_a_b p_b projects,
// sigma_z the depth noise model (camera.h). As in Henry et al.'s joint
// RGBD-ICP, the sparse inliers stay in the cost: their (virtual-)stereo
// reprojection residuals (estimators.h, StereoThreePointEstimator) over
// sigma_px hold the directions that flat scenes leave free to the dense term
// (a camera sliding along a wall). Huber weights bound the influence of
// wrong associations. The Gauss-Newton step is over the right perturbation
// T_a_b Exp(xi), xi = [rho; phi] (se3.h), so J^T W J is the information of
// the result in the pose graph's parameterisation.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"

namespace rsslam {

struct DepthAlignmentOptions {
  int stride_px = 4;               // vertex maps are sampled every stride_px pixels
  // Normals from the vertices normal_radius grid points to either side
  // (wider than 1 so that per-pixel depth noise does not swamp them).
  int normal_radius = 1;
  double dense_weight = 1.0;       // multiplies the dense term against the sparse one
  // Source points: every source_step-th grid point of the moving frame in
  // each direction (the target keeps the full grid for the association).
  int source_step = 2;
  int max_iterations = 12;         // Gauss-Newton iterations
  double max_distance_m = 0.04;    // an association farther apart is dropped
  double max_normal_angle_deg = 30;
  // Neighbours whose depths differ by more than this fraction of z (over
  // one grid step) make a depth edge: no normal there.
  double max_relative_jump = 0.05;
  double huber_k = 1.345;          // Huber threshold on the whitened residual
  double min_depth_m = 0.2, max_depth_m = 4.0;
  int min_associations = 100;      // fewer: the refinement is not trusted
  // A refinement that moves the estimate farther than this from its start
  // is not trusted either (the sparse estimate is then kept).
  double max_correction_m = 0.05;
  double max_correction_deg = 3.0;
  double convergence_m = 2e-5;     // stop when the step is below this ...
  double convergence_rad = 2e-5;   // ... and this

  bool IsValid(std::string* error) const;
};

// Vertex and normal maps of one depth image on a grid (camera frame).
class DepthSurface {
 public:
  DepthSurface() = default;
  // `depth`: CV_32F metres, 0 / NaN = none. Throws std::invalid_argument for
  // another type.
  static DepthSurface FromDepth(const cv::Mat& depth, const PinholeCamera& camera,
                                const DepthAlignmentOptions& options);

  bool empty() const { return vertices_.empty(); }
  int cols() const { return cols_; }
  int rows() const { return rows_; }
  int stride() const { return stride_; }
  int valid_points() const { return valid_; }
  // NaN vertex / normal where there is none.
  const Eigen::Vector3f& vertex(int gx, int gy) const { return vertices_[gy * cols_ + gx]; }
  const Eigen::Vector3f& normal(int gx, int gy) const { return normals_[gy * cols_ + gx]; }
  size_t MemoryBytes() const { return (vertices_.capacity() + normals_.capacity()) * 12; }

 private:
  int cols_ = 0, rows_ = 0, stride_ = 1, valid_ = 0;
  std::vector<Eigen::Vector3f> vertices_, normals_;
};

struct DepthAlignmentResult {
  bool success = false;  // converged with enough associations, within the correction limits
  std::string reason;    // why not, when !success
  SE3 T_a_b;             // refined (the start when !success)
  Matrix6d information = Matrix6d::Zero();  // J^T W J at the result, over [rho; phi]
  int associations = 0;
  int iterations = 0;
  double rms_whitened = 0;  // of the inlier residuals, in sigmas
  double ms = 0;
};

// Sparse correspondences kept in the cost: points p_a (frame a) measured in
// frame b as z_b = (u, u_right, v) of `rig` (a real or virtual stereo rig).
struct SparseTerm {
  const StereoRig* rig = nullptr;
  std::vector<Eigen::Vector3d> p_a, z_b;
  double sigma_px = 1.0;
};

// Refines T_a_b (p_a = T_a_b p_b) so that surface b lies on surface a (and
// the sparse points, if given, reproject onto their measurements).
DepthAlignmentResult AlignDepth(const DepthSurface& a, const DepthSurface& b, const SE3& T_a_b,
                                const PinholeCamera& camera, const DepthNoiseModel& noise,
                                const DepthAlignmentOptions& options,
                                const SparseTerm* sparse = nullptr);

}  // namespace rsslam
