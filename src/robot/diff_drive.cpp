// Differential drive: wheel speeds, limits, exact arc odometry, slip/noise simulation.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {
namespace {

std::string check_positive(const char* name, double value) {
  if (!std::isfinite(value) || value <= 0.0) return std::string(name) + " must be finite and > 0";
  return {};
}
std::string check_finite(const char* name, double value) {
  if (!std::isfinite(value)) return std::string(name) + " must be finite";
  return {};
}

// sin(x) / x, stable at 0.
double sinc(double x) {
  if (std::abs(x) < 1e-4) {
    const double x2 = x * x;
    return 1.0 - x2 / 6.0 + x2 * x2 / 120.0;
  }
  return std::sin(x) / x;
}

// Moves along the arc with travel `ds` (m) of the midpoint and heading change `dyaw` (rad): the
// chord has length ds * sinc(dyaw / 2) and points along the mean heading.
Pose2 advance(const Pose2& p, double ds, double dyaw) {
  const double chord = ds * sinc(0.5 * dyaw);
  const double mid = p.yaw + 0.5 * dyaw;
  return {p.x + chord * std::cos(mid), p.y + chord * std::sin(mid), wrap_angle(p.yaw + dyaw)};
}

// Limits as half-planes n . x <= b in (v, y) with y = omega * b / 2 (both in m/s: rim speeds).
struct HalfPlane {
  Eigen::Vector2d n;
  double b;
};

bool inside(const std::vector<HalfPlane>& hs, const Eigen::Vector2d& x, double tol = 1e-12) {
  for (const HalfPlane& h : hs) {
    if (h.n.dot(x) > h.b + tol) return false;
  }
  return true;
}

// Sutherland-Hodgman clipping of a convex polygon by one half-plane.
std::vector<Eigen::Vector2d> clip(const std::vector<Eigen::Vector2d>& poly, const HalfPlane& h) {
  std::vector<Eigen::Vector2d> out;
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& c = poly[(i + 1) % n];
    const double fa = h.n.dot(a) - h.b, fc = h.n.dot(c) - h.b;
    if (fa <= 0) out.push_back(a);
    if ((fa < 0 && fc > 0) || (fa > 0 && fc < 0)) out.push_back(a + (c - a) * (fa / (fa - fc)));
  }
  return out;
}

Eigen::Vector2d closest_on_segment(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                                   const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (len2 <= 0.0) return a;
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return a + t * ab;
}

// Largest s in [0, 1] with s * c inside every half-plane; nullopt when none is.
std::optional<double> largest_scale(const std::vector<HalfPlane>& hs, const Eigen::Vector2d& c) {
  double lo = 0.0, hi = 1.0;
  for (const HalfPlane& h : hs) {
    const double nc = h.n.dot(c);
    if (nc > 0) {
      hi = std::min(hi, h.b / nc);
    } else if (nc < 0) {
      lo = std::max(lo, h.b / nc);
    } else if (h.b < 0) {
      return std::nullopt;
    }
  }
  if (lo > hi) return std::nullopt;
  return hi;
}

}  // namespace

std::string DriveLimits::validate() const {
  for (auto [name, value] :
       std::array<std::pair<const char*, double>, 5>{{{"max_speed", max_speed},
                                                      {"max_yaw_rate", max_yaw_rate},
                                                      {"max_accel", max_accel},
                                                      {"max_yaw_accel", max_yaw_accel},
                                                      {"max_wheel_speed", max_wheel_speed}}}) {
    if (std::string e = check_positive(name, value); !e.empty()) return "limits: " + e;
  }
  return {};
}

std::string DiffDriveParams::validate() const {
  if (std::string e = check_positive("wheel_radius", wheel_radius); !e.empty()) return e;
  if (std::string e = check_positive("track_width", track_width); !e.empty()) return e;
  return limits.validate();
}

std::string OdometryNoise::validate() const {
  for (auto [name, value] :
       std::array<std::pair<const char*, double>, 3>{{{"left_scale_error", left_scale_error},
                                                      {"right_scale_error", right_scale_error},
                                                      {"track_error", track_error}}}) {
    if (std::string e = check_finite(name, value); !e.empty()) return e;
    if (value <= -1.0) return std::string(name) + " must be > -1 (a relative error)";
  }
  for (auto [name, value] : std::array<std::pair<const char*, double>, 3>{
           {{"slip_sigma", slip_sigma}, {"k_left", k_left}, {"k_right", k_right}}}) {
    if (!std::isfinite(value) || value < 0.0) return std::string(name) + " must be finite and >= 0";
  }
  return {};
}

DiffDrive::DiffDrive(const DiffDriveParams& params) : params_(params) {
  if (std::string e = params.validate(); !e.empty()) throw Error("differential drive: " + e);
}

WheelSpeeds DiffDrive::to_wheels(const Twist2& t) const {
  const double half = 0.5 * params_.track_width * t.omega;
  return {(t.v - half) / params_.wheel_radius, (t.v + half) / params_.wheel_radius};
}

Twist2 DiffDrive::to_twist(const WheelSpeeds& w) const {
  const double r = params_.wheel_radius;
  return {0.5 * r * (w.left + w.right), r * (w.right - w.left) / params_.track_width};
}

Twist2 DiffDrive::limit(const Twist2& command, const Twist2& current, double dt) const {
  if (!std::isfinite(dt) || dt <= 0.0) throw Error("differential drive limit: dt must be finite and > 0");
  if (!std::isfinite(command.v) || !std::isfinite(command.omega) || !std::isfinite(current.v) ||
      !std::isfinite(current.omega)) {
    throw Error("differential drive limit: twist is not finite");
  }
  const DriveLimits& L = params_.limits;
  const double hb = 0.5 * params_.track_width;
  const double rim = params_.wheel_radius * L.max_wheel_speed;
  const Eigen::Vector2d c(command.v, command.omega * hb);
  const Eigen::Vector2d x0(current.v, current.omega * hb);
  const double dv = L.max_accel * dt, dy = L.max_yaw_accel * dt * hb;

  const std::vector<HalfPlane> speed = {{{1, 0}, L.max_speed},
                                        {{-1, 0}, L.max_speed},
                                        {{0, 1}, L.max_yaw_rate * hb},
                                        {{0, -1}, L.max_yaw_rate * hb},
                                        {{1, 1}, rim},
                                        {{1, -1}, rim},
                                        {{-1, 1}, rim},
                                        {{-1, -1}, rim}};  // |v +- y| <= r * wheel limit: each wheel
  const std::vector<HalfPlane> accel = {
      {{1, 0}, x0.x() + dv}, {{-1, 0}, dv - x0.x()}, {{0, 1}, x0.y() + dy}, {{0, -1}, dy - x0.y()}};
  std::vector<HalfPlane> all = speed;
  all.insert(all.end(), accel.begin(), accel.end());

  auto to_twist2 = [&](const Eigen::Vector2d& x) { return Twist2{x.x(), x.y() / hb}; };

  // 1. The command's own ray: keeps the curvature.
  if (std::optional<double> s = largest_scale(all, c)) return to_twist2(*s * c);

  // 2. Out of reach this step: nearest reachable point to the speed-limited command.
  const Eigen::Vector2d target = largest_scale(speed, c).value_or(0.0) * c;
  std::vector<Eigen::Vector2d> poly = {{x0.x() - dv, x0.y() - dy},
                                       {x0.x() + dv, x0.y() - dy},
                                       {x0.x() + dv, x0.y() + dy},
                                       {x0.x() - dv, x0.y() + dy}};
  for (const HalfPlane& h : speed) poly = clip(poly, h);
  if (poly.empty()) {
    // The robot moves faster than the limits allow: brake as hard as the accelerations permit.
    return to_twist2(
        {std::clamp(target.x(), x0.x() - dv, x0.x() + dv), std::clamp(target.y(), x0.y() - dy, x0.y() + dy)});
  }
  if (inside(all, target)) return to_twist2(target);
  Eigen::Vector2d best = poly.front();
  double best_d2 = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d p = closest_on_segment(target, poly[i], poly[(i + 1) % poly.size()]);
    if (const double d2 = (p - target).squaredNorm(); d2 < best_d2) {
      best_d2 = d2;
      best = p;
    }
  }
  return to_twist2(best);
}

Pose2 integrate_arc(const Pose2& odom_T_base, const Twist2& twist, double dt) {
  return advance(odom_T_base, twist.v * dt, twist.omega * dt);
}

Pose2 integrate_wheel_travel(const Pose2& odom_T_base, double left_m, double right_m, double track_width) {
  return advance(odom_T_base, 0.5 * (left_m + right_m), (right_m - left_m) / track_width);
}

OdometryNoise OdometryNoise::scaled(double s) const {
  OdometryNoise n = *this;
  n.left_scale_error *= s;
  n.right_scale_error *= s;
  n.track_error *= s;
  n.slip_sigma *= s;
  n.k_left *= s * s;
  n.k_right *= s * s;
  return n;
}

DiffDriveSimulator::DiffDriveSimulator(const DiffDrive& drive, const OdometryNoise& noise, std::uint64_t seed,
                                       const Pose2& start)
    : drive_(drive), noise_(noise), rng_(seed), odom_T_base_(start), true_pose_(start) {
  if (std::string e = noise.validate(); !e.empty()) throw Error("odometry noise: " + e);
}

void DiffDriveSimulator::step(const WheelSpeeds& wheels, double dt) {
  if (!std::isfinite(dt) || dt < 0.0) throw Error("simulator step: dt must be finite and >= 0");
  const double r = drive_.params().wheel_radius, b = drive_.params().track_width;
  const double sl = r * wheels.left * dt, sr = r * wheels.right * dt;  // what the encoders count
  // Always draw the same number of variates so a seed gives the same stream for any parameters.
  std::normal_distribution<double> unit(0.0, 1.0);
  const double slip_l = unit(rng_), slip_r = unit(rng_), n_l = unit(rng_), n_r = unit(rng_);
  const double true_l = (1.0 + noise_.left_scale_error) * (1.0 + noise_.slip_sigma * slip_l) * sl +
                        std::sqrt(noise_.k_left * std::abs(sl)) * n_l;
  const double true_r = (1.0 + noise_.right_scale_error) * (1.0 + noise_.slip_sigma * slip_r) * sr +
                        std::sqrt(noise_.k_right * std::abs(sr)) * n_r;
  odom_T_base_ = integrate_wheel_travel(odom_T_base_, sl, sr, b);
  true_pose_ = integrate_wheel_travel(true_pose_, true_l, true_r, b * (1.0 + noise_.track_error));
}

void DiffDriveSimulator::step(const Twist2& twist, double dt) { step(drive_.to_wheels(twist), dt); }

}  // namespace qrl::robot
