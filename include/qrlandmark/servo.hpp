// qrlandmark servo stage (paper section 3.3): the eye-gaze approach law that drives the robot to the
// reading pose in front of a landmark, the look-and-move final step, and an image-based baseline.
//
//   approach_law   position-based, on the camera's polar coordinates about the landmark (range,
//                  view angle, bearing) relative to the desired reading pose: the range closes
//                  exponentially, the view angle is corrected by steering the landmark's bearing to a
//                  reference saturated inside the horizontal field of view (the FOV-edge spirals of
//                  Bhattacharya et al. 2007), a barrier filter backs the bound up (all 4 corners and
//                  the rings stay in the image), then the drive's speed, turn-rate and acceleration limits
//   look-and-move  (driven by the sim stage) the same polar law run on odometry from the pose
//                  measured at rest, ending with an in-place turn below stop_distance
//   ibvs_law       the baseline: image-based visual servoing on the 4 frame corners, interaction
//                  matrix at the desired pose, through the robot Jacobian (ViSP's EYEINHAND_L_cVe_eJe)
//
// Conventions (docs/servo.md): SI units. The landmark's floor frame {L}: origin on the floor under the
// landmark's centre, x_L out of the printed face (horizontal, into the room), z_L up, y_L = z_L x x_L
// (REP-103). The landmark frame {o} (x_o up, y_o left, z_o out of the face) is then
// L_T_o = [x_o = z_L, y_o = -y_L, z_o = x_L], at height `landmark_height`. Robot poses are planar
// poses of the robot frame {R} (x forward, y left, z up, origin on the floor) in {L}: `L_T_robot`.
// The goal frame {G} is the desired robot pose; the landmark lies ahead of it on its x axis.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::servo {

// ============================================================================ geometry

// Where the landmark hangs and where the camera sits on the robot.
struct Setup {
  double landmark_height = 0.35;  // m, height of the landmark's centre above the floor
  // p_R = robot_T_cam * p_cam. Default: camera 0.10 m ahead of the rotation axis, 0.35 m above the
  // floor (the landmark's height: the approach is then level), looking straight ahead.
  Eigen::Isometry3d robot_T_cam = default_robot_T_cam();
  marker::Geometry geometry;  // the printed landmark
  camera::Camera camera = camera::paper_camera();

  static Eigen::Isometry3d default_robot_T_cam(double forward = 0.10, double height = 0.35);
  std::string validate() const;  // empty when valid
};

// L_T_o for a landmark at `height` (see the conventions).
Eigen::Isometry3d floor_T_landmark(double height);
// The camera's view of the landmark for a robot at L_T_robot: cam_T_o.
Eigen::Isometry3d cam_T_landmark(const Setup& setup, const robot::Pose2& L_T_robot);
// The robot's pose in {L} from a detected cam_T_o (the inverse of cam_T_landmark, projected on the floor).
robot::Pose2 robot_pose_from_detection(const Setup& setup, const Eigen::Isometry3d& cam_T_o);

// The reading pose: the camera `reading_distance` metres from the landmark's centre on the floor ray
// at `view_angle` (rad) from the landmark's normal x_L (0 = head-on), looking at the centre.
robot::Pose2 reading_pose(const Setup& setup, double reading_distance, double view_angle = 0.0);

struct FovOptions;
// How far round the landmark (rad of view angle) an eye-gaze approach from range r0 down to range
// r1 can move when the bearing must stay within the bound B(r) of FovOptions: a unicycle whose
// camera keeps the landmark within |b| <= B(r) moves round it by at most
// |d phi| <= tan(B(r)) |d ln r| (docs/servo.md), so the reach is int_{r1}^{r0} tan(B(r)) dr / r.
double view_angle_reach(const Setup& setup, double r0, double r1, const FovOptions& fov);

// The desired view angle for a start seen at `start_view_angle` from range r0: head-on when the
// start is within `safety` x the reach, else the start's angle moved towards the normal by that much.
double feasible_view_angle(const Setup& setup, double start_view_angle, double r0, double reading_distance,
                           const FovOptions& fov, double safety = 0.6);

// The desired pose from a desired image (the paper): the 4 frame corners P1..P4 in the desired image
// (distorted pixels) -> cam_T_o (pose stage) -> the robot pose in {L}. nullopt when the pose fails.
std::optional<robot::Pose2> desired_pose_from_image(const Setup& setup,
                                                    const std::array<Eigen::Vector2d, 4>& corners_px);

// Horizontal bearing of the landmark's centre from the camera's optical axis (rad, positive to the
// left, i.e. towards -x_cam) and its horizontal range from the camera centre (m), for a robot at L_T_robot.
struct Bearing {
  double bearing = 0.0;
  double range = 0.0;
};
Bearing landmark_bearing(const Setup& setup, const robot::Pose2& L_T_robot);

// ============================================================================ the approach law

// The eye-gaze state: the camera's polar coordinates about the landmark's centre in {L} (the
// paper's R-T-R arm with the landmark as its origin: theta1 = phi, d = r, theta3 = heading - phi - pi)
// relative to the goal's: rho = r - r* (m), phi = phi - phi* (rad), and the landmark's bearing b
// from the optical axis (rad, positive to the left). Moving forward at v: r' = -v cos(b) (camera on the
// axis of rotation; any mount is handled exactly by the law), phi' = v sin(b) / r, b' = v sin(b) / r - omega.
struct Polar {
  double rho = 0.0, phi = 0.0, bearing = 0.0;
  double range = 0.0;          // r (m)
  // b_ref = -sign(rho) sat(k_phi phi, B(r) - tracking_margin): where b is steered (reversing when
  // rho < 0 flips the sign, so that the view angle is corrected both ways)
  double bearing_ref = 0.0;
};

struct Gains {
  double k_r = 1.2;          // 1/s: v = k_r rho cos(b)
  double k_phi = 15.0;       // rad of bearing per rad of view-angle error
  double k_b = 3.0;          // 1/s: b - b_ref decays as exp(-k_b t)
  double tracking_margin = 0.026;  // rad (1.5 deg) between b_ref's saturation and the bound B(r)
  std::string validate() const;
};

struct FovOptions {
  bool enabled = true;            // the barrier filter (b_ref's saturation is always on)
  // Half of the horizontal field of view (rad); 0 = from the camera (the side nearer the centre).
  double half_fov = 0.0;
  double margin = 0.035;          // rad (2 deg) kept free between the landmark's disc and the image edge
  double landmark_radius = 0.0;   // m, radius that must stay in view; 0 = the printed disc (ring + margin)
  double kappa = 3.0;             // 1/s, barrier gain: h' >= -kappa h, h = B(r) - |b|
  std::string validate() const;
};

// The bearing bound B(r) = half_fov - margin - asin(R / r) (rad) at camera range r.
double bearing_bound(const Setup& setup, const FovOptions& fov, double range);

struct ApproachOptions {
  Gains gains;
  FovOptions fov;
  robot::DiffDriveParams drive;  // speed, turn-rate, acceleration and wheel-speed limits
  double stop_distance = 0.002;  // m: below |rho| only the heading is regulated (b -> 0, v = 0)
  // Speed profile |v| = max(min_speed, min(k_r |rho|, sqrt(2 brake_fraction max_accel |rho|))) cos b:
  // the braking curve keeps the command within reach of the deceleration limit (no overshoot), the
  // floor makes the range close in finite time.
  double brake_fraction = 0.6;
  double min_speed = 0.02;       // m/s
  double heading_gain = 2.0;     // 1/s, that final in-place turn
  std::string validate() const;
};

struct ApproachCommand {
  robot::Twist2 nominal;       // the eye-gaze law before the barrier filter and the limits
  robot::Twist2 twist;         // after the barrier filter and the drive limits: what to send
  Polar state;
  Bearing bearing;
  double bearing_bound = 0.0;  // rad, the allowed |bearing| at this range
  bool fov_active = false;     // the barrier filter changed the command
  double lyapunov = 0.0;       // V = (rho^2 + (b - b_ref)^2) / 2
};

// phi_sigma: the standard deviation of the view angle's estimate (rad); b_ref acts on the view-angle
// error shrunk by 2 phi_sigma (a dead band: far, head-on poses are uncertain in rotation).
Polar polar_state(const Setup& setup, const robot::Pose2& L_T_robot, const robot::Pose2& L_T_goal,
                  const Gains& gains, const FovOptions& fov, double phi_sigma = 0.0);

// One control step. L_T_robot: the robot's pose (from the detection), L_T_goal: the desired pose,
// current: the twist the robot moves with now (for the acceleration limits), dt: the control period.
ApproachCommand approach_law(const Setup& setup, const robot::Pose2& L_T_robot, const robot::Pose2& L_T_goal,
                             const robot::Twist2& current, double dt, const ApproachOptions& options = {},
                             double phi_sigma = 0.0);


// ============================================================================ the IBVS baseline

struct IbvsOptions {
  double lambda = 0.6;  // 1/s
  robot::DiffDriveParams drive;
  std::string validate() const;
};

struct IbvsCommand {
  robot::Twist2 twist;
  double error_norm = 0.0;  // ||s - s*|| in normalised image coordinates
};

// q' = (v, omega) = -lambda (L* cVe eJe)^+ (s - s*): s = the 4 corners' normalised coordinates
// (undistorted), L* the interaction matrix of the desired corners at their desired depths, cVe the
// twist transform from the robot frame to the camera, eJe the 6x2 Jacobian of the robot's (v, omega).
IbvsCommand ibvs_law(const Setup& setup, const std::array<Eigen::Vector2d, 4>& corners_px,
                     const std::array<Eigen::Vector2d, 4>& desired_corners_px,
                     const std::array<double, 4>& desired_depths, const robot::Twist2& current, double dt,
                     const IbvsOptions& options = {});

}  // namespace qrl::servo
