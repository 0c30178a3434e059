// Voxel map (issue 9): discretisation, occupancy counts, centroids and
// colours, the memory bound (voxels, not points), and the PLY writer.
#include "rsslam/core/voxel_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <sstream>
#include <stdexcept>

#include "rsslam/core/errors.h"
#include "test_data.h"

namespace rsslam {
namespace {

TEST(VoxelMapOptions, DefaultsAreValidAndBadValuesRejected) {
  VoxelMapOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.voxel_size = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("voxel_size"), std::string::npos);
  o.voxel_size = std::nan("");
  EXPECT_FALSE(o.IsValid(&error));
  o = VoxelMapOptions();
  o.max_voxels = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(VoxelMap m(o), std::invalid_argument);
}

TEST(VoxelMap, KeysFloorIncludingNegatives) {
  VoxelMapOptions o;
  o.voxel_size = 0.1;
  VoxelMap m(o);
  const VoxelKey k = m.KeyOf(Eigen::Vector3d(0.05, -0.05, 0.25));
  EXPECT_EQ(k.x, 0);
  EXPECT_EQ(k.y, -1);
  EXPECT_EQ(k.z, 2);
  const Eigen::Vector3d c = m.Center(k);
  EXPECT_NEAR(c.x(), 0.05, 1e-12);
  EXPECT_NEAR(c.y(), -0.05, 1e-12);
  EXPECT_NEAR(c.z(), 0.25, 1e-12);
}

TEST(VoxelMap, CountsCentroidsAndColours) {
  VoxelMapOptions o;
  o.voxel_size = 1.0;
  VoxelMap m(o);
  const std::vector<Eigen::Vector3f> pts = {{0.2f, 0.2f, 0.2f}, {0.4f, 0.6f, 0.8f}, {1.5f, 0.5f, 0.5f}};
  const std::vector<Rgb8> col = {Rgb8{{10, 20, 30}}, Rgb8{{30, 40, 50}}, Rgb8{{255, 0, 0}}};
  // T_w_c: a shift by (10, 0, 0); points are given in the camera frame.
  const VoxelInsertReport r =
      m.Insert(SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(10, 0, 0)), pts, &col);
  EXPECT_EQ(r.inserted, 3u);
  EXPECT_EQ(r.new_voxels, 2u);
  EXPECT_EQ(r.dropped, 0u);
  ASSERT_EQ(m.size(), 2u);
  const Voxel* v = m.Find(VoxelKey{10, 0, 0});
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->count, 2u);
  EXPECT_NEAR(v->Centroid().x(), 10.3, 1e-5);
  EXPECT_NEAR(v->Centroid().y(), 0.4, 1e-6);
  EXPECT_NEAR(v->Centroid().z(), 0.5, 1e-6);
  EXPECT_EQ(v->Colour()[0], 20);
  EXPECT_EQ(v->Colour()[1], 30);
  EXPECT_EQ(v->Colour()[2], 40);
  EXPECT_EQ(m.Find(VoxelKey{11, 0, 0})->count, 1u);
  EXPECT_EQ(m.Find(VoxelKey{0, 0, 0}), nullptr);
  // Points() is sorted by key and filters by count.
  const auto all = m.Points();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].key.x, 10);
  EXPECT_EQ(m.Points(2).size(), 1u);
  // Non-finite points are not counted anywhere.
  const std::vector<Eigen::Vector3f> bad = {Eigen::Vector3f(NAN, 0, 0)};
  EXPECT_EQ(m.Insert(SE3(), bad).invalid, 1u);
  EXPECT_EQ(m.points_inserted(), 3u);
  const std::vector<Rgb8> one_colour(1);
  EXPECT_THROW(m.Insert(SE3(), pts, &one_colour), std::invalid_argument);  // counts differ
}

TEST(VoxelMap, MemoryIsBoundedByVoxelsNotPoints) {
  VoxelMapOptions o;
  o.voxel_size = 0.05;
  o.max_voxels = 1000;
  VoxelMap m(o);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 0.5f);  // 10 x 10 x 10 voxels exactly
  std::vector<Eigen::Vector3f> pts(20000);
  for (auto& p : pts) p = Eigen::Vector3f(u(rng), u(rng), u(rng));
  m.Insert(SE3(), pts);
  EXPECT_EQ(m.size(), 1000u);
  const size_t bytes = m.MemoryBytes();
  // 300,000 more points (a Kinect frame) into the same cells: no growth.
  std::vector<Eigen::Vector3f> more(300000);
  for (auto& p : more) p = Eigen::Vector3f(u(rng), u(rng), u(rng));
  m.Insert(SE3(), more);
  EXPECT_EQ(m.size(), 1000u);
  EXPECT_EQ(m.MemoryBytes(), bytes);
  EXPECT_EQ(m.points_inserted(), 320000u);
  // Points in new cells beyond the cap are dropped, the size stays capped.
  for (auto& p : more) p += Eigen::Vector3f(1, 0, 0);
  const VoxelInsertReport r = m.Insert(SE3(), more);
  EXPECT_EQ(r.dropped, more.size());
  EXPECT_EQ(r.new_voxels, 0u);
  EXPECT_EQ(m.size(), 1000u);
  EXPECT_EQ(m.points_dropped(), more.size());
  m.Clear();
  EXPECT_EQ(m.size(), 0u);
  EXPECT_EQ(m.points_inserted(), 0u);
}

TEST(VoxelMap, AggregatesKeepCounts) {
  VoxelMapOptions o;
  o.voxel_size = 0.1;
  VoxelMap m(o);
  VoxelInsertReport r;
  EXPECT_TRUE(m.InsertAggregate(Eigen::Vector3d(0.01, 0.01, 0.01), 5, Rgb8{{100, 100, 100}}, &r));
  EXPECT_TRUE(m.InsertAggregate(Eigen::Vector3d(0.05, 0.05, 0.05), 15, Rgb8{{200, 0, 0}}, &r));
  const Voxel* v = m.Find(VoxelKey{0, 0, 0});
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->count, 20u);
  EXPECT_NEAR(v->Centroid().x(), (0.01 * 5 + 0.05 * 15) / 20, 1e-6);
  EXPECT_EQ(v->Colour()[0], 175);
  EXPECT_EQ(v->Colour()[1], 25);
  EXPECT_EQ(r.inserted, 20u);
}

TEST(VoxelMap, WritesAsciiAndBinaryPly) {
  testing::TempDir dir;
  VoxelMapOptions o;
  o.voxel_size = 1.0;
  VoxelMap m(o);
  const std::vector<Eigen::Vector3f> pts = {{0.5f, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f}, {2.5f, 0.5f, 0.5f}};
  const std::vector<Rgb8> col = {Rgb8{{1, 2, 3}}, Rgb8{{1, 2, 3}}, Rgb8{{9, 8, 7}}};
  m.Insert(SE3(), pts, &col);

  const auto ascii = (dir.path() / "map.ply").string();
  m.WritePly(ascii, 1, PlyFormat::kAscii);
  const auto lines = testing::Lines(testing::ReadText(ascii));
  ASSERT_GE(lines.size(), 14u);
  EXPECT_EQ(lines[0], "ply");
  EXPECT_EQ(lines[1], "format ascii 1.0");
  EXPECT_EQ(lines[3], "element vertex 2");
  size_t body = 0;
  while (body < lines.size() && lines[body] != "end_header") ++body;
  ASSERT_EQ(lines.size(), body + 3);
  std::istringstream v0(lines[body + 1]);
  double x, y, z;
  int r, g, b;
  unsigned count;
  v0 >> x >> y >> z >> r >> g >> b >> count;
  EXPECT_NEAR(x, 0.5, 1e-6);
  EXPECT_EQ(r, 1);
  EXPECT_EQ(b, 3);
  EXPECT_EQ(count, 2u);

  // min_count filters; the binary body is 19 bytes a vertex.
  const auto binary = (dir.path() / "map_bin.ply").string();
  m.WritePly(binary, 2);
  const std::string text = testing::ReadText(binary);
  const size_t end = text.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(text.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(text.find("element vertex 1\n"), std::string::npos);
  const std::string data = text.substr(end + 11);
  ASSERT_EQ(data.size(), 19u);
  float xyz[3];
  uint32_t c;
  std::memcpy(xyz, data.data(), 12);
  std::memcpy(&c, data.data() + 15, 4);
  EXPECT_FLOAT_EQ(xyz[2], 0.5f);
  EXPECT_EQ(static_cast<uint8_t>(data[13]), 2);
  EXPECT_EQ(c, 2u);

  EXPECT_THROW(m.WritePly((dir.path() / "missing" / "map.ply").string()), InputError);
}

}  // namespace
}  // namespace rsslam
