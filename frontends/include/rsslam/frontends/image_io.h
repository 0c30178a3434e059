// Image loading with the checks every dataset reader needs: a missing,
// unreadable or truncated file is an InputError naming the file and what was
// expected, never an empty cv::Mat passed on.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace rsslam {

enum class ImageKind {
  kGray8,    // 8-bit grey (colour images are converted)
  kColor8,   // 8-bit BGR
  kDepth16,  // 16-bit unsigned single channel, as stored (TUM depth)
};

// Throws InputError when the file is missing, cannot be decoded (including
// truncated PNGs, which OpenCV may otherwise decode partly), or is not of the
// expected kind (e.g. an 8-bit image where 16-bit depth was expected).
cv::Mat LoadImage(const std::string& path, ImageKind kind);

// The PNGs of KITTI and EuRoC (8-bit grey, not interlaced) decoded without
// libpng: zlib data through libdeflate, then the scanline filters. Through
// cv::imdecode most of a KITTI image's decoding time was zlib's inflate.
// False (out untouched) for anything else, or when built without
// libdeflate (FastPngDecoding()): LoadImage then uses cv::imdecode and its
// checks. Every chunk's CRC is checked.
bool DecodeGrayPng(const std::vector<unsigned char>& bytes, cv::Mat* out);
bool FastPngDecoding();

}  // namespace rsslam
