// qrlandmark robot stage (paper section 3.1): kinematic chains by Denavit-Hartenberg, the paper's
// differential-drive base as a generalised R-T-R arm (Table 4, equation 14), the (n+3)-DOF
// composition of a base with an arm, and the differential drive itself (wheel speeds, limits, exact
// arc odometry and a seeded slip/noise model for simulation).
//
// Conventions (docs/robot.md): SI units (metres, radians, seconds). Bodies follow REP-103: x forward,
// y left, z up. Frame-explicit names: `base_T_end` maps end-effector coordinates into the base frame,
// p_base = base_T_end * p_end. The planar pose of the robot in its odometry frame is `odom_T_base`.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace qrl::robot {

// =============================================================== general Denavit-Hartenberg chains

enum class JointType {
  kRevolute,   // the joint variable q adds to theta (radians)
  kPrismatic,  // the joint variable q adds to d (metres)
  kFixed,      // no variable: a rigid link described by its DH parameters
};

enum class DHConvention {
  // Standard (distal) DH: prev_T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha); the joint acts about/along
  // the previous frame's z axis.
  kStandard,
  // Modified (proximal, Craig) DH: prev_T_i = Rx(alpha) Tx(a) Rz(theta) Tz(d), where alpha and a
  // are those of the previous link (alpha_{i-1}, a_{i-1}); the joint acts about/along z_i. The
  // paper's Table 4 is printed in this form.
  kModified,
};

struct DHLink {
  double alpha = 0.0;  // rad, twist about x
  double a = 0.0;      // m, length along x
  double theta = 0.0;  // rad: the offset for a revolute joint (theta = theta + q), the value otherwise
  double d = 0.0;      // m: the offset for a prismatic joint (d = d + q), the value otherwise
  JointType joint = JointType::kRevolute;
  DHConvention convention = DHConvention::kStandard;
  // Fixed transform from the previous frame (the chain's base for the first link) to the frame in
  // which this link's DH transform starts. Identity in a plain DH table; composition uses it to
  // carry the mount of an arm on a base, so that any rigid mount can be expressed.
  Eigen::Isometry3d mount = Eigen::Isometry3d::Identity();
  std::string name;

  // Table rows: (alpha, a, theta, d) in the order of a DH table.
  static DHLink revolute(double alpha, double a, double theta_offset, double d,
                         DHConvention convention = DHConvention::kStandard);
  static DHLink prismatic(double alpha, double a, double theta, double d_offset,
                          DHConvention convention = DHConvention::kStandard);
  static DHLink fixed(double alpha, double a, double theta, double d,
                      DHConvention convention = DHConvention::kStandard);

  bool has_variable() const { return joint != JointType::kFixed; }
  // prev_T_this for the joint value q (ignored for a fixed link), including `mount`.
  Eigen::Isometry3d transform(double q) const;
};

struct ForwardKinematics {
  Eigen::Isometry3d base_T_end = Eigen::Isometry3d::Identity();
  // base_T_link[i]: the frame of links[i] after its joint moved (size = number of links, fixed ones
  // included). The end frame is base_T_link.back() * end_T_tool.
  std::vector<Eigen::Isometry3d> base_T_link;
};

// A serial chain: links from the base outwards, then a fixed tool frame.
struct Chain {
  std::vector<DHLink> links;
  Eigen::Isometry3d last_T_end = Eigen::Isometry3d::Identity();  // end-effector in the last link frame

  // Number of joint variables (revolute + prismatic links).
  int dof() const;
  // Throws qrl::Error when q.size() != dof().
  ForwardKinematics forward(const Eigen::VectorXd& q) const;
  Eigen::Isometry3d base_T_end(const Eigen::VectorXd& q) const { return forward(q).base_T_end; }
  // 6 x dof geometric Jacobian in the base frame: rows 0-2 the linear velocity of the end-effector's
  // origin, rows 3-5 its angular velocity, [v; w] = J(q) q_dot.
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian(const Eigen::VectorXd& q) const;
};

// The (n+3)-DOF composition of the paper's conclusion (3): `arm` mounted on the end frame of `base`
// at `base_end_T_arm_base`. Joint vector = [q_base; q_arm];
// compose(b, a, M).base_T_end([qb; qa]) == b.base_T_end(qb) * M * a.base_T_end(qa).
Chain compose(const Chain& base, const Chain& arm,
              const Eigen::Isometry3d& base_end_T_arm_base = Eigen::Isometry3d::Identity());

// =============================================================== the paper's mobile base (R-T-R)
// The differential-drive robot abstracted as a 3-DOF arm about the world origin {0}: joint vector
// q = (theta1, d, theta3) = polar angle of the robot's position, its distance from the origin, and
// its heading relative to the radial direction. End frame {E} = robot frame {R}.

// Table 4 as a DH chain (metres). kModified gives the table exactly as printed (alpha_{i-1}, a_{i-1});
// kStandard gives the equivalent standard-DH table (the alpha column shifted up by one row).
Chain mobile_base_chain(DHConvention convention = DHConvention::kModified);

// Equation (14), closed form: 0T_R = [[c13, -s13, 0, d c1], [s13, c13, 0, d s1], [0, 0, 1, 0]].
Eigen::Isometry3d mobile_base_forward(const Eigen::Vector3d& q);
// Equation (14): [vx, vy, wz] = J(q) [theta1_dot, d_dot, theta3_dot], in the world frame {0}.
Eigen::Matrix3d mobile_base_jacobian(const Eigen::Vector3d& q);

// A planar pose: position (m) and yaw (rad) of a body frame in a parent frame (z up).
struct Pose2 {
  double x = 0.0, y = 0.0, yaw = 0.0;
  Eigen::Isometry3d to_isometry() const;                   // the 3-D pose, z = 0
  static Pose2 from_isometry(const Eigen::Isometry3d& T);  // projects onto the plane (yaw from x axis)
};
// Planar pose algebra: compose(a_T_b, b_T_c) = a_T_c; inverse(a_T_b) = b_T_a (yaw wrapped to (-pi, pi]).
Pose2 compose(const Pose2& a_T_b, const Pose2& b_T_c);
Pose2 inverse(const Pose2& a_T_b);

enum class KinematicsStatus {
  kOk,
  // |d| below the singular radius: theta1 (the polar angle) is undefined there. The result keeps the
  // caller's previous theta1 (see the functions) so that joint trajectories stay continuous.
  kSingular,
};

struct MobileBaseIkOptions {
  double singular_radius = 1e-6;  // m: below this distance from the origin the pose is singular
  double previous_theta1 = 0.0;   // rad: theta1 kept at the singularity
};

struct MobileBaseIk {
  Eigen::Vector3d q = Eigen::Vector3d::Zero();  // (theta1, d, theta3); theta1, theta3 in (-pi, pi], d >= 0
  KinematicsStatus status = KinematicsStatus::kOk;
};

// theta1 = atan2(y, x), d = hypot(x, y) (the d >= 0 branch), theta3 = yaw - theta1 (wrapped).
// Singular (d < singular_radius): theta1 = previous_theta1, d = hypot(x, y), theta3 = yaw - theta1;
// the forward kinematics of the result then reproduces the pose to within singular_radius.
MobileBaseIk mobile_base_inverse(const Pose2& world_T_robot, const MobileBaseIkOptions& options = {});

struct MobileBaseRates {
  Eigen::Vector3d q_dot = Eigen::Vector3d::Zero();  // (theta1_dot rad/s, d_dot m/s, theta3_dot rad/s)
  KinematicsStatus status = KinematicsStatus::kOk;
};

// Inverse velocity kinematics, J(q)^-1 [vx, vy, wz] (det J = -d). Singular (|d| < singular_radius):
// theta1_dot = 0 (the tangential velocity is not reachable by theta1 there), d_dot = the velocity's
// component along the radial direction theta1, theta3_dot = wz.
MobileBaseRates mobile_base_inverse_velocity(const Eigen::Vector3d& q, const Eigen::Vector3d& v_world,
                                             double singular_radius = 1e-6);

// =============================================================== differential drive

// Body twist of a planar robot: forward speed (m/s) along x_base and yaw rate (rad/s) about z_base.
struct Twist2 {
  double v = 0.0;
  double omega = 0.0;
};

// Wheel angular speeds (rad/s), positive = driving the robot forward.
struct WheelSpeeds {
  double left = 0.0;
  double right = 0.0;
};

struct DriveLimits {
  double max_speed = 0.7;        // m/s, |v|
  double max_yaw_rate = 2.0;     // rad/s, |omega|
  double max_accel = 0.5;        // m/s^2, |dv/dt|
  double max_yaw_accel = 2.0;    // rad/s^2, |domega/dt|
  double max_wheel_speed = 8.0;  // rad/s, |each wheel|
  std::string validate() const;  // names the first non-positive or non-finite limit
};

// Defaults: a Pioneer-3-DX-class base like the paper's Leader 1-DX (195 mm wheels); measure yours.
struct DiffDriveParams {
  double wheel_radius = 0.0975;  // m
  double track_width = 0.33;     // m, distance between the wheels' contact points
  DriveLimits limits;
  std::string validate() const;
};

class DiffDrive {
 public:
  // Throws qrl::Error naming the bad parameter.
  explicit DiffDrive(const DiffDriveParams& params = {});
  const DiffDriveParams& params() const { return params_; }

  // left = (v - omega b / 2) / r, right = (v + omega b / 2) / r.
  WheelSpeeds to_wheels(const Twist2& twist) const;
  Twist2 to_twist(const WheelSpeeds& wheels) const;

  // The twist to apply for one step of dt seconds when `command` is wanted and the robot currently
  // moves at `current`: |v|, |omega|, each wheel's speed and both accelerations within the limits.
  // When the command is out of reach it is scaled down along its own ray (same curvature v / omega,
  // the largest reachable scale). If no point of that ray is reachable within dt (the acceleration
  // limit forbids it), the reachable twist nearest the speed-limited command is returned (distance
  // in wheel-rim speed: (dv, domega b / 2)), and the curvature is reached over the next steps.
  Twist2 limit(const Twist2& command, const Twist2& current, double dt) const;

 private:
  DiffDriveParams params_;
};

// Exact arc integration: the pose after moving at constant (v, omega) for dt seconds, along the
// circular arc (a straight line when omega -> 0, handled by a series without division by omega).
Pose2 integrate_arc(const Pose2& odom_T_base, const Twist2& twist, double dt);
// Odometry from the travel of each wheel's contact point (m) over one step (v dt = (sl + sr) / 2,
// omega dt = (sr - sl) / b, integrated along the arc).
Pose2 integrate_wheel_travel(const Pose2& odom_T_base, double left_m, double right_m, double track_width);

// Odometry error model for simulation (after Borenstein & Feng's systematic errors and the classic
// per-wheel variance proportional to the travelled distance, Siegwart & Nourbakhsh ch. 5).
// True travel of wheel w over one step, given the travel r * dphi its encoder measures:
//   s_true = (1 + scale_error_w) (1 + slip) s_meas + noise,
//   slip ~ N(0, slip_sigma^2),  noise ~ N(0, k_w |s_meas|) (variance in m^2, k_w in m),
// and the true track width is b (1 + track_error). Odometry integrates s_meas with the nominal b.
struct OdometryNoise {
  double left_scale_error = 0.0;   // systematic relative error of the left wheel's effective radius
  double right_scale_error = 0.0;  // systematic relative error of the right wheel's effective radius
  double track_error = 0.0;        // systematic relative error of the effective track width
  double slip_sigma = 0.0;         // per-step relative slip of each wheel (independent, Gaussian)
  double k_left = 0.0;             // m: variance of the left travel per metre travelled
  double k_right = 0.0;            // m: variance of the right travel per metre travelled
  std::string validate() const;
  // The same model with every error `s` times as large (the variances s^2 times): 0 = perfect wheels.
  OdometryNoise scaled(double s) const;
};

// Ground truth versus odometry for a simulated drive. Both start at `start` in the odometry frame.
class DiffDriveSimulator {
 public:
  DiffDriveSimulator(const DiffDrive& drive, const OdometryNoise& noise, std::uint64_t seed,
                     const Pose2& start = {});
  // Drives the wheels at `wheels` (rad/s, as the encoders measure them) for dt seconds.
  void step(const WheelSpeeds& wheels, double dt);
  // Convenience: the wheel speeds of `twist` (no limits applied).
  void step(const Twist2& twist, double dt);

  const Pose2& odom_T_base() const { return odom_T_base_; }     // what wheel odometry believes
  const Pose2& odom_T_base_true() const { return true_pose_; }  // where the robot really is

 private:
  DiffDrive drive_;
  OdometryNoise noise_;
  std::mt19937_64 rng_;
  Pose2 odom_T_base_;
  Pose2 true_pose_;
};

// Angle wrapped to (-pi, pi].
double wrap_angle(double a);

}  // namespace qrl::robot
