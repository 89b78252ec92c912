// General DH chains: link matrices, geometric Jacobian vs finite differences, composition.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {
namespace {

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Eigen::Isometry3d random_isometry(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
  T.translation() << u(rng), u(rng), u(rng);
  return T;
}

// Central differences of the end pose: linear part d p / dq, angular part vee(dR R^T).
Eigen::Matrix<double, 6, Eigen::Dynamic> numeric_jacobian(const Chain& c, const Eigen::VectorXd& q) {
  const double h = 1e-6;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, c.dof());
  for (int i = 0; i < c.dof(); ++i) {
    Eigen::VectorXd qp = q, qm = q;
    qp[i] += h;
    qm[i] -= h;
    const Eigen::Isometry3d Tp = c.base_T_end(qp), Tm = c.base_T_end(qm);
    J.col(i).head<3>() = (Tp.translation() - Tm.translation()) / (2 * h);
    J.col(i).tail<3>() = rotation_log(Tp.linear() * Tm.linear().transpose()) / (2 * h);
  }
  return J;
}

TEST(DHLink, StandardMatchesTextbookMatrix) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int k = 0; k < 100; ++k) {
    const DHLink l = DHLink::revolute(u(rng), u(rng), u(rng), u(rng));
    const double q = u(rng), t = l.theta + q, al = l.alpha;
    Eigen::Matrix4d M;
    M << std::cos(t), -std::sin(t) * std::cos(al), std::sin(t) * std::sin(al), l.a * std::cos(t),  //
        std::sin(t), std::cos(t) * std::cos(al), -std::cos(t) * std::sin(al), l.a * std::sin(t),   //
        0, std::sin(al), std::cos(al), l.d,                                                        //
        0, 0, 0, 1;
    EXPECT_LT((l.transform(q).matrix() - M).norm(), 1e-12);
  }
}

TEST(DHLink, ModifiedMatchesCraigMatrix) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int k = 0; k < 100; ++k) {
    const DHLink l = DHLink::prismatic(u(rng), u(rng), u(rng), u(rng), DHConvention::kModified);
    const double q = u(rng), t = l.theta, al = l.alpha, d = l.d + q;
    Eigen::Matrix4d M;
    M << std::cos(t), -std::sin(t), 0, l.a,                                                        //
        std::sin(t) * std::cos(al), std::cos(t) * std::cos(al), -std::sin(al), -std::sin(al) * d,  //
        std::sin(t) * std::sin(al), std::cos(t) * std::sin(al), std::cos(al), std::cos(al) * d,    //
        0, 0, 0, 1;
    EXPECT_LT((l.transform(q).matrix() - M).norm(), 1e-12);
  }
}

TEST(DHLink, FixedLinkIgnoresTheVariable) {
  const DHLink l = DHLink::fixed(0.3, 0.2, 0.1, 0.5);
  EXPECT_FALSE(l.has_variable());
  EXPECT_LT((l.transform(0.0).matrix() - l.transform(7.0).matrix()).norm(), 1e-15);
}

Chain random_chain(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  std::uniform_int_distribution<int> kind(0, 5), n_links(1, 7);
  Chain c;
  const int n = n_links(rng);
  for (int i = 0; i < n; ++i) {
    DHLink l = DHLink::revolute(u(rng), u(rng), u(rng), u(rng));
    const int k = kind(rng);
    l.joint = k < 3 ? JointType::kRevolute : (k < 5 ? JointType::kPrismatic : JointType::kFixed);
    l.convention = (k % 2 == 0) ? DHConvention::kStandard : DHConvention::kModified;
    if (kind(rng) == 0) l.mount = random_isometry(rng);
    c.links.push_back(l);
  }
  c.last_T_end = random_isometry(rng);
  return c;
}

TEST(Chain, GeometricJacobianMatchesFiniteDifferencesOnRandomMixedChains) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  int prismatic = 0, revolute = 0, fixed = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Chain c = random_chain(rng);
    for (const DHLink& l : c.links) {
      prismatic += l.joint == JointType::kPrismatic;
      revolute += l.joint == JointType::kRevolute;
      fixed += l.joint == JointType::kFixed;
    }
    Eigen::VectorXd q(c.dof());
    for (int i = 0; i < q.size(); ++i) q[i] = u(rng);
    const auto J = c.jacobian(q);
    ASSERT_EQ(J.cols(), c.dof());
    EXPECT_LT((J - numeric_jacobian(c, q)).norm(), 1e-7) << "trial " << trial;
  }
  EXPECT_GT(prismatic, 100);  // the random chains really mix joint kinds
  EXPECT_GT(revolute, 100);
  EXPECT_GT(fixed, 20);
}

TEST(Chain, LinkFramesAreTheRunningProducts) {
  std::mt19937 rng(4);
  const Chain c = random_chain(rng);
  Eigen::VectorXd q = Eigen::VectorXd::Constant(c.dof(), 0.4);
  const ForwardKinematics fk = c.forward(q);
  ASSERT_EQ(fk.base_T_link.size(), c.links.size());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (size_t i = 0, k = 0; i < c.links.size(); ++i) {
    T = T * c.links[i].transform(c.links[i].has_variable() ? q[static_cast<Eigen::Index>(k++)] : 0.0);
    EXPECT_LT((fk.base_T_link[i].matrix() - T.matrix()).norm(), 1e-12);
  }
  EXPECT_LT((fk.base_T_end.matrix() - (T * c.last_T_end).matrix()).norm(), 1e-12);
}

TEST(Chain, WrongJointCountThrows) {
  const Chain c = mobile_base_chain();
  EXPECT_THROW(c.forward(Eigen::VectorXd::Zero(2)), Error);
  EXPECT_THROW(c.jacobian(Eigen::VectorXd::Zero(4)), Error);
}

// A 2-link planar arm (shoulder, elbow; links 0.30 m and 0.25 m) in standard DH.
Chain planar_arm() {
  Chain arm;
  arm.links = {DHLink::revolute(0, 0.30, 0, 0), DHLink::revolute(0, 0.25, 0, 0)};
  return arm;
}

TEST(Compose, MobileBaseWithPlanarArmIsA5DofChain) {
  const Chain base = mobile_base_chain();
  const Chain arm = planar_arm();
  // Arm base 0.1 m ahead of the robot's axis and 0.4 m up, its joints about the robot's y axis so
  // the arm moves in the robot's vertical x-z plane.
  Eigen::Isometry3d R_T_arm = Eigen::Isometry3d::Identity();
  R_T_arm.translation() << 0.1, 0.0, 0.4;
  R_T_arm.linear() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Chain whole = compose(base, arm, R_T_arm);
  ASSERT_EQ(whole.dof(), 5);
  ASSERT_EQ(whole.links.size(), 5u);

  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ang(-kPi, kPi), dist(0.1, 5.0);
  for (int k = 0; k < 200; ++k) {
    Eigen::Vector3d qb(ang(rng), dist(rng), ang(rng));
    Eigen::Vector2d qa(ang(rng), ang(rng));
    Eigen::VectorXd q(5);
    q << qb, qa;
    const ForwardKinematics fk = whole.forward(q);
    const Eigen::Isometry3d expected = base.base_T_end(qb) * R_T_arm * arm.base_T_end(qa);
    EXPECT_LT((fk.base_T_end.matrix() - expected.matrix()).norm(), 1e-12);
    // The base's own frames are kept: frame 3 of the composition is the robot frame (eq. 14).
    EXPECT_LT((fk.base_T_link[2].matrix() - mobile_base_forward(qb).matrix()).norm(), 1e-12);
    EXPECT_LT((whole.jacobian(q) - numeric_jacobian(whole, q)).norm(), 1e-7);
  }
  // The planar arm alone: its tip is where the textbook closed form says.
  const double q1 = 0.3, q2 = -0.7;
  const Eigen::Vector3d tip = arm.base_T_end(Eigen::Vector2d(q1, q2)).translation();
  EXPECT_NEAR(tip.x(), 0.30 * std::cos(q1) + 0.25 * std::cos(q1 + q2), 1e-12);
  EXPECT_NEAR(tip.y(), 0.30 * std::sin(q1) + 0.25 * std::sin(q1 + q2), 1e-12);
}

TEST(Compose, CarriesToolFramesAndArmMounts) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 50; ++k) {
    const Chain a = random_chain(rng), b = random_chain(rng);
    const Eigen::Isometry3d M = random_isometry(rng);
    const Chain ab = compose(a, b, M);
    ASSERT_EQ(ab.dof(), a.dof() + b.dof());
    Eigen::VectorXd qa(a.dof()), qb(b.dof()), q(ab.dof());
    for (int i = 0; i < qa.size(); ++i) qa[i] = u(rng);
    for (int i = 0; i < qb.size(); ++i) qb[i] = u(rng);
    q << qa, qb;
    const Eigen::Isometry3d expected = a.base_T_end(qa) * M * b.base_T_end(qb);
    EXPECT_LT((ab.base_T_end(q).matrix() - expected.matrix()).norm(), 1e-11);
  }
  // An arm without links is a fixed tool.
  Chain tool;
  tool.last_T_end.translation() << 0, 0, 0.2;
  const Chain base = mobile_base_chain();
  const Chain with_tool = compose(base, tool);
  const Eigen::Vector3d q(0.2, 1.0, 0.3);
  EXPECT_LT((with_tool.base_T_end(q).translation() -
             (mobile_base_forward(q).translation() + Eigen::Vector3d(0, 0, 0.2)))
                .norm(),
            1e-12);
}

}  // namespace
}  // namespace qrl::robot
