#include "rsslam/frontends/sim/texture.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {

const char* ToString(TextureKind kind) {
  switch (kind) {
    case TextureKind::kNoise: return "noise";
    case TextureKind::kBlobs: return "blobs";
    case TextureKind::kMarks: return "marks";
    case TextureKind::kMixed: return "mixed";
  }
  return "unknown";
}

TextureKind TextureKindFromString(const std::string& name) {
  for (TextureKind k : {TextureKind::kNoise, TextureKind::kBlobs, TextureKind::kMarks,
                        TextureKind::kMixed})
    if (name == ToString(k)) return k;
  throw std::invalid_argument("unknown texture kind '" + name +
                              "' (known: noise, blobs, marks, mixed)");
}

bool TextureOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(scale > 0) || !std::isfinite(scale)) return fail("texture scale must be > 0 (m)");
  if (!(contrast >= 0 && contrast <= 2)) return fail("texture contrast must be in [0, 2]");
  if (!(texel_size > 0) || !std::isfinite(texel_size))
    return fail("texture texel_size must be > 0 (m)");
  if (max_atlas_side < 16 || max_atlas_side > 8192)
    return fail("texture max_atlas_side must be in [16, 8192]");
  return true;
}

namespace {

// Uniform [0, 1) from a lattice cell: a hash, so any point can be evaluated
// on its own (no global list of blobs or glyphs).
inline double CellRandom(uint64_t seed, uint64_t channel, int64_t ix, int64_t iy) {
  // One SplitMix finaliser over a linear key (odd 64-bit multipliers).
  const uint64_t key = seed + channel * 0x632BE59BD9B4E019ULL +
                       static_cast<uint64_t>(ix) * 0x9E3779B97F4A7C15ULL +
                       static_cast<uint64_t>(iy) * 0xC2B2AE3D27D4EB4FULL;
  return static_cast<double>(MixSeed(key, 0) >> 11) * 0x1.0p-53;
}

inline double Fade(double x) { return x * x * x * (x * (x * 6 - 15) + 10); }  // Perlin's quintic

inline double Clamp01(double x) { return x < 0 ? 0 : (x > 1 ? 1 : x); }

// Coverage of [lo, hi] at x with edges smoothed over `w`.
inline double Coverage(double x, double lo, double hi, double w) {
  return Clamp01(std::min(x - lo, hi - x) / w + 0.5);
}

double ValueNoise(uint64_t seed, uint64_t channel, double s, double t, double cell) {
  const double x = s / cell, y = t / cell;
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const double ax = Fade(x - fx), ay = Fade(y - fy);
  const double v00 = CellRandom(seed, channel, ix, iy);
  const double v10 = CellRandom(seed, channel, ix + 1, iy);
  const double v01 = CellRandom(seed, channel, ix, iy + 1);
  const double v11 = CellRandom(seed, channel, ix + 1, iy + 1);
  return (v00 * (1 - ax) + v10 * ax) * (1 - ay) + (v01 * (1 - ax) + v11 * ax) * ay;
}

// Multi-scale value noise: octaves from `scale` down to about 3 texels,
// amplitudes falling by 0.65 per octave; stretched to use the grey range.
double FractalNoise(uint64_t seed, double s, double t, double scale, double texel) {
  double sum = 0, norm = 0, amp = 1, cell = scale;
  for (int k = 0; k < 7 && cell >= 3 * texel; ++k, cell *= 0.5, amp *= 0.65) {
    sum += amp * ValueNoise(seed, 100 + k, s, t, cell);
    norm += amp;
  }
  if (norm == 0) return ValueNoise(seed, 100, s, t, 3 * texel);
  return Clamp01(0.5 + 2.2 * (sum / norm - 0.5));
}

// Discs of random grey, up to `per_cell` per cell of size `scale`, drawn in
// a fixed order of absolute cell index so overlaps agree everywhere.
double Blobs(uint64_t seed, double s, double t, double scale, double w, double base,
             int per_cell, double presence) {
  const int64_t cx = static_cast<int64_t>(std::floor(s / scale));
  const int64_t cy = static_cast<int64_t>(std::floor(t / scale));
  double v = base;
  for (int64_t iy = cy - 1; iy <= cy + 1; ++iy) {
    for (int64_t ix = cx - 1; ix <= cx + 1; ++ix) {
      for (int b = 0; b < per_cell; ++b) {
        const uint64_t ch = 200 + 8 * b;
        if (CellRandom(seed, ch, ix, iy) >= presence) continue;
        const double px = (ix + CellRandom(seed, ch + 1, ix, iy)) * scale;
        const double py = (iy + CellRandom(seed, ch + 2, ix, iy)) * scale;
        const double dx = s - px, dy = t - py, reach = 0.42 * scale + w;
        if (dx * dx + dy * dy > reach * reach) continue;  // beyond the largest radius
        const double r = scale * (0.12 + 0.3 * CellRandom(seed, ch + 3, ix, iy));
        const double d = std::sqrt(dx * dx + dy * dy);
        if (d > r + w) continue;
        const double g = CellRandom(seed, ch + 4, ix, iy);
        const double a = Clamp01((r - d) / w + 0.5);
        v = v * (1 - a) + g * a;
      }
    }
  }
  return v;
}

// Text-like marks: lines of glyph cells, each glyph a 3x4 grid of blocks
// switched on at random (sharp L and T corners), every fourth line left
// blank; some cells hold a 2x2 checker instead (X corners). Returns the ink
// coverage in [0, 1]; *ink_dark says whether the ink is darker than paper.
double Marks(uint64_t seed, double s, double t, double glyph_w, double w) {
  const double glyph_h = 1.4 * glyph_w;
  const int64_t gx = static_cast<int64_t>(std::floor(s / glyph_w));
  const int64_t gy = static_cast<int64_t>(std::floor(t / glyph_h));
  if (gy % 4 == 3 || gy % 4 == -1) return 0;  // line spacing
  if (CellRandom(seed, 300, gx, gy) < 0.2) return 0;  // word gap
  const double lx = s - gx * glyph_w, ly = t - gy * glyph_h;
  const double mx = 0.12 * glyph_w, my = 0.1 * glyph_h;
  const double bw = (glyph_w - 2 * mx), bh = (glyph_h - 2 * my);
  if (CellRandom(seed, 301, gx, gy) < 0.15) {  // checker
    const double cov_x = Coverage(lx, mx, mx + bw, w), cov_y = Coverage(ly, my, my + bh, w);
    if (cov_x * cov_y == 0) return 0;
    const double ux = Coverage(lx, mx, mx + bw / 2, w), uy = Coverage(ly, my, my + bh / 2, w);
    const double checker = ux * uy + (1 - ux) * (1 - uy);
    return cov_x * cov_y * checker;
  }
  constexpr int kCols = 3, kRows = 4;
  const double cw = bw / kCols, ch = bh / kRows;
  const int bx = static_cast<int>(std::floor((lx - mx) / cw));
  const int by = static_cast<int>(std::floor((ly - my) / ch));
  double ink = 0;
  // The block under the point and its neighbours (for smoothed edges).
  for (int j = std::max(0, by - 1); j <= std::min(kRows - 1, by + 1); ++j) {
    for (int i = std::max(0, bx - 1); i <= std::min(kCols - 1, bx + 1); ++i) {
      if (CellRandom(seed, 310 + j * kCols + i, gx, gy) >= 0.5) continue;
      const double x0 = mx + i * cw, y0 = my + j * ch;
      ink = std::max(ink, Coverage(lx, x0, x0 + cw, w) * Coverage(ly, y0, y0 + ch, w));
    }
  }
  return ink;
}

}  // namespace

double EvaluateTexture(const TextureOptions& o, uint64_t seed, double s, double t,
                       double edge_width) {
  const uint64_t sd = MixSeed(seed, o.seed_offset);
  const double w = std::max(edge_width, 1e-6);
  double v = 0.5;
  switch (o.kind) {
    case TextureKind::kNoise:
      v = FractalNoise(sd, s, t, o.scale, w);
      break;
    case TextureKind::kBlobs:
      v = Blobs(sd, s, t, o.scale, w, 0.3 + 0.4 * FractalNoise(sd, s, t, o.scale, w), 2, 0.8);
      break;
    case TextureKind::kMarks: {
      const double paper = 0.8 + 0.15 * ValueNoise(sd, 400, s, t, 4 * o.scale);
      const double ink = Marks(sd, s, t, 0.25 * o.scale, w);
      v = paper * (1 - ink) + 0.08 * ink;
      break;
    }
    case TextureKind::kMixed: {
      v = FractalNoise(sd, s, t, o.scale, w);
      v = Blobs(sd, s, t, o.scale, w, v, 1, 0.5);
      // Text patches on about 40% of 2x2-scale patches, ink contrasting with
      // the ground under it.
      const int64_t px = static_cast<int64_t>(std::floor(s / (2 * o.scale)));
      const int64_t py = static_cast<int64_t>(std::floor(t / (2 * o.scale)));
      if (CellRandom(sd, 500, px, py) < 0.4) {
        const double ink = Marks(sd, s, t, 0.2 * o.scale, w);
        const double ink_grey = CellRandom(sd, 501, px, py) < 0.5 ? 0.05 : 0.95;
        v = v * (1 - ink) + ink_grey * ink;
      }
      break;
    }
  }
  return Clamp01(0.5 + o.contrast * (v - 0.5));
}

float TextureAtlas::Sample(int level, double x, double y) const {
  const cv::Mat& img = levels[level];
  const double xc = std::min(std::max(x, 0.0), img.cols - 1.0);
  const double yc = std::min(std::max(y, 0.0), img.rows - 1.0);
  const int x0 = std::min(static_cast<int>(xc), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int y0 = std::min(static_cast<int>(yc), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const float ax = static_cast<float>(xc - x0), ay = static_cast<float>(yc - y0);
  const uint8_t* r0 = img.ptr<uint8_t>(y0);
  const uint8_t* r1 = img.ptr<uint8_t>(y1);
  return (r0[x0] * (1 - ax) + r0[x1] * ax) * (1 - ay) + (r1[x0] * (1 - ax) + r1[x1] * ax) * ay;
}

TextureAtlas BuildTextureAtlas(const TextureOptions& options, uint64_t seed, double width_m,
                               double height_m) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  if (!(width_m > 0 && height_m > 0)) throw std::invalid_argument("atlas size must be > 0");
  TextureAtlas atlas;
  atlas.texel_size = std::max(options.texel_size,
                              std::max(width_m, height_m) / options.max_atlas_side);
  const int cols = std::max(2, static_cast<int>(std::ceil(width_m / atlas.texel_size)));
  const int rows = std::max(2, static_cast<int>(std::ceil(height_m / atlas.texel_size)));
  cv::Mat level0(rows, cols, CV_8U);
  const double texel = atlas.texel_size;
  // Rows are independent, so the result does not depend on the thread count.
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& range) {
    for (int j = range.start; j < range.end; ++j) {
      uint8_t* row = level0.ptr<uint8_t>(j);
      const double t = (j + 0.5) * texel;
      for (int i = 0; i < cols; ++i) {
        const double v = EvaluateTexture(options, seed, (i + 0.5) * texel, t, texel);
        row[i] = static_cast<uint8_t>(std::lround(255.0 * v));
      }
    }
  });
  atlas.levels.push_back(level0);
  while (atlas.levels.back().cols >= 8 && atlas.levels.back().rows >= 8) {
    cv::Mat down;
    cv::pyrDown(atlas.levels.back(), down);
    atlas.levels.push_back(down);
  }
  return atlas;
}

}  // namespace rsslam
