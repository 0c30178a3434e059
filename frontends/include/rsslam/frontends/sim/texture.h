// Procedural surface textures for the simulator (issue 3, item 1): made by
// the project, no image downloads. A texture is a pure function of the
// surface coordinates (s, t) in metres and a seed, so the same world file
// gives the same pixels everywhere; for rendering it is sampled once into an
// image atlas with a mipmap pyramid (area filtering against aliasing when a
// surface is seen from far away or at a grazing angle).
//
// The kinds give detectors what they need: multi-scale value noise (SIFT
// blobs at many scales), discs (blobs), text-like glyphs built from blocks
// (high-contrast L corners for FAST/ORB and Shi-Tomasi), and their mix.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace rsslam {

enum class TextureKind { kNoise, kBlobs, kMarks, kMixed };
const char* ToString(TextureKind kind);  // "noise", "blobs", "marks", "mixed"
// Throws std::invalid_argument listing the known names.
TextureKind TextureKindFromString(const std::string& name);

struct TextureOptions {
  TextureKind kind = TextureKind::kMixed;
  double scale = 0.3;        // m, size of the largest structures (noise cell, glyph cell, blob)
  double contrast = 1.0;     // 0..2, gain around mid-grey
  uint64_t seed_offset = 0;  // added to the primitive's seed: change one surface only
  double texel_size = 0.01;  // m, atlas resolution (coarsened if the atlas would exceed max_atlas_side)
  int max_atlas_side = 2048; // texels

  bool IsValid(std::string* error) const;
};

// Grey value in [0, 1] at surface point (s, t) (metres) for `seed`. Edges
// are smoothed over `edge_width` metres (the atlas passes its texel size).
double EvaluateTexture(const TextureOptions& options, uint64_t seed, double s, double t,
                       double edge_width);

// A texture sampled over a width_m x height_m rectangle (along s and t). Texel (i, j) of level 0
// holds the value at s = (i + 0.5) * texel_size, t = (j + 0.5) * texel_size
// (column i along s, row j along t). Level k is cv::pyrDown of level k-1, so
// its continuous index is x_k = (s / texel_size - 0.5) / 2^k.
struct TextureAtlas {
  double texel_size = 0;        // m, of level 0
  std::vector<cv::Mat> levels;  // CV_8U; levels[0] full resolution

  // Bilinear sample at continuous texel index (x, y) of `level`, clamped at the border.
  float Sample(int level, double x, double y) const;
};

// Deterministic for any thread count: texels are independent.
TextureAtlas BuildTextureAtlas(const TextureOptions& options, uint64_t seed, double width_m,
                               double height_m);

}  // namespace rsslam
