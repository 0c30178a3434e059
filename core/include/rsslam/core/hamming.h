// Hamming distances between binary descriptors stored as 64-bit words (ORB:
// 256 bits, 4 words), for the vocabulary tree and the frontend's matcher.
// The popcnt instruction is used where the CPU reports it, chosen at run
// time: the build stays generic x86-64 (no -march flag; see
// third_party_notes.md), and without it the compiler's popcount is a
// bit-twiddling sequence several times slower.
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

// Whether the popcnt kernels are in use (reported by the benchmarks).
bool HammingUsesPopcnt();

}  // namespace rsslam
