#include "rsslam/frontends/sim/trajectory_profiles.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "rsslam/frontends/sim/sim_random.h"

namespace rsslam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kG = 9.81;

struct ProfileName {
  TrajectoryProfile profile;
  const char* name;
};
constexpr ProfileName kProfileNames[] = {
    {TrajectoryProfile::kSmooth, "smooth"},        {TrajectoryProfile::kErratic, "erratic"},
    {TrajectoryProfile::kStatic, "static"},        {TrajectoryProfile::kPureRotation, "pure_rotation"},
    {TrajectoryProfile::kLoop, "loop"},            {TrajectoryProfile::kUav, "uav"},
};

Eigen::Matrix3d Rx(double a) { return ExpSO3(a * Eigen::Vector3d::UnitX()); }
Eigen::Matrix3d Ry(double a) { return ExpSO3(a * Eigen::Vector3d::UnitY()); }
Eigen::Matrix3d Rz(double a) { return ExpSO3(a * Eigen::Vector3d::UnitZ()); }

// Camera axes in the vehicle body (x forward, y left, z up): camera z = body
// x, camera x = -body y, camera y = -body z.
Eigen::Matrix3d RBodyCamera(double tilt_deg) {
  Eigen::Matrix3d R_b_c;
  R_b_c << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return Ry(tilt_deg * kDeg) * R_b_c;  // positive pitch about body y: nose down
}

// One control pose in the start frame, as the vehicle's position and
// yaw/pitch/roll (R_s_b = Rz(yaw) Ry(pitch) Rx(roll)).
struct Knot {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double yaw = 0, pitch = 0, roll = 0;
};

// Cumulative cubic B-spline basis (Kim et al. 1995, uniform knots) and its
// first and second derivatives with respect to u in [0, 1].
struct Basis {
  double b[4], db[4], ddb[4];
  explicit Basis(double u) {
    const double u2 = u * u, u3 = u2 * u;
    b[0] = 1;
    b[1] = (5 + 3 * u - 3 * u2 + u3) / 6;
    b[2] = (1 + 3 * u + 3 * u2 - 2 * u3) / 6;
    b[3] = u3 / 6;
    db[0] = 0;
    db[1] = (3 - 6 * u + 3 * u2) / 6;
    db[2] = (3 + 6 * u - 6 * u2) / 6;
    db[3] = 3 * u2 / 6;
    ddb[0] = 0;
    ddb[1] = (-6 + 6 * u) / 6;
    ddb[2] = (6 - 12 * u) / 6;
    ddb[3] = u;
  }
};

// Smooth: constant speed, yaw rate a sum of three slow random sinusoids.
std::vector<Knot> SmoothKnots(const TrajectoryOptions& o, int n, double dt, SimRandom& rng) {
  double f[3], phase[3], amp[3], amp_sum = 0;
  for (int m = 0; m < 3; ++m) {
    f[m] = rng.Uniform(0.02, 0.1);
    phase[m] = rng.Uniform(0, 2 * kPi);
    amp[m] = rng.Uniform(0.5, 1.0);
    amp_sum += amp[m];
  }
  auto yaw_rate = [&](double t) {
    double w = 0;
    for (int m = 0; m < 3; ++m) w += amp[m] * std::sin(2 * kPi * f[m] * t + phase[m]);
    return o.max_turn_rate * w / amp_sum;
  };
  std::vector<Knot> knots(n);
  for (int k = 1; k < n; ++k) {
    const double t = (k - 1) * dt;
    knots[k].yaw = knots[k - 1].yaw + yaw_rate(t - 0.5 * dt) * dt;
    // Midpoint heading: the spline's tangent at knot k then matches yaw_k.
    const double h = 0.5 * (knots[k - 1].yaw + knots[k].yaw);
    knots[k].p = knots[k - 1].p + o.speed * dt * Eigen::Vector3d(std::cos(h), std::sin(h), 0);
  }
  return knots;
}

// Erratic: a sequence of events (cruise, stop, sudden acceleration, sharp
// turn) whose commands change in a step; the cubic spline turns each step
// into a change over two knot intervals. Camera shake: steps in pitch/roll.
std::vector<Knot> ErraticKnots(const TrajectoryOptions& o, int n, double dt, SimRandom& rng) {
  std::vector<Knot> knots(n);
  double v = o.speed, w = 0, pitch = 0, roll = 0;
  double event_end = 1.0;  // the first second is a plain cruise
  for (int k = 1; k < n; ++k) {
    const double t = (k - 1) * dt;
    if (t >= event_end) {
      const int kind = static_cast<int>(rng.UniformInt(0, 3));
      double length = rng.Uniform(0.5, 2.5);
      w = rng.Uniform(-0.2, 0.2);
      if (kind == 0) {  // cruise at a new speed
        v = std::max(0.0, o.speed * (1 + o.jerk * rng.Uniform(-0.5, 0.5)));
      } else if (kind == 1) {  // sudden stop
        v = o.speed * std::max(0.0, 1 - o.jerk);
        w = 0;
      } else if (kind == 2) {  // sudden acceleration
        v = o.speed * (1 + o.jerk * rng.Uniform(0.5, 1.0));
      } else {  // sharp turn of up to jerk * 60 deg within 0.4 s
        length = 0.4;
        const double angle = o.jerk * rng.Uniform(30, 60) * kDeg * (rng.Bernoulli(0.5) ? 1 : -1);
        w = angle / length;
        v = o.speed;
      }
      pitch = o.jerk * rng.Uniform(-5, 5) * kDeg;
      roll = o.jerk * rng.Uniform(-5, 5) * kDeg;
      event_end = t + length;
    }
    knots[k].yaw = knots[k - 1].yaw + w * dt;
    knots[k].pitch = pitch;
    knots[k].roll = roll;
    const double h = 0.5 * (knots[k - 1].yaw + knots[k].yaw);
    knots[k].p = knots[k - 1].p + v * dt * Eigen::Vector3d(std::cos(h), std::sin(h), 0);
  }
  return knots;
}

// Pure rotation: pan and tilt as sinusoids with the given peak rate, at most
// 60 deg of pan and 30 deg of tilt.
std::vector<Knot> PureRotationKnots(const TrajectoryOptions& o, int n, double dt, SimRandom& rng) {
  const double pan_max = 60 * kDeg, tilt_max = 30 * kDeg;
  double f_pan = rng.Uniform(0.05, 0.15);
  if (o.angular_rate / (2 * kPi * f_pan) > pan_max) f_pan = o.angular_rate / (2 * kPi * pan_max);
  const double a_pan = o.angular_rate / (2 * kPi * f_pan);
  double f_tilt = rng.Uniform(0.05, 0.15);
  const double tilt_rate = 0.5 * o.angular_rate;
  if (tilt_rate / (2 * kPi * f_tilt) > tilt_max) f_tilt = tilt_rate / (2 * kPi * tilt_max);
  const double a_tilt = tilt_rate / (2 * kPi * f_tilt);
  const double phase = rng.Uniform(0, 2 * kPi);
  std::vector<Knot> knots(n);
  for (int k = 0; k < n; ++k) {
    const double t = (k - 1) * dt;
    knots[k].yaw = a_pan * std::sin(2 * kPi * f_pan * t);
    knots[k].pitch = a_tilt * (std::sin(2 * kPi * f_tilt * t + phase) - std::sin(phase));
  }
  return knots;
}

std::vector<Knot> StaticKnots(const TrajectoryOptions& o, int n, SimRandom& rng) {
  std::vector<Knot> knots(n);
  if (o.static_jitter > 0) {
    for (Knot& k : knots) {
      k.p = o.static_jitter * rng.Normal3();
      k.yaw = o.static_jitter * rng.Normal();
      k.pitch = o.static_jitter * rng.Normal();
      k.roll = o.static_jitter * rng.Normal();
    }
  }
  return knots;
}

// UAV: commands (forward speed, climb rate, yaw rate) change per segment and
// are low-passed (time constant 0.7 s) into smooth flight; the attitude
// follows the dynamics of a multirotor: nose down to accelerate,
// pitch = atan(a_forward / g), and banked turns, roll = -atan(v * yaw_rate / g).
std::vector<Knot> UavKnots(const TrajectoryOptions& o, int n, double dt, SimRandom& rng) {
  std::vector<Knot> knots(n);
  double v = 0, vz = 0, w = 0;                 // filtered commands
  double v_cmd = 0, vz_cmd = 0, w_cmd = 0;     // targets
  const double alpha = 1 - std::exp(-dt / 0.7);
  double segment_end = 1.5;  // starts hovering
  knots[0].p = Eigen::Vector3d(0, 0, o.altitude);
  for (int k = 1; k < n; ++k) {
    const double t = (k - 1) * dt;
    const double z = knots[k - 1].p.z();
    if (t >= segment_end) {
      const int kind = static_cast<int>(rng.UniformInt(0, 3));
      v_cmd = o.speed;
      vz_cmd = 0;
      w_cmd = 0;
      if (kind == 0) {  // hover with a slow yaw
        v_cmd = 0;
        w_cmd = rng.Uniform(-0.2, 0.2);
      } else if (kind == 1) {  // cruise, slight climb or descent
        vz_cmd = rng.Uniform(-0.2, 0.2) * o.speed;
      } else if (kind == 2) {  // banked turn
        w_cmd = rng.Uniform(0.5, 1.0) * o.max_turn_rate * (rng.Bernoulli(0.5) ? 1 : -1);
      } else {  // climb or descend while moving slowly
        v_cmd = 0.5 * o.speed;
        vz_cmd = (rng.Bernoulli(0.5) ? 0.3 : -0.3) * std::max(o.speed, 0.5);
      }
      segment_end = t + rng.Uniform(2.0, 5.0);
    }
    // Keep the altitude within [0.5, 1.5] x the start altitude.
    if (z < 0.5 * o.altitude && vz_cmd < 0) vz_cmd = -vz_cmd;
    if (z > 1.5 * o.altitude && vz_cmd > 0) vz_cmd = -vz_cmd;
    const double v_prev = v;
    v += alpha * (v_cmd - v);
    vz += alpha * (vz_cmd - vz);
    w += alpha * (w_cmd - w);
    knots[k].yaw = knots[k - 1].yaw + w * dt;
    knots[k].pitch = std::atan((v - v_prev) / dt / kG);
    knots[k].roll = -std::atan(v * w / kG);
    const double h = 0.5 * (knots[k - 1].yaw + knots[k].yaw);
    knots[k].p = knots[k - 1].p + dt * Eigen::Vector3d(v * std::cos(h), v * std::sin(h), vz);
  }
  return knots;
}

// The closed circuit of the loop profile: r(theta) = radius (1 + small
// periodic harmonics), travelled counter-clockwise.
struct Circuit {
  double radius, a2, p2, a3, p3;
  Eigen::Vector3d At(double th) const {
    const double r = radius * (1 + a2 * std::sin(2 * th + p2) + a3 * std::sin(3 * th + p3));
    return {r * std::cos(th), r * std::sin(th), 0};
  }
};

}  // namespace

const char* ToString(TrajectoryProfile profile) {
  for (const auto& p : kProfileNames)
    if (p.profile == profile) return p.name;
  return "unknown";
}

TrajectoryProfile TrajectoryProfileFromString(const std::string& name) {
  for (const auto& p : kProfileNames)
    if (name == p.name) return p.profile;
  std::string known;
  for (const auto& p : kProfileNames) known += std::string(known.empty() ? "" : ", ") + p.name;
  throw std::invalid_argument("unknown trajectory profile '" + name + "' (known: " + known + ")");
}

bool TrajectoryOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  auto finite_nonneg = [](double x) { return std::isfinite(x) && x >= 0; };
  if (!(std::isfinite(duration_s) && duration_s > 0)) return fail("duration_s must be positive");
  if (!(std::isfinite(rate_hz) && rate_hz > 0)) return fail("rate_hz must be positive");
  if (!finite_nonneg(speed)) return fail("speed must be non-negative");
  if (profile == TrajectoryProfile::kLoop && !(speed > 0)) return fail("loop: speed must be positive");
  if (!finite_nonneg(jerk)) return fail("jerk must be non-negative");
  if (!(std::isfinite(radius) && radius > 0)) return fail("radius must be positive");
  if (!(std::isfinite(altitude) && altitude > 0)) return fail("altitude must be positive");
  if (!finite_nonneg(max_turn_rate)) return fail("max_turn_rate must be non-negative");
  if (!finite_nonneg(angular_rate)) return fail("angular_rate must be non-negative");
  if (!finite_nonneg(static_jitter)) return fail("static_jitter must be non-negative");
  if (!(std::isfinite(camera_tilt_deg) && std::abs(camera_tilt_deg) <= 90))
    return fail("camera_tilt_deg must be in [-90, 90]");
  if (!(std::isfinite(knot_interval_s) && knot_interval_s > 0 && knot_interval_s <= duration_s))
    return fail("knot_interval_s must be in (0, duration_s]");
  if (duration_s / knot_interval_s > 1e7) return fail("duration_s / knot_interval_s exceeds 1e7 knots");
  if (!T_w_start.translation().allFinite() || !IsRotation(T_w_start.rotation(), 1e-6))
    return fail("T_w_start must be a finite rigid transform");
  return true;
}

SE3 StartFrameForCameraWorld(const Eigen::Vector3d& origin_w) {
  Eigen::Matrix3d R_w_s;
  R_w_s.col(0) = Eigen::Vector3d::UnitZ();   // travel: camera-world z
  R_w_s.col(1) = -Eigen::Vector3d::UnitX();  // left
  R_w_s.col(2) = -Eigen::Vector3d::UnitY();  // up: against y down
  return SE3(R_w_s, origin_w);
}

ContinuousTrajectory::ContinuousTrajectory(const TrajectoryOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("TrajectoryOptions: " + error);
  SimRandom rng(MixSeed(options_.seed, static_cast<uint64_t>(options_.profile)));
  const Eigen::Matrix3d R_b_c = RBodyCamera(options_.camera_tilt_deg);

  // Control poses in a generation frame g (z up), one per knot.
  std::vector<Eigen::Vector3d> P;
  std::vector<Eigen::Matrix3d> R;
  int segments = 0;
  if (options_.profile == TrajectoryProfile::kLoop) {
    Circuit c{options_.radius, rng.Uniform(0, 0.1), rng.Uniform(0, 2 * kPi), rng.Uniform(0, 0.05),
              rng.Uniform(0, 2 * kPi)};
    // Arc-length table, so the circuit is driven at a constant speed.
    const int table = 4096;
    std::vector<double> arc(table + 1, 0.0);
    for (int j = 1; j <= table; ++j)
      arc[j] = arc[j - 1] + (c.At(2 * kPi * j / table) - c.At(2 * kPi * (j - 1) / table)).norm();
    const double perimeter = arc[table];
    const int laps = std::max(1, static_cast<int>(std::lround(options_.speed * options_.duration_s / perimeter)));
    const double lap_time = options_.duration_s / laps;
    const int per_lap = std::max(8, static_cast<int>(std::lround(lap_time / options_.knot_interval_s)));
    segments = laps * per_lap;
    dt_ = options_.duration_s / segments;  // a whole number of laps ends exactly at the start
    std::vector<Eigen::Vector3d> lap_p(per_lap);
    std::vector<Eigen::Matrix3d> lap_R(per_lap);
    for (int m = 0; m < per_lap; ++m) {
      const double s = perimeter * m / per_lap;
      const int j = static_cast<int>(std::upper_bound(arc.begin(), arc.end(), s) - arc.begin()) - 1;
      const double f = (s - arc[j]) / std::max(arc[j + 1] - arc[j], 1e-300);
      const double th = 2 * kPi * (j + f) / table;
      lap_p[m] = c.At(th);
      const Eigen::Vector3d tangent = c.At(th + 1e-6) - c.At(th - 1e-6);
      lap_R[m] = Rz(std::atan2(tangent.y(), tangent.x())) * R_b_c;
    }
    // Control k belongs to time (k - 1) dt; indices wrap, so the last
    // segments reuse the first controls bit for bit.
    for (int k = 0; k < segments + 3; ++k) {
      const int m = ((k - 1) % per_lap + per_lap) % per_lap;
      P.push_back(lap_p[m]);
      R.push_back(lap_R[m]);
    }
  } else {
    dt_ = options_.knot_interval_s;
    segments = std::max(1, static_cast<int>(std::ceil(options_.duration_s / dt_ - 1e-9)));
    const int n = segments + 3;
    std::vector<Knot> knots;
    switch (options_.profile) {
      case TrajectoryProfile::kSmooth: knots = SmoothKnots(options_, n, dt_, rng); break;
      case TrajectoryProfile::kErratic: knots = ErraticKnots(options_, n, dt_, rng); break;
      case TrajectoryProfile::kStatic: knots = StaticKnots(options_, n, rng); break;
      case TrajectoryProfile::kPureRotation: knots = PureRotationKnots(options_, n, dt_, rng); break;
      case TrajectoryProfile::kUav: knots = UavKnots(options_, n, dt_, rng); break;
      case TrajectoryProfile::kLoop: break;  // handled above
    }
    for (const Knot& k : knots) {
      P.push_back(k.p);
      R.push_back(Rz(k.yaw) * Ry(k.pitch) * Rx(k.roll) * R_b_c);
    }
  }

  // Place the spline: the camera at t = 0 sits at the start frame's origin
  // (uav: altitude above it) with its body heading along x. A rigid map of
  // the controls maps the spline rigidly (both splines are left-invariant).
  P_ = P;
  R_ = R;
  d_.assign(R_.size(), Eigen::Vector3d::Zero());
  for (size_t k = 1; k < R_.size(); ++k) d_[k] = LogSO3(R_[k - 1].transpose() * R_[k]);
  const TrajectoryState s0 = State(0.0);
  const Eigen::Matrix3d R_g_b0 = s0.T_w_c.rotation() * R_b_c.transpose();
  const double yaw0 = std::atan2(R_g_b0(1, 0), R_g_b0(0, 0));
  const bool is_uav = options_.profile == TrajectoryProfile::kUav;
  const Eigen::Vector3d p0_s = is_uav ? Eigen::Vector3d(0, 0, options_.altitude) : Eigen::Vector3d::Zero();
  const Eigen::Matrix3d R_s_g = Rz(-yaw0);
  const Eigen::Matrix3d R_w_g = options_.T_w_start.rotation() * R_s_g;
  const Eigen::Vector3d t_w_g =
      options_.T_w_start * p0_s - R_w_g * s0.T_w_c.translation();
  for (size_t k = 0; k < P_.size(); ++k) {
    P_[k] = R_w_g * P[k] + t_w_g;
    R_[k] = R_w_g * R[k];
  }
  // d_ is unchanged by a left rotation: (A R0)^T (A R1) = R0^T R1.
}

TrajectoryState ContinuousTrajectory::State(double t) const {
  TrajectoryState s;
  s.t = std::clamp(t, 0.0, options_.duration_s);
  const int segments = static_cast<int>(P_.size()) - 3;
  const double x = s.t / dt_;
  int i = static_cast<int>(std::floor(x));
  i = std::clamp(i, 0, segments - 1);
  const double u = std::clamp(x - i, 0.0, 1.0);
  const Basis B(u);

  Eigen::Vector3d p = P_[i], dp = Eigen::Vector3d::Zero(), ddp = Eigen::Vector3d::Zero();
  Eigen::Matrix3d Rot = R_[i];
  Eigen::Vector3d w = Eigen::Vector3d::Zero(), dw = Eigen::Vector3d::Zero();
  for (int j = 1; j <= 3; ++j) {
    const Eigen::Vector3d delta = P_[i + j] - P_[i + j - 1];
    p += B.b[j] * delta;
    dp += B.db[j] * delta;
    ddp += B.ddb[j] * delta;
    // R = R_i prod_j A_j with A_j = Exp(b_j d_j) and dA_j/du = A_j Hat(b_j' d_j),
    // so the body rate follows w_j = A_j^T w_{j-1} + b_j' d_j (Sommer et al.,
    // "Efficient derivative computation for cumulative B-splines on Lie
    // groups", CVPR 2020), and its derivative by the product rule.
    const Eigen::Vector3d& d = d_[i + j];
    const Eigen::Matrix3d At = ExpSO3(B.b[j] * d).transpose();
    const Eigen::Vector3d wj = B.db[j] * d;
    dw = At * dw - Hat(wj) * (At * w) + B.ddb[j] * d;
    w = At * w + wj;
    Rot = Rot * At.transpose();
  }
  s.T_w_c = SE3(Rot, p);
  s.v_w = dp / dt_;
  s.a_w = ddp / (dt_ * dt_);
  s.omega_c = w / dt_;
  s.alpha_c = dw / (dt_ * dt_);
  return s;
}

Trajectory ContinuousTrajectory::Sample(double rate_hz) const {
  if (!(std::isfinite(rate_hz) && rate_hz > 0))
    throw std::invalid_argument("ContinuousTrajectory::Sample: rate_hz must be positive");
  const long n = static_cast<long>(std::floor(options_.duration_s * rate_hz + 1e-9));
  Trajectory out;
  out.reserve(n + 1);
  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    out.push_back({t, Pose(t)});
  }
  return out;
}

}  // namespace rsslam
