// Simulator worlds: textures, primitives, presets and the world file loader
// with its errors (issue 3, items 1 and 6; "bad world files").
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "rsslam/core/errors.h"
#include "rsslam/frontends/sim/simulation.h"
#include "rsslam/frontends/sim/texture.h"
#include "rsslam/frontends/sim/world.h"

namespace rsslam {
namespace {

TEST(SimWorld, DefaultOptionsAreValid) {
  std::string error;
  EXPECT_TRUE(TextureOptions().IsValid(&error)) << error;
  EXPECT_TRUE(PresetOptions().IsValid(&error)) << error;
  EXPECT_TRUE(RenderOptions().IsValid(&error)) << error;
  EXPECT_TRUE(ImageNoiseOptions().IsValid(&error)) << error;
  EXPECT_FALSE(World().IsValid(&error));  // empty
}

TEST(SimWorld, EnumNamesRoundTrip) {
  for (TextureKind k : {TextureKind::kNoise, TextureKind::kBlobs, TextureKind::kMarks,
                        TextureKind::kMixed})
    EXPECT_EQ(TextureKindFromString(ToString(k)), k);
  for (WorldPreset p : {WorldPreset::kRoom, WorldPreset::kCorridor, WorldPreset::kStreetCanyon,
                        WorldPreset::kField})
    EXPECT_EQ(WorldPresetFromString(ToString(p)), p);
  EXPECT_THROW(TextureKindFromString("marble"), std::invalid_argument);
}

TEST(SimTexture, IsAPureFunctionOfPositionAndSeed) {
  TextureOptions o;
  int differ = 0;
  for (int i = 0; i < 200; ++i) {
    const double s = 0.037 * i, t = 0.011 * i * i;
    EXPECT_EQ(EvaluateTexture(o, 5, s, t, 0.01), EvaluateTexture(o, 5, s, t, 0.01));
    differ += EvaluateTexture(o, 5, s, t, 0.01) != EvaluateTexture(o, 6, s, t, 0.01);
  }
  EXPECT_GT(differ, 150);  // another seed is another texture
  const TextureAtlas a = BuildTextureAtlas(o, 9, 1.0, 0.5);
  const TextureAtlas b = BuildTextureAtlas(o, 9, 1.0, 0.5);
  ASSERT_EQ(a.levels.size(), b.levels.size());
  for (size_t k = 0; k < a.levels.size(); ++k)
    EXPECT_EQ(cv::norm(a.levels[k], b.levels[k], cv::NORM_INF), 0.0);
  // Level 0 holds the function at texel centres.
  EXPECT_EQ(a.levels[0].at<uint8_t>(20, 30),
            std::lround(255 * EvaluateTexture(o, 9, 30.5 * a.texel_size, 20.5 * a.texel_size,
                                              a.texel_size)));
}

// Every kind must give detectors something to find; marks and mixed (the
// default) plenty of corners.
TEST(SimTexture, RichEnoughForCornerDetectors) {
  for (TextureKind kind : {TextureKind::kNoise, TextureKind::kBlobs, TextureKind::kMarks,
                           TextureKind::kMixed}) {
    TextureOptions o;
    o.kind = kind;
    o.scale = 0.3;
    o.texel_size = 0.0025;  // 1 m x 1 m at 400 x 400
    const TextureAtlas atlas = BuildTextureAtlas(o, 3, 1.0, 1.0);
    std::vector<cv::Point2f> corners;
    cv::goodFeaturesToTrack(atlas.levels[0], corners, 2000, 0.01, 5);
    std::vector<cv::KeyPoint> orb;
    cv::ORB::create(2000)->detect(atlas.levels[0], orb);
    cv::Scalar mean, stddev;
    cv::meanStdDev(atlas.levels[0], mean, stddev);
    SCOPED_TRACE(ToString(kind));
    EXPECT_GT(stddev[0], 30) << "low contrast";
    // Noise and discs are for blob detectors (SIFT); marks and mixed have corners.
    const bool cornered = kind == TextureKind::kMarks || kind == TextureKind::kMixed;
    EXPECT_GT(corners.size(), cornered ? 200u : 50u);
    EXPECT_GT(orb.size(), cornered ? 300u : 100u);
  }
}

TEST(SimWorld, BoxHasSixFacesOnItsSurface) {
  const Primitive box = MakeBox(Eigen::Vector3d(1, 2, 0.5), Eigen::Vector3d(2, 1, 1), 0.3, false, {});
  ASSERT_EQ(box.faces.size(), 6u);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (const Face& f : box.faces) {
    EXPECT_NEAR(f.axis_s_w.dot(f.axis_t_w), 0, 1e-12);
    for (double s : {0.0, 0.5, 1.0})
      for (double t : {0.0, 0.5, 1.0}) {
        const Eigen::Vector3d q = R.transpose() * (f.Point(s * f.extent_s, t * f.extent_t) - box.center);
        // On the surface: inside the box and on at least one of its sides.
        EXPECT_LE((q.cwiseAbs() - Eigen::Vector3d(1, 0.5, 0.5)).maxCoeff(), 1e-9);
        EXPECT_NEAR((q.cwiseAbs() - Eigen::Vector3d(1, 0.5, 0.5)).maxCoeff(), 0, 1e-9);
      }
  }
}

TEST(SimWorld, PlaneFromCornersChecksTheRectangle) {
  const Primitive p = MakePlaneFromCorners(
      {{0, 0, 0}, {2, 0, 0}, {2, 0, 1}, {0, 0, 1}}, {});
  EXPECT_DOUBLE_EQ(p.faces[0].extent_s, 2);
  EXPECT_DOUBLE_EQ(p.faces[0].extent_t, 1);
  EXPECT_THROW(MakePlaneFromCorners({{0, 0, 0}, {2, 0, 0}, {2.5, 0, 1}, {0, 0, 1}}, {}),
               std::invalid_argument);
}

TEST(SimWorld, ObstructionsOfBoxesEnclosuresAndPlanes) {
  World w;
  w.Add(MakeBox(Eigen::Vector3d(0, 0, 1.5), Eigen::Vector3d(8, 6, 3), 0, true, {}));
  w.Add(MakeBox(Eigen::Vector3d(2, 0, 0.5), Eigen::Vector3d(1, 1, 1), 0, false, {}));
  w.Add(MakePlane(Eigen::Vector3d(-2, 0, 1), Eigen::Vector3d::UnitX(), Eigen::Vector2d(1, 1), {}));
  EXPECT_FALSE(FindObstruction(w, Eigen::Vector3d(0, 0, 1.5), 0.05));
  EXPECT_TRUE(FindObstruction(w, Eigen::Vector3d(2, 0, 0.5), 0.05));    // in the crate
  EXPECT_TRUE(FindObstruction(w, Eigen::Vector3d(5, 0, 1.5), 0.05));    // out of the room
  EXPECT_TRUE(FindObstruction(w, Eigen::Vector3d(-2.01, 0.2, 1), 0.05)); // on the plane
  EXPECT_FALSE(FindObstruction(w, Eigen::Vector3d(-2.01, 2, 1), 0.05));  // beside it
  EXPECT_TRUE(FindCrossing(w, Eigen::Vector3d(-2.5, 0, 1), Eigen::Vector3d(-1.5, 0, 1)));
  EXPECT_FALSE(FindCrossing(w, Eigen::Vector3d(-2.5, 2, 1), Eigen::Vector3d(-1.5, 2, 1)));
}

TEST(SimWorld, PresetsExpand) {
  for (WorldPreset preset : {WorldPreset::kRoom, WorldPreset::kCorridor,
                             WorldPreset::kStreetCanyon, WorldPreset::kField}) {
    World w;
    w.seed = 4;
    PresetOptions p;
    p.preset = preset;
    p.objects = 5;
    w.AddPreset(p);
    std::string error;
    EXPECT_TRUE(w.IsValid(&error)) << error;
    EXPECT_GE(w.primitives.size(), preset == WorldPreset::kStreetCanyon ? 10u : 6u) << ToString(preset);
    // Face seeds differ, so no two surfaces look alike.
    const auto faces = w.AllFaces();
    EXPECT_NE(faces.front().texture_seed, faces.back().texture_seed);
  }
}

std::string WorldsDir() { return std::string(RSSLAM_SOURCE_DIR) + "/experiments/worlds"; }

// The shipped worlds load and their trajectories stay clear of every surface.
TEST(SimWorldFile, ShippedWorldsLoadAndAreClear) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(WorldsDir())) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    const SimulationOptions o = LoadSimulationOptions(entry.path().string());
    ContinuousTrajectory trajectory(o.trajectory);
    EXPECT_NO_THROW(CheckCameraClearance(o, trajectory.Sample()));
    ++n;
  }
  EXPECT_GE(n, 3);
}

const char* kGoodWorld = R"(seed: 1
camera: {fx: 400, fy: 400, width: 320, height: 240, rate: 10}
stereo: {baseline: 0.1}
preset: {name: room, size: [6, 5, 3]}
trajectory: {profile: loop, radius: 1.2, speed: 0.5, duration: 5, start: [0, -1.2, 1.4]}
)";

TEST(SimWorldFile, ParsesEverySection) {
  const SimulationOptions o = ParseSimulationOptions(kGoodWorld, "good.yaml");
  EXPECT_EQ(o.sensor, SensorKind::kStereo);
  EXPECT_DOUBLE_EQ(o.baseline, 0.1);
  EXPECT_DOUBLE_EQ(o.camera.cx, 159.5);
  EXPECT_EQ(o.trajectory.profile, TrajectoryProfile::kLoop);
  EXPECT_DOUBLE_EQ(o.trajectory.rate_hz, 10);
  EXPECT_DOUBLE_EQ(o.trajectory.T_w_start.translation().y(), -1.2);
  EXPECT_FALSE(o.imu.has_value());
  EXPECT_EQ(o.world.primitives.size(), 1u);
  EXPECT_EQ(o.world.primitives[0].line, 4);
}

// Expects an InputError whose message contains every one of `parts`, and
// returns its line.
int ExpectError(const std::string& text, const std::vector<std::string>& parts) {
  try {
    ParseSimulationOptions(text, "bad.yaml");
  } catch (const InputError& e) {
    for (const std::string& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "message '" << e.what() << "' lacks '" << p << "'";
    EXPECT_EQ(e.file(), "bad.yaml");
    return e.line();
  }
  ADD_FAILURE() << "no InputError";
  return -1;
}

TEST(SimWorldFile, UnknownKeyNamesKeyLineAndValidKeys) {
  const std::string text = std::string(kGoodWorld) + "camra: {fx: 1}\n";
  EXPECT_EQ(ExpectError(text, {"unknown key 'camra'", "valid keys", "camera", "trajectory"}), 6);
  // Nested: the full path of the key.
  const std::string nested =
      "preset: {name: room}\ntrajectory:\n  profile: loop\n  speeed: 2\n";
  EXPECT_EQ(ExpectError(nested, {"'trajectory.speeed'", "speed", "radius"}), 4);
}

TEST(SimWorldFile, NegativeBaselineIsAnError) {
  const std::string text = "preset: {name: room}\nstereo:\n  baseline: -0.1\n";
  EXPECT_EQ(ExpectError(text, {"'stereo.baseline'", "positive", "-0.1"}), 3);
}

TEST(SimWorldFile, SeedsTakeTheFullUnsignedRangeAndRejectNegatives) {
  // A derived seed written back into a config is often above 2^63.
  const SimulationOptions o = ParseSimulationOptions(
      "preset: {name: room}\ntrajectory:\n  profile: loop\n  seed: 18446744073709551615\n",
      "big.yaml");
  EXPECT_EQ(o.trajectory.seed, 18446744073709551615ull);
  EXPECT_EQ(ExpectError("preset: {name: room}\ntrajectory:\n  profile: loop\n  seed: -3\n",
                        {"'trajectory.seed'", "non-negative integer seed", "-3"}),
            4);
}

TEST(SimWorldFile, EmptyWorldIsAnError) {
  ExpectError("seed: 3\ncamera: {fx: 400, fy: 400}\n", {"empty", "preset", "planes", "boxes"});
}

TEST(SimWorldFile, WrongTypeIsAnError) {
  EXPECT_EQ(ExpectError("preset: {name: room}\ncamera:\n  fx: fast\n",
                        {"'camera.fx'", "expected a number", "fast"}),
            3);
  ExpectError("preset: {name: castle}\n", {"preset.name", "castle", "street_canyon"});
}

// Camera inside a solid box / a wall: the trajectory line and the primitive's.
TEST(SimWorldFile, CameraInsideABoxIsAnError) {
  const std::string text =
      "preset: {name: room, size: [6, 5, 3]}\n"
      "boxes:\n"
      "  - {center: [0, -1.2, 1.0], size: [1, 1, 1]}\n"
      "trajectory: {profile: loop, radius: 1.2, speed: 0.5, duration: 5, start: [0, -1.2, 1.4]}\n";
  const SimulationOptions o = ParseSimulationOptions(text, "bad.yaml");
  try {
    Simulation sim(o);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 4);  // the trajectory section
    const std::string m = e.what();
    EXPECT_NE(m.find("frame 0"), std::string::npos) << m;
    EXPECT_NE(m.find("boxes[0]"), std::string::npos) << m;
    EXPECT_NE(m.find("line 3"), std::string::npos) << m;
  }
}

TEST(SimWorldFile, CameraInsideAWallIsAnError) {
  const std::string text =
      "planes:\n"
      "  - {center: [0, 0, 1], normal: [1, 0, 0], extent: [4, 2]}\n"
      "trajectory: {profile: static, duration: 1, start: [0.01, 0, 1]}\n";
  const SimulationOptions o = ParseSimulationOptions(text, "bad.yaml");
  try {
    Simulation sim(o);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("plane planes[0]"), std::string::npos) << e.what();
  }
  // Outside the room counts too.
  const std::string outside =
      "preset: {name: room, size: [6, 5, 3]}\n"
      "trajectory: {profile: static, duration: 1, start: [4, 0, 1]}\n";
  EXPECT_THROW(Simulation(ParseSimulationOptions(outside, "bad.yaml")), InputError);
}

}  // namespace
}  // namespace rsslam
