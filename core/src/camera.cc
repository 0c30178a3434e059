#include "rsslam/core/camera.h"

#include <cmath>
#include <stdexcept>

namespace rsslam {

bool PinholeCamera::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy)))
    return fail("intrinsics must be finite");
  if (!(fx > 0 && fy > 0)) return fail("focal lengths fx, fy must be positive");
  if (width <= 0 || height <= 0) return fail("image width and height must be positive");
  return true;
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& p_c,
                                       Eigen::Matrix<double, 2, 3>* J) const {
  const double iz = 1.0 / p_c.z();
  const double x = p_c.x() * iz, y = p_c.y() * iz;
  if (J) {
    *J << fx * iz, 0, -fx * x * iz,
          0, fy * iz, -fy * y * iz;
  }
  return {fx * x + cx, fy * y + cy};
}

Eigen::Vector3d PinholeCamera::Bearing(const Eigen::Vector2d& uv) const {
  return Eigen::Vector3d((uv.x() - cx) / fx, (uv.y() - cy) / fy, 1.0).normalized();
}

Eigen::Vector3d PinholeCamera::Backproject(const Eigen::Vector2d& uv, double z,
                                           Eigen::Matrix3d* J) const {
  const double x = (uv.x() - cx) / fx, y = (uv.y() - cy) / fy;
  if (J) {
    *J << z / fx, 0, x,
          0, z / fy, y,
          0, 0, 1;
  }
  return {x * z, y * z, z};
}

bool PinholeCamera::InImage(const Eigen::Vector2d& uv, double border_px) const {
  return uv.x() >= border_px && uv.y() >= border_px && uv.x() <= width - 1 - border_px &&
         uv.y() <= height - 1 - border_px;
}

bool StereoRig::IsValid(std::string* error) const {
  if (!left.IsValid(error)) return false;
  if (!(baseline > 0 && std::isfinite(baseline))) {
    if (error) *error = "stereo baseline must be positive";
    return false;
  }
  return true;
}

Eigen::Vector3d StereoRig::Project(const Eigen::Vector3d& p_l, Eigen::Matrix3d* J) const {
  const double iz = 1.0 / p_l.z();
  const double uL = left.fx * p_l.x() * iz + left.cx;
  const double uR = left.fx * (p_l.x() - baseline) * iz + left.cx;
  const double v = left.fy * p_l.y() * iz + left.cy;
  if (J) {
    *J << left.fx * iz, 0, -left.fx * p_l.x() * iz * iz,
          left.fx * iz, 0, -left.fx * (p_l.x() - baseline) * iz * iz,
          0, left.fy * iz, -left.fy * p_l.y() * iz * iz;
  }
  return {uL, uR, v};
}

Eigen::Vector3d StereoRig::Triangulate(const Eigen::Vector3d& z, Eigen::Matrix3d* J) const {
  // Z = f b / d with d = uL - uR; X = (uL - cx) Z / fx; Y = (v - cy) Z / fy.
  const double d = z.x() - z.y();
  const double Z = left.fx * baseline / d;
  const double xn = (z.x() - left.cx) / left.fx;
  const double yn = (z.z() - left.cy) / left.fy;
  if (J) {
    const double dZ_dd = -Z / d;  // dZ/dd, with dd/duL = 1 and dd/duR = -1
    *J << Z / left.fx + xn * dZ_dd, -xn * dZ_dd, 0,
          yn * dZ_dd, -yn * dZ_dd, Z / left.fy,
          dZ_dd, -dZ_dd, 0;
  }
  return {xn * Z, yn * Z, Z};
}

Eigen::Matrix3d StereoMeasurementCovariance(double pixel_sigma, double disparity_sigma) {
  if (!(pixel_sigma > 0 && std::isfinite(pixel_sigma)) ||
      !(std::isnan(disparity_sigma) || (disparity_sigma > 0 && std::isfinite(disparity_sigma))))
    throw std::invalid_argument("StereoMeasurementCovariance: pixel_sigma must be positive and "
                                "disparity_sigma NaN or positive");
  const double s2 = pixel_sigma * pixel_sigma;
  if (std::isnan(disparity_sigma)) return s2 * Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R;
  R << s2, s2, 0,
       s2, s2 + disparity_sigma * disparity_sigma, 0,
       0, 0, s2;
  return R;
}

bool RgbdCamera::IsValid(std::string* error) const {
  if (!intrinsics.IsValid(error)) return false;
  if (!(min_depth > 0 && max_depth > min_depth)) {
    if (error) *error = "RGB-D depth range must satisfy 0 < min_depth < max_depth";
    return false;
  }
  if (depth_noise.sigma_0 < 0 || depth_noise.k_quadratic < 0) {
    if (error) *error = "depth noise coefficients must be non-negative";
    return false;
  }
  return true;
}

Eigen::Vector3d RgbdCamera::Project(const Eigen::Vector3d& p_c, Eigen::Matrix3d* J) const {
  Eigen::Matrix<double, 2, 3> Juv;
  const Eigen::Vector2d uv = intrinsics.Project(p_c, J ? &Juv : nullptr);
  if (J) {
    J->topRows<2>() = Juv;
    J->row(2) << 0, 0, 1;
  }
  return {uv.x(), uv.y(), p_c.z()};
}

Eigen::Vector3d RgbdCamera::Backproject(const Eigen::Vector3d& z, Eigen::Matrix3d* J) const {
  return intrinsics.Backproject(z.head<2>(), z.z(), J);
}

}  // namespace rsslam
