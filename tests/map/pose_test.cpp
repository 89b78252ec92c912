// Placement pose, robot pose from a landmark, covariance propagation and localization.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <random>

#include "map_test_support.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {
namespace {

Eigen::Isometry3d make_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Eigen::Matrix3d columns(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& z) {
  Eigen::Matrix3d R;
  R << x, y, z;
  return R;
}

Eigen::Isometry3d random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-2, 2);
  Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  return make_pose(q.normalized().toRotationMatrix(), Eigen::Vector3d(u(rng), u(rng), u(rng)));
}

TEST(Placement, FramesFromTheItem) {
  // Facing 0 (east): z_o = +x, x_o = up, y_o = z_o x x_o = -y (south: the viewer's left, looking west).
  const Eigen::Isometry3d east = placement_pose({'P', 1, {0, 150, 120, 0}});
  EXPECT_TRUE(east.linear().isApprox(columns({0, 0, 1}, {0, -1, 0}, {1, 0, 0}), 1e-12));
  EXPECT_TRUE(east.translation().isApprox(Eigen::Vector3d(0, 1.5, 1.2), 1e-12));
  // Facing 90 (north): z_o = +y, y_o = +x.
  const Eigen::Isometry3d north = placement_pose({'P', 2, {250, 0, 150, 90}});
  EXPECT_TRUE(north.linear().isApprox(columns({0, 0, 1}, {1, 0, 0}, {0, 1, 0}), 1e-12));
  // Any facing: a rotation whose z axis is horizontal at the facing angle.
  const Eigen::Isometry3d any = placement_pose({'P', 3, {10, 20, 30, 215}});
  EXPECT_NEAR(any.linear().determinant(), 1.0, 1e-12);
  EXPECT_NEAR(std::atan2(any.linear()(1, 2), any.linear()(0, 2)), deg2rad(215) - 2 * kPi, 1e-12);
  EXPECT_THROW(placement_pose({'w', 1, {0, 0, 100, 0}}), Error);

  EXPECT_TRUE(find_placement(test::test_room()).has_value());
  payload::NavigationLandmark none = test::test_room();
  none.items.pop_back();
  EXPECT_FALSE(find_placement(none).has_value());
}

TEST(RobotPose, HeadOnReadingGivesTheRobotPose) {
  // The test room's landmark hangs on the west wall at (0, 1.5), 1.2 m high, facing east. A robot at
  // (2.0, 1.5) facing west sees it 2 m ahead, 1.2 m up, its z axis pointing back at the robot and its
  // y axis to the robot's left. Built by hand, not from the code under test.
  const Eigen::Isometry3d map_T_landmark = *find_placement(test::test_room());
  const Eigen::Isometry3d robot_T_landmark =
      make_pose(columns({0, 0, 1}, {0, 1, 0}, {-1, 0, 0}), {2.0, 0, 1.2});
  const RobotPose r = robot_pose_from_landmark(map_T_landmark, robot_T_landmark);
  EXPECT_NEAR(r.floor.x, 2.0, 1e-12);
  EXPECT_NEAR(r.floor.y, 1.5, 1e-12);
  EXPECT_NEAR(std::abs(r.floor.yaw), kPi, 1e-12);
  EXPECT_NEAR(r.height_error, 0.0, 1e-12);
  EXPECT_NEAR(r.tilt, 0.0, 1e-7);
  EXPECT_TRUE(r.consistent) << r.message;
  EXPECT_TRUE(r.message.empty());
}

TEST(RobotPose, GeneralPoseRecovered) {
  const Eigen::Isometry3d map_T_landmark = placement_pose({'P', 1, {330, 80, 95, 200}});
  const Eigen::Isometry3d map_T_robot = to_isometry({1.2, 0.7, 0.4});
  const Eigen::Isometry3d robot_T_landmark = map_T_robot.inverse() * map_T_landmark;
  const RobotPose r = robot_pose_from_landmark(map_T_landmark, robot_T_landmark);
  EXPECT_NEAR(r.floor.x, 1.2, 1e-12);
  EXPECT_NEAR(r.floor.y, 0.7, 1e-12);
  EXPECT_NEAR(r.floor.yaw, 0.4, 1e-12);
  EXPECT_TRUE(r.map_T_robot.isApprox(map_T_robot, 1e-12));
  EXPECT_TRUE(r.consistent);
}

TEST(RobotPose, DisagreementsAreReported) {
  const Eigen::Isometry3d map_T_landmark = *find_placement(test::test_room());
  const Eigen::Isometry3d head_on = make_pose(columns({0, 0, 1}, {0, 1, 0}, {-1, 0, 0}), {2.0, 0, 1.2});

  // The robot measures the landmark 8 cm higher than the placement says: it comes out 8 cm under the floor.
  Eigen::Isometry3d higher = head_on;
  higher.translation().z() += 0.08;
  RobotPose r = robot_pose_from_landmark(map_T_landmark, higher);
  EXPECT_NEAR(r.height_error, -0.08, 1e-12);
  EXPECT_FALSE(r.consistent);
  EXPECT_NE(r.message.find("below"), std::string::npos);
  // Within a looser tolerance it is consistent.
  FloorCheckOptions loose;
  loose.height_tolerance = 0.10;
  EXPECT_TRUE(robot_pose_from_landmark(map_T_landmark, higher, loose).consistent);

  // A pitched detection (e.g. the other planar-ambiguity branch) tilts the robot.
  Eigen::Isometry3d pitched = head_on;
  pitched.linear() = Eigen::AngleAxisd(deg2rad(10), Eigen::Vector3d::UnitY()) * head_on.linear();
  r = robot_pose_from_landmark(map_T_landmark, pitched);
  EXPECT_NEAR(r.tilt, deg2rad(10), 1e-9);
  EXPECT_FALSE(r.consistent);
  EXPECT_NE(r.message.find("tilted"), std::string::npos);

  // A robot frame on the robot's top, 0.3 m up: the landmark appears 0.3 m lower.
  FloorCheckOptions top;
  top.robot_frame_height = 0.3;
  Eigen::Isometry3d from_top = head_on;
  from_top.translation().z() = 0.9;
  r = robot_pose_from_landmark(map_T_landmark, from_top, top);
  EXPECT_NEAR(r.height_error, 0.0, 1e-12);
  EXPECT_TRUE(r.consistent);
  EXPECT_FALSE(robot_pose_from_landmark(map_T_landmark, from_top).consistent);

  FloorCheckOptions bad;
  bad.height_tolerance = 0;
  EXPECT_NE(bad.validate().find("height_tolerance"), std::string::npos);
  EXPECT_THROW(robot_pose_from_landmark(map_T_landmark, head_on, bad), Error);
}

// ---------------------------------------------------------------- covariance algebra
TEST(PoseAlgebra, PerturbationRoundTrip) {
  std::mt19937 rng(7);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Isometry3d T = random_pose(rng);
    Vector6d d;
    for (int k = 0; k < 6; ++k) d[k] = std::uniform_real_distribution<double>(-0.5, 0.5)(rng);
    EXPECT_TRUE(difference(perturbed(T, d), T).isApprox(d, 1e-9));
  }
}

// Central differences of f at x in the perturbation convention.
template <class F>
Matrix6d numeric_jacobian(const Eigen::Isometry3d& x, F f) {
  const double h = 1e-6;
  const Eigen::Isometry3d y0 = f(x);
  Matrix6d J;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d[k] = h;
    J.col(k) = (difference(f(perturbed(x, d)), y0) - difference(f(perturbed(x, -d)), y0)) / (2 * h);
  }
  return J;
}

TEST(PoseAlgebra, JacobiansMatchFiniteDifferences) {
  std::mt19937 rng(11);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Isometry3d a = random_pose(rng), b = random_pose(rng);
    const ComposeJacobians J = compose_jacobians(a, b);
    const Matrix6d Ja = numeric_jacobian(a, [&](const Eigen::Isometry3d& x) { return x * b; });
    const Matrix6d Jb = numeric_jacobian(b, [&](const Eigen::Isometry3d& x) { return a * x; });
    const Matrix6d Ji =
        numeric_jacobian(a, [](const Eigen::Isometry3d& x) { return x.inverse(Eigen::Isometry); });
    EXPECT_LT((J.wrt_a_T_b - Ja).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((J.wrt_b_T_c - Jb).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((inverse_jacobian(a) - Ji).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(PoseAlgebra, FloorCovarianceOfATiltedBody) {
  const Eigen::Isometry3d T = make_pose(
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(-0.1, Eigen::Vector3d::UnitX()))
          .toRotationMatrix(),
      {1, 2, 0.1});
  Matrix6d A;
  A << 3, 1, 0, 2, 0, 1,  //
      0, 2, 1, 0, 1, 0,   //
      1, 0, 4, 0, 0, 2,   //
      0, 1, 0, 3, 1, 0,   //
      2, 0, 1, 0, 2, 1,   //
      0, 1, 0, 1, 0, 3;
  const Matrix6d C = 1e-4 * A * A.transpose();
  // Numeric Jacobian of (x, y, yaw).
  Eigen::Matrix<double, 3, 6> J;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d[k] = h;
    const FloorPose p = project_to_floor(perturbed(T, d)), m = project_to_floor(perturbed(T, -d));
    J.col(k) = Eigen::Vector3d(p.x - m.x, p.y - m.y, p.yaw - m.yaw) / (2 * h);
  }
  const Eigen::Matrix3d expected = J * C * J.transpose();
  EXPECT_LT((floor_covariance({T, C}) - expected).cwiseAbs().maxCoeff(), 1e-9);
  // A level body: the yaw variance is the variance about z.
  const Eigen::Matrix3d level = floor_covariance({to_isometry({1, 2, 0.3}), C});
  EXPECT_NEAR(level(2, 2), C(5, 5), 1e-15);
  EXPECT_NEAR(level(0, 2), C(0, 5), 1e-15);
}

TEST(PoseAlgebra, CovarianceValidation) {
  Matrix6d C = Matrix6d::Identity();
  EXPECT_TRUE(validate_covariance(C).empty());
  C(0, 1) = 0.5;
  EXPECT_NE(validate_covariance(C).find("symmetric"), std::string::npos);
  C = Matrix6d::Identity();
  C(2, 2) = -1;
  EXPECT_NE(validate_covariance(C).find("positive"), std::string::npos);
  C = Matrix6d::Identity();
  C(3, 3) = std::nan("");
  EXPECT_NE(validate_covariance(C).find("finite"), std::string::npos);
}

// ---------------------------------------------------------------- localization
TEST(Localize, PoseAndFirstOrderCovarianceAgainstMonteCarlo) {
  RegistryEntry entry;
  entry.id = 4;
  entry.map_T_landmark = placement_pose({'P', 1, {0, 150, 120, 0}});
  Matrix6d survey = Matrix6d::Zero();
  survey.diagonal() << 0.004, 0.003, 0.002, 0.003, 0.002, 0.004;
  survey = (survey * survey).eval();
  entry.covariance = survey;

  // Detection from a robot at (2.4, 1.1, yaw 2.9), i.e. slightly off-axis.
  const Eigen::Isometry3d map_T_robot = to_isometry({2.4, 1.1, 2.9});
  PoseWithCovariance detected;
  detected.pose = map_T_robot.inverse() * entry.map_T_landmark;
  Matrix6d A;
  A << 4, 1, 0, 0, 1, 0,  //
      1, 3, 0, 1, 0, 0,   //
      0, 0, 6, 0, 0, 1,   //
      0, 1, 0, 2, 0, 0,   //
      1, 0, 0, 0, 2, 0,   //
      0, 0, 1, 0, 0, 3;
  detected.covariance = 1e-5 * A * A.transpose();  // ~1 cm, ~0.6 deg

  const Localization loc = localize(detected, entry);
  EXPECT_TRUE(loc.map_T_robot.pose.isApprox(map_T_robot, 1e-12));
  EXPECT_NEAR(loc.check.floor.x, 2.4, 1e-12);
  EXPECT_NEAR(loc.check.floor.y, 1.1, 1e-12);
  EXPECT_NEAR(loc.check.floor.yaw, 2.9, 1e-12);
  EXPECT_TRUE(loc.check.consistent);

  // Monte Carlo: perturb both inputs with their covariances, collect the output's perturbations.
  std::mt19937 rng(2024);
  std::normal_distribution<double> n01;
  const Matrix6d Ld = detected.covariance.llt().matrixL(), Ls = survey.llt().matrixL();
  const int N = 20000;
  Matrix6d sample = Matrix6d::Zero();
  for (int i = 0; i < N; ++i) {
    Vector6d zd, zs;
    for (int k = 0; k < 6; ++k) {
      zd[k] = n01(rng);
      zs[k] = n01(rng);
    }
    const Eigen::Isometry3d d = perturbed(detected.pose, Ld * zd),
                            m = perturbed(entry.map_T_landmark, Ls * zs);
    const Vector6d e = difference(m * d.inverse(Eigen::Isometry), loc.map_T_robot.pose);
    sample += e * e.transpose();
  }
  sample /= N;
  const Matrix6d& C = loc.map_T_robot.covariance;
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(sample(k, k), C(k, k), 0.05 * C(k, k)) << "diagonal " << k;
  }
  EXPECT_LT((sample - C).norm(), 0.05 * C.norm());

  // Without the survey covariance the result is the detection's part alone, and smaller.
  RegistryEntry exact = entry;
  exact.covariance.reset();
  const Localization loc2 = localize(detected, exact);
  EXPECT_LT(loc2.map_T_robot.covariance.trace(), C.trace());
  const Matrix6d J = compose_jacobians(entry.map_T_landmark, detected.pose.inverse()).wrt_b_T_c *
                     inverse_jacobian(detected.pose);
  EXPECT_LT((loc2.map_T_robot.covariance - J * detected.covariance * J.transpose()).norm(), 1e-15);
  // The floor covariance of a level robot: x, y and the rotation about z.
  EXPECT_NEAR(loc.floor_covariance(2, 2), C(5, 5), 1e-12);
  EXPECT_NEAR(loc.floor_covariance(0, 1), C(0, 1), 1e-15);

  PoseWithCovariance bad = detected;
  bad.covariance(0, 0) = -1;
  EXPECT_THROW(localize(bad, entry), Error);
}

}  // namespace
}  // namespace qrl::map
