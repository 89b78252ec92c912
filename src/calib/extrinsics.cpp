// Camera-to-robot extrinsics by pure rotation of the robot (paper section 3.2, equations 15-16).
#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <string>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::calib {
namespace {

Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

// The rotation nearest to M in the Frobenius norm (SVD: U diag(1, 1, det(U V^T)) V^T).
Eigen::Matrix3d project_to_so3(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

double rotation_angle(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0));
}

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

std::string fmt_deg(double rad) { return std::to_string(rad2deg(rad)); }

}  // namespace

// Written out exactly (the products of quarter turns, without the rounding of cos(90 deg)).
Eigen::Matrix3d paper_robot_R_target() {  // rot(Y, -90 deg) * rot(Z, 180 deg)
  return (Eigen::Matrix3d() << 0, 0, -1, 0, -1, 0, -1, 0, 0).finished();
}
Eigen::Matrix3d upright_landmark_robot_R_target() {  // rot(Y, -90 deg)
  return (Eigen::Matrix3d() << 0, 0, -1, 0, 1, 0, 1, 0, 0).finished();
}

std::string ExtrinsicsInput::validate() const {
  if (!finite(cam_T_target_before)) return "the 'before' target pose is not finite";
  if (cam_T_target_before.translation().z() <= 0.0)
    return "the 'before' target pose is not in front of the camera";
  if (after.empty()) return "no rotated view: at least one image after a rotation of the robot is needed";
  if (!std::isfinite(min_angle) || min_angle <= 0.0) return "min_angle must be finite and > 0";
  for (size_t k = 0; k < after.size(); ++k) {
    const std::string name = "rotated view " + std::to_string(k + 1);
    const double a = after[k].angle;
    if (!std::isfinite(a)) return name + ": the angle is not finite";
    // det of the x-y block of (RR_R* - I) is 4 sin^2(theta / 2): zero for theta = 0 (mod 360 deg).
    if (std::abs(std::sin(a / 2.0)) < std::sin(min_angle / 2.0)) {
      return name + ": rotation angle " + fmt_deg(a) + " deg is (nearly) 0 modulo 360 deg; below " +
             fmt_deg(min_angle) + " deg the camera's x, y position is undetermined";
    }
    if (!finite(after[k].cam_T_target)) return name + ": the target pose is not finite";
    if (after[k].cam_T_target.translation().z() <= 0.0)
      return name + ": the target pose is not in front of the camera";
  }
  const Eigen::Matrix3d& R = robot_R_target;
  if (!R.allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      std::abs(R.determinant() - 1.0) > 1e-6) {
    return "robot_R_target (RR_o) is not a rotation matrix";
  }
  if (!target_height)
    return "the target height H_o is missing (height of the target's origin above the floor, m)";
  if (!std::isfinite(*target_height) || *target_height <= 0.0)
    return "the target height H_o must be finite and > 0 (m)";
  if (origin == RobotOrigin::kTopSurface && !robot_height) {
    return "the robot height H_R is missing (height of the robot's top surface above the floor, m): the "
           "robot "
           "frame's origin was put on the top surface";
  }
  if (robot_height && (!std::isfinite(*robot_height) || *robot_height <= 0.0)) {
    return "the robot height H_R must be finite and > 0 (m)";
  }
  return {};
}

ExtrinsicsResult calibrate_extrinsics(const ExtrinsicsInput& in) {
  if (std::string e = in.validate(); !e.empty()) throw Error("extrinsic calibration: " + e);
  ExtrinsicsResult res;
  const Eigen::Matrix3d& RR_o = in.robot_R_target;

  // Rotation. The target stays fixed in the world while the robot turns by theta about z_R, so in the
  // turned frame {R*} the target's orientation is Rz(theta)^T RR_o and each view gives
  // RR_c = Rz(theta)^T RR_o cR_o^T; average the estimates (chordal mean) and project onto SO(3).
  std::vector<Eigen::Matrix3d> estimates;
  estimates.push_back(RR_o * in.cam_T_target_before.linear().transpose());
  for (const RotatedView& v : in.after) {
    estimates.push_back(rot_z(v.angle).transpose() * RR_o * v.cam_T_target.linear().transpose());
  }
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const Eigen::Matrix3d& E : estimates) sum += E;
  const Eigen::Matrix3d RR_c = project_to_so3(sum);
  for (const Eigen::Matrix3d& E : estimates)
    res.rotation_residuals.push_back(rotation_angle(E * RR_c.transpose()));

  // Translation x, y from (16): (RR_R* - I) Rt_c = RR_c ct_o - RR_R* RR_c c*t_o, the x-y rows of each
  // rotation stacked (the z row of RR_R* - I is zero).
  const Eigen::Vector3d ct_o = in.cam_T_target_before.translation();
  const int n = static_cast<int>(in.after.size());
  Eigen::MatrixXd A(2 * n, 2);
  Eigen::VectorXd b(2 * n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Matrix3d Rz = rot_z(in.after[k].angle);
    const Eigen::Vector3d rhs = RR_c * ct_o - Rz * RR_c * in.after[k].cam_T_target.translation();
    A.block<2, 2>(2 * k, 0) = (Rz - Eigen::Matrix3d::Identity()).topLeftCorner<2, 2>();
    b.segment<2>(2 * k) = rhs.head<2>();
    res.z_residuals.push_back(rhs.z());  // must be 0: a pure rotation about z keeps heights
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::Vector2d xy = svd.solve(b);
  res.xy_condition = svd.singularValues()(0) / svd.singularValues()(1);
  res.xy_noise_gain = 1.0 / svd.singularValues()(1);
  const Eigen::VectorXd r = A * xy - b;
  for (int k = 0; k < n; ++k) res.xy_residuals.emplace_back(r.segment<2>(2 * k));

  // z from the heights: the target's origin is H_o above the floor, i.e. at height h in {R}; the
  // camera sits (RR_c c t_o)_z below it. Every view gives an estimate (rotation about z keeps it).
  const double h =
      in.origin == RobotOrigin::kFloor ? *in.target_height : *in.target_height - *in.robot_height;
  std::vector<double> zs;
  zs.push_back(h - (RR_c * ct_o).z());
  for (const RotatedView& v : in.after) zs.push_back(h - (RR_c * v.cam_T_target.translation()).z());
  double z = 0.0;
  for (double zi : zs) z += zi;
  z /= static_cast<double>(zs.size());
  res.z_spread = *std::max_element(zs.begin(), zs.end()) - *std::min_element(zs.begin(), zs.end());

  res.robot_T_cam.linear() = RR_c;
  res.robot_T_cam.translation() << xy, z;
  res.camera_height_above_floor = in.origin == RobotOrigin::kFloor ? z : z + *in.robot_height;
  if (in.robot_height) res.camera_height_above_top = res.camera_height_above_floor - *in.robot_height;
  return res;
}

Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& R) {
  if (std::hypot(R(2, 1), R(2, 2)) < 1e-12) {
    // Gimbal lock (pitch = +-90 deg): only roll -+ yaw is defined; put it all in yaw.
    const double pitch = R(2, 0) < 0 ? kPi / 2 : -kPi / 2;
    return {0.0, pitch, std::atan2(-R(0, 1), R(1, 1))};
  }
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double pitch = std::atan2(-R(2, 0), std::hypot(R(2, 1), R(2, 2)));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return {roll, pitch, yaw};
}

Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace qrl::calib
