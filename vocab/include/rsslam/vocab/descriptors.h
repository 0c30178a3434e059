// Descriptor rows as a small type of our own (no OpenCV in vocab/): binary
// rows of 256 bits (ORB, Hamming distance) or float rows of 128 (SIFT, L2).
// Rows are stored contiguously on 8-byte boundaries so that Hamming distances
// run on 64-bit words with popcount.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rsslam/core/hamming.h"  // HammingDistance256

namespace rsslam {

enum class DescriptorType { kBinary256, kFloat128 };
const char* ToString(DescriptorType type);  // "binary256", "float128"
// Throws std::invalid_argument listing the known names.
DescriptorType DescriptorTypeFromString(const std::string& name);
// Bytes of one row: 32 (binary) or 512 (float).
size_t RowBytes(DescriptorType type);

class DescriptorSet {
 public:
  DescriptorSet() = default;
  explicit DescriptorSet(DescriptorType type, size_t rows = 0);
  // Copies `rows` rows of RowBytes(type) bytes each, `stride` bytes apart
  // (e.g. a cv::Mat's data and step[0]).
  static DescriptorSet FromRows(DescriptorType type, size_t rows, const void* data, size_t stride);

  DescriptorType type() const { return type_; }
  size_t size() const { return rows_; }
  bool empty() const { return rows_ == 0; }
  size_t row_bytes() const { return RowBytes(type_); }
  size_t row_words() const { return row_bytes() / 8; }

  const uint64_t* row(size_t i) const { return storage_.data() + i * row_words(); }
  uint64_t* row(size_t i) { return storage_.data() + i * row_words(); }
  const uint8_t* row_bytes_ptr(size_t i) const { return reinterpret_cast<const uint8_t*>(row(i)); }
  const float* float_row(size_t i) const { return reinterpret_cast<const float*>(row(i)); }

  void AppendRow(const void* bytes);
  // Rows of `other` (same type; std::invalid_argument otherwise).
  void Append(const DescriptorSet& other);
  void Reserve(size_t rows) { storage_.reserve(rows * row_words()); }
  // Rows `indices` of this set, in that order.
  DescriptorSet Subset(const std::vector<uint32_t>& indices) const;

 private:
  DescriptorType type_ = DescriptorType::kBinary256;
  size_t rows_ = 0;
  std::vector<uint64_t> storage_;
};

// Squared L2 distance of two 128-float rows.
float SquaredL2Distance128(const float* a, const float* b);
// The distance used for `type`: Hamming bits, or squared L2.
double DescriptorDistance(DescriptorType type, const uint64_t* a, const uint64_t* b);

// Index in [0, n) of the row nearest to `query` among `n` rows stored
// contiguously at `rows` (first on ties), and its distance (Hamming bits or
// squared L2). Binary rows go through core/hamming.h (popcnt where the CPU has it).
int NearestRow(DescriptorType type, const uint64_t* rows, int n, const uint64_t* query,
               double* distance = nullptr);

}  // namespace rsslam
