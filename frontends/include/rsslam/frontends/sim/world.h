// Simulated worlds (issue 3, item 1): textured rectangles and boxes in a
// z-up world frame w (gravity along -z, floors at z = 0). A box is six
// rectangles; a preset (room, corridor, street canyon, field) expands into
// primitives. Loading from YAML: simulation.h (LoadSimulationOptions).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rsslam/frontends/sim/texture.h"

namespace rsslam {

// One textured rectangle: the points origin + s * axis_s + t * axis_t with
// s in [0, extent_s], t in [0, extent_t]; (s, t) in metres are its texture
// coordinates. Both sides are visible.
struct Face {
  Eigen::Vector3d origin_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_s_w = Eigen::Vector3d::UnitX();  // unit
  Eigen::Vector3d axis_t_w = Eigen::Vector3d::UnitY();  // unit, orthogonal to axis_s_w
  double extent_s = 1, extent_t = 1;                    // m
  TextureOptions texture;
  uint64_t texture_seed = 0;  // world seed mixed with the face's index
  int primitive = -1;         // index into World::primitives

  Eigen::Vector3d normal_w() const { return axis_s_w.cross(axis_t_w); }
  Eigen::Vector3d Point(double s, double t) const { return origin_w + s * axis_s_w + t * axis_t_w; }
};

enum class PrimitiveKind { kPlane, kBox };
const char* ToString(PrimitiveKind kind);  // "plane", "box"
PrimitiveKind PrimitiveKindFromString(const std::string& name);

struct Primitive {
  PrimitiveKind kind = PrimitiveKind::kPlane;
  std::string name;  // for messages: "primitives[2]", "preset room: wall", ...
  int line = 0;      // line in the world file, 0 when built in code
  // Box only: centre, edge lengths along its own x, y, z, yaw about z, and
  // whether it is an enclosure seen from inside (a room: the camera must
  // stay in it) or a solid (the camera must stay out).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double yaw_rad = 0;
  bool inside = false;
  std::vector<Face> faces;
};

// A rectangle from its centre, normal and extent (along s, along t). s is
// horizontal (normal x up, up = world z, or world y for horizontal planes)
// unless `up_hint` is given. Throws std::invalid_argument for a zero normal
// or non-positive extent.
Primitive MakePlane(const Eigen::Vector3d& center, const Eigen::Vector3d& normal,
                    const Eigen::Vector2d& extent, const TextureOptions& texture,
                    const std::optional<Eigen::Vector3d>& up_hint = std::nullopt);
// A rectangle from its corners in order (c0 -> c1 along s, c0 -> c3 along t).
// Throws std::invalid_argument if they do not form a rectangle (1 mm / 1e-3 rad).
Primitive MakePlaneFromCorners(const std::vector<Eigen::Vector3d>& corners,
                               const TextureOptions& texture);
// A box of edge lengths `size` (x, y, z before yaw). Throws
// std::invalid_argument for a non-positive size.
Primitive MakeBox(const Eigen::Vector3d& center, const Eigen::Vector3d& size, double yaw_rad,
                  bool inside, const TextureOptions& texture);

enum class WorldPreset { kRoom, kCorridor, kStreetCanyon, kField };
const char* ToString(WorldPreset preset);  // "room", "corridor", "street_canyon", "field"
WorldPreset WorldPresetFromString(const std::string& name);

struct PresetOptions {
  WorldPreset preset = WorldPreset::kRoom;
  // room / corridor: inner size (x, y, z), the floor centred on `center`.
  // street_canyon: (length along x, street width along y, mean building height).
  // field: (extent x, extent y, largest object height).
  // Unset (zero) means the preset's default: room 8x6x3, corridor 30x2.4x2.8,
  // street 120x12x12, field 80x80x4.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // of the floor
  // room/corridor: crates along the walls; field: boxes on the ground;
  // street: ignored (the blocks are the buildings).
  int objects = 0;
  TextureOptions texture;
  uint64_t seed_offset = 0;  // mixed with the world seed for the random layout

  bool IsValid(std::string* error) const;
};

struct World {
  uint64_t seed = 0;
  std::vector<Primitive> primitives;

  // Appends, numbering the faces and deriving their texture seeds.
  void Add(Primitive primitive);
  void AddPreset(const PresetOptions& preset);
  std::vector<Face> AllFaces() const;
  size_t num_faces() const;
  bool IsValid(std::string* error) const;  // at least one primitive
};

// Why a camera centre may not be at p_w (or travel p0 -> p1): inside a solid
// box, outside an enclosure, closer than `clearance` to a face, or crossing
// a face. Empty when the position is free.
struct Obstruction {
  int primitive = -1;
  std::string what;  // "inside box primitives[2]", ...
};
std::optional<Obstruction> FindObstruction(const World& world, const Eigen::Vector3d& p_w,
                                           double clearance);
std::optional<Obstruction> FindCrossing(const World& world, const Eigen::Vector3d& p0_w,
                                        const Eigen::Vector3d& p1_w);

}  // namespace rsslam
