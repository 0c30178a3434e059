#include "rsslam/frontends/image_io.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "rsslam/core/errors.h"

#ifdef RSSLAM_HAVE_LIBDEFLATE
#include <libdeflate.h>
#endif

namespace rsslam {
namespace {

std::vector<unsigned char> ReadBytes(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(path, 0, "image path is not a regular file");
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path, 0, "cannot open image file");
  // One read of the file's size: through a stream iterator, byte by byte, the
  // copy cost a third of the PNG decoding.
  const std::streamoff size = in.tellg();
  std::vector<unsigned char> bytes(static_cast<size_t>(std::max<std::streamoff>(size, 0)));
  if (size < 0 || !in.seekg(0) || !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw InputError(path, 0, "cannot read image file");
  return bytes;
}

bool IsPng(const std::vector<unsigned char>& bytes) {
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  return bytes.size() >= 8 && std::equal(kSignature, kSignature + 8, bytes.begin());
}

// A PNG ends with an IEND chunk; libpng through OpenCV warns but still
// returns a partly decoded image for a truncated file, so check it here.
bool IsTruncatedPng(const std::vector<unsigned char>& bytes) {
  if (!IsPng(bytes)) return false;
  static const unsigned char kIend[8] = {'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  return bytes.size() < 20 || !std::equal(kIend, kIend + 8, bytes.end() - 8);
}

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

// PNG's scanline filters (PNG spec, sec. 9) for 1 byte a pixel: row and
// prior are the decoded bytes of this and the previous row (zeros above the
// first). False for an unknown filter type.
bool Unfilter(int type, unsigned char* row, const unsigned char* prior, size_t n) {
  switch (type) {
    case 0: return true;
    case 1:
      for (size_t x = 1; x < n; ++x) row[x] = static_cast<unsigned char>(row[x] + row[x - 1]);
      return true;
    case 2:
      for (size_t x = 0; x < n; ++x) row[x] = static_cast<unsigned char>(row[x] + prior[x]);
      return true;
    case 3:
      row[0] = static_cast<unsigned char>(row[0] + (prior[0] >> 1));
      for (size_t x = 1; x < n; ++x)
        row[x] = static_cast<unsigned char>(row[x] + ((row[x - 1] + prior[x]) >> 1));
      return true;
    case 4: {
      auto paeth = [](int a, int b, int c) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        return pa <= pb && pa <= pc ? a : (pb <= pc ? b : c);
      };
      row[0] = static_cast<unsigned char>(row[0] + prior[0]);
      for (size_t x = 1; x < n; ++x)
        row[x] = static_cast<unsigned char>(row[x] + paeth(row[x - 1], prior[x], prior[x - 1]));
      return true;
    }
  }
  return false;
}

}  // namespace

bool FastPngDecoding() {
#ifdef RSSLAM_HAVE_LIBDEFLATE
  return true;
#else
  return false;
#endif
}

bool DecodeGrayPng(const std::vector<unsigned char>& bytes, cv::Mat* out) {
#ifndef RSSLAM_HAVE_LIBDEFLATE
  (void)bytes;
  (void)out;
  return false;
#else
  if (!IsPng(bytes)) return false;
  uint32_t width = 0, height = 0;
  // Per thread and kept: fresh half-megabyte buffers an image cost more in
  // page faults than the inflate.
  thread_local std::vector<unsigned char> idat, raw;
  idat.clear();
  bool header = false, end = false;
  for (size_t at = 8; !end;) {
    if (bytes.size() - at < 12) return false;
    const uint32_t length = BigEndian32(&bytes[at]);
    if (length > bytes.size() - at - 12) return false;
    const unsigned char* type = &bytes[at + 4];
    const unsigned char* data = type + 4;
    if (libdeflate_crc32(0, type, length + 4) != BigEndian32(data + length)) return false;
    const std::string name(reinterpret_cast<const char*>(type), 4);
    if (name == "IHDR") {
      // 8-bit grey (colour type 0), deflate, filter method 0, no interlace.
      if (header || length != 13 || data[8] != 8 || data[9] != 0 || data[10] != 0 ||
          data[11] != 0 || data[12] != 0)
        return false;
      width = BigEndian32(data);
      height = BigEndian32(data + 4);
      if (width == 0 || height == 0 || width > (1u << 16) || height > (1u << 16)) return false;
      header = true;
    } else if (name == "IDAT") {
      if (!header) return false;
      idat.insert(idat.end(), data, data + length);
    } else if (name == "IEND") {
      end = true;
    } else if (!(type[0] & 0x20)) {
      return false;  // another critical chunk (PLTE...): not ours to read
    }  // ancillary chunks (gAMA, tEXt, ...) change no grey value OpenCV returns
    at += 12 + size_t(length);
  }
  if (!header || idat.empty()) return false;
  const size_t stride = size_t(width) + 1;  // the filter byte, then the row
  raw.resize(stride * height);
  libdeflate_decompressor* d = libdeflate_alloc_decompressor();
  if (!d) return false;
  const libdeflate_result r =
      libdeflate_zlib_decompress(d, idat.data(), idat.size(), raw.data(), raw.size(), nullptr);
  libdeflate_free_decompressor(d);
  if (r != LIBDEFLATE_SUCCESS) return false;  // also when the size is not exactly this
  cv::Mat image(static_cast<int>(height), static_cast<int>(width), CV_8UC1);
  const std::vector<unsigned char> zeros(width, 0);
  for (uint32_t y = 0; y < height; ++y) {
    unsigned char* row = image.ptr<unsigned char>(static_cast<int>(y));
    std::memcpy(row, &raw[y * stride + 1], width);
    const unsigned char* prior = y == 0 ? zeros.data() : image.ptr<unsigned char>(static_cast<int>(y) - 1);
    if (!Unfilter(raw[y * stride], row, prior, width)) return false;
  }
  *out = std::move(image);
  return true;
#endif
}

cv::Mat LoadImage(const std::string& path, ImageKind kind) {
  if (!std::filesystem::exists(path)) throw InputError(path, 0, "image file not found");
  const std::vector<unsigned char> bytes = ReadBytes(path);
  if (bytes.empty()) throw InputError(path, 0, "image file is empty");
  if (IsTruncatedPng(bytes)) throw InputError(path, 0, "truncated PNG (no IEND chunk at the end)");
  const int flags = kind == ImageKind::kDepth16 ? cv::IMREAD_UNCHANGED
                    : kind == ImageKind::kColor8 ? cv::IMREAD_COLOR
                                                 : cv::IMREAD_GRAYSCALE;
  cv::Mat image;
  if (kind != ImageKind::kGray8 || !DecodeGrayPng(bytes, &image)) image = cv::imdecode(bytes, flags);
  if (image.empty()) throw InputError(path, 0, "cannot decode image (not a PNG/JPEG, or corrupt)");
  if (kind == ImageKind::kDepth16 && (image.type() != CV_16UC1)) {
    throw InputError(path, 0, "expected a 16-bit single-channel depth image, got type " +
                                  cv::typeToString(image.type()));
  }
  return image;
}

}  // namespace rsslam
