#include "rsslam/frontends/sim/world.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {

const char* ToString(PrimitiveKind kind) {
  return kind == PrimitiveKind::kPlane ? "plane" : "box";
}

PrimitiveKind PrimitiveKindFromString(const std::string& name) {
  if (name == "plane") return PrimitiveKind::kPlane;
  if (name == "box") return PrimitiveKind::kBox;
  throw std::invalid_argument("unknown primitive type '" + name + "' (known: plane, box)");
}

const char* ToString(WorldPreset preset) {
  switch (preset) {
    case WorldPreset::kRoom: return "room";
    case WorldPreset::kCorridor: return "corridor";
    case WorldPreset::kStreetCanyon: return "street_canyon";
    case WorldPreset::kField: return "field";
  }
  return "unknown";
}

WorldPreset WorldPresetFromString(const std::string& name) {
  for (WorldPreset p : {WorldPreset::kRoom, WorldPreset::kCorridor, WorldPreset::kStreetCanyon,
                        WorldPreset::kField})
    if (name == ToString(p)) return p;
  throw std::invalid_argument("unknown preset '" + name +
                              "' (known: room, corridor, street_canyon, field)");
}

namespace {

Face MakeFace(const Eigen::Vector3d& origin, const Eigen::Vector3d& axis_s,
              const Eigen::Vector3d& axis_t, double extent_s, double extent_t,
              const TextureOptions& texture) {
  Face f;
  f.origin_w = origin;
  f.axis_s_w = axis_s;
  f.axis_t_w = axis_t;
  f.extent_s = extent_s;
  f.extent_t = extent_t;
  f.texture = texture;
  return f;
}

bool AllFinite(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

Primitive MakePlane(const Eigen::Vector3d& center, const Eigen::Vector3d& normal,
                    const Eigen::Vector2d& extent, const TextureOptions& texture,
                    const std::optional<Eigen::Vector3d>& up_hint) {
  if (!AllFinite(center) || !AllFinite(normal) || normal.norm() < 1e-9)
    throw std::invalid_argument("plane normal must be a non-zero vector");
  if (!(extent.x() > 0 && extent.y() > 0) || !extent.allFinite())
    throw std::invalid_argument("plane extent must be two positive lengths (m)");
  const Eigen::Vector3d n = normal.normalized();
  Eigen::Vector3d up = up_hint ? *up_hint : Eigen::Vector3d::UnitZ();
  if (!up_hint && std::abs(n.z()) > 0.9) up = Eigen::Vector3d::UnitY();
  Eigen::Vector3d axis_s = up.cross(n);
  if (axis_s.norm() < 1e-6) throw std::invalid_argument("plane 'up' must not be parallel to its normal");
  axis_s.normalize();
  const Eigen::Vector3d axis_t = n.cross(axis_s);
  Primitive p;
  p.kind = PrimitiveKind::kPlane;
  p.center = center;
  p.faces.push_back(MakeFace(center - 0.5 * extent.x() * axis_s - 0.5 * extent.y() * axis_t,
                             axis_s, axis_t, extent.x(), extent.y(), texture));
  return p;
}

Primitive MakePlaneFromCorners(const std::vector<Eigen::Vector3d>& c,
                               const TextureOptions& texture) {
  if (c.size() != 4) throw std::invalid_argument("a plane needs exactly 4 corners");
  const Eigen::Vector3d ds = c[1] - c[0], dt = c[3] - c[0];
  if (ds.norm() < 1e-6 || dt.norm() < 1e-6)
    throw std::invalid_argument("plane corners must be distinct");
  if (std::abs(ds.normalized().dot(dt.normalized())) > 1e-3 ||
      (c[2] - (c[1] + dt)).norm() > 1e-3)
    throw std::invalid_argument(
        "plane corners must form a rectangle in order c0 -> c1 -> c2 -> c3");
  Primitive p;
  p.kind = PrimitiveKind::kPlane;
  p.center = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  p.faces.push_back(MakeFace(c[0], ds.normalized(), dt.normalized(), ds.norm(), dt.norm(), texture));
  return p;
}

Primitive MakeBox(const Eigen::Vector3d& center, const Eigen::Vector3d& size, double yaw_rad,
                  bool inside, const TextureOptions& texture) {
  if (!AllFinite(center) || !(size.minCoeff() > 0) || !size.allFinite() || !std::isfinite(yaw_rad))
    throw std::invalid_argument("box size must be three positive lengths (m)");
  const Eigen::Vector3d X(std::cos(yaw_rad), std::sin(yaw_rad), 0);
  const Eigen::Vector3d Y(-std::sin(yaw_rad), std::cos(yaw_rad), 0);
  const Eigen::Vector3d Z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d h = 0.5 * size;
  Primitive p;
  p.kind = PrimitiveKind::kBox;
  p.center = center;
  p.size = size;
  p.yaw_rad = yaw_rad;
  p.inside = inside;
  for (int sign : {-1, 1}) {
    p.faces.push_back(MakeFace(center + sign * h.x() * X - h.y() * Y - h.z() * Z, Y, Z,
                               size.y(), size.z(), texture));
    p.faces.push_back(MakeFace(center + sign * h.y() * Y - h.x() * X - h.z() * Z, X, Z,
                               size.x(), size.z(), texture));
    p.faces.push_back(MakeFace(center + sign * h.z() * Z - h.x() * X - h.y() * Y, X, Y,
                               size.x(), size.y(), texture));
  }
  return p;
}

bool PresetOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!size.allFinite() || size.minCoeff() < 0)
    return fail("preset size must be non-negative (0 = default)");
  // The street fills its length with 6-15 m buildings: bounded work and memory.
  if (size.maxCoeff() > 1e4) return fail("preset size must be at most 10000 m a side");
  if (!center.allFinite()) return fail("preset center must be finite");
  if (objects < 0 || objects > 10000) return fail("preset objects must be in [0, 10000]");
  return texture.IsValid(error);
}

void World::Add(Primitive primitive) {
  const int index = static_cast<int>(primitives.size());
  uint64_t face_index = num_faces();
  for (Face& f : primitive.faces) {
    f.primitive = index;
    f.texture_seed = MixSeed(seed, 1000 + face_index++);
  }
  if (primitive.name.empty()) primitive.name = "primitives[" + std::to_string(index) + "]";
  primitives.push_back(std::move(primitive));
}

void World::AddPreset(const PresetOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  SimRandom rng(MixSeed(seed, 77 + o.seed_offset));
  const std::string label = std::string("preset ") + ToString(o.preset);
  auto add = [this, &label](Primitive p, const std::string& part) {
    p.name = label + ": " + part;
    Add(std::move(p));
  };
  auto textured = [&o](uint64_t k) {
    TextureOptions t = o.texture;
    t.seed_offset += k;
    return t;
  };
  Eigen::Vector3d size = o.size;
  const Eigen::Vector3d c = o.center;
  switch (o.preset) {
    case WorldPreset::kRoom:
    case WorldPreset::kCorridor: {
      const Eigen::Vector3d def = o.preset == WorldPreset::kRoom ? Eigen::Vector3d(8, 6, 3)
                                                                 : Eigen::Vector3d(30, 2.4, 2.8);
      for (int i = 0; i < 3; ++i) if (size[i] == 0) size[i] = def[i];
      add(MakeBox(c + Eigen::Vector3d(0, 0, 0.5 * size.z()), size, 0, true, o.texture), "walls");
      // Crates along the walls, inside a 1 m band, leaving the middle free.
      for (int k = 0; k < o.objects; ++k) {
        const Eigen::Vector3d crate(rng.Uniform(0.4, 0.9), rng.Uniform(0.4, 0.9),
                                    rng.Uniform(0.4, std::min(1.2, 0.8 * size.z())));
        const int side = static_cast<int>(rng.UniformInt(0, 3));
        const double along = rng.Uniform(-0.4, 0.4);
        const double gap = rng.Uniform(0.02, 0.2);
        Eigen::Vector3d p = c;
        if (side < 2) {
          p.x() += along * size.x();
          p.y() += (side == 0 ? -1 : 1) * (0.5 * size.y() - 0.5 * crate.y() - gap);
        } else {
          p.y() += along * size.y();
          p.x() += (side == 2 ? -1 : 1) * (0.5 * size.x() - 0.5 * crate.x() - gap);
        }
        p.z() += 0.5 * crate.z();
        add(MakeBox(p, crate, rng.Uniform(-0.05, 0.05), false, textured(k + 1)),
            "crate " + std::to_string(k));
      }
      break;
    }
    case WorldPreset::kStreetCanyon: {
      const Eigen::Vector3d def(120, 12, 12);
      for (int i = 0; i < 3; ++i) if (size[i] == 0) size[i] = def[i];
      const double depth = 8;
      add(MakePlane(c, Eigen::Vector3d::UnitZ(),
                    Eigen::Vector2d(size.x() + 40, size.y() + 2 * depth + 4), o.texture),
          "road");
      int k = 0;
      for (int sideway : {-1, 1}) {
        double x = c.x() - 0.5 * size.x() - 10;
        while (x < c.x() + 0.5 * size.x() + 10) {
          const double len = rng.Uniform(6, 15);
          const double height = size.z() * rng.Uniform(0.5, 1.5);
          const double setback = rng.Uniform(0, 1.5);
          const Eigen::Vector3d center(x + 0.5 * len,
                                       c.y() + sideway * (0.5 * size.y() + setback + 0.5 * depth),
                                       c.z() + 0.5 * height);
          ++k;
          add(MakeBox(center, Eigen::Vector3d(len, depth, height), 0, false, textured(k)),
              "building " + std::to_string(k));
          x += len;
        }
      }
      break;
    }
    case WorldPreset::kField: {
      const Eigen::Vector3d def(80, 80, 4);
      for (int i = 0; i < 3; ++i) if (size[i] == 0) size[i] = def[i];
      add(MakePlane(c, Eigen::Vector3d::UnitZ(), Eigen::Vector2d(size.x(), size.y()), o.texture),
          "ground");
      for (int k = 0; k < o.objects; ++k) {
        const Eigen::Vector3d box(rng.Uniform(1, 5), rng.Uniform(1, 5),
                                  rng.Uniform(0.5, size.z()));
        const Eigen::Vector3d p(c.x() + rng.Uniform(-0.45, 0.45) * size.x(),
                                c.y() + rng.Uniform(-0.45, 0.45) * size.y(), c.z() + 0.5 * box.z());
        add(MakeBox(p, box, rng.Uniform(-M_PI, M_PI), false, textured(k + 1)),
            "object " + std::to_string(k));
      }
      break;
    }
  }
}

std::vector<Face> World::AllFaces() const {
  std::vector<Face> faces;
  for (const Primitive& p : primitives) faces.insert(faces.end(), p.faces.begin(), p.faces.end());
  return faces;
}

size_t World::num_faces() const {
  size_t n = 0;
  for (const Primitive& p : primitives) n += p.faces.size();
  return n;
}

bool World::IsValid(std::string* error) const {
  if (primitives.empty() || num_faces() == 0) {
    if (error) *error = "the world is empty: it needs at least one plane, box or preset";
    return false;
  }
  for (const Primitive& p : primitives)
    for (const Face& f : p.faces)
      if (!f.texture.IsValid(error)) return false;
  return true;
}

std::optional<Obstruction> FindObstruction(const World& world, const Eigen::Vector3d& p_w,
                                           double clearance) {
  for (size_t i = 0; i < world.primitives.size(); ++i) {
    const Primitive& prim = world.primitives[i];
    if (prim.kind == PrimitiveKind::kBox) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(prim.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Vector3d q = (R.transpose() * (p_w - prim.center)).cwiseAbs();
      const Eigen::Vector3d h = 0.5 * prim.size;
      if (prim.inside) {
        if ((q.array() >= (h.array() - clearance)).any())
          return Obstruction{static_cast<int>(i),
                             "outside (or within " + std::to_string(clearance) +
                                 " m of a wall of) the enclosure " + prim.name};
      } else if ((q.array() < (h.array() + clearance)).all()) {
        return Obstruction{static_cast<int>(i), "inside (or within " + std::to_string(clearance) +
                                                    " m of) box " + prim.name};
      }
      continue;
    }
    for (const Face& f : prim.faces) {
      const Eigen::Vector3d q = p_w - f.origin_w;
      const double s = q.dot(f.axis_s_w), t = q.dot(f.axis_t_w), d = q.dot(f.normal_w());
      if (std::abs(d) < clearance && s > -clearance && s < f.extent_s + clearance &&
          t > -clearance && t < f.extent_t + clearance)
        return Obstruction{static_cast<int>(i), "within " + std::to_string(clearance) +
                                                    " m of plane " + prim.name};
    }
  }
  return std::nullopt;
}

std::optional<Obstruction> FindCrossing(const World& world, const Eigen::Vector3d& p0_w,
                                        const Eigen::Vector3d& p1_w) {
  for (size_t i = 0; i < world.primitives.size(); ++i) {
    for (const Face& f : world.primitives[i].faces) {
      const Eigen::Vector3d n = f.normal_w();
      const double d0 = (p0_w - f.origin_w).dot(n), d1 = (p1_w - f.origin_w).dot(n);
      if (!(d0 * d1 < 0)) continue;
      const Eigen::Vector3d x = p0_w + (p1_w - p0_w) * (d0 / (d0 - d1)) - f.origin_w;
      const double s = x.dot(f.axis_s_w), t = x.dot(f.axis_t_w);
      if (s >= 0 && s <= f.extent_s && t >= 0 && t <= f.extent_t)
        return Obstruction{static_cast<int>(i),
                           "passes through a face of " + world.primitives[i].name};
    }
  }
  return std::nullopt;
}

}  // namespace rsslam
