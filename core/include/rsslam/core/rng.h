// Counter-based random numbers (Salmon et al., "Parallel random numbers: as
// easy as 1, 2, 3", SC 2011): Philox4x32-10 keyed by the filter seed and a
// stream id, counting over (step, particle, block). Every particle of every
// step owns its own stream, so the numbers a particle sees do not depend on
// which thread runs it or in which order: results are bit-identical for any
// thread count. The normal generator is our own (Box-Muller), not
// std::normal_distribution, whose output differs between standard libraries.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

namespace rsslam {

// Stream ids: one per use, so adding a random draw in one place never shifts
// the numbers drawn elsewhere.
enum class RngStream : uint32_t {
  kProposal = 1,
  kResampling = 2,
  kLandmarkInit = 3,
  kProposalPrepare = 4,
  kTest = 100,
};

class CounterRng {
 public:
  CounterRng(uint64_t seed, uint64_t step, uint64_t particle, RngStream stream)
      : CounterRng(seed, step, particle, static_cast<uint32_t>(stream)) {}
  CounterRng(uint64_t seed, uint64_t step, uint64_t particle, uint32_t stream) {
    const uint64_t k = SplitMix64(seed ^ SplitMix64(0x9E3779B97F4A7C15ull + stream));
    key_ = {static_cast<uint32_t>(k), static_cast<uint32_t>(k >> 32)};
    counter_ = {0u, static_cast<uint32_t>(particle), static_cast<uint32_t>(step),
                static_cast<uint32_t>(step >> 32) ^ static_cast<uint32_t>(particle >> 32)};
  }

  uint32_t NextU32() {
    if (used_ == 4) Refill();
    return buffer_[used_++];
  }
  uint64_t NextU64() {
    const uint64_t hi = NextU32();
    return (hi << 32) | NextU32();
  }
  // Uniform in [0, 1), 53 random bits.
  double Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  // Uniform in (0, 1): safe for log().
  double UniformOpen() { return (static_cast<double>(NextU64() >> 12) + 0.5) * 0x1.0p-52; }
  // Standard normal by Box-Muller; the second value of each pair is kept.
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * std::log(UniformOpen()));
    const double a = 2.0 * M_PI * Uniform();
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }
  template <int N>
  Eigen::Matrix<double, N, 1> NormalVector() {
    Eigen::Matrix<double, N, 1> v;
    for (int i = 0; i < N; ++i) v[i] = Normal();
    return v;
  }

  static uint64_t SplitMix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
  }

 private:
  // Philox4x32 with 10 rounds; constants from Salmon et al., Table 2.
  void Refill() {
    std::array<uint32_t, 4> c = counter_;
    std::array<uint32_t, 2> k = key_;
    for (int round = 0; round < 10; ++round) {
      const uint64_t p0 = static_cast<uint64_t>(0xD2511F53u) * c[0];
      const uint64_t p1 = static_cast<uint64_t>(0xCD9E8D57u) * c[2];
      c = {static_cast<uint32_t>(p1 >> 32) ^ c[1] ^ k[0], static_cast<uint32_t>(p1),
           static_cast<uint32_t>(p0 >> 32) ^ c[3] ^ k[1], static_cast<uint32_t>(p0)};
      k[0] += 0x9E3779B9u;
      k[1] += 0xBB67AE85u;
    }
    buffer_ = c;
    used_ = 0;
    ++counter_[0];  // the block counter
  }

  std::array<uint32_t, 2> key_{};
  std::array<uint32_t, 4> counter_{};
  std::array<uint32_t, 4> buffer_{};
  int used_ = 4;
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace rsslam
