// Binary vocabulary file (layout in vocabulary.h). The checksum covers the
// header (up to the checksum field) and the payload, so a flipped byte
// anywhere is caught.
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>

#include "rsslam/core/errors.h"
#include "rsslam/vocab/vocabulary.h"

namespace rsslam {
namespace {

constexpr char kMagic[8] = {'R', 'S', 'S', 'L', 'V', 'O', 'C', '\0'};
constexpr uint32_t kVersion = 1;

struct Header {
  char magic[8];
  uint32_t version;
  uint32_t type;
  uint32_t k;
  uint32_t L;
  uint32_t weighting;
  uint32_t reserved;
  uint64_t node_count;
  uint64_t word_count;
  uint64_t payload_bytes;
  uint64_t checksum;
};
static_assert(sizeof(Header) == 64, "the header is 64 bytes on disk");

uint64_t Fnv1a64Continue(uint64_t h, const uint8_t* p, size_t bytes) {
  for (size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

// FNV-1a 64 over the header bytes, then over the payload taken as 64-bit
// little-endian words (8x fewer multiply steps than byte-wise FNV on the
// 50+ MB of a 1M-word tree; every payload array is a multiple of 4 bytes and
// a trailing 4 bytes are hashed byte-wise).
uint64_t Checksum(const Header& header, const uint8_t* payload, size_t bytes) {
  uint64_t h = Fnv1a64Continue(0xcbf29ce484222325ull, reinterpret_cast<const uint8_t*>(&header),
                               offsetof(Header, checksum));
  const size_t words = bytes / 8;
  for (size_t i = 0; i < words; ++i) {
    uint64_t w;
    std::memcpy(&w, payload + 8 * i, 8);
    h ^= w;
    h *= 0x100000001b3ull;
  }
  return Fnv1a64Continue(h, payload + 8 * words, bytes - 8 * words);
}

size_t PayloadBytes(uint64_t nodes, uint64_t words, DescriptorType type) {
  return nodes * (4 + 4 + 4) + words * (4 + 4) + nodes * RowBytes(type);
}

struct FileCloser {
  void operator()(std::FILE* f) const { if (f) std::fclose(f); }
};

template <class T>
void Put(std::vector<uint8_t>* out, const std::vector<T>& v) {
  const size_t at = out->size();
  out->resize(at + v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(out->data() + at, v.data(), v.size() * sizeof(T));
}

template <class T>
void Take(const uint8_t** p, size_t count, std::vector<T>* v) {
  v->resize(count);
  if (count) std::memcpy(v->data(), *p, count * sizeof(T));
  *p += count * sizeof(T);
}

}  // namespace

void Vocabulary::Save(const std::string& path) const {
  Header h{};
  std::memcpy(h.magic, kMagic, 8);
  h.version = kVersion;
  h.type = static_cast<uint32_t>(a_.type);
  h.k = static_cast<uint32_t>(a_.k);
  h.L = static_cast<uint32_t>(a_.L);
  h.weighting = static_cast<uint32_t>(a_.weighting);
  h.node_count = num_nodes();
  h.word_count = num_words();
  std::vector<uint8_t> payload;
  payload.reserve(PayloadBytes(h.node_count, h.word_count, a_.type));
  Put(&payload, a_.first_child);
  Put(&payload, a_.num_children);
  Put(&payload, a_.word_of_node);
  Put(&payload, a_.node_of_word);
  Put(&payload, a_.weights);
  Put(&payload, a_.centres);
  h.payload_bytes = payload.size();
  h.checksum = Checksum(h, payload.data(), payload.size());
  // Written to a temporary name and renamed: an interrupted save never
  // leaves a truncated file under the final name.
  const std::string tmp = path + ".tmp";
  {
    std::unique_ptr<std::FILE, FileCloser> f(std::fopen(tmp.c_str(), "wb"));
    if (!f) throw InputError(path, 0, "cannot open the vocabulary file for writing");
    if (std::fwrite(&h, sizeof(h), 1, f.get()) != 1 ||
        std::fwrite(payload.data(), 1, payload.size(), f.get()) != payload.size() ||
        std::fflush(f.get()) != 0)
      throw InputError(path, 0, "failed while writing the vocabulary file");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, 0, "cannot move the written vocabulary into place");
  }
}

Vocabulary Vocabulary::Load(const std::string& path) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) throw InputError(path, 0, "cannot open the vocabulary file");
  std::fseek(f.get(), 0, SEEK_END);
  const long size = std::ftell(f.get());
  std::fseek(f.get(), 0, SEEK_SET);
  if (size < 0) throw InputError(path, 0, "cannot determine the size of the vocabulary file");
  if (size_t(size) < sizeof(Header))
    throw InputError(path, 0, "truncated vocabulary file: " + std::to_string(size) +
                                  " bytes, shorter than the 64-byte header");
  Header h;
  if (std::fread(&h, sizeof(h), 1, f.get()) != 1) throw InputError(path, 0, "cannot read the header");
  if (std::memcmp(h.magic, kMagic, 8) != 0)
    throw InputError(path, 0, "not an rsslam vocabulary file (bad magic; expected \"RSSLVOC\")");
  if (h.version != kVersion)
    throw InputError(path, 0, "vocabulary file version " + std::to_string(h.version) +
                                  ", this build reads version " + std::to_string(kVersion));
  if (h.type > 1) throw InputError(path, 0, "unknown descriptor type code " + std::to_string(h.type));
  if (h.weighting > 1) throw InputError(path, 0, "unknown weighting code " + std::to_string(h.weighting));
  const DescriptorType type = static_cast<DescriptorType>(h.type);
  if (h.node_count == 0 || h.node_count > (uint64_t(1) << 32) || h.word_count > h.node_count ||
      h.payload_bytes != PayloadBytes(h.node_count, h.word_count, type))
    throw InputError(path, 0, "inconsistent header: " + std::to_string(h.node_count) + " nodes, " +
                                  std::to_string(h.word_count) + " words, payload " +
                                  std::to_string(h.payload_bytes) + " bytes");
  const uint64_t expected = sizeof(Header) + h.payload_bytes;
  if (uint64_t(size) < expected)
    throw InputError(path, 0, "truncated vocabulary file: " + std::to_string(size) + " bytes, the header announces " +
                                  std::to_string(expected));
  if (uint64_t(size) > expected)
    throw InputError(path, 0, "vocabulary file has " + std::to_string(uint64_t(size) - expected) +
                                  " trailing bytes after the payload");
  // One block read, then plain copies: no per-word parsing.
  std::vector<uint8_t> payload(h.payload_bytes);
  if (std::fread(payload.data(), 1, payload.size(), f.get()) != payload.size())
    throw InputError(path, 0, "failed while reading the vocabulary payload");
  const uint64_t checksum = Checksum(h, payload.data(), payload.size());
  if (checksum != h.checksum)
    throw InputError(path, 0, "checksum mismatch (file corrupted): stored " + std::to_string(h.checksum) +
                                  ", computed " + std::to_string(checksum));
  Arrays a;
  a.type = type;
  a.k = static_cast<int>(h.k);
  a.L = static_cast<int>(h.L);
  a.weighting = static_cast<WordWeighting>(h.weighting);
  const uint8_t* p = payload.data();
  Take(&p, h.node_count, &a.first_child);
  Take(&p, h.node_count, &a.num_children);
  Take(&p, h.node_count, &a.word_of_node);
  Take(&p, h.word_count, &a.node_of_word);
  Take(&p, h.word_count, &a.weights);
  Take(&p, h.node_count * (RowBytes(type) / 8), &a.centres);
  try {
    return FromArrays(std::move(a));
  } catch (const std::invalid_argument& e) {
    throw InputError(path, 0, e.what());
  }
}

}  // namespace rsslam
