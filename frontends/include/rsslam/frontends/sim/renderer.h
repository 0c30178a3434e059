// Rendering a World into pinhole images (issue 3, item 4) by scanline
// rasterisation of each face with a z-buffer. For a face on the plane
// n_c . X = d_c (camera frame) the inverse depth along the ray of pixel
// (u, v) is affine in the pixel, 1/z = n_c . K^-1 (u, v, 1)^T / d_c, and the
// face's texture coordinates are a homography of the pixel with the same
// denominator (the plane-induced homography, Hartley & Zisserman eq. 13.2),
// so per pixel the depth is the exact ray-plane intersection and the texture
// lookup is one division. The texture is sampled bilinearly from the mipmap
// level matching the pixel's footprint (the homography's Jacobian).
//
// Pixel (u, v) is the ray through the point (u, v) itself (OpenCV
// convention: integer coordinates at pixel centres), so a world point X lands
// at PinholeCamera::Project(T_c_w X) exactly.
//
// Deterministic: every pixel is computed on its own in a fixed face order,
// so rows may be split across threads without changing a bit.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "rsslam/core/camera.h"
#include "rsslam/core/se3.h"
#include "rsslam/frontends/sim/texture.h"
#include "rsslam/frontends/sim/world.h"

namespace rsslam {

struct RenderOptions {
  double near_clip = 0.01;  // m, faces are clipped at this depth
  uint8_t background = 0;   // grey where no face is hit (depth 0 there)
  bool mipmaps = true;      // false: always level 0 (aliases when minified)
  bool parallel = true;     // split rows over cv::parallel_for_ (same result)

  bool IsValid(std::string* error) const;
};

struct RenderedView {
  cv::Mat gray;     // CV_8U
  cv::Mat depth;    // CV_32F, metres along the optical axis, 0 = nothing hit
  cv::Mat face_id;  // CV_32S, index into Renderer::faces(), -1 = nothing hit
};

class Renderer {
 public:
  // Builds every face's texture atlas (the slow part: about 0.1-0.3 s per
  // million texels). Throws std::invalid_argument for an invalid world.
  Renderer(const World& world, const RenderOptions& options = {});

  const std::vector<Face>& faces() const { return faces_; }
  const TextureAtlas& atlas(size_t face) const { return atlases_[face]; }
  const RenderOptions& options() const { return options_; }

  // Renders the view of `camera` at pose T_w_c into *out (buffers reused when
  // their size matches). want_depth / want_ids: fill out->depth / face_id.
  void Render(const PinholeCamera& camera, const SE3& T_w_c, RenderedView* out,
              bool want_depth = true, bool want_ids = false) const;

 private:
  // Raw view of one mipmap level for the inner loop.
  struct Level {
    const uint8_t* data;
    size_t step;
    int cols, rows;
  };

  RenderOptions options_;
  std::vector<Face> faces_;
  std::vector<TextureAtlas> atlases_;
  std::vector<std::vector<Level>> levels_;  // per face
};

}  // namespace rsslam
