#include "rsslam/frontends/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/core/utility.hpp>

namespace rsslam {

bool RenderOptions::IsValid(std::string* error) const {
  if (!(near_clip > 0) || !std::isfinite(near_clip)) {
    if (error) *error = "render near_clip must be > 0 (m)";
    return false;
  }
  return true;
}

Renderer::Renderer(const World& world, const RenderOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error) || !world.IsValid(&error)) throw std::invalid_argument(error);
  faces_ = world.AllFaces();
  atlases_.reserve(faces_.size());
  for (const Face& f : faces_) {
    atlases_.push_back(BuildTextureAtlas(f.texture, f.texture_seed, f.extent_s, f.extent_t));
    std::vector<Level> levels;
    for (const cv::Mat& m : atlases_.back().levels)
      levels.push_back({m.ptr<uint8_t>(0), m.step[0], m.cols, m.rows});
    levels_.push_back(std::move(levels));
  }
}

namespace {

// A face as seen from one camera: its clipped image polygon and the affine /
// projective coefficients of inverse depth and texture index in the pixel.
struct FaceView {
  int face = -1;
  int v_min = 0, v_max = -1;
  std::vector<Eigen::Vector2d> poly;  // convex, image pixels
  double A = 0, B = 0, C = 0;          // 1/z = A u + B v + C
  // Level-0 texel index numerators: x = (Xu u + Xv v + X0) / (1/z) + Xoff, same for y.
  double Xu = 0, Xv = 0, X0 = 0, Xoff = 0;
  double Yu = 0, Yv = 0, Y0 = 0, Yoff = 0;
};

// Sutherland-Hodgman against the plane z = near.
std::vector<Eigen::Vector3d> ClipNear(const std::vector<Eigen::Vector3d>& in, double near) {
  std::vector<Eigen::Vector3d> out;
  for (size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3d& a = in[i];
    const Eigen::Vector3d& b = in[(i + 1) % in.size()];
    const bool a_in = a.z() >= near, b_in = b.z() >= near;
    if (a_in) out.push_back(a);
    if (a_in != b_in) out.push_back(a + (b - a) * ((near - a.z()) / (b.z() - a.z())));
  }
  return out;
}

bool SetupFace(const Face& f, const TextureAtlas& atlas, int index, const PinholeCamera& cam,
               const SE3& T_c_w, double near, FaceView* fv) {
  const Eigen::Matrix3d& R = T_c_w.rotation();
  const Eigen::Vector3d o = T_c_w * f.origin_w;
  const Eigen::Vector3d a = R * f.axis_s_w, b = R * f.axis_t_w;
  const Eigen::Vector3d n = a.cross(b);
  const double d = n.dot(o);
  if (std::abs(d) < 1e-9) return false;  // seen edge-on
  std::vector<Eigen::Vector3d> corners = {o, o + f.extent_s * a, o + f.extent_s * a + f.extent_t * b,
                                          o + f.extent_t * b};
  corners = ClipNear(corners, near);
  if (corners.size() < 3) return false;
  fv->poly.clear();
  double vlo = 1e300, vhi = -1e300;
  for (const Eigen::Vector3d& p : corners) {
    const Eigen::Vector2d uv(cam.fx * p.x() / p.z() + cam.cx, cam.fy * p.y() / p.z() + cam.cy);
    fv->poly.push_back(uv);
    vlo = std::min(vlo, uv.y());
    vhi = std::max(vhi, uv.y());
  }
  constexpr double kEps = 1e-4;  // px: pixel centres on a shared edge go to both faces
  fv->v_min = static_cast<int>(std::max(0.0, std::ceil(vlo - kEps)));
  fv->v_max = static_cast<int>(std::min(cam.height - 1.0, std::floor(vhi + kEps)));
  if (fv->v_min > fv->v_max) return false;
  fv->face = index;
  // Ray r(u, v) = ((u - cx) / fx, (v - cy) / fy, 1): for a vector m, m . r is
  // affine in (u, v) with these coefficients.
  auto affine = [&cam](const Eigen::Vector3d& m, double* cu, double* cv, double* c0) {
    *cu = m.x() / cam.fx;
    *cv = m.y() / cam.fy;
    *c0 = m.z() - m.x() * cam.cx / cam.fx - m.y() * cam.cy / cam.fy;
  };
  affine(n / d, &fv->A, &fv->B, &fv->C);
  // s = a . (z r - o) = (a . r) / (1/z) - a . o; texel index x = s / texel - 0.5.
  const double inv_texel = 1.0 / atlas.texel_size;
  affine(a * inv_texel, &fv->Xu, &fv->Xv, &fv->X0);
  affine(b * inv_texel, &fv->Yu, &fv->Yv, &fv->Y0);
  fv->Xoff = -a.dot(o) * inv_texel - 0.5;
  fv->Yoff = -b.dot(o) * inv_texel - 0.5;
  return true;
}

// Columns [u0, u1] whose centres in row v lie inside the convex polygon.
bool RowSpan(const std::vector<Eigen::Vector2d>& poly, double v, int width, int* u0, int* u1) {
  double lo = 1e300, hi = -1e300;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& p = poly[i];
    const Eigen::Vector2d& q = poly[(i + 1) % poly.size()];
    const double ymin = std::min(p.y(), q.y()), ymax = std::max(p.y(), q.y());
    if (v < ymin - 1e-4 || v > ymax + 1e-4) continue;
    if (q.y() == p.y()) {
      lo = std::min(lo, std::min(p.x(), q.x()));
      hi = std::max(hi, std::max(p.x(), q.x()));
      continue;
    }
    const double s = std::min(1.0, std::max(0.0, (v - p.y()) / (q.y() - p.y())));
    const double x = p.x() + s * (q.x() - p.x());
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  if (lo > hi) return false;
  *u0 = static_cast<int>(std::max(0.0, std::ceil(lo - 1e-4)));
  *u1 = static_cast<int>(std::min(width - 1.0, std::floor(hi + 1e-4)));
  return *u0 <= *u1;
}

}  // namespace

void Renderer::Render(const PinholeCamera& cam, const SE3& T_w_c, RenderedView* out,
                      bool want_depth, bool want_ids) const {
  std::string error;
  if (!cam.IsValid(&error)) throw std::invalid_argument(error);
  const SE3 T_c_w = T_w_c.Inverse();
  std::vector<FaceView> views;
  views.reserve(faces_.size());
  for (size_t i = 0; i < faces_.size(); ++i) {
    FaceView fv;
    if (SetupFace(faces_[i], atlases_[i], static_cast<int>(i), cam, T_c_w, options_.near_clip, &fv))
      views.push_back(std::move(fv));
  }
  const int W = cam.width, H = cam.height;
  out->gray.create(H, W, CV_8U);
  if (want_depth) out->depth.create(H, W, CV_32F);
  out->face_id.create(H, W, CV_32S);  // also the visibility buffer
  cv::Mat inv_depth(H, W, CV_32F);

  auto render_rows = [&](const cv::Range& rows) {
    // Pass 1: visibility. The nearest face (largest 1/z) wins; ties keep the
    // first face, so the result does not depend on how rows are split.
    for (int v = rows.start; v < rows.end; ++v) {
      float* zb = inv_depth.ptr<float>(v);
      int32_t* id = out->face_id.ptr<int32_t>(v);
      std::fill(zb, zb + W, 0.0f);
      std::fill(id, id + W, -1);
    }
    for (size_t k = 0; k < views.size(); ++k) {
      const FaceView& fv = views[k];
      const int v0 = std::max(rows.start, fv.v_min), v1 = std::min(rows.end - 1, fv.v_max);
      for (int v = v0; v <= v1; ++v) {
        int u0, u1;
        if (!RowSpan(fv.poly, v, W, &u0, &u1)) continue;
        float* zb = inv_depth.ptr<float>(v);
        int32_t* id = out->face_id.ptr<int32_t>(v);
        const double row = fv.B * v + fv.C;
        for (int u = u0; u <= u1; ++u) {
          const float iz = static_cast<float>(fv.A * u + row);
          if (iz > zb[u]) {
            zb[u] = iz;
            id[u] = static_cast<int32_t>(k);
          }
        }
      }
    }
    // Pass 2: texture and exact depth of the winning face, run by run of
    // pixels showing the same face.
    for (int v = rows.start; v < rows.end; ++v) {
      int32_t* id = out->face_id.ptr<int32_t>(v);
      uint8_t* g = out->gray.ptr<uint8_t>(v);
      float* dp = want_depth ? out->depth.ptr<float>(v) : nullptr;
      int u = 0;
      while (u < W) {
        const int k = id[u];
        int end = u + 1;
        while (end < W && id[end] == k) ++end;
        if (k < 0) {
          std::fill(g + u, g + end, options_.background);
          if (dp) std::fill(dp + u, dp + end, 0.0f);
          u = end;
          continue;
        }
        const FaceView& fv = views[k];
        const std::vector<Level>& levels = levels_[fv.face];
        const int top = options_.mipmaps ? static_cast<int>(levels.size()) - 1 : 0;
        const double iz_row = fv.B * v + fv.C;
        const double nx_row = fv.Xv * v + fv.X0, ny_row = fv.Yv * v + fv.Y0;
        for (; u < end; ++u) {
          // Exact per pixel (no accumulation along the row).
          const double z = 1.0 / (fv.A * u + iz_row);
          const double xs = (fv.Xu * u + nx_row) * z, ys = (fv.Yu * u + ny_row) * z;
          int level = 0;
          if (top > 0) {
            // Texels per pixel from the homography's Jacobian: d(N/D)/du = (N_u - (N/D) D_u) / D.
            const float xu = static_cast<float>((fv.Xu - xs * fv.A) * z);
            const float xv = static_cast<float>((fv.Xv - xs * fv.B) * z);
            const float yu = static_cast<float>((fv.Yu - ys * fv.A) * z);
            const float yv = static_cast<float>((fv.Yv - ys * fv.B) * z);
            const float rho2 = std::max(xu * xu + yu * yu, xv * xv + yv * yv);
            if (rho2 >= 2.0f) {
              int e;
              std::frexp(rho2, &e);  // rho2 in [2^(e-1), 2^e): level round(log2 rho)
              level = std::min(e / 2, top);
            }
          }
          // pyrDown keeps texel 2j of level k-1 at texel j of level k.
          const Level& L = levels[level];
          const float scale = 1.0f / static_cast<float>(1 << level);
          float x = static_cast<float>(xs + fv.Xoff) * scale;
          float y = static_cast<float>(ys + fv.Yoff) * scale;
          x = std::min(std::max(x, 0.0f), L.cols - 1.0f);
          y = std::min(std::max(y, 0.0f), L.rows - 1.0f);
          const int x0 = std::min(static_cast<int>(x), L.cols - 2);
          const int y0 = std::min(static_cast<int>(y), L.rows - 2);
          const float ax = x - x0, ay = y - y0;
          const uint8_t* r0 = L.data + y0 * L.step + x0;
          const uint8_t* r1 = r0 + L.step;
          const float value = (r0[0] + ax * (r0[1] - r0[0])) * (1 - ay) +
                              (r1[0] + ax * (r1[1] - r1[0])) * ay;
          g[u] = static_cast<uint8_t>(value + 0.5f);
          if (dp) dp[u] = static_cast<float>(z);
          if (want_ids) id[u] = fv.face;
        }
      }
    }
  };
  if (options_.parallel)
    cv::parallel_for_(cv::Range(0, H), render_rows, 8);
  else
    render_rows(cv::Range(0, H));
  if (!want_ids) out->face_id.release();
}

}  // namespace rsslam
