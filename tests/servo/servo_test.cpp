// The approach law on the kinematic model (no rendering): Lyapunov decrease, limits, field of view,
// convergence from many starts; the desired pose from a desired image; the IBVS baseline.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/servo.hpp"

namespace {

using qrl::robot::Pose2;
using qrl::robot::Twist2;
namespace sv = qrl::servo;

constexpr double kDt = 1.0 / 15.0;
constexpr double kReading = 0.8;

// A start d metres from the landmark, seen at `view_deg` off its normal, heading offset from the
// direction to the landmark by `offset_deg`.
Pose2 start(double d, double view_deg, double offset_deg) {
  const double psi = qrl::deg2rad(view_deg);
  return {d * std::cos(psi), d * std::sin(psi), qrl::robot::wrap_angle(psi + qrl::kPi + qrl::deg2rad(offset_deg))};
}

struct Trajectory {
  Pose2 end;
  bool fov_kept = true;
  bool limits_kept = true;
  bool rho_monotone = true;     // V = rho^2 / 2 never grows (the range subsystem's Lyapunov function)
  bool phi_monotone = true;     // nor the view-angle error
  bool eb_decays = true;        // the bearing error decays where the law is not limited
  double worst_margin = 1e9;  // min over the run of (half FOV - |bearing| - asin(R / r)), rad
  int steps = 0;
};

// The desired pose for a start (the feasible view angle) and the start itself.
struct Case {
  Pose2 start, goal;
};
Case make_case(double d, double view_deg, double offset_fraction) {
  const sv::Setup setup;
  const sv::FovOptions fov;
  const double view = qrl::deg2rad(view_deg);
  const Pose2 s0 = start(d, view_deg, 0);
  const sv::Bearing b0 = sv::landmark_bearing(setup, s0);
  // The heading offset as a fraction of the bound at the start: the landmark starts in view.
  const double offset = offset_fraction * sv::bearing_bound(setup, fov, b0.range);
  const Pose2 s{s0.x, s0.y, qrl::robot::wrap_angle(s0.yaw + offset)};
  return {s, sv::reading_pose(setup, kReading, sv::feasible_view_angle(setup, view, b0.range, kReading, fov))};
}

Trajectory simulate(const Pose2& s0, const Pose2& goal, double seconds, const sv::ApproachOptions& opt = {}) {
  const sv::Setup setup;
  const double half_fov = std::atan(320.0 / setup.camera.fx());
  const double R = setup.geometry.extent_radius();
  const auto& lim = opt.drive.limits;
  Trajectory run;
  Pose2 p = s0;
  Twist2 current;
  double rho_prev = 1e9, phi_prev = 1e9, eb_prev = 1e9;
  for (int i = 0; i * kDt < seconds; ++i) {
    const sv::ApproachCommand c = sv::approach_law(setup, p, goal, current, kDt, opt);
    const sv::Bearing b = sv::landmark_bearing(setup, p);
    const double margin = half_fov - std::abs(b.bearing) - std::asin(std::min(1.0, R / b.range));
    run.worst_margin = std::min(run.worst_margin, margin);
    if (margin < 0) run.fov_kept = false;
    const double tol = 1e-9;
    if (std::abs(c.twist.v) > lim.max_speed + tol || std::abs(c.twist.omega) > lim.max_yaw_rate + tol ||
        std::abs(c.twist.v - current.v) > lim.max_accel * kDt + 1e-6 ||
        std::abs(c.twist.omega - current.omega) > lim.max_yaw_accel * kDt + 1e-6)
      run.limits_kept = false;
    if (std::abs(c.state.rho) > rho_prev + 1e-6) run.rho_monotone = false;
    const double eb = std::abs(c.state.bearing - c.state.bearing_ref);
    const bool travel = std::abs(c.state.rho) >= opt.stop_distance;
    // Once the bearing has reached its reference, the view-angle error never grows while travelling
    // (the final in-place turn moves the camera, which sits ahead of the axis).
    if (travel && eb < qrl::deg2rad(1) && std::abs(c.state.phi) > phi_prev + 1e-5) run.phi_monotone = false;
    const bool nominal = travel && !c.fov_active && std::abs(c.twist.v - c.nominal.v) < 1e-12 &&
                         std::abs(c.twist.omega - c.nominal.omega) < 1e-12;
    const Pose2 next = qrl::robot::integrate_arc(p, c.twist, kDt);
    // Towards the step's own reference the bearing error decays as exp(-k_b t): allow the step's
    // discretisation (k_b dt = 0.2), not growth.
    const double eb_next = std::abs(sv::landmark_bearing(setup, next).bearing - c.state.bearing_ref);
    if (nominal && eb > 1e-4 && eb_next > eb * 0.9) run.eb_decays = false;
    rho_prev = std::abs(c.state.rho);
    phi_prev = std::abs(c.state.phi);
    (void)eb_prev;
    p = next;
    current = c.twist;
    ++run.steps;
  }
  run.end = p;
  return run;
}

}  // namespace

TEST(Servo, PolarStateOfTheGoalAndOnItsRay) {
  const sv::Setup setup;
  const sv::Gains g;
  const sv::FovOptions fov;
  const Pose2 goal = sv::reading_pose(setup, kReading, 0.3);
  const sv::Polar at = sv::polar_state(setup, goal, goal, g, fov);
  EXPECT_NEAR(at.rho, 0, 1e-12);
  EXPECT_NEAR(at.phi, 0, 1e-12);
  EXPECT_NEAR(at.bearing, 0, 1e-12);
  EXPECT_NEAR(at.range, kReading, 1e-12);
  // 1 m further out on the same ray, facing the landmark: only the range differs.
  const sv::Polar out = sv::polar_state(setup, sv::reading_pose(setup, kReading + 1, 0.3), goal, g, fov);
  EXPECT_NEAR(out.rho, 1, 1e-12);
  EXPECT_NEAR(out.phi, 0, 1e-12);
  EXPECT_NEAR(out.bearing, 0, 1e-12);
  // Off the ray by +0.1 rad: b_ref turns the landmark to the right (negative bearing).
  const sv::Polar off = sv::polar_state(setup, sv::reading_pose(setup, kReading + 1, 0.4), goal, g, fov);
  EXPECT_NEAR(off.phi, 0.1, 1e-12);
  EXPECT_LT(off.bearing_ref, 0);
}

TEST(Servo, ReadingPoseLooksAtTheLandmarkHeadOn) {
  const sv::Setup setup;
  const Pose2 g = sv::reading_pose(setup, kReading);
  const Eigen::Isometry3d cTo = sv::cam_T_landmark(setup, g);
  EXPECT_NEAR(cTo.translation().norm(), kReading, 1e-12);
  EXPECT_NEAR(cTo.translation().x(), 0, 1e-12);
  EXPECT_NEAR(cTo.translation().y(), 0, 1e-12);
  // Head-on: the landmark's z_o points at the camera (-z_cam), x_o up (-y_cam).
  EXPECT_NEAR((cTo.linear().col(2) + Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  EXPECT_NEAR((cTo.linear().col(0) + Eigen::Vector3d::UnitY()).norm(), 0, 1e-12);
  // And the detection's inverse gives the pose back.
  const Pose2 back = sv::robot_pose_from_detection(setup, cTo);
  EXPECT_NEAR(back.x, g.x, 1e-12);
  EXPECT_NEAR(back.y, g.y, 1e-12);
  EXPECT_NEAR(qrl::robot::wrap_angle(back.yaw - g.yaw), 0, 1e-12);
}

TEST(Servo, DesiredPoseFromADesiredImage) {
  const sv::Setup setup;
  const Pose2 g = sv::reading_pose(setup, kReading);
  const qrl::marker::Pattern pattern("Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000");
  const auto truth = qrl::imaging::ground_truth(setup.camera, {&pattern, sv::cam_T_landmark(setup, g)});
  const auto d = sv::desired_pose_from_image(setup, truth.corners_px);
  ASSERT_TRUE(d.has_value());
  EXPECT_NEAR(d->x, g.x, 1e-6);
  EXPECT_NEAR(d->y, g.y, 1e-6);
  EXPECT_NEAR(qrl::robot::wrap_angle(d->yaw - g.yaw), 0, 1e-6);
}

TEST(Servo, ConvergesFromManyStartsKeepingTheLandmarkInViewAndTheLimits) {
  int n = 0;
  double worst = 1e9;
  for (double d : {1.0, 1.8, 2.6, 3.4, 4.2, 5.0}) {
    for (double view : {-60.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0}) {
      for (double offset : {-0.8, 0.0, 0.8}) {
        const Case k = make_case(d, view, offset);
        const Pose2& goal = k.goal;
        const Trajectory r = simulate(k.start, goal, 40.0);
        SCOPED_TRACE(testing::Message() << "start d " << d << " view " << view << " offset " << offset);
        EXPECT_TRUE(r.fov_kept) << "worst margin " << qrl::rad2deg(r.worst_margin) << " deg";
        EXPECT_TRUE(r.limits_kept);
        EXPECT_TRUE(r.rho_monotone);
        // The approach alone (no look-and-move): the view angle's residual is what the range left.
        EXPECT_LT(std::hypot(r.end.x - goal.x, r.end.y - goal.y), 0.02);
        EXPECT_LT(std::abs(qrl::robot::wrap_angle(r.end.yaw - goal.yaw)), qrl::deg2rad(1.5));
        worst = std::min(worst, r.worst_margin);
        ++n;
      }
    }
  }
  EXPECT_EQ(n, 162);
  RecordProperty("worst_fov_margin_deg", std::to_string(qrl::rad2deg(worst)));
}

TEST(Servo, AnOutAndBackLegRemovesTheViewAngleResidual) {
  // Look-and-move's re-positioning on the kinematic model: from the worst approach-only ends above,
  // 0.3 m out (reversing: the bearing reference flips) and back in.
  const sv::Setup setup;
  for (double view : {-60.0, 60.0}) {
    const Case k = make_case(1.8, view, view < 0 ? 0.8 : -0.8);
    const Trajectory a = simulate(k.start, k.goal, 40.0);
    const Eigen::Vector3d c = k.goal.to_isometry() * setup.robot_T_cam.translation();
    const Pose2 out = sv::reading_pose(setup, std::hypot(c.x(), c.y()) + 0.3, std::atan2(c.y(), c.x()));
    const Trajectory b = simulate(a.end, out, 20.0);
    const Trajectory r = simulate(b.end, k.goal, 20.0);
    EXPECT_TRUE(b.fov_kept && r.fov_kept);
    EXPECT_LT(std::hypot(r.end.x - k.goal.x, r.end.y - k.goal.y), 0.005) << view;
    EXPECT_LT(std::abs(qrl::robot::wrap_angle(r.end.yaw - k.goal.yaw)), qrl::deg2rad(0.5)) << view;
  }
}

TEST(Servo, WithoutTheFilterTheLandmarkLeavesTheView) {
  // A goal beyond the reach of an eye-gaze approach: the bearing reference saturates and the barrier
  // filter keeps the landmark in view; without both, the landmark leaves the view.
  sv::ApproachOptions opt;
  const sv::Setup setup;
  const Trajectory kept = simulate(start(2.0, 40, 0), sv::reading_pose(setup, kReading), 30.0, opt);
  EXPECT_TRUE(kept.fov_kept);
  opt.fov.enabled = false;
  opt.gains.tracking_margin = -0.2;  // b_ref saturates beyond the bound
  const Trajectory lost = simulate(start(2.0, 40, 0), sv::reading_pose(setup, kReading), 30.0, opt);
  EXPECT_FALSE(lost.fov_kept);
}

TEST(Servo, OptionsNameTheBadField) {
  sv::ApproachOptions opt;
  EXPECT_EQ(opt.validate(), "");
  opt.gains.k_r = -1;
  EXPECT_NE(opt.validate().find("gains.k_r"), std::string::npos);
  opt = {};
  opt.fov.kappa = 0;
  EXPECT_NE(opt.validate().find("fov.kappa"), std::string::npos);
}

TEST(Servo, IbvsReducesTheImageErrorFromASmallOffset) {
  const sv::Setup setup;
  const Pose2 goal = sv::reading_pose(setup, kReading);
  const qrl::marker::Pattern pattern("Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000");
  const auto desired = qrl::imaging::ground_truth(setup.camera, {&pattern, sv::cam_T_landmark(setup, goal)});
  std::array<double, 4> depths;
  const Eigen::Isometry3d cTo = sv::cam_T_landmark(setup, goal);
  for (int i = 0; i < 4; ++i) depths[i] = (cTo * setup.geometry.corners()[i]).z();
  Pose2 p{goal.x + 0.6, goal.y + 0.05, goal.yaw + 0.05};
  Twist2 cur;
  double first = -1, last = 0;
  for (int i = 0; i < 300; ++i) {
    const auto now = qrl::imaging::ground_truth(setup.camera, {&pattern, sv::cam_T_landmark(setup, p)});
    ASSERT_TRUE(now.in_view);
    const sv::IbvsCommand c = sv::ibvs_law(setup, now.corners_px, desired.corners_px, depths, cur, kDt);
    if (first < 0) first = c.error_norm;
    last = c.error_norm;
    p = qrl::robot::integrate_arc(p, c.twist, kDt);
    cur = c.twist;
  }
  EXPECT_LT(last, 0.1 * first);
  EXPECT_LT(std::abs(p.x - goal.x), 0.02);
}
