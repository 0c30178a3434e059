#include "rsslam/frontends/image_io.h"

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "rsslam/core/errors.h"

namespace rsslam {
namespace {

std::vector<unsigned char> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "cannot open image file");
  return std::vector<unsigned char>((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
}

// A PNG ends with an IEND chunk; libpng through OpenCV warns but still
// returns a partly decoded image for a truncated file, so check it here.
bool IsTruncatedPng(const std::vector<unsigned char>& bytes) {
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() < 8 || !std::equal(kSignature, kSignature + 8, bytes.begin())) return false;
  static const unsigned char kIend[8] = {'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  return bytes.size() < 20 || !std::equal(kIend, kIend + 8, bytes.end() - 8);
}

}  // namespace

cv::Mat LoadImage(const std::string& path, ImageKind kind) {
  if (!std::filesystem::exists(path)) throw InputError(path, 0, "image file not found");
  const std::vector<unsigned char> bytes = ReadBytes(path);
  if (bytes.empty()) throw InputError(path, 0, "image file is empty");
  if (IsTruncatedPng(bytes)) throw InputError(path, 0, "truncated PNG (no IEND chunk at the end)");
  const int flags = kind == ImageKind::kDepth16 ? cv::IMREAD_UNCHANGED
                    : kind == ImageKind::kColor8 ? cv::IMREAD_COLOR
                                                 : cv::IMREAD_GRAYSCALE;
  cv::Mat image = cv::imdecode(bytes, flags);
  if (image.empty()) throw InputError(path, 0, "cannot decode image (not a PNG/JPEG, or corrupt)");
  if (kind == ImageKind::kDepth16 && (image.type() != CV_16UC1)) {
    throw InputError(path, 0, "expected a 16-bit single-channel depth image, got type " +
                                  cv::typeToString(image.type()));
  }
  return image;
}

}  // namespace rsslam
