// Simulator rendering (issue 3, item 4; "What it must show"): byte-identical
// images for the same world and seed, depth equal to the analytic ray-plane
// intersection with correct occlusion, texture where the ground-truth
// projection says it is, and ORB matches between two rendered views obeying
// the ground-truth epipolar geometry to sub-pixel accuracy.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "rsslam/frontends/sim/renderer.h"
#include "rsslam/frontends/sim/simulation.h"

namespace rsslam {
namespace {

const PinholeCamera kCamera{450, 450, 319.5, 239.5, 640, 480};

World RoomWorld() {
  World w;
  w.seed = 17;
  PresetOptions room;
  room.preset = WorldPreset::kRoom;
  room.size = Eigen::Vector3d(6, 5, 3);
  room.objects = 8;
  w.AddPreset(room);
  return w;
}

// Camera at p_w looking along yaw (about z) and pitch (down, rad).
SE3 LookPose(const Eigen::Vector3d& p_w, double yaw, double pitch = 0) {
  // Camera axes in a z-up world: z forward, x right, y down.
  const Eigen::Vector3d fwd(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                            -std::sin(pitch));
  const Eigen::Vector3d right = fwd.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = fwd.cross(right);
  Eigen::Matrix3d R;
  R << right, down, fwd;
  return SE3(R, p_w);
}

class SimRender : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { renderer_ = std::make_unique<Renderer>(RoomWorld()); }
  static void TearDownTestSuite() { renderer_.reset(); }
  static std::unique_ptr<Renderer> renderer_;
};
std::unique_ptr<Renderer> SimRender::renderer_;

// Independent ray casting: the nearest face hit by the ray of pixel uv.
double CastRay(const std::vector<Face>& faces, const SE3& T_w_c, const Eigen::Vector2d& uv,
               int* face, double* edge_distance) {
  const Eigen::Vector3d d_c((uv.x() - kCamera.cx) / kCamera.fx, (uv.y() - kCamera.cy) / kCamera.fy, 1);
  const Eigen::Vector3d C = T_w_c.translation(), d = T_w_c.rotation() * d_c;
  double best = 0;
  *face = -1;
  for (size_t i = 0; i < faces.size(); ++i) {
    const Eigen::Vector3d n = faces[i].normal_w();
    const double denom = n.dot(d);
    if (std::abs(denom) < 1e-12) continue;
    const double lambda = n.dot(faces[i].origin_w - C) / denom;  // z = lambda (d_c.z = 1)
    if (lambda <= 0.01) continue;
    const Eigen::Vector3d q = C + lambda * d - faces[i].origin_w;
    const double s = q.dot(faces[i].axis_s_w), t = q.dot(faces[i].axis_t_w);
    const double margin = std::min({s, faces[i].extent_s - s, t, faces[i].extent_t - t});
    if (margin < -1e-9) continue;
    if (*face < 0 || lambda < best) {
      best = lambda;
      *face = static_cast<int>(i);
      *edge_distance = margin;
    }
  }
  return best;
}

TEST_F(SimRender, DepthIsTheAnalyticRayPlaneIntersection) {
  const std::vector<Face>& faces = renderer_->faces();
  int checked = 0, occluded = 0;
  for (const SE3& T_w_c : {LookPose({0.5, -1, 1.4}, 0.3), LookPose({-1, 1, 1.0}, -2.0, 0.4),
                           LookPose({0, 0, 2.5}, 1.2, 1.2)}) {
    RenderedView view;
    renderer_->Render(kCamera, T_w_c, &view, true, true);
    double max_rel = 0;
    for (int v = 0; v < kCamera.height; v += 3) {
      for (int u = 0; u < kCamera.width; u += 3) {
        int face = -1;
        double edge = 0;
        const double z = CastRay(faces, T_w_c, Eigen::Vector2d(u, v), &face, &edge);
        ASSERT_GE(face, 0);  // inside a closed room every ray hits
        if (edge < 1e-3) continue;  // a pixel centre on an edge may go either way
        EXPECT_EQ(view.face_id.at<int32_t>(v, u), face) << "pixel " << u << "," << v;
        max_rel = std::max(max_rel, std::abs(view.depth.at<float>(v, u) - z) / z);
        occluded += faces[face].primitive != 0;  // a crate in front of a wall
        ++checked;
      }
    }
    EXPECT_LT(max_rel, 1e-6);  // float rounding of the exact value
  }
  EXPECT_GT(checked, 50000);
  EXPECT_GT(occluded, 100);  // the views do see crates, so ordering was tested
}

TEST_F(SimRender, SameInputsGiveIdenticalBytes) {
  const SE3 T = LookPose({0.3, 0.2, 1.5}, 0.7, 0.2);
  RenderedView a, b, c;
  renderer_->Render(kCamera, T, &a);
  renderer_->Render(kCamera, LookPose({0, 0, 1}, 2.0), &c);  // reuse of buffers in between
  renderer_->Render(kCamera, T, &c);
  const Renderer other(RoomWorld());  // rebuilt atlases
  RenderOptions serial;
  serial.parallel = false;
  const Renderer one_thread(RoomWorld(), serial);
  one_thread.Render(kCamera, T, &b);
  for (const RenderedView* x : {&b, &c}) {
    EXPECT_EQ(cv::norm(a.gray, x->gray, cv::NORM_INF), 0.0);
    EXPECT_EQ(std::memcmp(a.depth.data, x->depth.data, a.depth.total() * 4), 0);
  }
  other.Render(kCamera, T, &b);
  EXPECT_EQ(cv::norm(a.gray, b.gray, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a.gray, cv::NORM_L1) / a.gray.total(), 20);  // not blank
}

TEST(SimSimulation, SameWorldFileGivesIdenticalFramesAndPoses) {
  const char* text = R"(seed: 4
camera: {fx: 400, fy: 400, width: 320, height: 240, rate: 10}
stereo: {baseline: 0.1}
image_noise: {sigma: 2, blur: 0.7, exposure_change: 0.1}
preset: {name: room, size: [6, 5, 3], objects: 4}
trajectory: {profile: loop, radius: 1.2, speed: 0.5, duration: 3, start: [0, -1.2, 1.4]}
imu: {rate: 100}
)";
  const Simulation a(ParseSimulationOptions(text, "a.yaml"));
  const Simulation b(ParseSimulationOptions(text, "b.yaml"));
  ASSERT_EQ(a.size(), b.size());
  const SimFrame b5 = b.Render(5);  // order of calls does not matter
  for (size_t i : {0, 5}) {
    const SimFrame fa = a.Render(i), fb = i == 5 ? b5 : b.Render(i);
    EXPECT_EQ(fa.T_w_c.Matrix(), fb.T_w_c.Matrix());
    EXPECT_EQ(cv::norm(fa.left, fb.left, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(fa.right, fb.right, cv::NORM_INF), 0.0);
    ASSERT_EQ(fa.imu.size(), fb.imu.size());
    for (size_t k = 0; k < fa.imu.size(); ++k) EXPECT_EQ(fa.imu[k].accel, fb.imu[k].accel);
  }
  // The noise is there: a noise-free render differs.
  SimulationOptions clean = ParseSimulationOptions(text, "c.yaml");
  clean.image_noise = {};
  const Simulation c(clean);
  EXPECT_GT(cv::norm(a.Render(5).left, c.Render(5).left, cv::NORM_L1) / (320 * 240), 1.0);
}

// A surface point X shows its own texture at Project(T_c_w X): sample the
// rendered image at the projection of random face points and compare with
// the texture there; shifting the projection by 2 px must break the match.
TEST_F(SimRender, TextureLandsWhereTheProjectionSays) {
  const SE3 T_w_c = LookPose({-1.5, 0, 1.5}, 0.0);  // facing the +x wall from 1.5 m
  RenderedView view;
  renderer_->Render(kCamera, T_w_c, &view, true, true);
  cv::Mat gray_f;
  view.gray.convertTo(gray_f, CV_32F);
  const std::vector<Face>& faces = renderer_->faces();
  const SE3 T_c_w = T_w_c.Inverse();
  cv::RNG rng(1);
  double err = 0, err_shift = 0;
  int n = 0;
  for (size_t f = 0; f < faces.size() && n < 2000; ++f) {
    const TextureAtlas& atlas = renderer_->atlas(f);
    for (int k = 0; k < 4000 && n < 2000; ++k) {
      const double s = rng.uniform(0.0, faces[f].extent_s), t = rng.uniform(0.0, faces[f].extent_t);
      const Eigen::Vector3d p_c = T_c_w * faces[f].Point(s, t);
      if (p_c.z() < 0.5) continue;
      const Eigen::Vector2d uv = kCamera.Project(p_c);
      if (!kCamera.InImage(uv, 5)) continue;
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      // Visible and seen at about one texel a pixel or larger (level 0).
      if (view.face_id.at<int32_t>(v, u) != static_cast<int>(f)) continue;
      if (std::abs(view.depth.at<float>(v, u) - p_c.z()) > 1e-3) continue;
      if (p_c.z() / kCamera.fx > atlas.texel_size) continue;  // minified: a coarser level
      const float expected = atlas.Sample(0, s / atlas.texel_size - 0.5, t / atlas.texel_size - 0.5);
      auto sample = [&gray_f](double x, double y) {
        cv::Mat patch;
        cv::getRectSubPix(gray_f, cv::Size(1, 1), cv::Point2f(x, y), patch);
        return patch.at<float>(0, 0);
      };
      err += std::abs(sample(uv.x(), uv.y()) - expected);
      err_shift += std::abs(sample(uv.x() + 2, uv.y()) - expected);
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  err /= n;
  err_shift /= n;
  EXPECT_LT(err, 4.0) << "mean |grey difference| at the projection";
  EXPECT_GT(err_shift, 3 * err) << "2 px off should be clearly worse";
}

// Median Sampson distance of ORB matches between two rendered views under the
// ground-truth essential matrix E = [t]x R (Hartley & Zisserman eq. 9.12,
// Sampson eq. 11.9), F = K^-T E K^-1, for the relative pose T_c2_c1.
double MedianSampson(const cv::Mat& im1, const cv::Mat& im2, const SE3& T_c2_c1, int* matches) {
  auto orb = cv::ORB::create(3000);
  std::vector<cv::KeyPoint> k1, k2;
  cv::Mat d1, d2;
  orb->detectAndCompute(im1, cv::noArray(), k1, d1);
  orb->detectAndCompute(im2, cv::noArray(), k2, d2);
  cv::BFMatcher matcher(cv::NORM_HAMMING, true);
  std::vector<cv::DMatch> m;
  matcher.match(d1, d2, m);
  *matches = static_cast<int>(m.size());
  const Eigen::Matrix3d K = kCamera.K();
  const Eigen::Matrix3d E = Hat(T_c2_c1.translation()) * T_c2_c1.rotation();
  const Eigen::Matrix3d F = K.inverse().transpose() * E * K.inverse();
  std::vector<double> err;
  for (const cv::DMatch& dm : m) {
    const Eigen::Vector3d x1(k1[dm.queryIdx].pt.x, k1[dm.queryIdx].pt.y, 1);
    const Eigen::Vector3d x2(k2[dm.trainIdx].pt.x, k2[dm.trainIdx].pt.y, 1);
    const Eigen::Vector3d Fx1 = F * x1, Ftx2 = F.transpose() * x2;
    const double r = x2.dot(Fx1);
    err.push_back(std::abs(r) / std::sqrt(Fx1.head<2>().squaredNorm() + Ftx2.head<2>().squaredNorm()));
  }
  if (err.empty()) return 1e9;
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  return err[err.size() / 2];
}

TEST_F(SimRender, OrbMatchesObeyTheGroundTruthEpipolarGeometry) {
  const SE3 T_w_c1 = LookPose({-0.5, -0.8, 1.4}, 0.4, 0.15);
  const SE3 T_w_c2 = LookPose({-0.2, -0.6, 1.5}, 0.3, 0.1);
  RenderedView v1, v2;
  renderer_->Render(kCamera, T_w_c1, &v1, false);
  renderer_->Render(kCamera, T_w_c2, &v2, false);
  const SE3 T_c2_c1 = T_w_c2.Inverse() * T_w_c1;
  int matches = 0;
  const double median = MedianSampson(v1.gray, v2.gray, T_c2_c1, &matches);
  EXPECT_GT(matches, 300);
  EXPECT_LT(median, 0.5) << "px";
  // A pose wrong by 2 degrees of yaw must fail the same check.
  const SE3 wrong = SE3(ExpSO3(Eigen::Vector3d(0, 0.035, 0)), Eigen::Vector3d::Zero()) * T_c2_c1;
  EXPECT_GT(MedianSampson(v1.gray, v2.gray, wrong, &matches), 2.0);
}

// The stereo pair: each left pixel with depth z shows up fx b / z to the left
// in the right image (rectified rig, camera.h StereoRig).
TEST_F(SimRender, StereoPairIsRectified) {
  const double b = 0.12;
  const SE3 T_w_l = LookPose({0, -1, 1.4}, 0.5, 0.1);
  const SE3 T_w_r = T_w_l * SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(b, 0, 0));
  RenderedView left, right;
  renderer_->Render(kCamera, T_w_l, &left, true, true);
  renderer_->Render(kCamera, T_w_r, &right, true, true);
  int n = 0, same = 0, depth_checked = 0;
  for (int v = 10; v < kCamera.height - 10; v += 7) {
    for (int u = 60; u < kCamera.width - 10; u += 7) {
      const float z = left.depth.at<float>(v, u);
      const int face = left.face_id.at<int32_t>(v, u);
      const double ur = u - kCamera.fx * b / z;
      const int u0 = static_cast<int>(std::floor(ur));
      if (u0 < 0 || u0 + 1 >= kCamera.width) continue;
      if (right.face_id.at<int32_t>(v, u0) != face || right.face_id.at<int32_t>(v, u0 + 1) != face)
        continue;  // occluded in the right view, or at an edge
      // On a plane 1/z is affine in the pixel, so interpolating it is exact.
      const double a = ur - u0;
      const double inv_z = (1 - a) / right.depth.at<float>(v, u0) + a / right.depth.at<float>(v, u0 + 1);
      EXPECT_NEAR(1.0 / inv_z, z, 1e-5 * z);
      ++depth_checked;
      const int ui = static_cast<int>(std::lround(ur));
      if (std::abs(ur - ui) > 0.05) continue;  // grey: only near-integer disparities
      ++n;
      same += std::abs(left.gray.at<uint8_t>(v, u) - right.gray.at<uint8_t>(v, ui)) <= 3;
    }
  }
  EXPECT_GT(depth_checked, 1000);
  ASSERT_GT(n, 100);
  EXPECT_GT(same, 0.95 * n);
}

}  // namespace
}  // namespace rsslam
