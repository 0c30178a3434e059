#include "rsslam/core/hamming.h"

#include <limits>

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

#undef RSSLAM_INLINE

struct Kernels {
  bool popcnt;
  uint32_t (*distance256)(const uint64_t*, const uint64_t*);
  int (*nearest256)(const uint64_t*, int, const uint64_t*, uint32_t*);
  void (*distances)(const uint64_t*, int, int, const uint64_t*, uint32_t*);
};

uint32_t Distance256Generic(const uint64_t* a, const uint64_t* b) { return Distance256(a, b); }
int Nearest256Generic(const uint64_t* rows, int n, const uint64_t* q, uint32_t* d) {
  return Nearest256(rows, n, q, d);
}
void DistancesGeneric(const uint64_t* rows, int n, int words, const uint64_t* q, uint32_t* out) {
  Distances(rows, n, words, q, out);
}

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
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
#undef RSSLAM_POPCNT

Kernels Choose() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("popcnt"))
    return {true, Distance256Popcnt, Nearest256Popcnt, DistancesPopcnt};
  return {false, Distance256Generic, Nearest256Generic, DistancesGeneric};
}
#else
Kernels Choose() { return {false, Distance256Generic, Nearest256Generic, DistancesGeneric}; }
#endif

const Kernels& Get() {
  static const Kernels kernels = Choose();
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

bool HammingUsesPopcnt() { return Get().popcnt; }

}  // namespace rsslam
