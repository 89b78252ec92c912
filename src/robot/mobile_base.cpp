// The paper's differential-drive base as a generalised R-T-R arm (section 3.1, Table 4, eq. 14).
#include <cmath>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);  // [-pi, pi]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

Chain mobile_base_chain(DHConvention convention) {
  auto link = [&](double alpha, double theta, JointType j, const char* name) {
    DHLink l = j == JointType::kRevolute ? DHLink::revolute(alpha, 0.0, theta, 0.0, convention)
                                         : DHLink::prismatic(alpha, 0.0, theta, 0.0, convention);
    l.name = name;
    return l;
  };
  Chain c;
  if (convention == DHConvention::kModified) {
    // Table 4 as printed: alpha_{i-1} = 0, pi/2, -pi/2; theta offsets pi/2, 0, -pi/2; a = d = 0.
    c.links = {link(0.0, kPi / 2, JointType::kRevolute, "theta1"),
               link(kPi / 2, 0.0, JointType::kPrismatic, "d"),
               link(-kPi / 2, -kPi / 2, JointType::kRevolute, "theta3")};
  } else {
    // The same chain in standard DH: each link's alpha is the next row's alpha_{i-1}.
    c.links = {link(kPi / 2, kPi / 2, JointType::kRevolute, "theta1"),
               link(-kPi / 2, 0.0, JointType::kPrismatic, "d"),
               link(0.0, -kPi / 2, JointType::kRevolute, "theta3")};
  }
  return c;  // row E of Table 4 is all zeros: end frame = frame 3 = {R}
}

Eigen::Isometry3d mobile_base_forward(const Eigen::Vector3d& q) {
  const double t1 = q[0], d = q[1], t13 = q[0] + q[2];
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << std::cos(t13), -std::sin(t13), 0, std::sin(t13), std::cos(t13), 0, 0, 0, 1;
  T.translation() << d * std::cos(t1), d * std::sin(t1), 0;
  return T;
}

Eigen::Matrix3d mobile_base_jacobian(const Eigen::Vector3d& q) {
  const double s1 = std::sin(q[0]), c1 = std::cos(q[0]), d = q[1];
  Eigen::Matrix3d J;
  J << -d * s1, c1, 0, d * c1, s1, 0, 1, 0, 1;
  return J;
}

Eigen::Isometry3d Pose2::to_isometry() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() << x, y, 0;
  return T;
}

Pose2 Pose2::from_isometry(const Eigen::Isometry3d& T) {
  return {T.translation().x(), T.translation().y(), std::atan2(T.linear()(1, 0), T.linear()(0, 0))};
}

Pose2 compose(const Pose2& a, const Pose2& b) {
  const double c = std::cos(a.yaw), s = std::sin(a.yaw);
  return {a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap_angle(a.yaw + b.yaw)};
}

Pose2 inverse(const Pose2& a) {
  const double c = std::cos(a.yaw), s = std::sin(a.yaw);
  return {-(c * a.x + s * a.y), -(-s * a.x + c * a.y), wrap_angle(-a.yaw)};
}

MobileBaseIk mobile_base_inverse(const Pose2& world_T_robot, const MobileBaseIkOptions& options) {
  MobileBaseIk ik;
  const double d = std::hypot(world_T_robot.x, world_T_robot.y);
  double theta1 = 0.0;
  if (d < options.singular_radius) {
    // The polar angle is undefined at the origin: keep the previous one so joints stay continuous.
    theta1 = wrap_angle(options.previous_theta1);
    ik.status = KinematicsStatus::kSingular;
  } else {
    theta1 = std::atan2(world_T_robot.y, world_T_robot.x);
  }
  ik.q << theta1, d, wrap_angle(world_T_robot.yaw - theta1);
  return ik;
}

MobileBaseRates mobile_base_inverse_velocity(const Eigen::Vector3d& q, const Eigen::Vector3d& v_world,
                                             double singular_radius) {
  MobileBaseRates r;
  const double s1 = std::sin(q[0]), c1 = std::cos(q[0]), d = q[1];
  const double radial = c1 * v_world[0] + s1 * v_world[1];
  const double tangential = -s1 * v_world[0] + c1 * v_world[1];
  double theta1_dot = 0.0;
  if (std::abs(d) < singular_radius) {
    r.status = KinematicsStatus::kSingular;  // det J = -d: the tangential component is unreachable
  } else {
    theta1_dot = tangential / d;
  }
  r.q_dot << theta1_dot, radial, v_world[2] - theta1_dot;
  return r;
}

}  // namespace qrl::robot
