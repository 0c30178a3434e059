#include "rsslam/core/voxel_map.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "rsslam/core/errors.h"

namespace rsslam {

bool VoxelMapOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  if (!(voxel_size > 0) || !std::isfinite(voxel_size))
    return fail("voxel_map.voxel_size must be a positive number of metres");
  if (max_voxels < 1) return fail("voxel_map.max_voxels must be >= 1");
  return true;
}

Rgb8 Voxel::Colour() const {
  Rgb8 c{{0, 0, 0}};
  if (count == 0) return c;
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<uint8_t>(std::min<uint32_t>(255, (colour_sum[k] + count / 2) / count));
  return c;
}

VoxelMap::VoxelMap(const VoxelMapOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  inv_size_ = 1.0 / options.voxel_size;
}

VoxelKey VoxelMap::KeyOf(const Eigen::Vector3d& p) const {
  constexpr double kLimit = std::numeric_limits<int32_t>::max() - 1;
  auto cell = [&](double v) {
    return static_cast<int32_t>(std::clamp(std::floor(v * inv_size_), -kLimit, kLimit));
  };
  return VoxelKey{cell(p.x()), cell(p.y()), cell(p.z())};
}

Eigen::Vector3d VoxelMap::Center(const VoxelKey& k) const {
  return (Eigen::Vector3d(k.x, k.y, k.z) + Eigen::Vector3d::Constant(0.5)) * options_.voxel_size;
}

Voxel* VoxelMap::Slot(const VoxelKey& key, VoxelInsertReport* report) {
  auto it = voxels_.find(key);
  if (it != voxels_.end()) return &it->second;
  if (voxels_.size() >= options_.max_voxels) return nullptr;
  ++report->new_voxels;
  return &voxels_.emplace(key, Voxel()).first->second;
}

VoxelInsertReport VoxelMap::Insert(const SE3& T_w_c, const std::vector<Eigen::Vector3f>& points_c,
                                   const std::vector<Rgb8>* colours) {
  if (colours && colours->size() != points_c.size())
    throw std::invalid_argument("VoxelMap::Insert: " + std::to_string(colours->size()) +
                                " colours for " + std::to_string(points_c.size()) + " points");
  VoxelInsertReport rep;
  const Eigen::Matrix3d& R = T_w_c.rotation();
  const Eigen::Vector3d& t = T_w_c.translation();
  for (size_t i = 0; i < points_c.size(); ++i) {
    if (!points_c[i].allFinite()) {
      ++rep.invalid;
      continue;
    }
    const Eigen::Vector3d p = R * points_c[i].cast<double>() + t;
    Voxel* v = Slot(KeyOf(p), &rep);
    if (!v) {
      ++rep.dropped;
      continue;
    }
    ++v->count;
    for (int k = 0; k < 3; ++k) v->sum[k] += static_cast<float>(p[k]);
    if (colours)
      for (int k = 0; k < 3; ++k) v->colour_sum[k] += (*colours)[i][k];
    ++rep.inserted;
  }
  points_inserted_ += rep.inserted;
  points_dropped_ += rep.dropped;
  return rep;
}

bool VoxelMap::InsertAggregate(const Eigen::Vector3d& p_w, uint32_t count, const Rgb8& colour,
                               VoxelInsertReport* report) {
  VoxelInsertReport local;
  VoxelInsertReport* rep = report ? report : &local;
  if (count == 0) return true;
  if (!p_w.allFinite()) {
    rep->invalid += count;
    return false;
  }
  Voxel* v = Slot(KeyOf(p_w), rep);
  if (!v) {
    rep->dropped += count;
    points_dropped_ += count;
    return false;
  }
  v->count += count;
  for (int k = 0; k < 3; ++k) {
    v->sum[k] += static_cast<float>(p_w[k] * count);
    v->colour_sum[k] += static_cast<uint32_t>(colour[k]) * count;
  }
  rep->inserted += count;
  points_inserted_ += count;
  return true;
}

const Voxel* VoxelMap::Find(const VoxelKey& key) const {
  auto it = voxels_.find(key);
  return it == voxels_.end() ? nullptr : &it->second;
}

std::vector<VoxelPoint> VoxelMap::Points(uint32_t min_count) const {
  std::vector<VoxelPoint> out;
  out.reserve(voxels_.size());
  for (const auto& [key, v] : voxels_) {
    if (v.count < min_count) continue;
    out.push_back(VoxelPoint{key, v.Centroid(), v.Colour(), v.count});
  }
  std::sort(out.begin(), out.end(),
            [](const VoxelPoint& a, const VoxelPoint& b) { return a.key < b.key; });
  return out;
}

size_t VoxelMap::MemoryBytes() const {
  // libstdc++ nodes: next pointer, value, cached hash.
  const size_t node = sizeof(void*) + sizeof(std::pair<const VoxelKey, Voxel>) + sizeof(size_t);
  return voxels_.bucket_count() * sizeof(void*) + voxels_.size() * node;
}

void VoxelMap::Clear() {
  voxels_.clear();
  points_inserted_ = points_dropped_ = 0;
}

void VoxelMap::WritePly(const std::string& path, uint32_t min_count, PlyFormat format) const {
  const std::vector<VoxelPoint> points = Points(min_count);
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, 0, "cannot open the PLY file for writing");
  out << "ply\nformat "
      << (format == PlyFormat::kAscii ? "ascii" : "binary_little_endian") << " 1.0\n"
      << "comment rsslam voxel map, voxel size " << options_.voxel_size << " m\n"
      << "element vertex " << points.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "property uint count\nend_header\n";
  if (format == PlyFormat::kAscii) {
    for (const VoxelPoint& p : points) {
      out << static_cast<float>(p.centroid.x()) << " " << static_cast<float>(p.centroid.y()) << " "
          << static_cast<float>(p.centroid.z()) << " " << int(p.colour[0]) << " "
          << int(p.colour[1]) << " " << int(p.colour[2]) << " " << p.count << "\n";
    }
  } else {
    // The bytes are written as stored: right on little-endian hosts only.
    const uint16_t probe = 1;
    if (*reinterpret_cast<const uint8_t*>(&probe) != 1)
      throw std::runtime_error("VoxelMap::WritePly: binary PLY needs a little-endian host");
    char record[3 * 4 + 3 + 4];
    for (const VoxelPoint& p : points) {
      const float xyz[3] = {static_cast<float>(p.centroid.x()), static_cast<float>(p.centroid.y()),
                            static_cast<float>(p.centroid.z())};
      std::memcpy(record, xyz, 12);
      std::memcpy(record + 12, p.colour.data(), 3);
      std::memcpy(record + 15, &p.count, 4);
      out.write(record, sizeof(record));
    }
  }
  out.flush();
  if (!out) throw InputError(path, 0, "failed while writing the PLY file");
}

}  // namespace rsslam
