#include "rsslam/core/hamming.h"

#include <limits>
#include <stdexcept>
#include <string>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#endif

namespace rsslam {
namespace {

// The bodies, inlined into a generic and a popcnt-compiled entry point each
// (GCC inlines a generic function into one with a wider target, and expands
// the builtin for the target it lands in).
#define RSSLAM_INLINE inline __attribute__((always_inline))

RSSLAM_INLINE uint32_t Distance256(const uint64_t* a, const uint64_t* b) {
  return __builtin_popcountll(a[0] ^ b[0]) + __builtin_popcountll(a[1] ^ b[1]) +
         __builtin_popcountll(a[2] ^ b[2]) + __builtin_popcountll(a[3] ^ b[3]);
}

RSSLAM_INLINE int Nearest256(const uint64_t* rows, int n, const uint64_t* q, uint32_t* best_d) {
  int best = 0;
  uint32_t bd = std::numeric_limits<uint32_t>::max();
  for (int i = 0; i < n; ++i, rows += 4) {
    const uint32_t d = Distance256(rows, q);
    if (d < bd) {
      bd = d;
      best = i;
    }
  }
  *best_d = bd;
  return best;
}

RSSLAM_INLINE void Distances(const uint64_t* rows, int n, int words, const uint64_t* q,
                             uint32_t* out) {
  if (words == 4) {
    for (int i = 0; i < n; ++i, rows += 4) out[i] = Distance256(rows, q);
    return;
  }
  for (int i = 0; i < n; ++i, rows += words) {
    uint32_t d = 0;
    for (int w = 0; w < words; ++w) d += __builtin_popcountll(rows[w] ^ q[w]);
    out[i] = d;
  }
}

RSSLAM_INLINE void UpdateNearest(const uint32_t* d, int n, int32_t query, uint32_t* nearest_d,
                                 int32_t* nearest_q) {
  for (int i = 0; i < n; ++i) {
    if (d[i] < nearest_d[i]) {
      nearest_d[i] = d[i];
      nearest_q[i] = query;
    }
  }
}

#undef RSSLAM_INLINE

using DistancesAndNearestFn = void (*)(const uint64_t*, int, int, const uint64_t*, int32_t,
                                       uint32_t*, uint32_t*, int32_t*);
struct Kernels {
  HammingKernel kind;
  uint32_t (*distance256)(const uint64_t*, const uint64_t*);
  int (*nearest256)(const uint64_t*, int, const uint64_t*, uint32_t*);
  void (*distances)(const uint64_t*, int, int, const uint64_t*, uint32_t*);
  DistancesAndNearestFn distances_and_nearest;
};

uint32_t Distance256Generic(const uint64_t* a, const uint64_t* b) { return Distance256(a, b); }
int Nearest256Generic(const uint64_t* rows, int n, const uint64_t* q, uint32_t* d) {
  return Nearest256(rows, n, q, d);
}
void DistancesGeneric(const uint64_t* rows, int n, int words, const uint64_t* q, uint32_t* out) {
  Distances(rows, n, words, q, out);
}
void DistancesAndNearestGeneric(const uint64_t* rows, int n, int words, const uint64_t* q,
                                int32_t query, uint32_t* out, uint32_t* nearest_d, int32_t* nearest_q) {
  Distances(rows, n, words, q, out);
  UpdateNearest(out, n, query, nearest_d, nearest_q);
}
const Kernels kGeneric = {HammingKernel::kGeneric, Distance256Generic, Nearest256Generic,
                          DistancesGeneric, DistancesAndNearestGeneric};

#if defined(__GNUC__) && defined(__x86_64__)
#define RSSLAM_POPCNT __attribute__((target("popcnt")))
RSSLAM_POPCNT uint32_t Distance256Popcnt(const uint64_t* a, const uint64_t* b) {
  return Distance256(a, b);
}
RSSLAM_POPCNT int Nearest256Popcnt(const uint64_t* rows, int n, const uint64_t* q, uint32_t* d) {
  return Nearest256(rows, n, q, d);
}
RSSLAM_POPCNT void DistancesPopcnt(const uint64_t* rows, int n, int words, const uint64_t* q,
                                   uint32_t* out) {
  Distances(rows, n, words, q, out);
}
RSSLAM_POPCNT void DistancesAndNearestPopcnt(const uint64_t* rows, int n, int words,
                                             const uint64_t* q, int32_t query, uint32_t* out,
                                             uint32_t* nearest_d, int32_t* nearest_q) {
  Distances(rows, n, words, q, out);
  UpdateNearest(out, n, query, nearest_d, nearest_q);
}
#undef RSSLAM_POPCNT
const Kernels kPopcnt = {HammingKernel::kPopcnt, Distance256Popcnt, Nearest256Popcnt,
                         DistancesPopcnt, DistancesAndNearestPopcnt};

// 256-bit rows, 8 at a time: 4 registers of 2 rows XORed with q and counted
// per word, then the 4 words of each row summed by two rounds of pairwise
// adds across registers. The frontend's matcher computes a distance for
// every (feature, active track) pair, millions a KITTI frame.
#define RSSLAM_AVX512 __attribute__((target("popcnt,avx512f,avx512vpopcntdq")))
// Per-word counts of two rows against q (in both halves of qq).
RSSLAM_AVX512 inline __attribute__((always_inline)) __m512i Count2(const uint64_t* two_rows,
                                                                   __m512i qq) {
  return _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(two_rows), qq));
}
// The sums of adjacent words of the concatenation a, b.
RSSLAM_AVX512 inline __attribute__((always_inline)) __m512i PairSums(__m512i a, __m512i b) {
  const __m512i even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14);  // index bit 3: b
  const __m512i odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
  return _mm512_add_epi64(_mm512_permutex2var_epi64(a, even, b),
                          _mm512_permutex2var_epi64(a, odd, b));
}
// The distances of 8 rows to q (in both halves of qq), as 32-bit lanes.
RSSLAM_AVX512 inline __attribute__((always_inline)) __m256i Distances8(const uint64_t* rows,
                                                                       __m512i qq) {
  // Word pairs of rows 0..3, then of rows 4..7; then whole rows.
  const __m512i p = PairSums(Count2(rows, qq), Count2(rows + 8, qq));
  const __m512i r = PairSums(p, PairSums(Count2(rows + 16, qq), Count2(rows + 24, qq)));
  return _mm512_maskz_cvtepi64_epi32(0xFF, r);
}
RSSLAM_AVX512 void DistancesAvx512(const uint64_t* rows, int n, int words, const uint64_t* q,
                                   uint32_t* out) {
  if (words != 4) {
    Distances(rows, n, words, q, out);
    return;
  }
  // (set and maskz rather than broadcast and cvt: GCC 12's headers for those
  // warn of an uninitialised operand)
  const __m512i qq = _mm512_setr_epi64(q[0], q[1], q[2], q[3], q[0], q[1], q[2], q[3]);
  int i = 0;
  for (; i + 8 <= n; i += 8, rows += 32)
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i), Distances8(rows, qq));
  for (; i < n; ++i, rows += 4) out[i] = Distance256(rows, q);
}
// The nearest-query update 16 rows at a time, by a masked store of the rows
// this query is nearer to: the scalar loop's branch on every (query, row)
// pair was half of the frontend matcher's time.
RSSLAM_AVX512 void DistancesAndNearestAvx512(const uint64_t* rows, int n, int words,
                                             const uint64_t* q, int32_t query, uint32_t* out,
                                             uint32_t* nearest_d, int32_t* nearest_q) {
  if (words != 4) {
    Distances(rows, n, words, q, out);
    UpdateNearest(out, n, query, nearest_d, nearest_q);
    return;
  }
  const __m512i qq = _mm512_setr_epi64(q[0], q[1], q[2], q[3], q[0], q[1], q[2], q[3]);
  const __m512i qi = _mm512_set1_epi32(query);
  int i = 0;
  for (; i + 16 <= n; i += 16, rows += 64) {
    // (the masked inserts: GCC 12's plain insert warns of an undefined operand)
    const __m512i zero = _mm512_setzero_si512();
    const __m512i lo = _mm512_mask_inserti64x4(zero, 0xFF, zero, Distances8(rows, qq), 0);
    const __m512i d = _mm512_mask_inserti64x4(lo, 0xFF, lo, Distances8(rows + 32, qq), 1);
    _mm512_storeu_si512(out + i, d);
    const __mmask16 nearer = _mm512_cmplt_epu32_mask(d, _mm512_loadu_si512(nearest_d + i));
    _mm512_mask_storeu_epi32(nearest_d + i, nearer, d);
    _mm512_mask_storeu_epi32(nearest_q + i, nearer, qi);
  }
  for (; i < n; ++i, rows += 4) out[i] = Distance256(rows, q);
  UpdateNearest(out + (n & ~15), n & 15, query, nearest_d + (n & ~15), nearest_q + (n & ~15));
}
#undef RSSLAM_AVX512
const Kernels kAvx512 = {HammingKernel::kAvx512, Distance256Popcnt, Nearest256Popcnt,
                         DistancesAvx512, DistancesAndNearestAvx512};

bool Supported(HammingKernel kind) {
  __builtin_cpu_init();
  switch (kind) {
    case HammingKernel::kGeneric: return true;
    case HammingKernel::kPopcnt: return __builtin_cpu_supports("popcnt");
    case HammingKernel::kAvx512:
      return __builtin_cpu_supports("popcnt") && __builtin_cpu_supports("avx512f") &&
             __builtin_cpu_supports("avx512vpopcntdq");
  }
  return false;
}
const Kernels& KernelsOf(HammingKernel kind) {
  switch (kind) {
    case HammingKernel::kGeneric: return kGeneric;
    case HammingKernel::kPopcnt: return kPopcnt;
    case HammingKernel::kAvx512: return kAvx512;
  }
  return kGeneric;
}
#else
bool Supported(HammingKernel kind) { return kind == HammingKernel::kGeneric; }
const Kernels& KernelsOf(HammingKernel) { return kGeneric; }
#endif

const Kernels& Get() {
  static const Kernels& kernels = []() -> const Kernels& {
    for (HammingKernel k : {HammingKernel::kAvx512, HammingKernel::kPopcnt})
      if (Supported(k)) return KernelsOf(k);
    return kGeneric;
  }();
  return kernels;
}

}  // namespace

uint32_t HammingDistance256(const uint64_t* a, const uint64_t* b) {
  return Get().distance256(a, b);
}

int NearestHamming256(const uint64_t* rows, int n, const uint64_t* q, uint32_t* distance) {
  return Get().nearest256(rows, n, q, distance);
}

void HammingDistances(const uint64_t* rows, int n, int words, const uint64_t* q, uint32_t* out) {
  Get().distances(rows, n, words, q, out);
}

void HammingDistancesAndNearest(const uint64_t* rows, int n, int words, const uint64_t* q,
                                int32_t query, uint32_t* out, uint32_t* nearest_distance,
                                int32_t* nearest_query) {
  Get().distances_and_nearest(rows, n, words, q, query, out, nearest_distance, nearest_query);
}

const char* ToString(HammingKernel kernel) {
  switch (kernel) {
    case HammingKernel::kGeneric: return "generic";
    case HammingKernel::kPopcnt: return "popcnt";
    case HammingKernel::kAvx512: return "avx512_vpopcntdq";
  }
  return "?";
}

HammingKernel HammingKernelInUse() { return Get().kind; }

bool HammingKernelSupported(HammingKernel kernel) { return Supported(kernel); }

void HammingDistancesWith(HammingKernel kernel, const uint64_t* rows, int n, int words,
                          const uint64_t* q, uint32_t* out) {
  if (!Supported(kernel))
    throw std::invalid_argument(std::string("Hamming kernel not supported by this CPU: ") +
                                ToString(kernel));
  KernelsOf(kernel).distances(rows, n, words, q, out);
}

void HammingDistancesAndNearestWith(HammingKernel kernel, const uint64_t* rows, int n, int words,
                                    const uint64_t* q, int32_t query, uint32_t* out,
                                    uint32_t* nearest_distance, int32_t* nearest_query) {
  if (!Supported(kernel))
    throw std::invalid_argument(std::string("Hamming kernel not supported by this CPU: ") +
                                ToString(kernel));
  KernelsOf(kernel).distances_and_nearest(rows, n, words, q, query, out, nearest_distance,
                                          nearest_query);
}

}  // namespace rsslam
