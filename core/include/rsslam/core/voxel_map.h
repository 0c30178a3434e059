// Voxel map of registered point clouds (issue 9; the map of Munoz et al.'s
// RGB-D SLAM, whose Kinect gives ~300,000 points a frame). Points are
// discretised into cubic voxels of a configurable edge; each voxel keeps
// its occupancy count (points that fell into it), the sum of their
// positions (for the centroid) and of their colours. Voxels live in a hash
// map keyed by their integer grid coordinates, so memory grows with the
// number of occupied voxels, never with the number of points, and a cap on
// the voxel count bounds it: points that would open a voxel beyond the cap
// are counted as dropped.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "rsslam/core/se3.h"

namespace rsslam {

struct VoxelMapOptions {
  double voxel_size = 0.02;     // m, edge of a voxel
  size_t max_voxels = 4000000;  // occupied voxels at most (memory bound)

  bool IsValid(std::string* error) const;
};

struct VoxelKey {
  int32_t x = 0, y = 0, z = 0;  // floor(p / voxel_size)
  bool operator==(const VoxelKey& o) const { return x == o.x && y == o.y && z == o.z; }
  bool operator<(const VoxelKey& o) const {
    return x != o.x ? x < o.x : (y != o.y ? y < o.y : z < o.z);
  }
};

struct VoxelKeyHash {
  size_t operator()(const VoxelKey& k) const {
    // Teschner et al. 2003, "Optimized spatial hashing for collision detection".
    return (static_cast<size_t>(static_cast<uint32_t>(k.x)) * 73856093u) ^
           (static_cast<size_t>(static_cast<uint32_t>(k.y)) * 19349663u) ^
           (static_cast<size_t>(static_cast<uint32_t>(k.z)) * 83492791u);
  }
};

using Rgb8 = std::array<uint8_t, 3>;  // red, green, blue

struct Voxel {
  uint32_t count = 0;                     // occupancy: points inserted into it
  std::array<float, 3> sum{{0, 0, 0}};    // of positions, m (float: a voxel's points are close)
  std::array<uint32_t, 3> colour_sum{{0, 0, 0}};
  Eigen::Vector3d Centroid() const {
    return Eigen::Vector3d(sum[0], sum[1], sum[2]) / std::max<uint32_t>(count, 1);
  }
  Rgb8 Colour() const;
};

// One occupied voxel, for output.
struct VoxelPoint {
  VoxelKey key;
  Eigen::Vector3d centroid;
  Rgb8 colour{{0, 0, 0}};
  uint32_t count = 0;
};

struct VoxelInsertReport {
  size_t inserted = 0;    // points added to a voxel
  size_t new_voxels = 0;  // voxels they opened
  size_t dropped = 0;     // points refused: their voxel would exceed max_voxels
  size_t invalid = 0;     // non-finite points
};

enum class PlyFormat { kAscii, kBinaryLittleEndian };

class VoxelMap {
 public:
  // Throws std::invalid_argument when the options are not valid.
  explicit VoxelMap(const VoxelMapOptions& options = {});

  VoxelKey KeyOf(const Eigen::Vector3d& p) const;
  // Centre of the voxel of `key`.
  Eigen::Vector3d Center(const VoxelKey& key) const;

  // Adds points given in frame c, placed in the map by T_w_c. `colours`
  // (optional, may be null) has one entry per point.
  VoxelInsertReport Insert(const SE3& T_w_c, const std::vector<Eigen::Vector3f>& points_c,
                           const std::vector<Rgb8>* colours = nullptr);
  // Adds one voxel's worth at once: `count` points with centroid p_w (used
  // to fuse pre-aggregated clouds without losing the occupancy counts).
  bool InsertAggregate(const Eigen::Vector3d& p_w, uint32_t count, const Rgb8& colour,
                       VoxelInsertReport* report);

  size_t size() const { return voxels_.size(); }
  const Voxel* Find(const VoxelKey& key) const;
  // Occupied voxels with at least min_count points, sorted by key (a
  // deterministic order for files and tests).
  std::vector<VoxelPoint> Points(uint32_t min_count = 1) const;
  // Totals over the map's life (since the last Clear).
  size_t points_inserted() const { return points_inserted_; }
  size_t points_dropped() const { return points_dropped_; }
  // Bytes held by the hash map: buckets and nodes (an estimate of the
  // allocator's use; independent of the points inserted).
  size_t MemoryBytes() const;
  void Clear();

  // Writes the voxels with at least min_count points as a PLY point cloud:
  // vertex x y z (centroid, float), red green blue (uchar), count (uint).
  // Throws InputError naming the file when it cannot be written.
  void WritePly(const std::string& path, uint32_t min_count = 1,
                PlyFormat format = PlyFormat::kBinaryLittleEndian) const;

  const VoxelMapOptions& options() const { return options_; }

 private:
  Voxel* Slot(const VoxelKey& key, VoxelInsertReport* report);

  VoxelMapOptions options_;
  double inv_size_ = 50;
  std::unordered_map<VoxelKey, Voxel, VoxelKeyHash> voxels_;
  size_t points_inserted_ = 0, points_dropped_ = 0;
};

}  // namespace rsslam
