// Floor poses, the placement item, the robot pose from a landmark, first-order pose covariance
// algebra and localization against the registry.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "detail.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {

using detail::skew;

FloorPose project_to_floor(const Eigen::Isometry3d& map_T_body) {
  const Eigen::Matrix3d R = map_T_body.linear();
  return {map_T_body.translation().x(), map_T_body.translation().y(), std::atan2(R(1, 0), R(0, 0))};
}

Eigen::Isometry3d to_isometry(const FloorPose& pose, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(pose.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose.x, pose.y, z);
  return T;
}

// ---------------------------------------------------------------- placement item
Eigen::Isometry3d placement_pose(const payload::NavItem& item) {
  if (item.item_kind() != payload::ItemKind::Placement) {
    throw Error(std::string("item '") + item.kind + std::to_string(item.number) +
                "' is not a placement item 'P'");
  }
  const double facing = deg2rad(item.values[3]);
  const Eigen::Vector3d z_o(std::cos(facing), std::sin(facing), 0.0);
  const Eigen::Vector3d x_o = Eigen::Vector3d::UnitZ();  // the print's top points up
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x_o;
  T.linear().col(1) = z_o.cross(x_o);
  T.linear().col(2) = z_o;
  T.translation() = Eigen::Vector3d(item.values[0], item.values[1], item.values[2]) / 100.0;
  return T;
}

std::optional<Eigen::Isometry3d> find_placement(const payload::NavigationLandmark& room) {
  for (const auto& item : room.items) {
    if (item.item_kind() == payload::ItemKind::Placement) return placement_pose(item);
  }
  return std::nullopt;
}

// ---------------------------------------------------------------- robot pose and its check
std::string FloorCheckOptions::validate() const {
  if (!std::isfinite(robot_frame_height)) return "robot_frame_height must be finite";
  if (!(height_tolerance > 0) || !std::isfinite(height_tolerance)) return "height_tolerance must be > 0 (m)";
  if (!(tilt_tolerance > 0) || !(tilt_tolerance <= kPi)) return "tilt_tolerance must be in (0, pi] (rad)";
  return {};
}

RobotPose robot_pose_from_landmark(const Eigen::Isometry3d& map_T_landmark,
                                   const Eigen::Isometry3d& robot_T_landmark,
                                   const FloorCheckOptions& options) {
  if (auto why = options.validate(); !why.empty()) throw Error("floor check options: " + why);
  RobotPose out;
  out.map_T_robot = map_T_landmark * robot_T_landmark.inverse(Eigen::Isometry);
  out.floor = project_to_floor(out.map_T_robot);
  out.height_error = out.map_T_robot.translation().z() - options.robot_frame_height;
  out.tilt = std::acos(std::clamp(out.map_T_robot.linear()(2, 2), -1.0, 1.0));
  std::ostringstream why;
  why.precision(3);
  if (std::abs(out.height_error) > options.height_tolerance) {
    why << "the robot frame comes out " << std::fixed << std::abs(out.height_error) << " m "
        << (out.height_error > 0 ? "above" : "below") << " its height (tolerance " << options.height_tolerance
        << " m): the placement height and the detected landmark height disagree";
  }
  if (out.tilt > options.tilt_tolerance) {
    if (why.tellp() > 0) why << "; ";
    why << "the robot comes out tilted by " << std::fixed << rad2deg(out.tilt) << " deg (tolerance "
        << rad2deg(options.tilt_tolerance) << " deg): a wrong pose branch or a wrong placement facing";
  }
  out.message = why.str();
  out.consistent = out.message.empty();
  return out;
}

// ---------------------------------------------------------------- covariance algebra
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& pose, const Vector6d& delta) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = detail::exp_so3(delta.tail<3>()) * pose.linear();
  out.translation() = pose.translation() + delta.head<3>();
  return out;
}

Vector6d difference(const Eigen::Isometry3d& pose, const Eigen::Isometry3d& reference) {
  Vector6d d;
  d.head<3>() = pose.translation() - reference.translation();
  d.tail<3>() = detail::log_so3(pose.linear() * reference.linear().transpose());
  return d;
}

ComposeJacobians compose_jacobians(const Eigen::Isometry3d& a_T_b, const Eigen::Isometry3d& b_T_c) {
  // a_T_c = (R_ab R_bc, t_ab + R_ab t_bc). Perturbing a_T_b: dt_ac = dt_ab + dtheta_ab x (R_ab t_bc),
  // dtheta_ac = dtheta_ab. Perturbing b_T_c: dt_ac = R_ab dt_bc, dtheta_ac = R_ab dtheta_bc.
  const Eigen::Matrix3d& R = a_T_b.linear();
  ComposeJacobians J;
  J.wrt_a_T_b.setIdentity();
  J.wrt_a_T_b.block<3, 3>(0, 3) = -skew(R * b_T_c.translation());
  J.wrt_b_T_c.setZero();
  J.wrt_b_T_c.block<3, 3>(0, 0) = R;
  J.wrt_b_T_c.block<3, 3>(3, 3) = R;
  return J;
}

Matrix6d inverse_jacobian(const Eigen::Isometry3d& a_T_b) {
  // b_T_a = (R^T, -R^T t): dtheta_ba = -R^T dtheta, dt_ba = -R^T dt + [t_ba]x R^T dtheta.
  const Eigen::Matrix3d Rt = a_T_b.linear().transpose();
  const Eigen::Vector3d t_ba = -Rt * a_T_b.translation();
  Matrix6d J = Matrix6d::Zero();
  J.block<3, 3>(0, 0) = -Rt;
  J.block<3, 3>(0, 3) = skew(t_ba) * Rt;
  J.block<3, 3>(3, 3) = -Rt;
  return J;
}

PoseWithCovariance compose(const PoseWithCovariance& a_T_b, const PoseWithCovariance& b_T_c) {
  const ComposeJacobians J = compose_jacobians(a_T_b.pose, b_T_c.pose);
  PoseWithCovariance out;
  out.pose = a_T_b.pose * b_T_c.pose;
  out.covariance = J.wrt_a_T_b * a_T_b.covariance * J.wrt_a_T_b.transpose() +
                   J.wrt_b_T_c * b_T_c.covariance * J.wrt_b_T_c.transpose();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose()).eval();
  return out;
}

PoseWithCovariance inverse(const PoseWithCovariance& a_T_b) {
  const Matrix6d J = inverse_jacobian(a_T_b.pose);
  PoseWithCovariance out;
  out.pose = a_T_b.pose.inverse(Eigen::Isometry);
  out.covariance = J * a_T_b.covariance * J.transpose();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose()).eval();
  return out;
}

Eigen::Matrix3d floor_covariance(const PoseWithCovariance& map_T_body) {
  // yaw = atan2(c1, c0) with c = R e_x; dc = dtheta x c, so
  // dyaw/dtheta = (-c0 c2, -c1 c2, c0^2 + c1^2) / (c0^2 + c1^2).
  const Eigen::Vector3d c = map_T_body.pose.linear().col(0);
  const double h2 = std::max(c.x() * c.x() + c.y() * c.y(), 1e-300);
  Eigen::Matrix<double, 3, 6> J = Eigen::Matrix<double, 3, 6>::Zero();
  J(0, 0) = 1.0;
  J(1, 1) = 1.0;
  J.block<1, 3>(2, 3) = Eigen::RowVector3d(-c.x() * c.z(), -c.y() * c.z(), h2) / h2;
  return J * map_T_body.covariance * J.transpose();
}

std::string validate_covariance(const Matrix6d& C) {
  if (!C.allFinite()) return "covariance has a non-finite element";
  const double scale = std::max(1.0, C.cwiseAbs().maxCoeff());
  if ((C - C.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) return "covariance is not symmetric";
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(0.5 * (C + C.transpose()));
  if (eig.eigenvalues().minCoeff() < -1e-12 * scale) {
    std::ostringstream s;
    s << "covariance is not positive semi-definite (eigenvalue " << eig.eigenvalues().minCoeff() << ")";
    return s.str();
  }
  return {};
}

// ---------------------------------------------------------------- localization
Localization localize(const PoseWithCovariance& robot_T_landmark, const RegistryEntry& entry,
                      const FloorCheckOptions& options) {
  if (auto why = validate_covariance(robot_T_landmark.covariance); !why.empty()) {
    throw Error("localize: robot_T_landmark " + why);
  }
  PoseWithCovariance map_T_landmark{entry.map_T_landmark, entry.covariance.value_or(Matrix6d::Zero())};
  Localization out;
  out.map_T_robot = compose(map_T_landmark, inverse(robot_T_landmark));
  out.check = robot_pose_from_landmark(entry.map_T_landmark, robot_T_landmark.pose, options);
  out.floor_covariance = floor_covariance(out.map_T_robot);
  return out;
}

}  // namespace qrl::map
