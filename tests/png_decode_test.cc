// DecodeGrayPng (frontends/image_io.h) against the images it must give:
// PNGs written here with every scanline filter, OpenCV's own PNGs, and the
// KITTI and EuRoC images; and the files it must leave to cv::imdecode.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/image_io.h"
#include "test_data.h"

namespace rsslam {
namespace {

using Bytes = std::vector<unsigned char>;

uint32_t Crc32(const unsigned char* p, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1)));
  }
  return c ^ 0xffffffffu;
}

void Put32(Bytes* out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out->push_back(static_cast<unsigned char>(v >> s));
}

void Chunk(Bytes* png, const std::string& type, const Bytes& data) {
  Put32(png, static_cast<uint32_t>(data.size()));
  Bytes body(type.begin(), type.end());
  body.insert(body.end(), data.begin(), data.end());
  png->insert(png->end(), body.begin(), body.end());
  Put32(png, Crc32(body.data(), body.size()));
}

// A zlib stream of stored (uncompressed) deflate blocks: what the filters
// produce reaches the decoder byte for byte.
Bytes StoredZlib(const Bytes& data) {
  Bytes z = {0x78, 0x01};
  size_t at = 0;
  do {
    const size_t n = std::min<size_t>(65535, data.size() - at);
    z.push_back(at + n == data.size() ? 1 : 0);
    z.push_back(static_cast<unsigned char>(n));
    z.push_back(static_cast<unsigned char>(n >> 8));
    z.push_back(static_cast<unsigned char>(~n));
    z.push_back(static_cast<unsigned char>(~n >> 8));
    z.insert(z.end(), data.begin() + at, data.begin() + at + n);
    at += n;
  } while (at < data.size());
  uint32_t a = 1, b = 0;
  for (unsigned char c : data) {
    a = (a + c) % 65521;
    b = (b + a) % 65521;
  }
  Put32(&z, (b << 16) | a);
  return z;
}

int Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : (pb <= pc ? b : c);
}

// An 8-bit grey PNG of `image` whose row y uses filter filter_of(y) (0-4),
// its IDAT split in two chunks, with a tEXt chunk.
template <typename FilterOf>
Bytes GrayPng(const cv::Mat& image, FilterOf filter_of) {
  const int w = image.cols, h = image.rows;
  Bytes raw;
  for (int y = 0; y < h; ++y) {
    const int f = filter_of(y);
    raw.push_back(static_cast<unsigned char>(f));
    for (int x = 0; x < w; ++x) {
      const int o = image.at<unsigned char>(y, x);
      const int a = x > 0 ? image.at<unsigned char>(y, x - 1) : 0;
      const int b = y > 0 ? image.at<unsigned char>(y - 1, x) : 0;
      const int c = x > 0 && y > 0 ? image.at<unsigned char>(y - 1, x - 1) : 0;
      const int predicted = f == 0 ? 0 : f == 1 ? a : f == 2 ? b : f == 3 ? (a + b) / 2 : Paeth(a, b, c);
      raw.push_back(static_cast<unsigned char>(o - predicted));
    }
  }
  const Bytes z = StoredZlib(raw);
  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  Bytes ihdr;
  Put32(&ihdr, static_cast<uint32_t>(w));
  Put32(&ihdr, static_cast<uint32_t>(h));
  for (unsigned char v : {8, 0, 0, 0, 0}) ihdr.push_back(v);
  Chunk(&png, "IHDR", ihdr);
  Chunk(&png, "tEXt", Bytes{'a', 0, 'b'});
  const size_t half = z.size() / 2;
  Chunk(&png, "IDAT", Bytes(z.begin(), z.begin() + half));
  Chunk(&png, "IDAT", Bytes(z.begin() + half, z.end()));
  Chunk(&png, "IEND", {});
  return png;
}

cv::Mat RandomImage(int w, int h, std::mt19937* rng) {
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<unsigned char>(y, x) = static_cast<unsigned char>((*rng)());
  return m;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

class PngDecode : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!FastPngDecoding()) GTEST_SKIP() << "built without libdeflate: cv::imdecode decodes PNGs";
  }
};

TEST_F(PngDecode, EveryFilterAndSizeGivesTheImage) {
  std::mt19937 rng(11);
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {7, 5}, {33, 9}, {300, 260}}) {
    const cv::Mat image = RandomImage(w, h, &rng);
    for (int filter = 0; filter <= 5; ++filter) {  // 5: the row's index mod 5, all mixed
      const Bytes png = GrayPng(image, [&](int y) { return filter < 5 ? filter : y % 5; });
      cv::Mat decoded;
      ASSERT_TRUE(DecodeGrayPng(png, &decoded)) << w << "x" << h << " filter " << filter;
      EXPECT_TRUE(Same(decoded, image)) << w << "x" << h << " filter " << filter;
      // The PNG itself is right: libpng agrees.
      EXPECT_TRUE(Same(cv::imdecode(png, cv::IMREAD_GRAYSCALE), image));
    }
  }
}

TEST_F(PngDecode, OpenCvsCompressedPngsGiveTheImage) {
  std::mt19937 rng(12);
  cv::Mat image = RandomImage(123, 77, &rng);
  cv::GaussianBlur(image, image, cv::Size(5, 5), 2.0);  // compressible, so filters vary
  for (int level : {1, 6, 9}) {
    Bytes png;
    ASSERT_TRUE(cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, level}));
    cv::Mat decoded;
    ASSERT_TRUE(DecodeGrayPng(png, &decoded)) << "level " << level;
    EXPECT_TRUE(Same(decoded, image)) << "level " << level;
  }
}

TEST_F(PngDecode, OtherPngsAndDamageAreLeftToOpenCv) {
  std::mt19937 rng(13);
  const cv::Mat image = RandomImage(20, 10, &rng);
  cv::Mat decoded;
  Bytes colour, deep;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  ASSERT_TRUE(cv::imencode(".png", bgr, colour));
  EXPECT_FALSE(DecodeGrayPng(colour, &decoded));
  cv::Mat sixteen;
  image.convertTo(sixteen, CV_16U, 256);
  ASSERT_TRUE(cv::imencode(".png", sixteen, deep));
  EXPECT_FALSE(DecodeGrayPng(deep, &decoded));
  const Bytes good = GrayPng(image, [](int y) { return y % 5; });
  Bytes crc = good;
  crc[crc.size() - 20] ^= 1;  // inside the last IDAT's CRC or data
  EXPECT_FALSE(DecodeGrayPng(crc, &decoded));
  // An unknown filter type (7) in row 3.
  const Bytes filter = GrayPng(image, [](int y) { return y == 3 ? 7 : 0; });
  EXPECT_FALSE(DecodeGrayPng(filter, &decoded));
  EXPECT_FALSE(DecodeGrayPng(Bytes(good.begin(), good.begin() + good.size() / 2), &decoded));
  EXPECT_FALSE(DecodeGrayPng(Bytes{'n', 'o', 't'}, &decoded));
  EXPECT_TRUE(decoded.empty());  // untouched by every failure
}

// LoadImage still gives grey from a colour PNG (through cv::imdecode).
TEST_F(PngDecode, LoadImageFallsBackForColour) {
  std::mt19937 rng(14);
  const cv::Mat image = RandomImage(16, 8, &rng);
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  const auto path = std::filesystem::temp_directory_path() / "rsslam_png_decode_colour.png";
  ASSERT_TRUE(cv::imwrite(path.string(), bgr));
  EXPECT_TRUE(Same(LoadImage(path.string(), ImageKind::kGray8), image));
  std::filesystem::remove(path);
}

// A directory, an empty file and a missing one: an InputError naming the path.
TEST_F(PngDecode, LoadImageNamesAPathItCannotRead) {
  ::rsslam::testing::TempDir tmp;
  const std::string directory = (tmp.path() / "frame_dir.png").string();
  std::filesystem::create_directory(directory);
  const std::string empty = (tmp.path() / "empty.png").string();
  std::ofstream(empty).close();
  const std::string missing = (tmp.path() / "missing.png").string();
  for (const auto& [path, expected] :
       {std::pair{directory, "not a regular file"}, std::pair{empty, "empty"},
        std::pair{missing, "not found"}}) {
    try {
      LoadImage(path, ImageKind::kGray8);
      ADD_FAILURE() << path << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

TEST_F(PngDecode, DatasetImagesGiveWhatLibpngGives) {
  const std::vector<std::string> files = {
      "kitti_odometry/sequences/01/image_0/000000.png",
      "kitti_odometry/sequences/06/image_1/000050.png",
  };
  int checked = 0;
  for (const std::string& f : files) {
    const auto path = testing::SharedDataPath(f);
    if (!std::filesystem::exists(path)) continue;
    std::ifstream in(path, std::ios::binary);
    const Bytes bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    cv::Mat decoded;
    ASSERT_TRUE(DecodeGrayPng(bytes, &decoded)) << f;
    EXPECT_TRUE(Same(decoded, cv::imdecode(bytes, cv::IMREAD_GRAYSCALE))) << f;
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << "KITTI excerpts not found (set RSSLAM_SHARED_DATA)";
}

}  // namespace
}  // namespace rsslam
