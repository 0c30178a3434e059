#include "rsslam/core/ekf_slam.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <unordered_set>

#include "rsslam/core/landmark.h"

namespace rsslam {

namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// e^T S^-1 e, NaN when S is not positive definite.
template <int D>
double Mahalanobis2(const Eigen::Matrix<double, D, 1>& e, const Eigen::Matrix<double, D, D>& S) {
  const Eigen::LLT<Eigen::Matrix<double, D, D>> llt(S);
  if (llt.info() != Eigen::Success) return EkfStepSummary::kNaN;
  return e.dot(llt.solve(e));
}

}  // namespace

const char* ToString(EkfMotionModel model) {
  return model == EkfMotionModel::kImu ? "imu" : "constant_velocity";
}

EkfMotionModel EkfMotionModelFromString(const std::string& name) {
  for (EkfMotionModel m : {EkfMotionModel::kConstantVelocity, EkfMotionModel::kImu})
    if (name == ToString(m)) return m;
  throw std::invalid_argument("unknown motion model '" + name + "' (known: constant_velocity, imu)");
}

bool EkfSlamOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* msg) {
    if (error) *error = msg;
    return false;
  };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!nonneg(sigma_linear_acceleration) || !nonneg(sigma_angular_acceleration))
    return fail("sigma_linear_acceleration and sigma_angular_acceleration must be non-negative");
  if (!nonneg(accel_noise_density) || !nonneg(gyro_noise_density))
    return fail("accel_noise_density and gyro_noise_density must be non-negative");
  if (!gravity_w.allFinite()) return fail("gravity_w must be finite");
  if (!IsRotation(R_c_b, 1e-6)) return fail("R_c_b must be a rotation matrix");
  if (!nonneg(initial_sigma_position) || !nonneg(initial_sigma_orientation) ||
      !nonneg(initial_sigma_velocity) || !nonneg(initial_sigma_angular_velocity))
    return fail("initial sigmas must be non-negative");
  if (!nonneg(pixel_sigma)) return fail("pixel_sigma must be non-negative (0: the frame's)");
  if (!(search_probability > 0 && search_probability < 1))
    return fail("search_probability must be in (0, 1)");
  if (!(rescue_probability > 0 && rescue_probability < 1))
    return fail("rescue_probability must be in (0, 1)");
  if (target_visible_features < 1) return fail("target_visible_features must be at least 1");
  if (max_new_features_per_frame < 0) return fail("max_new_features_per_frame must be non-negative");
  if (init_grid_cols < 1 || init_grid_rows < 1) return fail("init_grid_cols and init_grid_rows must be at least 1");
  if (!nonneg(border_px)) return fail("border_px must be non-negative");
  if (!positive(inverse_depth_rho0) || !positive(inverse_depth_sigma))
    return fail("inverse_depth_rho0 and inverse_depth_sigma must be positive");
  if (!nonneg(linearity_threshold)) return fail("linearity_threshold must be non-negative");
  if (!positive(mature_sigma_rho_ratio)) return fail("mature_sigma_rho_ratio must be positive");
  if (!nonneg(feature_depth_sigma_ratio)) return fail("feature_depth_sigma_ratio must be non-negative");
  if (deletion_min_predicted < 1) return fail("deletion_min_predicted must be at least 1");
  if (!(deletion_min_ratio >= 0 && deletion_min_ratio <= 1))
    return fail("deletion_min_ratio must be in [0, 1]");
  return true;
}

// The 1-point hypotheses over this frame's matches (ekf_ransac.h).
class EkfSlam::Hypotheses : public EkfHypothesisGenerator {
 public:
  Hypotheses(const EkfSlamState* state, const PinholeCamera* camera, const std::vector<EkfMatch>* matches)
      : state_(*state), camera_(*camera), matches_(*matches) {}
  bool PredictAfterSingleUpdate(int i, std::vector<Eigen::Vector2d>* h) const override {
    const EkfMatch& m = matches_[i];
    if (!state_.StateAfterSingleUpdate(camera_, EkfMeasurement{m.feature, m.z, m.R}, &x_)) return false;
    h->resize(matches_.size());
    for (size_t k = 0; k < matches_.size(); ++k) {
      const FeatureProjection p = state_.Project(camera_, x_, matches_[k].feature, false);
      (*h)[k] = p.valid ? p.uv : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
    }
    return true;
  }

 private:
  const EkfSlamState& state_;
  const PinholeCamera& camera_;
  const std::vector<EkfMatch>& matches_;
  mutable Eigen::VectorXd x_;  // scratch: one generator serves one Select() call
};

EkfSlam::EkfSlam(const EkfSlamOptions& options, const PinholeCamera& camera,
                 std::shared_ptr<const EkfOutlierRejection> rejection)
    : options_(options), camera_(camera), rejection_(std::move(rejection)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("EkfSlamOptions: " + error);
  if (!camera_.IsValid(&error)) throw std::invalid_argument("EkfSlam camera: " + error);
  if (!rejection_) rejection_ = std::make_shared<OnePointRansac>();
  chi2_search_ = ChiSquareQuantile(options_.search_probability, 2);
  chi2_rescue_ = ChiSquareQuantile(options_.rescue_probability, 2);
  Initialize(SE3());
}

void EkfSlam::Initialize(const SE3& T_w_c0, const Eigen::Vector3d& v_w0, const Eigen::Vector3d& omega_c0) {
  using I = CameraIndex;
  Vector13d x;
  x << T_w_c0.translation(), RotationToQuat(T_w_c0.rotation()), v_w0, omega_c0;
  Matrix13d P = Matrix13d::Zero();
  const auto sq = [](double s) { return s * s; };
  P.block<3, 3>(I::kR, I::kR) = sq(options_.initial_sigma_position) * Eigen::Matrix3d::Identity();
  // Orientation std s (rad) about the camera axes: q covariance
  // (1/4) s^2 L(q) diag(0, 1, 1, 1) L(q)^T, since q_true = q (x) (1, dtheta / 2).
  Eigen::Matrix<double, 4, 3> E = Eigen::Matrix<double, 4, 3>::Zero();
  E.bottomRows<3>().setIdentity();
  const Eigen::Matrix<double, 4, 3> G = 0.5 * QuatLeftMatrix(x.segment<4>(I::kQ)) * E;
  P.block<4, 4>(I::kQ, I::kQ) = sq(options_.initial_sigma_orientation) * G * G.transpose();
  P.block<3, 3>(I::kV, I::kV) = sq(options_.initial_sigma_velocity) * Eigen::Matrix3d::Identity();
  P.block<3, 3>(I::kW, I::kW) = sq(options_.initial_sigma_angular_velocity) * Eigen::Matrix3d::Identity();
  state_.Reset(x, P);
  trajectory_.clear();
  previous_uv_.clear();
  last_imu_.reset();
  previous_timestamp_ = 0;
  step_ = 0;
}

void EkfSlam::Predict(const FrameMeasurements& frame, double dt, EkfStepSummary* summary) {
  Vector13d x = state_.camera();
  Matrix13d F, Q;
  const double t_prev = previous_timestamp_, t_curr = frame.timestamp;
  if (options_.motion_model == EkfMotionModel::kImu && !frame.imu.empty()) {
    summary->prediction = "imu";
    Matrix13d F_total = Matrix13d::Identity(), Q_total = Matrix13d::Zero();
    // The signal between two samples taken as linear: each interval [a, b]
    // uses its value at (a + b) / 2; before the first sample of the frame,
    // the previous frame's last one bounds the interval.
    bool has_before = last_imu_.has_value();
    ImuSample before = last_imu_.value_or(ImuSample());
    double t = t_prev;
    auto integrate = [&](const Eigen::Vector3d& gyro_b, const Eigen::Vector3d& accel_b, double delta) {
      if (!(delta > 1e-9)) return;
      Vector13d x_new;
      Matrix13d F_k, Q_k;
      PredictImuStep(x, options_.R_c_b * accel_b, options_.R_c_b * gyro_b, options_.gravity_w, delta,
                     options_.accel_noise_density / std::sqrt(delta),
                     options_.gyro_noise_density / std::sqrt(delta), &x_new, &F_k, &Q_k);
      x = x_new;
      F_total = F_k * F_total;
      Q_total = F_k * Q_total * F_k.transpose() + Q_k;
    };
    for (const ImuSample& s : frame.imu) {
      if (s.timestamp <= t) continue;
      const double b = std::min(s.timestamp, t_curr);
      Eigen::Vector3d gyro = s.gyro, accel = s.accel;
      if (has_before && s.timestamp > before.timestamp) {
        const double u =
            std::clamp((0.5 * (t + b) - before.timestamp) / (s.timestamp - before.timestamp), 0.0, 1.0);
        gyro = (1 - u) * before.gyro + u * s.gyro;
        accel = (1 - u) * before.accel + u * s.accel;
      }
      integrate(gyro, accel, b - t);
      t = b;
      before = s;
      has_before = true;
      if (t >= t_curr) break;
    }
    if (t < t_curr) integrate(frame.imu.back().gyro, frame.imu.back().accel, t_curr - t);
    last_imu_ = frame.imu.back();
    F = F_total;
    Q = Q_total;
  } else {
    summary->prediction = "constant_velocity";
    Vector13d x_new;
    PredictConstantVelocity(x, std::max(dt, 0.0), options_.sigma_linear_acceleration,
                            options_.sigma_angular_acceleration, &x_new, &F, &Q);
    x = x_new;
    if (!frame.imu.empty()) last_imu_ = frame.imu.back();
  }
  state_.PredictCamera(x, F, Q);
}

EkfStepSummary EkfSlam::Step(const FrameMeasurements& frame, const std::optional<SE3>& T_w_c_true) {
  const auto t_start = Clock::now();
  EkfStepSummary summary;
  summary.step = step_;
  summary.frame_index = frame.frame_index;
  summary.timestamp = frame.timestamp;
  summary.rejection = rejection_->name();
  summary.num_features = static_cast<int>(frame.features.size());
  const double sigma = options_.pixel_sigma > 0 ? options_.pixel_sigma
                                                : (frame.pixel_sigma > 0 ? frame.pixel_sigma : 1.0);
  const Eigen::Matrix2d R = sigma * sigma * Eigen::Matrix2d::Identity();
  std::vector<bool> in_view(state_.num_features(), false);

  if (step_ == 0) {
    summary.first_frame = true;
  } else {
    auto t0 = Clock::now();
    Predict(frame, frame.timestamp - previous_timestamp_, &summary);
    summary.predict_ms = MsSince(t0);

    // Active search by track id, gated by the innovation ellipse.
    t0 = Clock::now();
    std::unordered_map<int64_t, int> by_track;
    by_track.reserve(frame.features.size());
    for (int k = 0; k < static_cast<int>(frame.features.size()); ++k)
      by_track.emplace(frame.features[k].track_id, k);
    std::vector<EkfMatch> matches;
    for (int i = 0; i < state_.num_features(); ++i) {
      EkfFeature& f = state_.feature(i);
      const FeatureProjection p = state_.Project(camera_, i, true);
      if (!p.valid || !camera_.InImage(p.uv, options_.border_px)) continue;
      in_view[i] = true;
      ++f.num_predicted;
      ++summary.predicted_visible;
      const auto it = by_track.find(f.id);
      if (it == by_track.end()) continue;
      ++summary.matched;
      EkfMatch m;
      m.feature = i;
      m.track_id = f.id;
      m.z = frame.features[it->second].uv;
      m.h = p.uv;
      m.R = R;
      if (options_.second_order_inverse_depth) {
        const Eigen::Matrix2d extra = state_.SecondOrderNoise(p, i);
        m.R += extra;
        summary.second_order_px += 0.5 * extra.trace();
      }
      m.S = state_.InnovationCovariance(p, i, m.R);
      const Eigen::Vector2d nu = m.z - m.h;
      if (!(Mahalanobis2<2>(nu, m.S) < chi2_search_)) continue;
      const auto prev = previous_uv_.find(f.id);
      if (prev != previous_uv_.end()) {
        m.has_previous = true;
        m.z_previous = prev->second;
      }
      matches.push_back(m);
    }
    summary.compatible = static_cast<int>(matches.size());
    for (const EkfMatch& m : matches) summary.compatible_tracks.push_back(m.track_id);
    if (summary.matched > 0) summary.second_order_px = std::sqrt(summary.second_order_px / summary.matched);
    summary.search_ms = MsSince(t0);

    // Outlier rejection: the low-innovation inliers.
    t0 = Clock::now();
    const Hypotheses generator(&state_, &camera_, &matches);
    EkfRejectionInput input;
    input.matches = &matches;
    input.generator = &generator;
    input.camera = &camera_;
    input.pixel_sigma = sigma;
    input.seed = options_.seed;
    input.step = step_;
    const EkfRejectionResult rejection = rejection_->Select(input);
    summary.ransac_ms = MsSince(t0);
    summary.hypotheses = rejection.hypotheses;
    summary.models = rejection.models;
    summary.rejection_success = rejection.success;
    summary.degeneracy = rejection.degeneracy;

    t0 = Clock::now();
    std::vector<bool> used(matches.size(), false);
    std::vector<EkfMeasurement> batch;
    for (int k : rejection.inliers) batch.push_back({matches[k].feature, matches[k].z, matches[k].R});
    if (!batch.empty()) {
      if (ApplyUpdate(batch)) {
        for (int k : rejection.inliers) used[k] = true;
        summary.low_innovation_inliers = static_cast<int>(batch.size());
      } else {
        summary.update_failed = true;
      }
    }
    summary.update_ms = MsSince(t0);

    // Rescue of the high-innovation inliers on the updated state.
    t0 = Clock::now();
    if (options_.rescue) {
      batch.clear();
      std::vector<int> rescued;
      for (size_t k = 0; k < matches.size(); ++k) {
        if (used[k]) continue;
        const FeatureProjection p = state_.Project(camera_, matches[k].feature, true);
        if (!p.valid) continue;
        Eigen::Matrix2d R_k = R;
        if (options_.second_order_inverse_depth) R_k += state_.SecondOrderNoise(p, matches[k].feature);
        const Eigen::Matrix2d S = state_.InnovationCovariance(p, matches[k].feature, R_k);
        const Eigen::Vector2d nu = matches[k].z - p.uv;
        if (Mahalanobis2<2>(nu, S) < chi2_rescue_) {
          batch.push_back({matches[k].feature, matches[k].z, R_k});
          rescued.push_back(static_cast<int>(k));
        }
      }
      if (!batch.empty()) {
        if (ApplyUpdate(batch)) {
          for (int k : rescued) used[k] = true;
          summary.rescued = static_cast<int>(batch.size());
        } else {
          summary.update_failed = true;
        }
      }
    }
    summary.rescue_ms = MsSince(t0);
    for (size_t k = 0; k < matches.size(); ++k) {
      if (!used[k]) continue;
      ++state_.feature(matches[k].feature).num_measured;
      summary.used_tracks.push_back(matches[k].track_id);
    }
    summary.rejected = summary.compatible - summary.low_innovation_inliers - summary.rescued;
    if (summary.compatible > 0)
      summary.inlier_ratio = double(summary.low_innovation_inliers + summary.rescued) / summary.compatible;
  }

  const auto t_map = Clock::now();
  ManageMap(frame, in_view, sigma, &summary);
  summary.map_ms = MsSince(t_map);

  previous_uv_.clear();
  for (const Feature& f : frame.features) previous_uv_.emplace(f.track_id, f.uv);
  previous_timestamp_ = frame.timestamp;
  if (step_ == 0 && !frame.imu.empty()) last_imu_ = frame.imu.back();

  summary.T_w_c = state_.pose();
  summary.v_w = state_.velocity();
  summary.state_size = state_.size();
  summary.features_in_state = state_.num_features();
  for (const EkfFeature& f : state_.features())
    (f.inverse_depth() ? summary.inverse_depth_features : summary.xyz_features)++;
  if (T_w_c_true) {
    summary.has_ground_truth = true;
    Vector6d e;
    e.head<3>() = T_w_c_true->translation() - summary.T_w_c.translation();
    e.tail<3>() = LogSO3(summary.T_w_c.rotation().transpose() * T_w_c_true->rotation());
    const Matrix6d S = state_.PoseErrorCovariance();
    summary.position_error = e.head<3>().norm();
    summary.orientation_error = e.tail<3>().norm();
    summary.nees = Mahalanobis2<6>(e, S);
    summary.nees_position = Mahalanobis2<3>(Eigen::Vector3d(e.head<3>()), Eigen::Matrix3d(S.topLeftCorner<3, 3>()));
    summary.nees_orientation =
        Mahalanobis2<3>(Eigen::Vector3d(e.tail<3>()), Eigen::Matrix3d(S.bottomRightCorner<3, 3>()));
  }
  trajectory_.push_back({frame.timestamp, summary.T_w_c});
  ++step_;
  summary.total_ms = MsSince(t_start);
  return summary;
}

bool EkfSlam::ApplyUpdate(const std::vector<EkfMeasurement>& batch) {
  std::vector<EkfMeasurement> mature, immature;
  for (const EkfMeasurement& m : batch) {
    const EkfFeature& f = state_.features()[m.feature];
    bool is_mature = true;
    if (options_.consider_immature_features && f.inverse_depth()) {
      const double rho = state_.x()[f.offset + 5];
      const double sigma = std::sqrt(state_.P()(f.offset + 5, f.offset + 5));
      is_mature = rho > 0 && sigma < options_.mature_sigma_rho_ratio * rho;
    }
    (is_mature ? mature : immature).push_back(m);
  }
  // Sequential: the full update, then the consider update on its result.
  if (!state_.Update(camera_, mature)) return false;
  state_.NormalizeQuaternion();
  if (!state_.ConsiderUpdate(camera_, immature)) return false;
  state_.NormalizeQuaternion();
  return true;
}

void EkfSlam::ManageMap(const FrameMeasurements& frame, const std::vector<bool>& in_view,
                        double sigma, EkfStepSummary* summary) {
  // Deletion and conversion, one relayout of the state.
  const int n = state_.num_features();
  std::vector<bool> remove(n, false), to_xyz(n, false);
  std::unordered_set<int64_t> deleted;
  const Eigen::Vector3d r = state_.position();
  for (int i = 0; i < n; ++i) {
    const EkfFeature& f = state_.features()[i];
    const bool seen_before = i < static_cast<int>(in_view.size());
    if (seen_before && options_.delete_out_of_view && !in_view[i]) {
      remove[i] = true;
    } else if (f.num_predicted >= options_.deletion_min_predicted &&
               f.num_measured < options_.deletion_min_ratio * f.num_predicted) {
      remove[i] = true;
    } else if (f.inverse_depth()) {
      Landmark l;  // the (theta, phi, rho) part, for landmark.h's LinearityIndex
      l.kind = LandmarkKind::kInverseDepth;
      l.x = state_.x().segment<3>(f.offset + 3);
      l.anchor_w = state_.x().segment<3>(f.offset);
      l.P(2, 2) = state_.P()(f.offset + 5, f.offset + 5);
      to_xyz[i] = LinearityIndex(l, r) < options_.linearity_threshold;
    }
    if (remove[i]) {
      deleted.insert(f.id);
      ++summary->deleted_features;
    } else if (to_xyz[i]) {
      ++summary->converted_features;
    }
  }
  if (summary->deleted_features > 0 || summary->converted_features > 0) state_.Restructure(remove, to_xyz);

  // Features in view now, per cell of the initialisation grid.
  const int cols = options_.init_grid_cols, rows = options_.init_grid_rows;
  auto cell_of = [&](const Eigen::Vector2d& uv) {
    const int cx = std::clamp(static_cast<int>(uv.x() * cols / camera_.width), 0, cols - 1);
    const int cy = std::clamp(static_cast<int>(uv.y() * rows / camera_.height), 0, rows - 1);
    return cy * cols + cx;
  };
  std::vector<int> occupancy(cols * rows, 0);
  std::unordered_set<int64_t> in_state;
  int visible = 0;
  for (int i = 0; i < state_.num_features(); ++i) {
    in_state.insert(state_.features()[i].id);
    const FeatureProjection p = state_.Project(camera_, i, false);
    if (!p.valid || !camera_.InImage(p.uv, options_.border_px)) continue;
    ++visible;
    ++occupancy[cell_of(p.uv)];
  }
  int need = options_.target_visible_features - visible;
  if (options_.max_new_features_per_frame > 0) need = std::min(need, options_.max_new_features_per_frame);
  if (need <= 0) return;
  // Candidates: tracks not in the state (nor deleted this frame), in view,
  // grouped by cell in frame order.
  std::vector<std::vector<int>> candidates(cols * rows);
  std::unordered_set<int64_t> taken;
  for (int k = 0; k < static_cast<int>(frame.features.size()); ++k) {
    const Feature& f = frame.features[k];
    if (in_state.count(f.track_id) || deleted.count(f.track_id) || taken.count(f.track_id)) continue;
    if (!camera_.InImage(f.uv, options_.border_px)) continue;
    taken.insert(f.track_id);
    candidates[cell_of(f.uv)].push_back(k);
  }
  // Greedy: the next feature always goes to the emptiest cell with a candidate.
  std::vector<size_t> next(cols * rows, 0);
  std::vector<EkfNewFeature> added;
  while (static_cast<int>(added.size()) < need) {
    int best = -1;
    for (int c = 0; c < cols * rows; ++c) {
      if (next[c] >= candidates[c].size()) continue;
      if (best < 0 || occupancy[c] < occupancy[best]) best = c;
    }
    if (best < 0) break;
    const Feature& f = frame.features[candidates[best][next[best]++]];
    EkfNewFeature n{f.track_id, f.uv};
    if (options_.feature_depth_sigma_ratio > 0 && f.HasDepth() && f.depth > 0) {
      const Eigen::Vector3d h((f.uv.x() - camera_.cx) / camera_.fx, (f.uv.y() - camera_.cy) / camera_.fy, 1.0);
      n.rho0 = 1.0 / (f.depth * h.norm());
      n.sigma_rho = options_.feature_depth_sigma_ratio * n.rho0;
    }
    added.push_back(n);
    ++occupancy[best];
  }
  state_.AddInverseDepthFeatures(camera_, added, sigma, options_.inverse_depth_rho0,
                                 options_.inverse_depth_sigma, step_);
  summary->new_features = static_cast<int>(added.size());
}

}  // namespace rsslam
