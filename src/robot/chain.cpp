// General DH chains: forward kinematics, geometric Jacobian, composition.
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {
namespace {

Eigen::Isometry3d rot_z(double a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}
Eigen::Isometry3d rot_x(double a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return T;
}
Eigen::Isometry3d trans(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

double joint_theta(const DHLink& l, double q) {
  return l.theta + (l.joint == JointType::kRevolute ? q : 0.0);
}
double joint_d(const DHLink& l, double q) { return l.d + (l.joint == JointType::kPrismatic ? q : 0.0); }

// The part of the link transform before the joint acts, and the joint's own motion plus the rest.
// Standard: [mount] [Rz Tz Tx Rx]; modified: [mount Rx Tx] [Rz Tz]. The joint axis is the z axis of
// the frame reached by the first part.
Eigen::Isometry3d pre_joint(const DHLink& l) {
  if (l.convention == DHConvention::kModified) return l.mount * rot_x(l.alpha) * trans(l.a, 0, 0);
  return l.mount;
}
Eigen::Isometry3d post_joint(const DHLink& l, double q) {
  const Eigen::Isometry3d rz_tz = rot_z(joint_theta(l, q)) * trans(0, 0, joint_d(l, q));
  if (l.convention == DHConvention::kModified) return rz_tz;
  return rz_tz * trans(l.a, 0, 0) * rot_x(l.alpha);
}

void check_size(const Chain& c, const Eigen::VectorXd& q) {
  if (q.size() != c.dof()) {
    throw Error("robot chain: joint vector has " + std::to_string(q.size()) + " values, the chain has " +
                std::to_string(c.dof()) + " joints");
  }
}

}  // namespace

namespace {
DHLink make_link(double alpha, double a, double theta, double d, JointType j, DHConvention c) {
  DHLink l;
  l.alpha = alpha;
  l.a = a;
  l.theta = theta;
  l.d = d;
  l.joint = j;
  l.convention = c;
  return l;
}
}  // namespace

DHLink DHLink::revolute(double alpha, double a, double theta_offset, double d, DHConvention c) {
  return make_link(alpha, a, theta_offset, d, JointType::kRevolute, c);
}
DHLink DHLink::prismatic(double alpha, double a, double theta, double d_offset, DHConvention c) {
  return make_link(alpha, a, theta, d_offset, JointType::kPrismatic, c);
}
DHLink DHLink::fixed(double alpha, double a, double theta, double d, DHConvention c) {
  return make_link(alpha, a, theta, d, JointType::kFixed, c);
}

Eigen::Isometry3d DHLink::transform(double q) const { return pre_joint(*this) * post_joint(*this, q); }

int Chain::dof() const {
  int n = 0;
  for (const DHLink& l : links) n += l.has_variable() ? 1 : 0;
  return n;
}

ForwardKinematics Chain::forward(const Eigen::VectorXd& q) const {
  check_size(*this, q);
  ForwardKinematics fk;
  fk.base_T_link.reserve(links.size());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  int k = 0;
  for (const DHLink& l : links) {
    const double qi = l.has_variable() ? q[k++] : 0.0;
    T = T * l.transform(qi);
    fk.base_T_link.push_back(T);
  }
  fk.base_T_end = T * last_T_end;
  return fk;
}

Eigen::Matrix<double, 6, Eigen::Dynamic> Chain::jacobian(const Eigen::VectorXd& q) const {
  check_size(*this, q);
  const Eigen::Vector3d p_end = base_T_end(q).translation();
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, dof());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  int k = 0;
  for (const DHLink& l : links) {
    const double qi = l.has_variable() ? q[k] : 0.0;
    const Eigen::Isometry3d axis_frame = T * pre_joint(l);
    if (l.has_variable()) {
      const Eigen::Vector3d z = axis_frame.linear().col(2);
      if (l.joint == JointType::kRevolute) {
        J.col(k) << z.cross(p_end - axis_frame.translation()), z;
      } else {
        J.col(k) << z, Eigen::Vector3d::Zero();
      }
      ++k;
    }
    T = axis_frame * post_joint(l, qi);
  }
  return J;
}

Chain compose(const Chain& base, const Chain& arm, const Eigen::Isometry3d& base_end_T_arm_base) {
  Chain out;
  out.links = base.links;
  // Everything between the base's last link frame and the arm's first DH frame folds into the first
  // arm link's mount: base's tool frame, the mount, and the arm link's own mount.
  Eigen::Isometry3d carry = base.last_T_end * base_end_T_arm_base;
  for (const DHLink& l : arm.links) {
    DHLink moved = l;
    moved.mount = carry * l.mount;
    carry = Eigen::Isometry3d::Identity();
    out.links.push_back(moved);
  }
  // An arm without links is a pure fixed transform.
  out.last_T_end = carry * arm.last_T_end;
  return out;
}

}  // namespace qrl::robot
