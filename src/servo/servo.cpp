// The approach law, its field-of-view filter and the IBVS baseline (docs/servo.md).
#include "qrlandmark/servo.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::servo {

namespace {

using robot::Pose2;
using robot::Twist2;
using robot::wrap_angle;

bool finite_positive(double x) { return std::isfinite(x) && x > 0; }

std::string name_bad(const char* field, double value, const char* want) {
  std::ostringstream s;
  s << field << " = " << value << ": must be " << want;
  return s.str();
}

// Half of the horizontal FOV on the narrower side of the principal point.
double camera_half_fov(const camera::Camera& cam) {
  const double left = cam.cx() + 0.5, right = cam.width - 0.5 - cam.cx();
  return std::atan(std::min(left, right) / cam.fx());
}

}  // namespace

// ============================================================================ geometry

Eigen::Isometry3d Setup::default_robot_T_cam(double forward, double height) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // Columns: the camera's x (right) = -y_R, y (down) = -z_R, z (forward) = x_R.
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T.translation() = Eigen::Vector3d(forward, 0, height);
  return T;
}

std::string Setup::validate() const {
  if (!finite_positive(landmark_height)) return name_bad("landmark_height", landmark_height, "> 0 m");
  if (!robot_T_cam.matrix().allFinite()) return "robot_T_cam: not finite";
  const Eigen::Matrix3d R = robot_T_cam.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0)
    return "robot_T_cam: the rotation is not orthonormal";
  if (std::string why = geometry.validate(); !why.empty()) return "geometry: " + why;
  if (std::string why = camera.validate(); !why.empty()) return "camera: " + why;
  return {};
}

Eigen::Isometry3d floor_T_landmark(double height) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // Columns x_o = z_L (up), y_o = -y_L, z_o = x_L.
  T.linear() << 0, 0, 1, 0, -1, 0, 1, 0, 0;
  T.translation() = Eigen::Vector3d(0, 0, height);
  return T;
}

Eigen::Isometry3d cam_T_landmark(const Setup& setup, const Pose2& L_T_robot) {
  return (L_T_robot.to_isometry() * setup.robot_T_cam).inverse() * floor_T_landmark(setup.landmark_height);
}

Pose2 robot_pose_from_detection(const Setup& setup, const Eigen::Isometry3d& cam_T_o) {
  const Eigen::Isometry3d robot_T_o = setup.robot_T_cam * cam_T_o;
  return Pose2::from_isometry(floor_T_landmark(setup.landmark_height) * robot_T_o.inverse());
}

Pose2 reading_pose(const Setup& setup, double reading_distance, double view_angle) {
  // The camera's optical axis in {R}, projected on the floor, gives its yaw offset.
  const Eigen::Vector3d z = setup.robot_T_cam.linear().col(2);
  const double cam_yaw = std::atan2(z.y(), z.x());
  const double yaw = wrap_angle(view_angle + kPi - cam_yaw);
  const Eigen::Vector3d c = setup.robot_T_cam.translation();
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  return {reading_distance * std::cos(view_angle) - (cy * c.x() - sy * c.y()),
          reading_distance * std::sin(view_angle) - (sy * c.x() + cy * c.y()), yaw};
}

double bearing_bound(const Setup& setup, const FovOptions& f, double range) {
  const double half_fov = f.half_fov > 0 ? f.half_fov : camera_half_fov(setup.camera);
  const double R = f.landmark_radius > 0 ? f.landmark_radius : setup.geometry.extent_radius();
  return half_fov - f.margin - std::asin(std::min(1.0, R / std::max(range, 1e-9)));
}

double view_angle_reach(const Setup& setup, double r0, double r1, const FovOptions& fov) {
  if (!(r0 > r1) || !(r1 > 0)) return 0.0;
  constexpr int n = 64;
  const double a = std::log(r1), b = std::log(r0), step = (b - a) / n;
  double sum = 0;
  for (int i = 0; i < n; ++i) {  // midpoint rule on ln r
    const double B = bearing_bound(setup, fov, std::exp(a + (i + 0.5) * step));
    sum += B > 0 ? std::tan(B) * step : 0.0;
  }
  return sum;
}

double feasible_view_angle(const Setup& setup, double start_view_angle, double r0, double reading_distance,
                           const FovOptions& fov, double safety) {
  const double reach = safety * view_angle_reach(setup, r0, reading_distance, fov);
  const double a = std::abs(start_view_angle);
  return a <= reach ? 0.0 : std::copysign(a - reach, start_view_angle);
}

std::optional<Pose2> desired_pose_from_image(const Setup& setup, const std::array<Eigen::Vector2d, 4>& corners_px) {
  std::array<Eigen::Vector2d, 4> undistorted;
  for (int i = 0; i < 4; ++i) {
    const camera::Undistorted u = setup.camera.undistort_pixel(corners_px[i]);
    if (!u.converged) return std::nullopt;
    undistorted[i] = u.point;
  }
  const std::array<Eigen::Vector3d, 4> P = setup.geometry.corners();
  pose::PlaneObservations obs;
  obs.image_px = undistorted;
  obs.landmark_points = P;
  obs.K = setup.camera.K;
  const pose::PoseEstimate est = pose::estimate(obs);
  if (!est.ok()) return std::nullopt;
  return robot_pose_from_detection(setup, est.best.cam_T_landmark);
}

Bearing landmark_bearing(const Setup& setup, const Pose2& L_T_robot) {
  const Eigen::Isometry3d cam_T_L = (L_T_robot.to_isometry() * setup.robot_T_cam).inverse();
  const Eigen::Vector3d p = cam_T_L * Eigen::Vector3d(0, 0, setup.landmark_height);
  return {std::atan2(-p.x(), p.z()), std::hypot(p.x(), p.z())};
}

// ============================================================================ the approach law

namespace {
// Camera position (x, y) in {L} and its range and polar angle about the landmark's centre.
struct CamPolar {
  double r = 0, phi = 0;
};
CamPolar camera_polar(const Setup& setup, const Pose2& L_T_robot) {
  const Eigen::Vector3d c = L_T_robot.to_isometry() * setup.robot_T_cam.translation();
  return {std::hypot(c.x(), c.y()), std::atan2(c.y(), c.x())};
}
}  // namespace

Polar polar_state(const Setup& setup, const Pose2& L_T_robot, const Pose2& L_T_goal, const Gains& g,
                  const FovOptions& fov, double phi_sigma) {
  const CamPolar now = camera_polar(setup, L_T_robot), goal = camera_polar(setup, L_T_goal);
  Polar s;
  s.range = now.r;
  s.rho = now.r - goal.r;
  s.phi = wrap_angle(now.phi - goal.phi);
  s.bearing = landmark_bearing(setup, L_T_robot).bearing;
  const double cap = std::max(0.0, bearing_bound(setup, fov, now.r) - g.tracking_margin);
  // Forward (rho > 0) a negative bearing turns phi down; reversing (rho < 0) a positive one does.
  const double phi_used = std::copysign(std::max(0.0, std::abs(s.phi) - 2.0 * std::max(0.0, phi_sigma)), s.phi);
  s.bearing_ref = (s.rho >= 0 ? -1.0 : 1.0) * std::clamp(g.k_phi * phi_used, -cap, cap);
  return s;
}

std::string Gains::validate() const {
  if (!finite_positive(k_r)) return name_bad("k_r", k_r, "> 0");
  if (!finite_positive(k_phi)) return name_bad("k_phi", k_phi, "> 0");
  if (!finite_positive(k_b)) return name_bad("k_b", k_b, "> 0");
  if (!(std::isfinite(tracking_margin) && tracking_margin >= 0))
    return name_bad("tracking_margin", tracking_margin, ">= 0");
  return {};
}

std::string FovOptions::validate() const {
  if (!(std::isfinite(half_fov) && half_fov >= 0 && half_fov < kPi / 2)) return name_bad("half_fov", half_fov, "in [0, pi/2)");
  if (!(std::isfinite(margin) && margin >= 0)) return name_bad("margin", margin, ">= 0");
  if (!(std::isfinite(landmark_radius) && landmark_radius >= 0))
    return name_bad("landmark_radius", landmark_radius, ">= 0");
  if (!finite_positive(kappa)) return name_bad("kappa", kappa, "> 0");
  return {};
}

std::string ApproachOptions::validate() const {
  if (std::string why = gains.validate(); !why.empty()) return "gains." + why;
  if (std::string why = fov.validate(); !why.empty()) return "fov." + why;
  if (std::string why = drive.validate(); !why.empty()) return "drive." + why;
  if (!(std::isfinite(stop_distance) && stop_distance >= 0)) return name_bad("stop_distance", stop_distance, ">= 0");
  if (!finite_positive(heading_gain)) return name_bad("heading_gain", heading_gain, "> 0");
  if (!(brake_fraction > 0 && brake_fraction <= 1)) return name_bad("brake_fraction", brake_fraction, "in (0, 1]");
  if (!(std::isfinite(min_speed) && min_speed >= 0)) return name_bad("min_speed", min_speed, ">= 0");
  return {};
}

ApproachCommand approach_law(const Setup& setup, const Pose2& L_T_robot, const Pose2& L_T_goal,
                             const Twist2& current, double dt, const ApproachOptions& options, double phi_sigma) {
  ApproachCommand out;
  const Gains& g = options.gains;
  out.state = polar_state(setup, L_T_robot, L_T_goal, g, options.fov, phi_sigma);
  const Polar& s = out.state;
  const double eb = s.bearing - s.bearing_ref;
  out.lyapunov = 0.5 * (s.rho * s.rho + eb * eb);

  // Rates of the bearing b and the range r per unit v and per unit omega, by a small exact motion
  // (exact for any camera mount; for a camera on the axis, b_v = sin(b) / r, b_omega = -1).
  constexpr double eps = 1e-5;
  const Bearing b0 = landmark_bearing(setup, L_T_robot);
  const Bearing bv = landmark_bearing(setup, robot::integrate_arc(L_T_robot, {1.0, 0.0}, eps));
  const Bearing bw = landmark_bearing(setup, robot::integrate_arc(L_T_robot, {0.0, 1.0}, eps));
  const double b_v = wrap_angle(bv.bearing - b0.bearing) / eps, b_w = wrap_angle(bw.bearing - b0.bearing) / eps;
  const double r_v = (bv.range - b0.range) / eps, r_w = (bw.range - b0.range) / eps;

  // step 1: the eye-gaze law. The range closes, v = k_r rho cos(b) (forward only); omega makes the
  // bearing error decay, b' = b_v v + b_w omega = -k_b (b - b_ref). Below stop_distance, turn to b = 0.
  if (std::abs(s.rho) < options.stop_distance) {
    out.nominal = {0.0, std::abs(b_w) > 1e-9 ? -options.heading_gain * s.bearing / b_w : 0.0};
  } else {
    const double a = std::abs(s.rho);
    const double speed = std::max(options.min_speed,
                                  std::min(g.k_r * a, std::sqrt(2.0 * options.brake_fraction *
                                                                options.drive.limits.max_accel * a)));
    out.nominal.v = std::copysign(speed, s.rho) * std::cos(s.bearing);
    out.nominal.omega = std::abs(b_w) > 1e-9 ? (-g.k_b * eb - b_v * out.nominal.v) / b_w : 0.0;
  }
  Twist2 cmd = out.nominal;

  // step 2: the barrier filter on h = B(r) - |b| (b bearing, r range from the camera,
  // B(r) = half_fov - margin - asin(R / r)): keep h' >= -kappa h, changing omega first, then v.
  out.bearing = landmark_bearing(setup, L_T_robot);
  const FovOptions& f = options.fov;
  auto bound = [&](double r) { return bearing_bound(setup, f, r); };
  out.bearing_bound = bound(out.bearing.range);
  if (f.enabled) {
    const double b = out.bearing.bearing, r = out.bearing.range;
    const double sgn = b >= 0 ? 1.0 : -1.0;
    const double dB_dr = (bound(r + 1e-6) - bound(r - 1e-6)) / 2e-6;
    const double gv = dB_dr * r_v - sgn * b_v;
    const double gw = dB_dr * r_w - sgn * b_w;
    const double hval = out.bearing_bound - std::abs(b);
    const double need = -f.kappa * hval;  // h' must be >= need
    if (gv * cmd.v + gw * cmd.omega < need && std::abs(gw) > 1e-9) {
      out.fov_active = true;
      cmd.omega = (need - gv * cmd.v) / gw;
      const double wmax = options.drive.limits.max_yaw_rate;
      if (std::abs(cmd.omega) > wmax) {
        cmd.omega = std::copysign(wmax, cmd.omega);
        // The turn alone cannot hold the bearing: slow down (gv < 0 while approaching).
        if (std::abs(gv) > 1e-9) {
          const double v_edge = (need - gw * cmd.omega) / gv;
          cmd.v = gv < 0 ? std::min(cmd.v, std::max(0.0, v_edge)) : std::max(cmd.v, v_edge);
        }
      }
    }
  }

  // step 3: the drive's limits (scaled along the command's own curvature where possible).
  const robot::DiffDrive drive(options.drive);
  out.twist = drive.limit(cmd, current, dt);
  return out;
}

// ============================================================================ the IBVS baseline

std::string IbvsOptions::validate() const {
  if (!finite_positive(lambda)) return name_bad("lambda", lambda, "> 0");
  if (std::string why = drive.validate(); !why.empty()) return "drive." + why;
  return {};
}

IbvsCommand ibvs_law(const Setup& setup, const std::array<Eigen::Vector2d, 4>& corners_px,
                     const std::array<Eigen::Vector2d, 4>& desired_corners_px,
                     const std::array<double, 4>& desired_depths, const Twist2& current, double dt,
                     const IbvsOptions& options) {
  const camera::Camera& cam = setup.camera;
  Eigen::Matrix<double, 8, 6> L;
  Eigen::Matrix<double, 8, 1> err;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d s = cam.to_normalised(cam.undistort_pixel(corners_px[i]).point);
    const Eigen::Vector2d sd = cam.to_normalised(cam.undistort_pixel(desired_corners_px[i]).point);
    const double x = sd.x(), y = sd.y(), Z = desired_depths[i];
    // Interaction matrix of a point (Chaumette & Hutchinson 2006), at the desired pose.
    L.row(2 * i) << -1 / Z, 0, x / Z, x * y, -(1 + x * x), y;
    L.row(2 * i + 1) << 0, -1 / Z, y / Z, 1 + y * y, -x * y, -x;
    err.segment<2>(2 * i) = s - sd;
  }
  // cVe: the robot's twist (in {R}) as the camera's twist (in {c}); eJe: (v, omega) -> the robot's twist.
  const Eigen::Matrix3d Rt = setup.robot_T_cam.linear().transpose();
  const Eigen::Vector3d t = setup.robot_T_cam.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix<double, 6, 6> cVe = Eigen::Matrix<double, 6, 6>::Zero();
  cVe.topLeftCorner<3, 3>() = Rt;
  cVe.topRightCorner<3, 3>() = -Rt * tx;
  cVe.bottomRightCorner<3, 3>() = Rt;
  Eigen::Matrix<double, 6, 2> eJe = Eigen::Matrix<double, 6, 2>::Zero();
  eJe(0, 0) = 1;
  eJe(5, 1) = 1;
  const Eigen::Matrix<double, 8, 2> J = L * cVe * eJe;
  const Eigen::Vector2d q = -options.lambda * J.completeOrthogonalDecomposition().solve(err);
  IbvsCommand out;
  out.error_norm = err.norm();
  const robot::DiffDrive drive(options.drive);
  out.twist = drive.limit({q.x(), q.y()}, current, dt);
  return out;
}

}  // namespace qrl::servo
