// The paper's R-T-R base: Table 4 vs equation (14), inverse kinematics and its singularity.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {
namespace {

double angle_diff(double a, double b) { return std::abs(wrap_angle(a - b)); }

TEST(MobileBase, Table4ChainEqualsClosedFormsOfEquation14) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ang(-2 * kPi, 2 * kPi), dist(-5.0, 5.0);
  for (DHConvention conv : {DHConvention::kModified, DHConvention::kStandard}) {
    const Chain c = mobile_base_chain(conv);
    ASSERT_EQ(c.dof(), 3);
    for (int k = 0; k < 1000; ++k) {
      const Eigen::Vector3d q(ang(rng), dist(rng), ang(rng));
      EXPECT_LT((c.base_T_end(q).matrix() - mobile_base_forward(q).matrix()).norm(), 1e-12);
      const auto J6 = c.jacobian(q);
      Eigen::Matrix3d planar;
      planar << J6.row(0), J6.row(1), J6.row(5);
      EXPECT_LT((planar - mobile_base_jacobian(q)).norm(), 1e-12);
      // A planar robot: no vz, no roll or pitch rates.
      EXPECT_LT(J6.row(2).norm() + J6.row(3).norm() + J6.row(4).norm(), 1e-12);
    }
  }
}

TEST(MobileBase, ClosedFormMatchesThePaperAtAPoint) {
  // theta1 = 30 deg, d = 2 m, theta3 = 45 deg: position (2 cos 30, 2 sin 30), heading 75 deg.
  const Eigen::Isometry3d T = mobile_base_forward({deg2rad(30), 2.0, deg2rad(45)});
  EXPECT_NEAR(T.translation().x(), std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(T.translation().y(), 1.0, 1e-12);
  EXPECT_NEAR(Pose2::from_isometry(T).yaw, deg2rad(75), 1e-12);
  EXPECT_NEAR(mobile_base_jacobian({0.3, 2.0, 0.1}).determinant(), -2.0, 1e-12);  // det J = -d
}

TEST(MobileBase, InverseInvertsForwardAwayFromTheSingularity) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> ang(-kPi, kPi), dist(1e-3, 10.0);
  for (int k = 0; k < 1000; ++k) {
    const Eigen::Vector3d q(ang(rng), dist(rng), ang(rng));
    const MobileBaseIk ik = mobile_base_inverse(Pose2::from_isometry(mobile_base_forward(q)));
    ASSERT_EQ(ik.status, KinematicsStatus::kOk);
    EXPECT_LT(angle_diff(ik.q[0], q[0]), 1e-9);
    EXPECT_NEAR(ik.q[1], q[1], 1e-12);
    EXPECT_LT(angle_diff(ik.q[2], q[2]), 1e-9);
  }
}

TEST(MobileBase, ForwardInvertsInverse) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> pos(-10.0, 10.0), ang(-kPi, kPi);
  for (int k = 0; k < 1000; ++k) {
    const Pose2 p{pos(rng), pos(rng), ang(rng)};
    const MobileBaseIk ik = mobile_base_inverse(p);
    ASSERT_EQ(ik.status, KinematicsStatus::kOk);
    EXPECT_GE(ik.q[1], 0.0);
    const Pose2 back = Pose2::from_isometry(mobile_base_forward(ik.q));
    EXPECT_NEAR(back.x, p.x, 1e-12);
    EXPECT_NEAR(back.y, p.y, 1e-12);
    EXPECT_LT(angle_diff(back.yaw, p.yaw), 1e-12);
  }
}

TEST(MobileBase, SingularityIsReportedAndKeepsThePreviousTheta1) {
  for (double r : {0.0, 5e-7}) {
    const Pose2 p{r, 0.0, 1.0};
    const MobileBaseIk ik = mobile_base_inverse(p, {.singular_radius = 1e-6, .previous_theta1 = 0.8});
    EXPECT_EQ(ik.status, KinematicsStatus::kSingular);
    EXPECT_DOUBLE_EQ(ik.q[0], 0.8);
    EXPECT_NEAR(ik.q[1], r, 1e-15);
    EXPECT_NEAR(ik.q[2], 0.2, 1e-12);  // theta3 = yaw - theta1: the heading is still exact
    const Pose2 back = Pose2::from_isometry(mobile_base_forward(ik.q));
    EXPECT_NEAR(back.yaw, 1.0, 1e-12);
    EXPECT_LT(std::hypot(back.x - p.x, back.y - p.y), 2e-6);
  }
  // Just outside the radius: regular.
  EXPECT_EQ(mobile_base_inverse({2e-6, 0, 0}).status, KinematicsStatus::kOk);
}

TEST(MobileBase, InverseVelocityInvertsTheJacobian) {
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> ang(-kPi, kPi), dist(0.01, 10.0), vel(-2.0, 2.0);
  for (int k = 0; k < 1000; ++k) {
    const Eigen::Vector3d q(ang(rng), dist(rng), ang(rng));
    const Eigen::Vector3d v(vel(rng), vel(rng), vel(rng));
    const MobileBaseRates r = mobile_base_inverse_velocity(q, v);
    ASSERT_EQ(r.status, KinematicsStatus::kOk);
    EXPECT_LT((mobile_base_jacobian(q) * r.q_dot - v).norm(), 1e-9);
  }
  // Singular: tangential motion unreachable, radial and rotation kept.
  const MobileBaseRates s = mobile_base_inverse_velocity({0.0, 0.0, 0.0}, {0.5, 0.3, 0.2});
  EXPECT_EQ(s.status, KinematicsStatus::kSingular);
  EXPECT_DOUBLE_EQ(s.q_dot[0], 0.0);
  EXPECT_DOUBLE_EQ(s.q_dot[1], 0.5);
  EXPECT_DOUBLE_EQ(s.q_dot[2], 0.2);
}

TEST(MobileBase, JointRatesOfAUnicycleReproduceItsArc) {
  // A robot driving at (v, omega) moves its R-T-R joints by the inverse velocity kinematics; Euler
  // integration of the joints must follow the exact arc of the unicycle.
  const Twist2 tw{0.4, 0.3};
  Pose2 start{1.0, 0.5, 0.2};
  Eigen::Vector3d q = mobile_base_inverse(start).q;
  const int n = 20000;
  const double T = 4.0, dt = T / n;
  for (int i = 0; i < n; ++i) {
    // Midpoint (RK2) step in joint space.
    auto rates = [&](const Eigen::Vector3d& qq) {
      const double yaw = qq[0] + qq[2];
      return mobile_base_inverse_velocity(qq, {tw.v * std::cos(yaw), tw.v * std::sin(yaw), tw.omega}).q_dot;
    };
    q += dt * rates(q + 0.5 * dt * rates(q));
  }
  const Pose2 joints = Pose2::from_isometry(mobile_base_forward(q));
  const Pose2 arc = integrate_arc(start, tw, T);
  EXPECT_NEAR(joints.x, arc.x, 1e-8);
  EXPECT_NEAR(joints.y, arc.y, 1e-8);
  EXPECT_LT(angle_diff(joints.yaw, arc.yaw), 1e-8);
}

TEST(Pose2, IsometryRoundTripAndWrap) {
  const Pose2 p{1.5, -2.0, 3.0};
  const Pose2 q = Pose2::from_isometry(p.to_isometry());
  EXPECT_NEAR(q.x, 1.5, 1e-15);
  EXPECT_NEAR(q.y, -2.0, 1e-15);
  EXPECT_NEAR(q.yaw, 3.0, 1e-15);
  EXPECT_NEAR(wrap_angle(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_angle(-kPi), kPi, 1e-12);  // (-pi, pi]
  EXPECT_NEAR(wrap_angle(-0.5), -0.5, 1e-15);
}

}  // namespace
}  // namespace qrl::robot
