#include "rsslam/experiments/depth_alignment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>

namespace rsslam {

bool DepthAlignmentOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (stride_px < 1) return fail("dense.stride_px must be >= 1");
  if (source_step < 1) return fail("dense.source_step must be >= 1");
  if (normal_radius < 1) return fail("dense.normal_radius must be >= 1");
  if (!(dense_weight > 0)) return fail("dense.dense_weight must be > 0");
  if (max_iterations < 1) return fail("dense.max_iterations must be >= 1");
  if (!(max_distance_m > 0)) return fail("dense.max_distance_m must be > 0");
  if (!(max_normal_angle_deg > 0 && max_normal_angle_deg <= 90))
    return fail("dense.max_normal_angle_deg must be in (0, 90]");
  if (!(max_relative_jump > 0)) return fail("dense.max_relative_jump must be > 0");
  if (!(huber_k > 0)) return fail("dense.huber_k must be > 0");
  if (!(min_depth_m > 0 && max_depth_m > min_depth_m))
    return fail("dense.min_depth_m and max_depth_m must satisfy 0 < min < max");
  if (min_associations < 6) return fail("dense.min_associations must be >= 6");
  if (!(max_correction_m > 0) || !(max_correction_deg > 0))
    return fail("dense.max_correction_m and max_correction_deg must be > 0");
  if (!(convergence_m >= 0) || !(convergence_rad >= 0))
    return fail("dense.convergence_m and convergence_rad must be >= 0");
  return true;
}

DepthSurface DepthSurface::FromDepth(const cv::Mat& depth, const PinholeCamera& cam,
                                     const DepthAlignmentOptions& o) {
  if (depth.type() != CV_32FC1) throw std::invalid_argument("DepthSurface: depth must be CV_32F");
  DepthSurface s;
  s.stride_ = o.stride_px;
  s.cols_ = (depth.cols + o.stride_px - 1) / o.stride_px;
  s.rows_ = (depth.rows + o.stride_px - 1) / o.stride_px;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  s.vertices_.assign(size_t(s.cols_) * s.rows_, Eigen::Vector3f::Constant(nan));
  s.normals_.assign(size_t(s.cols_) * s.rows_, Eigen::Vector3f::Constant(nan));
  // Each grid point takes the mean depth of its stride x stride block, over
  // the pixels on the same surface as the centre (within max_relative_jump):
  // block averaging as in KinectFusion's depth pyramid, which divides the
  // per-pixel noise by up to the stride and steadies the normals.
  const int half = o.stride_px / 2;
  const float jump_px = static_cast<float>(o.max_relative_jump);
  for (int gy = 0; gy < s.rows_; ++gy) {
    const int v = gy * o.stride_px;
    for (int gx = 0; gx < s.cols_; ++gx) {
      const int u = gx * o.stride_px;  // grid point (gx, gy) is pixel (gx, gy) * stride
      const float zc = depth.at<float>(v, u);
      if (!(zc >= o.min_depth_m && zc <= o.max_depth_m)) continue;
      float sum = 0;
      int n = 0;
      for (int y = std::max(0, v - half); y <= std::min(depth.rows - 1, v + half); ++y) {
        const float* row = depth.ptr<float>(y);
        for (int x = std::max(0, u - half); x <= std::min(depth.cols - 1, u + half); ++x) {
          const float z = row[x];
          if (z > 0 && std::abs(z - zc) <= jump_px * zc) {
            sum += z;
            ++n;
          }
        }
      }
      const float z = sum / n;  // n >= 1: the centre itself
      s.vertices_[gy * s.cols_ + gx] = Eigen::Vector3f(static_cast<float>((u - cam.cx) / cam.fx * z),
                                                       static_cast<float>((v - cam.cy) / cam.fy * z), z);
    }
  }
  // Normals from central differences over +-r grid points, none across depth
  // edges (a jump between neighbours) or where a difference end is missing.
  const float jump = static_cast<float>(o.max_relative_jump);
  const int r = o.normal_radius;
  for (int gy = r; gy + r < s.rows_; ++gy) {
    for (int gx = r; gx + r < s.cols_; ++gx) {
      const Eigen::Vector3f& c = s.vertex(gx, gy);
      if (!std::isfinite(c.z())) continue;
      const Eigen::Vector3f& l = s.vertex(gx - r, gy);
      const Eigen::Vector3f& rt = s.vertex(gx + r, gy);
      const Eigen::Vector3f& t = s.vertex(gx, gy - r);
      const Eigen::Vector3f& b = s.vertex(gx, gy + r);
      if (!std::isfinite(l.z()) || !std::isfinite(rt.z()) || !std::isfinite(t.z()) ||
          !std::isfinite(b.z()))
        continue;
      const float limit = jump * c.z() * r;
      if (std::abs(l.z() - c.z()) > limit || std::abs(rt.z() - c.z()) > limit ||
          std::abs(t.z() - c.z()) > limit || std::abs(b.z() - c.z()) > limit)
        continue;
      Eigen::Vector3f n = (rt - l).cross(b - t);
      const float norm = n.norm();
      if (!(norm > 0)) continue;
      n /= norm;
      if (n.dot(c) > 0) n = -n;  // towards the camera
      s.normals_[gy * s.cols_ + gx] = n;
      ++s.valid_;
    }
  }
  return s;
}

namespace {

struct Normal6 {
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  int count = 0;
  double sum_r2 = 0;
};

// One pass of projective association and the normal equations at T_a_b,
// over every source_step-th grid point of b in each direction.
Normal6 Accumulate(const DepthSurface& a, const DepthSurface& b, const SE3& T_a_b,
                   const PinholeCamera& cam, const DepthNoiseModel& noise,
                   const DepthAlignmentOptions& o, const SparseTerm* sparse, int* sparse_used) {
  const Eigen::Matrix3f R = T_a_b.rotation().cast<float>();
  const Eigen::Vector3f t = T_a_b.translation().cast<float>();
  const float cos_max = static_cast<float>(std::cos(o.max_normal_angle_deg * M_PI / 180.0));
  const float max_d2 = static_cast<float>(o.max_distance_m * o.max_distance_m);
  const float inv_stride = 1.0f / a.stride();
  const float fx = cam.fx, fy = cam.fy, cx = cam.cx + 0.5f * a.stride(), cy = cam.cy + 0.5f * a.stride();
  const float huber = static_cast<float>(o.huber_k);
  const float s0 = static_cast<float>(noise.sigma_0), k2 = static_cast<float>(noise.k_quadratic);
  // Upper triangle of H and g in float (one point adds little), summed in double per row.
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  Normal6 ne;
  const int step = std::max(1, o.source_step);
  for (int gy = 1; gy + 1 < b.rows(); gy += step) {
    Eigen::Matrix<float, 6, 6> Hrow = Eigen::Matrix<float, 6, 6>::Zero();
    Eigen::Matrix<float, 6, 1> grow = Eigen::Matrix<float, 6, 1>::Zero();
    for (int gx = 1; gx + 1 < b.cols(); gx += step) {
      const Eigen::Vector3f& nb = b.normal(gx, gy);
      if (!(nb.x() == nb.x())) continue;
      const Eigen::Vector3f& pb = b.vertex(gx, gy);
      const Eigen::Vector3f p = R * pb + t;
      if (p.z() <= 0) continue;
      // +0.5 stride in cx, cy: truncation then rounds to the nearest grid point.
      const float fu = (fx * p.x() / p.z() + cx) * inv_stride;
      const float fv = (fy * p.y() / p.z() + cy) * inv_stride;
      if (!(fu >= 1 && fv >= 1)) continue;
      const int ax = static_cast<int>(fu), ay = static_cast<int>(fv);
      if (ax + 1 >= a.cols() || ay + 1 >= a.rows()) continue;
      const Eigen::Vector3f& na = a.normal(ax, ay);
      if (!(na.x() == na.x())) continue;
      const Eigen::Vector3f& q = a.vertex(ax, ay);
      const Eigen::Vector3f d = p - q;
      if (d.squaredNorm() > max_d2) continue;
      if (na.dot(R * nb) < cos_max) continue;
      const float inv_sigma = 1.0f / std::max(1e-4f, s0 + k2 * q.z() * q.z());
      const float r = na.dot(d) * inv_sigma;
      // d(T Exp(xi) p_b)/dxi = R [I, -[p_b]x]  (right perturbation, xi = [rho; phi])
      const Eigen::Vector3f nR = R.transpose() * na;
      Eigen::Matrix<float, 6, 1> J;
      J.head<3>() = nR * inv_sigma;
      J.tail<3>() = pb.cross(nR) * inv_sigma;
      const float ar = std::abs(r);
      const float w = ar <= huber ? 1.0f : huber / ar;
      Hrow.triangularView<Eigen::Upper>() += (w * J) * J.transpose();
      grow += (w * r) * J;
      ne.sum_r2 += w * r * r;
      ++ne.count;
    }
    H += Hrow.cast<double>();
    g += grow.cast<double>();
  }
  ne.H = o.dense_weight * Matrix6d(H.selfadjointView<Eigen::Upper>());
  ne.g = o.dense_weight * g;
  ne.sum_r2 *= o.dense_weight;
  if (sparse && sparse->rig) {
    // z = Project(p_b), p_b = Exp(-xi) T^-1 p_a: dp_b/dxi = [-I, [p_b]x].
    const SE3 T_b_a = T_a_b.Inverse();
    const double inv_sigma = 1.0 / sparse->sigma_px;
    for (size_t i = 0; i < sparse->p_a.size(); ++i) {
      const Eigen::Vector3d p_b = T_b_a * sparse->p_a[i];
      if (p_b.z() <= 1e-6) continue;
      Eigen::Matrix3d Jz;
      const Eigen::Vector3d r = (sparse->rig->Project(p_b, &Jz) - sparse->z_b[i]) * inv_sigma;
      Eigen::Matrix<double, 3, 6> Jp;
      Jp.leftCols<3>() = -Eigen::Matrix3d::Identity();
      Jp.rightCols<3>() = Hat(p_b);
      const Eigen::Matrix<double, 3, 6> J = Jz * Jp * inv_sigma;
      const double ar = r.norm();
      const double w = ar <= o.huber_k ? 1.0 : o.huber_k / ar;
      ne.H.noalias() += w * J.transpose() * J;
      ne.g.noalias() += w * J.transpose() * r;
      ne.sum_r2 += w * r.squaredNorm();
      if (sparse_used) ++*sparse_used;
    }
  }
  return ne;
}

}  // namespace

DepthAlignmentResult AlignDepth(const DepthSurface& a, const DepthSurface& b, const SE3& T_init,
                                const PinholeCamera& cam, const DepthNoiseModel& noise,
                                const DepthAlignmentOptions& o, const SparseTerm* sparse) {
  const auto t0 = std::chrono::steady_clock::now();
  DepthAlignmentResult res;
  res.T_a_b = T_init;
  auto done = [&](bool ok, std::string why) {
    res.success = ok;
    res.reason = std::move(why);
    res.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!ok) res.T_a_b = T_init;
    return res;
  };
  if (a.empty() || b.empty() || a.stride() != b.stride() || a.cols() != b.cols())
    return done(false, "depth surfaces missing or of different grids");
  SE3 T = T_init;
  Normal6 ne;
  bool converged = false;
  for (int it = 0; it < o.max_iterations; ++it) {
    ne = Accumulate(a, b, T, cam, noise, o, sparse, nullptr);
    res.iterations = it + 1;
    if (ne.count < o.min_associations)
      return done(false, "too few associations (" + std::to_string(ne.count) + ")");
    Eigen::LDLT<Matrix6d> ldlt(ne.H);
    const Vector6d dx = ldlt.solve(-ne.g);
    if (ldlt.info() != Eigen::Success || !dx.allFinite())
      return done(false, "degenerate normal equations (a plane, or too little structure)");
    T = T * SE3::Exp(dx);
    T.Normalize();
    if (dx.head<3>().norm() < o.convergence_m && dx.tail<3>().norm() < o.convergence_rad) {
      converged = true;
      break;
    }
  }
  ne = Accumulate(a, b, T, cam, noise, o, sparse, nullptr);  // information at the result
  res.associations = ne.count;
  res.rms_whitened = ne.count ? std::sqrt(ne.sum_r2 / ne.count) : 0;  // dense and sparse
  res.information = 0.5 * (ne.H + ne.H.transpose());
  if (ne.count < o.min_associations)
    return done(false, "too few associations (" + std::to_string(ne.count) + ")");
  const SE3 delta = T_init.Inverse() * T;
  if (delta.translation().norm() > o.max_correction_m ||
      RotationAngle(delta.rotation()) * 180.0 / M_PI > o.max_correction_deg)
    return done(false, "refinement moved too far from the sparse estimate");
  res.T_a_b = T;
  (void)converged;  // not converging within max_iterations still leaves a better estimate
  return done(true, "");
}

}  // namespace rsslam
