#include "rsslam/vocab/descriptors.h"

#include <cstring>
#include <limits>
#include <stdexcept>

namespace rsslam {

const char* ToString(DescriptorType type) {
  switch (type) {
    case DescriptorType::kBinary256: return "binary256";
    case DescriptorType::kFloat128: return "float128";
  }
  return "?";
}

DescriptorType DescriptorTypeFromString(const std::string& name) {
  if (name == "binary256") return DescriptorType::kBinary256;
  if (name == "float128") return DescriptorType::kFloat128;
  throw std::invalid_argument("unknown descriptor type '" + name + "' (known: binary256, float128)");
}

size_t RowBytes(DescriptorType type) { return type == DescriptorType::kBinary256 ? 32 : 512; }

DescriptorSet::DescriptorSet(DescriptorType type, size_t rows)
    : type_(type), rows_(rows), storage_(rows * RowBytes(type) / 8, 0) {}

DescriptorSet DescriptorSet::FromRows(DescriptorType type, size_t rows, const void* data,
                                      size_t stride) {
  DescriptorSet set(type, rows);
  const auto* src = static_cast<const uint8_t*>(data);
  for (size_t i = 0; i < rows; ++i) std::memcpy(set.row(i), src + i * stride, set.row_bytes());
  return set;
}

void DescriptorSet::AppendRow(const void* bytes) {
  const size_t w = row_words();
  storage_.resize(storage_.size() + w);
  std::memcpy(storage_.data() + rows_ * w, bytes, row_bytes());
  ++rows_;
}

void DescriptorSet::Append(const DescriptorSet& other) {
  if (other.empty()) return;
  if (other.type_ != type_)
    throw std::invalid_argument(std::string("cannot append ") + ToString(other.type_) +
                                " descriptors to a " + ToString(type_) + " set");
  storage_.insert(storage_.end(), other.storage_.begin(), other.storage_.end());
  rows_ += other.rows_;
}

DescriptorSet DescriptorSet::Subset(const std::vector<uint32_t>& indices) const {
  DescriptorSet out(type_, indices.size());
  for (size_t i = 0; i < indices.size(); ++i)
    std::memcpy(out.row(i), row(indices[i]), row_bytes());
  return out;
}

float SquaredL2Distance128(const float* a, const float* b) {
  // Four partial sums: lets the compiler vectorise without -ffast-math.
  float s[4] = {0, 0, 0, 0};
  for (int i = 0; i < 128; i += 4) {
    for (int j = 0; j < 4; ++j) {
      const float d = a[i + j] - b[i + j];
      s[j] += d * d;
    }
  }
  return (s[0] + s[1]) + (s[2] + s[3]);
}

double DescriptorDistance(DescriptorType type, const uint64_t* a, const uint64_t* b) {
  if (type == DescriptorType::kBinary256) return HammingDistance256(a, b);
  return SquaredL2Distance128(reinterpret_cast<const float*>(a), reinterpret_cast<const float*>(b));
}

int NearestRow(DescriptorType type, const uint64_t* rows, int n, const uint64_t* query,
               double* distance) {
  if (type == DescriptorType::kBinary256) {
    uint32_t d = 0;
    const int best = NearestHamming256(rows, n, query, &d);
    if (distance) *distance = d;
    return best;
  }
  const float* q = reinterpret_cast<const float*>(query);
  const float* r = reinterpret_cast<const float*>(rows);
  int best = 0;
  float bd = std::numeric_limits<float>::infinity();
  for (int i = 0; i < n; ++i, r += 128) {
    const float d = SquaredL2Distance128(r, q);
    if (d < bd) { bd = d; best = i; }
  }
  if (distance) *distance = bd;
  return best;
}

}  // namespace rsslam
