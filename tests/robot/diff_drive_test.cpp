// Differential drive: wheel round trips, exact arcs vs fine Euler, limits, slip/noise simulation.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "qrlandmark/common.hpp"
#include "qrlandmark/robot.hpp"

namespace qrl::robot {
namespace {

double angle_diff(double a, double b) { return std::abs(wrap_angle(a - b)); }

Pose2 euler(Pose2 p, const Twist2& t, double T, int n) {
  const double dt = T / n;
  for (int i = 0; i < n; ++i) {
    p.x += t.v * std::cos(p.yaw) * dt;
    p.y += t.v * std::sin(p.yaw) * dt;
    p.yaw += t.omega * dt;
  }
  p.yaw = wrap_angle(p.yaw);
  return p;
}

double pose_error(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x - b.x, a.y - b.y) + angle_diff(a.yaw, b.yaw);
}

TEST(DiffDrive, WheelSpeedsRoundTrip) {
  const DiffDrive dd;
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int k = 0; k < 1000; ++k) {
    const Twist2 t{u(rng), u(rng)};
    const Twist2 back = dd.to_twist(dd.to_wheels(t));
    EXPECT_NEAR(back.v, t.v, 1e-12);
    EXPECT_NEAR(back.omega, t.omega, 1e-12);
    const WheelSpeeds w{u(rng), u(rng)};
    const WheelSpeeds wb = dd.to_wheels(dd.to_twist(w));
    EXPECT_NEAR(wb.left, w.left, 1e-12);
    EXPECT_NEAR(wb.right, w.right, 1e-12);
  }
  // Turning on the spot to the left: the right wheel forward, the left one backward (REP-103).
  const WheelSpeeds spin = dd.to_wheels({0.0, 1.0});
  EXPECT_NEAR(spin.right, 0.5 * 0.33 / 0.0975, 1e-12);
  EXPECT_NEAR(spin.left, -spin.right, 1e-12);
}

TEST(DiffDrive, ArcIntegrationMatchesFineEuler) {
  const Pose2 start{0.3, -0.2, 0.7};
  for (const Twist2 t : {Twist2{0.5, 0.8}, Twist2{-0.3, 1.5}, Twist2{0.4, -2.0}, Twist2{0.6, 0.0},
                         Twist2{0.0, 1.2}, Twist2{1.0, 1e-9}}) {
    const double T = 3.0;
    const Pose2 arc = integrate_arc(start, t, T);
    const double e1 = pose_error(euler(start, t, T, 100000), arc);
    const double e2 = pose_error(euler(start, t, T, 200000), arc);
    EXPECT_LT(e2, 5e-5) << "v " << t.v << " omega " << t.omega;
    // Euler converges to the arc at first order: doubling the steps halves the gap.
    if (e1 > 1e-10) {
      EXPECT_NEAR(e1 / e2, 2.0, 0.05) << "v " << t.v << " omega " << t.omega;
    }
  }
}

TEST(DiffDrive, ArcIsExactOnAFullCircleAndContinuousAtZeroOmega) {
  const Pose2 start{1.0, 2.0, 0.3};
  const Twist2 t{0.5, 0.25};
  const Pose2 full = integrate_arc(start, t, 2 * kPi / t.omega);
  EXPECT_LT(pose_error(full, start), 1e-12);
  // Half circle: diametrically opposite at distance 2 v / omega, heading reversed.
  const Pose2 half = integrate_arc(start, t, kPi / t.omega);
  EXPECT_NEAR(std::hypot(half.x - start.x, half.y - start.y), 2 * t.v / t.omega, 1e-12);
  EXPECT_LT(angle_diff(half.yaw, start.yaw + kPi), 1e-12);
  // omega -> 0: the series branch joins the straight line and the exact arc smoothly.
  const Pose2 line = integrate_arc(start, {0.5, 0.0}, 2.0);
  EXPECT_NEAR(line.x, 1.0 + std::cos(0.3), 1e-15);
  EXPECT_NEAR(line.y, 2.0 + std::sin(0.3), 1e-15);
  for (double w : {1e-12, 1e-8, 4.9e-5, 5.1e-5, 1e-3}) {
    const Pose2 p = integrate_arc(start, {0.5, w}, 2.0);
    // Closed form with division by omega, fine for these omegas in long double.
    const long double R = 0.5L / w, th = 0.3L, dth = static_cast<long double>(w) * 2.0L;
    const double x = static_cast<double>(1.0L + R * (std::sin(th + dth) - std::sin(th)));
    const double y = static_cast<double>(2.0L - R * (std::cos(th + dth) - std::cos(th)));
    EXPECT_NEAR(p.x, x, w < 1e-7 ? 1e-8 : 1e-13) << w;
    EXPECT_NEAR(p.y, y, w < 1e-7 ? 1e-8 : 1e-13) << w;
  }
}

TEST(DiffDrive, WheelTravelOdometryEqualsTheArcOfTheTwist) {
  const DiffDrive dd;
  const Twist2 t{0.35, -0.6};
  const WheelSpeeds w = dd.to_wheels(t);
  const double dt = 0.7, r = dd.params().wheel_radius;
  const Pose2 a =
      integrate_wheel_travel({0, 0, 1}, r * w.left * dt, r * w.right * dt, dd.params().track_width);
  const Pose2 b = integrate_arc({0, 0, 1}, t, dt);
  EXPECT_LT(pose_error(a, b), 1e-14);
}

bool within_limits(const DiffDrive& dd, const Twist2& out, const Twist2& cur, double dt) {
  const DriveLimits& L = dd.params().limits;
  const WheelSpeeds w = dd.to_wheels(out);
  const double tol = 1e-9;
  return std::abs(out.v) <= L.max_speed + tol && std::abs(out.omega) <= L.max_yaw_rate + tol &&
         std::abs(w.left) <= L.max_wheel_speed + tol && std::abs(w.right) <= L.max_wheel_speed + tol &&
         std::abs(out.v - cur.v) <= L.max_accel * dt + tol &&
         std::abs(out.omega - cur.omega) <= L.max_yaw_accel * dt + tol;
}

TEST(DiffDriveLimit, ReachableCommandsPassUnchanged) {
  const DiffDrive dd;
  const Twist2 out = dd.limit({0.30, 0.5}, {0.28, 0.45}, 0.1);
  EXPECT_DOUBLE_EQ(out.v, 0.30);
  EXPECT_DOUBLE_EQ(out.omega, 0.5);
}

TEST(DiffDriveLimit, ScalesDownAlongTheCommandKeepingCurvature) {
  const DiffDrive dd;
  const DriveLimits& L = dd.params().limits;
  // From rest, one 0.1 s step: the acceleration limit binds.
  const Twist2 a = dd.limit({0.6, 1.0}, {0, 0}, 0.1);
  EXPECT_NEAR(a.v, L.max_accel * 0.1, 1e-12);
  EXPECT_NEAR(a.omega / a.v, 1.0 / 0.6, 1e-12);
  // Steady state (current = the scaled command) with a command beyond the wheel limit.
  const Twist2 cmd{0.7, 1.9};
  Twist2 cur{0, 0};
  for (int i = 0; i < 200; ++i) cur = dd.limit(cmd, cur, 0.05);
  const WheelSpeeds w = dd.to_wheels(cur);
  EXPECT_NEAR(std::max(std::abs(w.left), std::abs(w.right)), L.max_wheel_speed, 1e-9);
  EXPECT_NEAR(cur.omega / cur.v, cmd.omega / cmd.v, 1e-9);
  // Too fast a yaw rate: scaled to max_yaw_rate, curvature kept.
  const Twist2 spin = dd.limit({0.1, 5.0}, {0.04, 2.0}, 0.1);
  EXPECT_NEAR(spin.omega, L.max_yaw_rate, 1e-12);
  EXPECT_NEAR(spin.v, 0.04, 1e-12);
}

TEST(DiffDriveLimit, RandomCommandsAlwaysRespectEveryLimit) {
  const DiffDrive dd;
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> cmd(-4.0, 4.0), dtd(0.005, 0.5);
  Twist2 cur{0, 0};
  int curvature_kept = 0, n = 20000;
  for (int k = 0; k < n; ++k) {
    const Twist2 c{cmd(rng) * 0.5, cmd(rng)};
    const double dt = dtd(rng);
    const Twist2 out = dd.limit(c, cur, dt);
    ASSERT_TRUE(within_limits(dd, out, cur, dt)) << k;
    // Either the curvature is kept (out parallel to the command, same direction) or the output is the
    // nearest reachable point; in both cases it must not move away from the command.
    if (std::abs(out.v * c.omega - out.omega * c.v) < 1e-9 && out.v * c.v >= 0 && out.omega * c.omega >= 0) {
      ++curvature_kept;
    }
    cur = out;
  }
  EXPECT_GT(curvature_kept, n / 10);
}

TEST(DiffDriveLimit, ConvergesToTheCommandOverSteps) {
  const DiffDrive dd;
  Twist2 cur{0.5, -1.5};
  const Twist2 cmd{-0.2, 0.8};  // reversing: out of reach for several steps
  for (int i = 0; i < 100; ++i) {
    const Twist2 out = dd.limit(cmd, cur, 0.05);
    ASSERT_TRUE(within_limits(dd, out, cur, 0.05));
    cur = out;
  }
  EXPECT_NEAR(cur.v, cmd.v, 1e-12);
  EXPECT_NEAR(cur.omega, cmd.omega, 1e-12);
}

TEST(DiffDriveLimit, BrakesAsHardAsAllowedWhenAboveTheLimits) {
  DiffDriveParams p;
  p.limits.max_speed = 0.3;
  const DiffDrive dd(p);
  const Twist2 out = dd.limit({1.0, 0.0}, {0.6, 0.0}, 0.1);  // already faster than allowed
  EXPECT_NEAR(out.v, 0.6 - p.limits.max_accel * 0.1, 1e-12);
}

TEST(DiffDrive, BadParametersAreNamed) {
  DiffDriveParams p;
  p.track_width = 0.0;
  try {
    DiffDrive dd(p);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("track_width"), std::string::npos);
  }
  p = {};
  p.limits.max_accel = -1;
  EXPECT_NE(p.validate().find("max_accel"), std::string::npos);
  const DiffDrive dd;
  EXPECT_THROW(dd.limit({0, 0}, {0, 0}, 0.0), Error);
  OdometryNoise n;
  n.slip_sigma = -0.1;
  EXPECT_NE(n.validate().find("slip_sigma"), std::string::npos);
  EXPECT_THROW(DiffDriveSimulator(dd, n, 1), Error);
}

TEST(DiffDriveSimulator, NoNoiseMeansOdometryIsTruth) {
  const DiffDrive dd;
  DiffDriveSimulator sim(dd, {}, 7, {1, 2, 0.5});
  for (int i = 0; i < 500; ++i) sim.step(Twist2{0.4, std::sin(i * 0.01)}, 0.02);
  EXPECT_LT(pose_error(sim.odom_T_base(), sim.odom_T_base_true()), 1e-12);
}

TEST(DiffDriveSimulator, SystematicWheelErrorCurvesTheTruePath) {
  const DiffDrive dd;
  OdometryNoise n;
  n.left_scale_error = 0.01;  // left wheel 1% larger: the robot veers right
  DiffDriveSimulator sim(dd, n, 7);
  for (int i = 0; i < 100; ++i) sim.step(Twist2{0.5, 0.0}, 0.1);  // 5 m straight, as odometry sees it
  EXPECT_NEAR(sim.odom_T_base().x, 5.0, 1e-12);
  EXPECT_NEAR(sim.odom_T_base().yaw, 0.0, 1e-15);
  // True heading change = (s_r - s_l) / b = -0.01 * 5 / b.
  EXPECT_NEAR(sim.odom_T_base_true().yaw, -0.01 * 5.0 / dd.params().track_width, 1e-12);
  EXPECT_LT(sim.odom_T_base_true().y, -0.1);
}

TEST(DiffDriveSimulator, SeededAndWithTheModelledVariance) {
  const DiffDrive dd;
  OdometryNoise n;
  n.k_left = n.k_right = 1e-4;  // variance 1e-4 m^2 per metre and wheel
  auto run = [&](std::uint64_t seed) {
    DiffDriveSimulator sim(dd, n, seed);
    for (int i = 0; i < 100; ++i) sim.step(Twist2{0.5, 0.0}, 0.04);  // 2 m
    return sim.odom_T_base_true();
  };
  const Pose2 p3 = run(3), p3again = run(3), p4 = run(4);
  EXPECT_EQ(p3.x, p3again.x);
  EXPECT_EQ(p3.yaw, p3again.yaw);
  EXPECT_NE(p3.x, p4.x);
  // Straight 2 m: x = sum (s_l + s_r) / 2, var(x) ~= (k_l + k_r) D / 4 (heading errors are second order
  // in x); var(yaw) = (k_l + k_r) D / b^2.
  const int runs = 1000;
  double sx = 0, sxx = 0, sy = 0, syy = 0;
  for (int s = 0; s < runs; ++s) {
    const Pose2 p = run(100 + s);
    sx += p.x - 2.0;
    sxx += (p.x - 2.0) * (p.x - 2.0);
    sy += p.yaw;
    syy += p.yaw * p.yaw;
  }
  const double var_x = sxx / runs - (sx / runs) * (sx / runs);
  const double var_yaw = syy / runs - (sy / runs) * (sy / runs);
  const double b = dd.params().track_width;
  EXPECT_NEAR(var_x / (2e-4 * 2.0 / 4.0), 1.0, 0.15);
  EXPECT_NEAR(var_yaw / (2e-4 * 2.0 / (b * b)), 1.0, 0.15);
}

}  // namespace
}  // namespace qrl::robot

TEST(OdometryNoise, ScaledMultipliesTheErrorsAndTheVariancesBySquared) {
  const qrl::robot::OdometryNoise n{0.002, -0.002, 0.005, 0.01, 1e-5, 2e-5};
  const auto h = n.scaled(0.5);
  EXPECT_DOUBLE_EQ(h.left_scale_error, 0.001);
  EXPECT_DOUBLE_EQ(h.right_scale_error, -0.001);
  EXPECT_DOUBLE_EQ(h.track_error, 0.0025);
  EXPECT_DOUBLE_EQ(h.slip_sigma, 0.005);
  EXPECT_DOUBLE_EQ(h.k_left, 2.5e-6);
  EXPECT_DOUBLE_EQ(h.k_right, 5e-6);
  const auto z = n.scaled(0.0);
  EXPECT_EQ(z.track_error, 0.0);
  EXPECT_EQ(z.k_right, 0.0);
}
