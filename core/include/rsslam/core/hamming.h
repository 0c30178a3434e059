// Hamming distances between binary descriptors stored as 64-bit words (ORB:
// 256 bits, 4 words), for the vocabulary tree and the frontend's matcher.
// The kernels are chosen at run time from what the CPU reports: the build
// stays generic x86-64 (no -march flag; see third_party_notes.md), where the
// compiler's popcount is a bit-twiddling sequence several times slower than
// the popcnt instruction, and AVX-512's vpopcntq counts 8 words at once.
#pragma once

#include <cstdint>

namespace rsslam {

// Hamming distance of two 256-bit rows.
uint32_t HammingDistance256(const uint64_t* a, const uint64_t* b);

// Index of the row nearest to q among n 256-bit rows stored contiguously
// (first on ties), and its distance. n > 0.
int NearestHamming256(const uint64_t* rows, int n, const uint64_t* q, uint32_t* distance);

// out[i] = Hamming distance of q to row i, for n rows of `words` 64-bit words
// stored contiguously.
void HammingDistances(const uint64_t* rows, int n, int words, const uint64_t* q, uint32_t* out);

// HammingDistances, and the running nearest query of every row: where
// out[i] < nearest_distance[i], nearest_distance[i] = out[i] and
// nearest_query[i] = query (so over queries in ascending order the first
// nearest wins ties). For the frontend's bijective matching, which needs
// every row's nearest query from the same distances.
void HammingDistancesAndNearest(const uint64_t* rows, int n, int words, const uint64_t* q,
                                int32_t query, uint32_t* out, uint32_t* nearest_distance,
                                int32_t* nearest_query);

enum class HammingKernel {
  kGeneric,  // the compiler's popcount for generic x86-64
  kPopcnt,   // the popcnt instruction
  kAvx512,   // HammingDistances of 256-bit rows with AVX-512 VPOPCNTDQ, 8 rows at once
};
const char* ToString(HammingKernel kernel);
// The best kernel this CPU has: the one the functions above use.
HammingKernel HammingKernelInUse();
bool HammingKernelSupported(HammingKernel kernel);
// HammingDistances with a given kernel (tests: every kernel gives the same
// distances). Throws std::invalid_argument when the CPU lacks it.
void HammingDistancesWith(HammingKernel kernel, const uint64_t* rows, int n, int words,
                          const uint64_t* q, uint32_t* out);
void HammingDistancesAndNearestWith(HammingKernel kernel, const uint64_t* rows, int n, int words,
                                    const uint64_t* q, int32_t query, uint32_t* out,
                                    uint32_t* nearest_distance, int32_t* nearest_query);

}  // namespace rsslam
