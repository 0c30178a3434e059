#include "rsslam/frontends/frontend.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <numeric>
#include <stdexcept>

#include "frontend_util.h"
#include "rsslam/core/errors.h"
#include "rsslam/core/worker_thread.h"

namespace rsslam {

using frontend_internal::SizeString;
using frontend_internal::Stopwatch;

bool FrontendOptions::IsValid(std::string* error) const {
  if (!features.IsValid(error) || !tracker.IsValid(error) || !gate.IsValid(error) ||
      !stereo.IsValid(error) || !depth.IsValid(error))
    return false;
  if (!(pixel_sigma > 0)) {
    if (error) *error = "frontend.pixel_sigma must be > 0";
    return false;
  }
  return true;
}

FrontendOptions MunozRgbdOptions() {
  FrontendOptions o;
  o.sensor = SensorKind::kRgbd;
  o.features.type = FeatureType::kShiTomasi;
  o.features.num_features = 600;
  o.tracker.filters.dispersion = true;
  o.gate.enabled = true;
  return o;
}

namespace {

std::string FrameName(const Frame& frame) { return "frame " + std::to_string(frame.index); }

class MonoFrontend : public Frontend {
 public:
  using Frontend::Frontend;

 protected:
  void CheckFrame(const Frame&) const override {}
  void Measure3d(const Frame&, const FeatureSet&, std::vector<Feature>*, FrameReport*,
                 StageTimings*) override {}
};

class StereoFrontend : public Frontend {
 public:
  StereoFrontend(const FrontendOptions& o, const DatasetCalibration& c)
      : Frontend(o, c),
        matcher_(Adjusted(o), *c.stereo),
        right_extractor_(o.parallel_right_image ? FeatureExtractor::Create(o.features) : nullptr),
        right_worker_(right_extractor_ ? std::make_unique<WorkerThread>() : nullptr) {}

 protected:
  void CheckFrame(const Frame& frame) const override {
    if (frame.right.empty())
      throw InputError(FrameName(frame), 0, "stereo frontend needs a right image, got none");
    if (frame.right.size() != frame.left.size())
      throw InputError(FrameName(frame), 0,
                       "right image is " + SizeString(frame.right) + ", expected the left's size " +
                           SizeString(frame.left));
    if (frame.right.type() != CV_8UC1)
      throw InputError(FrameName(frame), 0, "right image must be 8-bit grey");
  }

  void Measure3d(const Frame& frame, const FeatureSet& left, std::vector<Feature>* features,
                 FrameReport* report, StageTimings* timings) override {
    Stopwatch watch;
    const FeatureSet right = right_.valid() ? right_.get() : extractor_->Extract(frame.right);
    const auto matches = matcher_.Match(frame.left, left, frame.right, right, &report->stereo);
    report->stereo.triangulated = matcher_.Triangulate(matches, left, features);
    report->with_3d = report->stereo.triangulated;
    timings->Add("stereo", watch.ElapsedMs());
  }

  void Start3d(const Frame& frame) override {
    if (!right_extractor_) return;
    if (right_.valid()) right_.wait();  // a frame that threw before Measure3d
    // The image by value: cv::Mat shares the pixels and keeps them alive.
    const cv::Mat image = frame.right;
    FeatureExtractor* extractor = right_extractor_.get();
    right_ = right_worker_->Submit([extractor, image] { return extractor->Extract(image); });
  }

 private:
  static StereoMatcherOptions Adjusted(const FrontendOptions& o) {
    StereoMatcherOptions s = o.stereo;
    s.pixel_sigma_px = o.pixel_sigma;
    s.octave_scale_factor = o.features.orb_scale_factor;
    return s;
  }
  StereoMatcher matcher_;
  // Its own extractor (Extract is not shared between threads), declared
  // before the worker, whose destructor finishes a running extraction.
  std::unique_ptr<FeatureExtractor> right_extractor_;
  std::future<FeatureSet> right_;
  std::unique_ptr<WorkerThread> right_worker_;
};

class RgbdFrontend : public Frontend {
 public:
  using Frontend::Frontend;

 protected:
  void CheckFrame(const Frame& frame) const override {
    if (frame.depth.empty())
      throw InputError(FrameName(frame), 0, "RGB-D frontend needs a depth image, got none");
    if (frame.depth.size() != frame.left.size())
      throw InputError(FrameName(frame), 0,
                       "depth image is " + SizeString(frame.depth) +
                           ", expected the colour image's size " + SizeString(frame.left));
    if (frame.depth.type() != CV_32FC1)
      throw InputError(FrameName(frame), 0, "depth image must be CV_32F metres");
  }

  void Measure3d(const Frame& frame, const FeatureSet&, std::vector<Feature>* features,
                 FrameReport* report, StageTimings* timings) override {
    Stopwatch watch;
    report->depth =
        MeasureDepth(frame.depth, *calibration_.rgbd, options_.depth, options_.pixel_sigma, features);
    report->with_3d = report->depth.valid;
    timings->Add("depth", watch.ElapsedMs());
  }
};

}  // namespace

Frontend::Frontend(const FrontendOptions& options, const DatasetCalibration& calibration)
    : options_(options),
      calibration_(calibration),
      extractor_(FeatureExtractor::Create(options.features)),
      gate_(options.gate),
      tracker_(options.tracker, DescriptorKindOf(options.features.type)) {}

std::unique_ptr<Frontend> Frontend::Create(const FrontendOptions& options,
                                           const DatasetCalibration& calibration) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  if (!calibration.camera.IsValid(&error))
    throw std::invalid_argument("frontend: camera: " + error);
  switch (options.sensor) {
    case SensorKind::kMono: return std::unique_ptr<Frontend>(new MonoFrontend(options, calibration));
    case SensorKind::kStereo:
      if (!calibration.stereo)
        throw std::invalid_argument("stereo frontend needs a calibration with a stereo rig");
      return std::unique_ptr<Frontend>(new StereoFrontend(options, calibration));
    case SensorKind::kRgbd:
      if (!calibration.rgbd)
        throw std::invalid_argument("RGB-D frontend needs a calibration with an RGB-D camera");
      if (!calibration.rgbd->IsValid(&error))
        throw std::invalid_argument("frontend: RGB-D camera: " + error);
      return std::unique_ptr<Frontend>(new RgbdFrontend(options, calibration));
  }
  throw std::invalid_argument("unknown sensor");
}

FrameMeasurements Frontend::Process(const Frame& frame) {
  Stopwatch total;
  if (frame.left.empty()) throw InputError(FrameName(frame), 0, "left image is empty");
  if (frame.left.type() != CV_8UC1)
    throw InputError(FrameName(frame), 0, "left image must be 8-bit grey");
  CheckFrame(frame);

  FrameMeasurements m;
  m.frame_index = static_cast<int>(frame.index);
  m.timestamp = frame.timestamp;
  m.sensor = options_.sensor;
  m.imu = frame.imu;
  m.pixel_sigma = options_.pixel_sigma;
  if (options_.sensor == SensorKind::kStereo) m.disparity_sigma = options_.stereo.DisparitySigma();
  FrameReport report;
  report.frame_index = m.frame_index;
  ++stats_.frames;

  // With Shi-Tomasi features the gate tracks the features' own corners.
  const bool shared_corners = options_.features.type == FeatureType::kShiTomasi;
  report.gate = gate_.Check(frame.left, !shared_corners);
  m.timings.Add("gate", report.gate.ms);
  if (report.gate.skip) {
    m.skipped = report.skipped = true;
    ++stats_.skipped;
    m.timings.Add("total", total.ElapsedMs());
    last_report_ = std::move(report);
    return m;
  }

  Start3d(frame);
  FeatureSet set = extractor_->Extract(frame.left);
  if (shared_corners && options_.gate.enabled) {
    std::vector<size_t> order(set.keypoints.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return set.keypoints[a].response > set.keypoints[b].response;
    });
    std::vector<cv::Point2f> corners;
    corners.reserve(order.size());
    for (size_t i : order) corners.push_back(set.keypoints[i].pt);
    gate_.SetReferenceCorners(std::move(corners));
  }
  m.timings.Add("detect", set.detect_ms);
  m.timings.Add("describe", set.describe_ms);
  report.features = static_cast<int>(set.size());

  report.tracking = tracker_.Track(set.keypoints, set.descriptors, frame.left.size());
  m.timings.Add("match", report.tracking.match_ms);
  m.timings.Add("filter", report.tracking.filter_ms);

  const PinholeCamera& cam = calibration_.camera;
  m.features.resize(set.size());
  for (size_t i = 0; i < set.size(); ++i) {
    Feature& f = m.features[i];
    const cv::KeyPoint& kp = set.keypoints[i];
    f.track_id = report.tracking.track_ids[i];
    f.uv = Eigen::Vector2d(kp.pt.x, kp.pt.y);
    f.bearing = cam.Bearing(f.uv);
    f.descriptor_row = static_cast<int>(i);
  }
  Measure3d(frame, set, &m.features, &report, &m.timings);

  if (set.size() == 0) ++stats_.empty;
  stats_.features += static_cast<long long>(set.size());
  stats_.matched += report.tracking.matched;
  stats_.with_3d += report.with_3d;
  last_features_ = std::move(set);
  last_report_ = std::move(report);
  m.timings.Add("total", total.ElapsedMs());
  return m;
}

std::vector<Reassociation> Frontend::Reassociate(const std::vector<LostLandmark>& lost,
                                                 FrameMeasurements* measurements) {
  auto result = tracker_.Reassociate(lost);
  if (measurements) {
    for (const auto& r : result) {
      if (r.feature_index >= 0 && r.feature_index < static_cast<int>(measurements->features.size()))
        measurements->features[r.feature_index].track_id = r.track_id;
    }
  }
  for (const auto& r : result) {
    if (r.feature_index < static_cast<int>(last_report_.tracking.track_ids.size())) {
      last_report_.tracking.track_ids[r.feature_index] = r.track_id;
      last_report_.tracking.is_new[r.feature_index] = 0;
    }
  }
  return result;
}

FrontendStats Frontend::Stats() const {
  FrontendStats s = stats_;
  s.tracks = tracker_.LengthStats();
  return s;
}

}  // namespace rsslam
