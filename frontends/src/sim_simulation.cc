#include "rsslam/frontends/sim/simulation.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {

bool ImageNoiseOptions::IsValid(std::string* error) const {
  if (!(sigma >= 0 && blur >= 0 && exposure_change >= 0) ||
      !std::isfinite(sigma + blur + exposure_change)) {
    if (error) *error = "image_noise sigma, blur and exposure_change must be >= 0";
    return false;
  }
  return true;
}

RgbdCamera SimulationOptions::Rgbd() const {
  RgbdCamera r;
  r.intrinsics = camera;
  r.depth_noise = depth_noise;
  r.min_depth = min_depth;
  r.max_depth = max_depth;
  return r;
}

bool SimulationOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!camera.IsValid(error)) return false;
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return fail("camera rate must be > 0 (Hz)");
  if (sensor == SensorKind::kStereo && !(baseline > 0 && std::isfinite(baseline)))
    return fail("stereo baseline must be > 0 (m)");
  if (sensor == SensorKind::kRgbd) {
    if (!(min_depth > 0 && max_depth > min_depth))
      return fail("rgbd needs 0 < min_depth < max_depth (m)");
    if (!(depth_noise.sigma_0 >= 0 && depth_noise.k_quadratic >= 0))
      return fail("rgbd sigma_0 and k must be >= 0");
  }
  if (!image_noise.IsValid(error) || !render.IsValid(error)) return false;
  if (!(blackout_start >= 0 && blackout_duration >= 0 &&
        std::isfinite(blackout_start + blackout_duration)))
    return fail("blackout start and duration must be >= 0 (s)");
  if (!trajectory.IsValid(error)) return false;
  if (imu && !imu->IsValid(error)) return false;
  if (frames < 0) return fail("frames must be >= 0");
  if (!(clearance >= 0)) return fail("clearance must be >= 0 (m)");
  return world.IsValid(error);
}

// ---------------------------------------------------------------------------
// YAML with every key checked.

namespace {

int LineOf(const YAML::Node& node) {
  const YAML::Mark m = node.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

// A mapping whose keys must all be in `valid`; typed getters naming the key
// and its line on failure.
class Section {
 public:
  Section(const YAML::Node& node, std::string file, std::string path,
          std::vector<std::string> valid)
      : node_(node), file_(std::move(file)), path_(std::move(path)), valid_(std::move(valid)) {
    if (!node_.IsMap())
      throw InputError(file_, LineOf(node_), "'" + path_ + "' must be a mapping of keys");
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      // A list or mapping as a key ("[a, b]: 1") has no name to check.
      if (!it->first.IsScalar()) {
        throw InputError(file_, LineOf(it->first),
                         (path_.empty() ? std::string("the top level") : "'" + path_ + "'") +
                             ": expected key names, got a " +
                             (it->first.IsSequence() ? "list" : "mapping") + " as a key");
      }
      const std::string key = it->first.Scalar();
      if (std::find(valid_.begin(), valid_.end(), key) == valid_.end()) {
        std::string list;
        for (const auto& v : valid_) list += (list.empty() ? "" : ", ") + v;
        throw InputError(file_, LineOf(it->first),
                         "unknown key '" + Name(key) + "' (valid keys here: " + list + ")");
      }
    }
  }

  bool Has(const std::string& key) const { return static_cast<bool>(node_[key]); }
  YAML::Node Get(const std::string& key) const { return node_[key]; }
  int Line(const std::string& key) const { return Has(key) ? LineOf(node_[key]) : LineOf(node_); }
  int line() const { return LineOf(node_); }
  const std::string& file() const { return file_; }
  std::string Name(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw InputError(file_, Line(key), "'" + Name(key) + "': " + what);
  }

  double Double(const std::string& key, double def) const {
    if (!Has(key)) return def;
    return ScalarDouble(node_[key], Name(key));
  }
  double Positive(const std::string& key, double def) const {
    const double v = Double(key, def);
    if (!(v > 0)) Fail(key, "expected a positive number, got " + Text(key));
    return v;
  }
  double NonNegative(const std::string& key, double def) const {
    const double v = Double(key, def);
    if (!(v >= 0)) Fail(key, "expected a number >= 0, got " + Text(key));
    return v;
  }
  int64_t Int(const std::string& key, int64_t def) const {
    if (!Has(key)) return def;
    const YAML::Node n = node_[key];
    try {
      if (!n.IsScalar()) throw YAML::Exception(n.Mark(), "");
      return n.as<int64_t>();
    } catch (const YAML::Exception&) {
      Fail(key, "expected an integer, got " + Text(key));
    }
  }
  // Seeds are full 64-bit unsigned values (derived seeds written back by a
  // config are often above 2^63), so they are not read through Int().
  uint64_t Seed(const std::string& key, uint64_t def) const {
    if (!Has(key)) return def;
    const YAML::Node n = node_[key];
    const std::string text = n.IsScalar() ? n.Scalar() : std::string();
    if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos)
      Fail(key, "expected a non-negative integer seed, got " + Text(key));
    try {
      return n.as<uint64_t>();
    } catch (const YAML::Exception&) {
      Fail(key, "expected a seed below 2^64, got " + Text(key));
    }
  }
  bool Bool(const std::string& key, bool def) const {
    if (!Has(key)) return def;
    try {
      return node_[key].as<bool>();
    } catch (const YAML::Exception&) {
      Fail(key, "expected true or false, got " + Text(key));
    }
  }
  std::string String(const std::string& key, const std::string& def) const {
    if (!Has(key)) return def;
    if (!node_[key].IsScalar()) Fail(key, "expected a name");
    return node_[key].as<std::string>();
  }
  std::vector<double> Vector(const std::string& key, size_t n) const {
    const YAML::Node v = node_[key];
    if (!v.IsSequence() || v.size() != n)
      Fail(key, "expected a list of " + std::to_string(n) + " numbers");
    std::vector<double> out;
    for (size_t i = 0; i < n; ++i) out.push_back(ScalarDouble(v[i], Name(key)));
    return out;
  }
  Eigen::Vector3d Vec3(const std::string& key, const Eigen::Vector3d& def) const {
    if (!Has(key)) return def;
    const auto v = Vector(key, 3);
    return {v[0], v[1], v[2]};
  }
  Eigen::Vector2d Vec2(const std::string& key) const {
    const auto v = Vector(key, 2);
    return {v[0], v[1]};
  }
  Section Sub(const std::string& key, std::vector<std::string> valid) const {
    return Section(node_[key], file_, Name(key), std::move(valid));
  }

 private:
  std::string Text(const std::string& key) const {
    const YAML::Node n = node_[key];
    return n.IsScalar() ? "'" + n.Scalar() + "'" : "a " + std::string(n.IsSequence() ? "list" : "mapping");
  }
  double ScalarDouble(const YAML::Node& n, const std::string& name) const {
    double v = 0;
    try {
      if (!n.IsScalar()) throw YAML::Exception(n.Mark(), "");
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      throw InputError(file_, LineOf(n), "'" + name + "': expected a number, got " +
                                             (n.IsScalar() ? "'" + n.Scalar() + "'" : "a list or mapping"));
    }
    if (!std::isfinite(v)) throw InputError(file_, LineOf(n), "'" + name + "': expected a finite number");
    return v;
  }

  YAML::Node node_;
  std::string file_, path_;
  std::vector<std::string> valid_;
};

template <typename F>
auto Named(const Section& s, const std::string& key, F from_string) {
  try {
    return from_string(s.String(key, ""));
  } catch (const std::invalid_argument& e) {
    s.Fail(key, e.what());
  }
}

TextureOptions ParseTexture(const Section& parent, const TextureOptions& def) {
  if (!parent.Has("texture")) return def;
  const Section s = parent.Sub("texture", {"kind", "scale", "contrast", "seed_offset", "texel_size",
                                           "max_atlas_side"});
  TextureOptions t = def;
  if (s.Has("kind")) t.kind = Named(s, "kind", TextureKindFromString);
  t.scale = s.Positive("scale", t.scale);
  t.contrast = s.NonNegative("contrast", t.contrast);
  if (t.contrast > 2) s.Fail("contrast", "expected a value in [0, 2]");
  t.seed_offset = s.Seed("seed_offset", t.seed_offset);
  t.texel_size = s.Positive("texel_size", t.texel_size);
  t.max_atlas_side = static_cast<int>(s.Int("max_atlas_side", t.max_atlas_side));
  std::string error;
  if (!t.IsValid(&error)) throw InputError(s.file(), s.line(), error);
  return t;
}

// Runs `make`, turning std::invalid_argument into an InputError at `line`.
template <typename F>
auto AtLine(const std::string& file, int line, const std::string& what, F make) {
  try {
    return make();
  } catch (const std::invalid_argument& e) {
    throw InputError(file, line, what + ": " + e.what());
  }
}

void ParsePrimitives(const Section& root, const TextureOptions& texture, World* world) {
  const std::string& file = root.file();
  auto each = [&](const std::string& key, auto parse) {
    if (!root.Has(key)) return;
    const YAML::Node list = root.Get(key);
    if (list.IsMap()) {
      parse(list, key);
      return;
    }
    if (!list.IsSequence()) root.Fail(key, "expected a list");
    for (size_t i = 0; i < list.size(); ++i) parse(list[i], key + "[" + std::to_string(i) + "]");
  };
  each("preset", [&](const YAML::Node& n, const std::string& name) {
    const Section s(n, file, name, {"name", "size", "center", "objects", "texture", "seed_offset"});
    if (!s.Has("name")) s.Fail("name", "missing (room, corridor, street_canyon, field)");
    PresetOptions p;
    p.preset = Named(s, "name", WorldPresetFromString);
    p.size = s.Vec3("size", p.size);
    p.center = s.Vec3("center", p.center);
    p.objects = static_cast<int>(s.Int("objects", 0));
    p.texture = ParseTexture(s, texture);
    p.seed_offset = s.Seed("seed_offset", 0);
    const size_t first = world->primitives.size();
    AtLine(file, s.line(), name, [&] { world->AddPreset(p); return 0; });
    for (size_t i = first; i < world->primitives.size(); ++i) world->primitives[i].line = s.line();
  });
  each("planes", [&](const YAML::Node& n, const std::string& name) {
    const Section s(n, file, name, {"center", "normal", "extent", "up", "corners", "texture"});
    const TextureOptions t = ParseTexture(s, texture);
    Primitive p;
    if (s.Has("corners")) {
      if (s.Has("center") || s.Has("normal") || s.Has("extent"))
        s.Fail("corners", "give either corners or center/normal/extent, not both");
      const YAML::Node c = s.Get("corners");
      if (!c.IsSequence() || c.size() != 4) s.Fail("corners", "expected a list of 4 points [x, y, z]");
      std::vector<Eigen::Vector3d> corners;
      for (size_t i = 0; i < 4; ++i) {
        if (!c[i].IsSequence() || c[i].size() != 3)
          throw InputError(file, LineOf(c[i]), "'" + s.Name("corners") + "': expected [x, y, z]");
        Eigen::Vector3d v;
        for (int k = 0; k < 3; ++k) {
          try {
            v[k] = c[i][k].as<double>();
          } catch (const YAML::Exception&) {
            throw InputError(file, LineOf(c[i]), "'" + s.Name("corners") + "': expected numbers");
          }
        }
        corners.push_back(v);
      }
      p = AtLine(file, s.Line("corners"), name, [&] { return MakePlaneFromCorners(corners, t); });
    } else {
      for (const char* k : {"center", "normal", "extent"})
        if (!s.Has(k)) s.Fail(k, "missing (a plane needs center, normal and extent, or corners)");
      const Eigen::Vector3d center = s.Vec3("center", Eigen::Vector3d::Zero());
      const Eigen::Vector3d normal = s.Vec3("normal", Eigen::Vector3d::Zero());
      const Eigen::Vector2d extent = s.Vec2("extent");
      std::optional<Eigen::Vector3d> up;
      if (s.Has("up")) up = s.Vec3("up", Eigen::Vector3d::Zero());
      p = AtLine(file, s.line(), name, [&] { return MakePlane(center, normal, extent, t, up); });
    }
    p.line = s.line();
    p.name = name;
    world->Add(std::move(p));
  });
  each("boxes", [&](const YAML::Node& n, const std::string& name) {
    const Section s(n, file, name, {"center", "size", "yaw_deg", "faces", "texture"});
    for (const char* k : {"center", "size"})
      if (!s.Has(k)) s.Fail(k, "missing (a box needs center and size)");
    const Eigen::Vector3d center = s.Vec3("center", Eigen::Vector3d::Zero());
    const Eigen::Vector3d size = s.Vec3("size", Eigen::Vector3d::Zero());
    const double yaw = s.Double("yaw_deg", 0) * M_PI / 180;
    const std::string faces = s.String("faces", "outside");
    if (faces != "outside" && faces != "inside")
      s.Fail("faces", "expected 'outside' (a solid) or 'inside' (an enclosure), got '" + faces + "'");
    const TextureOptions t = ParseTexture(s, texture);
    Primitive p = AtLine(file, s.line(), name,
                         [&] { return MakeBox(center, size, yaw, faces == "inside", t); });
    p.line = s.line();
    p.name = name;
    world->Add(std::move(p));
  });
}

SimulationOptions ParseRoot(const YAML::Node& doc, const std::string& file) {
  if (!doc || doc.IsNull()) throw InputError(file, 0, "the world file is empty");
  const Section root(doc, file, "",
                     {"seed", "sensor", "camera", "stereo", "rgbd", "image_noise", "blackout", "render",
                      "clearance", "frames", "trajectory", "imu", "preset", "planes", "boxes",
                      "texture"});
  SimulationOptions o;
  o.source = file;
  o.seed = root.Seed("seed", 0);
  o.world.seed = o.seed;
  o.noise_seed = MixSeed(o.seed, 3);

  if (root.Has("camera")) {
    const Section s = root.Sub("camera", {"fx", "fy", "cx", "cy", "width", "height", "rate"});
    PinholeCamera& c = o.camera;
    c.width = static_cast<int>(s.Int("width", c.width));
    c.height = static_cast<int>(s.Int("height", c.height));
    if (c.width <= 0) s.Fail("width", "expected a positive number of pixels");
    if (c.height <= 0) s.Fail("height", "expected a positive number of pixels");
    c.fx = s.Positive("fx", c.fx);
    c.fy = s.Positive("fy", c.fy);
    c.cx = s.Double("cx", (c.width - 1) / 2.0);
    c.cy = s.Double("cy", (c.height - 1) / 2.0);
    o.rate_hz = s.Positive("rate", o.rate_hz);
  }
  if (root.Has("stereo")) {
    const Section s = root.Sub("stereo", {"baseline"});
    o.stereo_line = s.Line("baseline");
    o.baseline = s.Positive("baseline", o.baseline);
    o.sensor = SensorKind::kStereo;
  }
  if (root.Has("rgbd")) {
    const Section s = root.Sub("rgbd", {"sigma_0", "k", "min_depth", "max_depth"});
    o.depth_noise.sigma_0 = s.NonNegative("sigma_0", o.depth_noise.sigma_0);
    o.depth_noise.k_quadratic = s.NonNegative("k", o.depth_noise.k_quadratic);
    o.min_depth = s.Positive("min_depth", o.min_depth);
    o.max_depth = s.Positive("max_depth", o.max_depth);
    if (o.max_depth <= o.min_depth) s.Fail("max_depth", "must exceed min_depth");
    o.sensor = SensorKind::kRgbd;
  }
  if (root.Has("stereo") && root.Has("rgbd") && !root.Has("sensor"))
    root.Fail("sensor", "both stereo and rgbd are given: say which with 'sensor:'");
  if (root.Has("sensor")) {
    o.sensor = Named(root, "sensor", SensorKindFromString);
    if (o.sensor == SensorKind::kStereo && !root.Has("stereo"))
      root.Fail("sensor", "a stereo sensor needs a 'stereo: {baseline: ...}' section");
  }
  if (root.Has("blackout")) {
    const Section s = root.Sub("blackout", {"start", "duration"});
    o.blackout_start = s.NonNegative("start", 0);
    o.blackout_duration = s.NonNegative("duration", 0);
  }
  if (root.Has("image_noise")) {
    const Section s = root.Sub("image_noise", {"sigma", "blur", "exposure_change", "seed"});
    o.image_noise.sigma = s.NonNegative("sigma", 0);
    o.image_noise.blur = s.NonNegative("blur", 0);
    o.image_noise.exposure_change = s.NonNegative("exposure_change", 0);
    o.noise_seed = s.Seed("seed", o.noise_seed);
  }
  if (root.Has("render")) {
    const Section s = root.Sub("render", {"near_clip", "background", "mipmaps"});
    o.render.near_clip = s.Positive("near_clip", o.render.near_clip);
    const int64_t bg = s.Int("background", o.render.background);
    if (bg < 0 || bg > 255) s.Fail("background", "expected a grey level in [0, 255]");
    o.render.background = static_cast<uint8_t>(bg);
    o.render.mipmaps = s.Bool("mipmaps", o.render.mipmaps);
  }
  o.clearance = root.NonNegative("clearance", o.clearance);
  const int64_t frames = root.Int("frames", 0);
  if (frames < 0) root.Fail("frames", "expected a number of frames >= 0");
  o.frames = static_cast<int>(frames);

  TrajectoryOptions& tr = o.trajectory;
  tr.seed = MixSeed(o.seed, 1);
  o.trajectory_line = root.line();
  if (root.Has("trajectory")) {
    const Section s = root.Sub(
        "trajectory", {"profile", "duration", "speed", "jerk", "radius", "altitude",
                       "max_turn_rate", "angular_rate", "static_jitter", "camera_tilt_deg",
                       "knot_interval", "start", "start_yaw_deg", "seed"});
    o.trajectory_line = s.line();
    if (s.Has("profile")) tr.profile = Named(s, "profile", TrajectoryProfileFromString);
    tr.duration_s = s.Positive("duration", tr.duration_s);
    tr.speed = s.NonNegative("speed", tr.speed);
    tr.jerk = s.NonNegative("jerk", tr.jerk);
    tr.radius = s.Positive("radius", tr.radius);
    tr.altitude = s.Double("altitude", tr.altitude);
    tr.max_turn_rate = s.NonNegative("max_turn_rate", tr.max_turn_rate);
    tr.angular_rate = s.NonNegative("angular_rate", tr.angular_rate);
    tr.static_jitter = s.NonNegative("static_jitter", tr.static_jitter);
    tr.camera_tilt_deg = s.Double("camera_tilt_deg", tr.camera_tilt_deg);
    tr.knot_interval_s = s.Positive("knot_interval", tr.knot_interval_s);
    const Eigen::Vector3d start = s.Vec3("start", Eigen::Vector3d::Zero());
    const double yaw = s.Double("start_yaw_deg", 0) * M_PI / 180;
    tr.T_w_start = SE3(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(), start);
    tr.seed = s.Seed("seed", tr.seed);
  }
  tr.rate_hz = o.rate_hz;
  std::string error;
  if (!tr.IsValid(&error)) throw InputError(file, o.trajectory_line, "trajectory: " + error);

  if (root.Has("imu")) {
    const Section s = root.Sub(
        "imu", {"rate", "gyro_noise_density", "accel_noise_density", "gyro_bias_random_walk",
                "accel_bias_random_walk", "initial_gyro_bias", "initial_accel_bias", "gravity",
                "T_b_c", "seed"});
    ImuOptions imu;
    imu.seed = MixSeed(o.seed, 2);
    imu.rate_hz = s.Positive("rate", imu.rate_hz);
    imu.gyro_noise_density = s.NonNegative("gyro_noise_density", imu.gyro_noise_density);
    imu.accel_noise_density = s.NonNegative("accel_noise_density", imu.accel_noise_density);
    imu.gyro_bias_random_walk = s.NonNegative("gyro_bias_random_walk", imu.gyro_bias_random_walk);
    imu.accel_bias_random_walk = s.NonNegative("accel_bias_random_walk", imu.accel_bias_random_walk);
    imu.initial_gyro_bias = s.Vec3("initial_gyro_bias", imu.initial_gyro_bias);
    imu.initial_accel_bias = s.Vec3("initial_accel_bias", imu.initial_accel_bias);
    if (s.Has("gravity")) imu.gravity_w = s.Vec3("gravity", Eigen::Vector3d::Zero());
    if (s.Has("T_b_c")) {
      const auto v = s.Vector("T_b_c", 16);
      Eigen::Matrix4d M;
      for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = v[i];
      if (!IsRotation(M.topLeftCorner<3, 3>(), 1e-6) || M.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
        s.Fail("T_b_c", "expected a rigid 4x4 transform [R t; 0 0 0 1], row-major");
      imu.T_b_c = SE3::FromMatrix(M);
    }
    imu.seed = s.Seed("seed", imu.seed);
    if (!imu.IsValid(&error)) throw InputError(file, s.line(), "imu: " + error);
    o.imu = imu;
  }

  TextureOptions texture;
  texture = ParseTexture(root, texture);
  ParsePrimitives(root, texture, &o.world);
  if (o.world.primitives.empty())
    throw InputError(file, root.line(),
                     "the world is empty: add at least one of 'preset', 'planes' or 'boxes'");
  if (!o.IsValid(&error)) throw InputError(file, root.line(), error);
  return o;
}

}  // namespace

SimulationOptions ParseSimulationOptions(const std::string& text, const std::string& name) {
  YAML::Node doc;
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(name, e.mark.line >= 0 ? e.mark.line + 1 : 0, "not valid YAML: " + e.msg);
  }
  return ParseRoot(doc, name);
}

SimulationOptions LoadSimulationOptions(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open the world file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseSimulationOptions(ss.str(), path);
}

// ---------------------------------------------------------------------------

Simulation::Simulation(const SimulationOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
  options_.trajectory.rate_hz = options_.rate_hz;
  trajectory_ = std::make_unique<ContinuousTrajectory>(options_.trajectory);
  ground_truth_ = trajectory_->Sample();
  if (options_.frames > 0 && static_cast<size_t>(options_.frames) < ground_truth_.size())
    ground_truth_.resize(options_.frames);
  CheckCameraClearance(options_, ground_truth_);
  if (options_.imu) imu_ = std::make_unique<ImuSimulator>(*options_.imu, *trajectory_);
  renderer_ = std::make_unique<Renderer>(options_.world, options_.render);
}

void CheckCameraClearance(const SimulationOptions& options, const Trajectory& poses) {
  const World& world = options.world;
  const bool stereo = options.sensor == SensorKind::kStereo;
  const Eigen::Vector3d right_c(options.baseline, 0, 0);
  auto describe = [&](size_t i, const Eigen::Vector3d& p, const Obstruction& o,
                      const char* which) {
    std::ostringstream m;
    const Primitive& prim = world.primitives[o.primitive];
    m << "the " << which << " camera at frame " << i << " (t = " << poses[i].timestamp
      << " s, p_w = [" << p.x() << ", " << p.y() << ", " << p.z() << "]) is " << o.what;
    if (prim.line > 0) m << " (defined at line " << prim.line << ")";
    m << "; move the trajectory ('start', 'radius', 'altitude', ...) or the primitive";
    throw InputError(options.source, options.trajectory_line, m.str());
  };
  for (size_t i = 0; i < poses.size(); ++i) {
    const SE3& T = poses[i].T_w_c;
    std::vector<std::pair<Eigen::Vector3d, const char*>> centres = {{T.translation(), "left"}};
    if (stereo) centres.push_back({T * right_c, "right"});
    for (size_t c = 0; c < centres.size(); ++c) {
      const Eigen::Vector3d& p = centres[c].first;
      if (auto o = FindObstruction(world, p, options.clearance)) describe(i, p, *o, centres[c].second);
      if (i > 0) {
        const SE3& Tp = poses[i - 1].T_w_c;
        const Eigen::Vector3d prev = c == 0 ? Tp.translation() : Tp * right_c;
        if (auto o = FindCrossing(world, prev, p)) describe(i, p, *o, centres[c].second);
      }
    }
  }
}

void ApplyImageNoise(const ImageNoiseOptions& options, double gain, uint64_t seed, cv::Mat* gray) {
  if (!options.Active() && gain == 1.0) return;
  cv::Mat f;
  gray->convertTo(f, CV_32F, gain);
  if (options.blur > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), options.blur, options.blur,
                                         cv::BORDER_REFLECT);
  if (options.sigma > 0) {
    SimRandom rng(seed);
    for (int v = 0; v < f.rows; ++v) {
      float* row = f.ptr<float>(v);
      for (int u = 0; u < f.cols; ++u) row[u] += static_cast<float>(options.sigma * rng.Normal());
    }
  }
  f.convertTo(*gray, CV_8U);  // saturating, round to nearest
}

SimFrame Simulation::Render(size_t i) const {
  if (i >= size()) throw std::out_of_range("simulation frame " + std::to_string(i));
  SimFrame frame;
  frame.index = i;
  frame.timestamp = ground_truth_[i].timestamp;
  frame.T_w_c = ground_truth_[i].T_w_c;
  const bool rgbd = options_.sensor == SensorKind::kRgbd;
  RenderedView view;
  renderer_->Render(options_.camera, frame.T_w_c, &view, true, rgbd);
  frame.left = view.gray;
  frame.true_depth = view.depth;
  const uint64_t frame_seed = MixSeed(options_.noise_seed, i);
  const double gain = options_.image_noise.exposure_change > 0
                          ? std::exp(options_.image_noise.exposure_change *
                                     SimRandom(MixSeed(frame_seed, 0)).Normal())
                          : 1.0;
  if (options_.sensor == SensorKind::kStereo) {
    RenderedView right;
    const SE3 T_w_r = frame.T_w_c * SE3(Eigen::Matrix3d::Identity(),
                                        Eigen::Vector3d(options_.baseline, 0, 0));
    renderer_->Render(options_.camera, T_w_r, &right, false, false);
    frame.right = right.gray;
    ApplyImageNoise(options_.image_noise, gain, MixSeed(frame_seed, 2), &frame.right);
  }
  if (rgbd) {
    // Colour: the grey texture tinted per primitive (a hue from the world seed).
    std::vector<cv::Vec3f> tint(options_.world.primitives.size());
    for (size_t p = 0; p < tint.size(); ++p) {
      SimRandom rng(MixSeed(options_.seed, 5000 + p));
      for (int c = 0; c < 3; ++c) tint[p][c] = static_cast<float>(rng.Uniform(0.55, 1.0));
    }
    const std::vector<Face>& faces = renderer_->faces();
    frame.color.create(view.gray.size(), CV_8UC3);
    frame.depth = view.depth.clone();
    SimRandom depth_rng(MixSeed(frame_seed, 3));
    const DepthNoiseModel& dn = options_.depth_noise;
    for (int v = 0; v < view.gray.rows; ++v) {
      const uint8_t* g = view.gray.ptr<uint8_t>(v);
      const int32_t* id = view.face_id.ptr<int32_t>(v);
      cv::Vec3b* c = frame.color.ptr<cv::Vec3b>(v);
      float* d = frame.depth.ptr<float>(v);
      for (int u = 0; u < view.gray.cols; ++u) {
        const cv::Vec3f t = id[u] >= 0 ? tint[faces[id[u]].primitive] : cv::Vec3f(1, 1, 1);
        for (int k = 0; k < 3; ++k) c[u][k] = cv::saturate_cast<uint8_t>(g[u] * t[k]);
        if (d[u] <= 0) continue;
        // sigma_z = sigma_0 + k z^2 (camera.h); draws in raster order.
        const double noise = depth_rng.Normal() * dn.Sigma(d[u]);
        const double z = d[u] + noise;
        d[u] = (d[u] < options_.min_depth || d[u] > options_.max_depth || z <= 0)
                   ? 0.0f
                   : static_cast<float>(z);
      }
    }
    if (options_.image_noise.Active() || gain != 1.0) {
      std::vector<cv::Mat> ch;
      cv::split(frame.color, ch);
      for (int k = 0; k < 3; ++k) ApplyImageNoise(options_.image_noise, gain, MixSeed(frame_seed, 10 + k), &ch[k]);
      cv::merge(ch, frame.color);
    }
    cv::cvtColor(frame.color, frame.left, cv::COLOR_BGR2GRAY);
  } else {
    ApplyImageNoise(options_.image_noise, gain, MixSeed(frame_seed, 1), &frame.left);
  }
  const double t = frame.timestamp - ground_truth_.front().timestamp;
  if (options_.blackout_duration > 0 && t >= options_.blackout_start &&
      t < options_.blackout_start + options_.blackout_duration) {
    for (cv::Mat* image : {&frame.left, &frame.right, &frame.color, &frame.depth})
      if (!image->empty()) image->setTo(0);
  }
  if (imu_) {
    const double t_prev = i == 0 ? -1.0 : ground_truth_[i - 1].timestamp;
    frame.imu = imu_->Between(t_prev, frame.timestamp);
  }
  return frame;
}

Frame ToDatasetFrame(const SimFrame& s) {
  Frame f;
  f.index = s.index;
  f.timestamp = s.timestamp;
  f.left = s.left;
  f.right = s.right;
  f.color = s.color;
  f.depth = s.depth;
  f.imu = s.imu;
  f.T_w_c = s.T_w_c;
  return f;
}

DatasetCalibration SimulationCalibration(const SimulationOptions& o) {
  DatasetCalibration c;
  c.camera = o.camera;
  c.original_camera = o.camera;
  if (o.sensor == SensorKind::kStereo) c.stereo = o.Rig();
  if (o.sensor == SensorKind::kRgbd) c.rgbd = o.Rgbd();
  if (o.imu) {
    c.T_b_c = o.imu->T_b_c;
    c.imu_rate_hz = o.imu->rate_hz;
  }
  return c;
}

}  // namespace rsslam
