// Extrinsics by pure rotation: exact recovery from synthetic poses, the paper's numbers, the errors,
// corner-based target poses with noise, and the extrinsics file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::calib {
namespace {
namespace fs = std::filesystem;

Eigen::Matrix3d rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Isometry3d rz_iso(double a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rz(a);
  return T;
}

double rot_err(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle();
}

// A forward-looking camera: optical z = robot x, optical x = -robot y, optical y = -robot z, then
// pitched up, yawed and rolled a little; mounted 12 cm ahead of the axis, 3 cm right, 42 cm up.
Eigen::Isometry3d true_robot_T_cam() {
  Eigen::Matrix3d forward;
  forward << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg2rad(3), Eigen::Vector3d::UnitZ()) *
               Eigen::AngleAxisd(deg2rad(-8), Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(deg2rad(1), Eigen::Vector3d::UnitX()) * forward;
  T.translation() << 0.12, -0.03, 0.42;
  return T;
}

struct Scene {
  Eigen::Isometry3d robot_T_cam = true_robot_T_cam();
  Eigen::Matrix3d robot_R_target = paper_robot_R_target();
  double wall_distance = 0.62;  // m from the rotation axis
  double lateral = 0.04;        // target's y in {R} at the first pose
  double H_o = 0.50, H_R = 0.30;
  RobotOrigin origin = RobotOrigin::kFloor;

  // robot_T_target in the floor-level frame {R} at the first pose (the geometry of the scene; the
  // top-surface frame is this one raised by H_R).
  Eigen::Isometry3d robot_T_target() const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = robot_R_target;
    T.translation() << wall_distance, lateral, H_o;
    return T;
  }
  // The robot turned by theta in place: {R*} = {R} Rz(theta); the target is fixed in the world.
  Eigen::Isometry3d cam_T_target(double theta) const {
    return robot_T_cam.inverse() * rz_iso(theta).inverse() * robot_T_target();
  }
  ExtrinsicsInput input(const std::vector<double>& angles) const {
    ExtrinsicsInput in;
    in.cam_T_target_before = cam_T_target(0.0);
    for (double a : angles) in.after.push_back({a, cam_T_target(a)});
    in.robot_R_target = robot_R_target;
    in.target_height = H_o;
    in.robot_height = H_R;
    in.origin = origin;
    return in;
  }
};

TEST(Extrinsics, SetUpRotationsAreThePapers) {
  // RR_o = rot(Y, -90 deg) rot(Z, 180 deg): X_o points down, Z_o towards the robot, Y_o to its right.
  const Eigen::Matrix3d P = paper_robot_R_target();
  const Eigen::Matrix3d product =
      Eigen::AngleAxisd(deg2rad(-90), Eigen::Vector3d::UnitY()).toRotationMatrix() *
      Eigen::AngleAxisd(deg2rad(180), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((P - product).norm(), 1e-15);
  EXPECT_LT((upright_landmark_robot_R_target() -
             Eigen::AngleAxisd(deg2rad(-90), Eigen::Vector3d::UnitY()).toRotationMatrix())
                .norm(),
            1e-15);
  EXPECT_LT((P.col(0) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-15);
  EXPECT_LT((P.col(1) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-15);
  EXPECT_LT((P.col(2) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-15);
  // The upright qrlandmark landmark: x_o up, y_o to the robot's left, z_o towards the robot.
  const Eigen::Matrix3d U = upright_landmark_robot_R_target();
  EXPECT_LT((U.col(0) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-15);
  EXPECT_LT((U.col(1) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  EXPECT_LT((U.col(2) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-15);
}

TEST(Extrinsics, PaperRotationExampleToFourDecimals) {
  // Paper 3.2 steps 3-4: cR_o | ct_o as printed (4 decimals; cm -> m) and the RR_c it prints.
  Eigen::Matrix3d cR_o;
  cR_o << -0.0406, 0.9960, 0.0796, 0.9797, 0.0240, 0.1992, 0.1965, 0.0860, -0.9767;
  Eigen::Matrix3d printed;
  printed << -0.0796, -0.1992, 0.9767, -0.9960, -0.0240, -0.0860, 0.0406, -0.9797, -0.1965;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cR_o, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d cam_T_o = Eigen::Isometry3d::Identity();
  cam_T_o.linear() = svd.matrixU() * svd.matrixV().transpose();  // the printed matrix, made orthonormal
  cam_T_o.translation() << -0.072802, -0.080888, 0.496983;
  // The paper gives no second image: synthesise the 25 deg view from the first one and some camera
  // position (it does not change the rotation).
  Eigen::Isometry3d robot_T_cam = Eigen::Isometry3d::Identity();
  robot_T_cam.linear() = paper_robot_R_target() * cam_T_o.linear().transpose();
  robot_T_cam.translation() << 0.1, 0.0, 0.4;
  const Eigen::Isometry3d robot_T_o = robot_T_cam * cam_T_o;
  ExtrinsicsInput in;
  in.cam_T_target_before = cam_T_o;
  in.after.push_back({deg2rad(25), robot_T_cam.inverse() * rz_iso(deg2rad(25)).inverse() * robot_T_o});
  in.target_height = 0.5;
  const ExtrinsicsResult r = calibrate_extrinsics(in);
  EXPECT_LT((r.robot_T_cam.linear() - printed).cwiseAbs().maxCoeff(), 1.5e-4) << r.robot_T_cam.linear();
  EXPECT_LT((r.robot_T_cam.translation().head<2>() - Eigen::Vector2d(0.1, 0.0)).norm(), 1e-12);
}

TEST(Extrinsics, ExactRecoveryFromNoiselessPoses) {
  for (RobotOrigin origin : {RobotOrigin::kFloor, RobotOrigin::kTopSurface}) {
    for (const Eigen::Matrix3d& RR_o : {paper_robot_R_target(), upright_landmark_robot_R_target()}) {
      for (const std::vector<double>& angles :
           {std::vector<double>{deg2rad(25)}, std::vector<double>{deg2rad(-20), deg2rad(15), deg2rad(30)},
            std::vector<double>{deg2rad(-12)}}) {
        Scene s;
        s.origin = origin;
        s.robot_R_target = RR_o;
        const ExtrinsicsInput in = s.input(angles);
        ASSERT_TRUE(in.validate().empty()) << in.validate();
        const ExtrinsicsResult r = calibrate_extrinsics(in);
        Eigen::Isometry3d expected = s.robot_T_cam;
        if (origin == RobotOrigin::kTopSurface) expected.translation().z() -= s.H_R;
        EXPECT_LT((r.robot_T_cam.translation() - expected.translation()).norm(), 1e-12);
        EXPECT_LT(rot_err(r.robot_T_cam.linear(), expected.linear()), 1e-12);
        for (double e : r.rotation_residuals) EXPECT_LT(e, 1e-7);
        for (const Eigen::Vector2d& e : r.xy_residuals) EXPECT_LT(e.norm(), 1e-12);
        for (double e : r.z_residuals) EXPECT_LT(std::abs(e), 1e-12);
        EXPECT_LT(r.z_spread, 1e-12);
        EXPECT_NEAR(r.camera_height_above_floor, 0.42, 1e-12);
        ASSERT_TRUE(r.camera_height_above_top.has_value());
        EXPECT_NEAR(*r.camera_height_above_top, 0.42 - s.H_R, 1e-12);
        EXPECT_EQ(r.rotation_residuals.size(), angles.size() + 1);
        EXPECT_EQ(r.xy_residuals.size(), angles.size());
        if (angles.size() == 1) {
          EXPECT_NEAR(r.xy_noise_gain, 1.0 / (2.0 * std::sin(std::abs(angles[0]) / 2.0)), 1e-9);
          EXPECT_NEAR(r.xy_condition, 1.0, 1e-9);
        }
      }
    }
  }
}

TEST(Extrinsics, EffectsOfSetUpErrors) {
  Scene s;
  // A wrong H_o shifts z only, by the same amount.
  ExtrinsicsInput in = s.input({deg2rad(20), deg2rad(-25)});
  in.target_height = s.H_o + 0.01;
  const ExtrinsicsResult r = calibrate_extrinsics(in);
  EXPECT_NEAR(r.robot_T_cam.translation().z(), 0.43, 1e-12);
  EXPECT_LT((r.robot_T_cam.translation().head<2>() - s.robot_T_cam.translation().head<2>()).norm(), 1e-12);

  // The robot not square to the wall (yaw error e): RR_o is off by a rotation about z, which commutes
  // with the robot's own rotations, so nothing in the data shows it: the whole result is turned by -e
  // about z_R and every residual stays zero. The set-up must be squared by hand.
  Scene yawed = s;
  yawed.robot_R_target = rz(deg2rad(2)) * s.robot_R_target;
  ExtrinsicsInput yin = yawed.input({deg2rad(20), deg2rad(-25)});
  yin.robot_R_target = s.robot_R_target;
  const ExtrinsicsResult ry = calibrate_extrinsics(yin);
  const Eigen::Isometry3d expected = rz_iso(deg2rad(-2)) * s.robot_T_cam;
  EXPECT_LT(rot_err(ry.robot_T_cam.linear(), expected.linear()), 1e-9);
  EXPECT_LT((ry.robot_T_cam.translation() - expected.translation()).norm(), 1e-9);
  for (double e : ry.rotation_residuals) EXPECT_LT(e, 1e-7);
  for (const Eigen::Vector2d& e : ry.xy_residuals) EXPECT_LT(e.norm(), 1e-9);

  // A target not vertical (tilted 2 deg about the wall normal, x_R): the views disagree about RR_c,
  // which the rotation residuals show.
  Scene tilted = s;
  tilted.robot_R_target = Eigen::AngleAxisd(deg2rad(2), Eigen::Vector3d::UnitX()) * s.robot_R_target;
  ExtrinsicsInput tin = tilted.input({deg2rad(20), deg2rad(-25)});
  tin.robot_R_target = s.robot_R_target;
  const ExtrinsicsResult rt = calibrate_extrinsics(tin);
  double worst = 0;
  for (double e : rt.rotation_residuals) worst = std::max(worst, e);
  EXPECT_GT(worst, deg2rad(0.3));
}

TEST(Extrinsics, InvalidInputsAreNamed) {
  Scene s;
  auto message = [](const ExtrinsicsInput& in) { return in.validate(); };
  ExtrinsicsInput in = s.input({0.0});
  EXPECT_NE(message(in).find("angle 0"), std::string::npos) << message(in);
  EXPECT_THROW(calibrate_extrinsics(in), Error);
  in = s.input({2 * kPi});
  EXPECT_NE(message(in).find("(nearly) 0 modulo 360"), std::string::npos) << message(in);
  in = s.input({deg2rad(0.5)});
  EXPECT_NE(message(in).find("below 1"), std::string::npos) << message(in);
  in = s.input({});
  EXPECT_NE(message(in).find("no rotated view"), std::string::npos);
  in = s.input({deg2rad(25)});
  in.target_height.reset();
  EXPECT_NE(message(in).find("target height H_o is missing"), std::string::npos) << message(in);
  try {
    calibrate_extrinsics(in);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("H_o"), std::string::npos);
  }
  in = s.input({deg2rad(25)});
  in.target_height = -0.5;
  EXPECT_NE(message(in).find("must be finite and > 0"), std::string::npos);
  in = s.input({deg2rad(25)});
  in.origin = RobotOrigin::kTopSurface;
  in.robot_height.reset();
  EXPECT_NE(message(in).find("robot height H_R is missing"), std::string::npos) << message(in);
  in.origin = RobotOrigin::kFloor;  // H_R is optional with the floor origin
  EXPECT_TRUE(message(in).empty());
  EXPECT_FALSE(calibrate_extrinsics(in).camera_height_above_top.has_value());
  in = s.input({deg2rad(25)});
  in.robot_R_target(0, 0) += 0.1;
  EXPECT_NE(message(in).find("not a rotation"), std::string::npos);
  in = s.input({deg2rad(25)});
  in.after[0].cam_T_target.translation().z() = -1;
  EXPECT_NE(message(in).find("rotated view 1"), std::string::npos);
}

// Corners of the target seen by a camera (with distortion), with optional pixel noise.
std::array<Eigen::Vector2d, 4> corners(const camera::Camera& cam, const Eigen::Isometry3d& cam_T_target,
                                       double side, std::mt19937* rng = nullptr, double sigma = 0.0) {
  std::array<Eigen::Vector2d, 4> px;
  std::normal_distribution<double> n(0.0, 1.0);
  const auto P = pose::square_corners(side);
  for (size_t i = 0; i < 4; ++i) {
    px[i] = cam.project(cam_T_target * P[i]);
    if (rng) px[i] += sigma * Eigen::Vector2d(n(*rng), n(*rng));
  }
  return px;
}

TEST(TargetPose, FromCornersWithDistortionIsExact) {
  camera::Camera cam = camera::paper_camera();
  cam.dist = {-0.12, 0.05, 0.001, -0.0005, 0.0};
  Scene s;
  s.wall_distance = 0.9;  // the 143 mm target then spans ~160 px: room to turn +-10 deg
  s.lateral = 0.0;
  for (double a : {0.0, deg2rad(8), deg2rad(-8)}) {
    const Eigen::Isometry3d truth = s.cam_T_target(a);
    const TargetPose tp = cam_T_target_from_corners(cam, corners(cam, truth, 0.143), 0.143);
    ASSERT_TRUE(tp.ok()) << tp.failure << "\n" << truth.matrix();
    EXPECT_LT((tp.cam_T_target.translation() - truth.translation()).norm(), 1e-8);
    EXPECT_LT(rot_err(tp.cam_T_target.linear(), truth.linear()), 1e-7);
    EXPECT_LT(tp.rms_px, 1e-6);
  }
  std::array<Eigen::Vector2d, 4> out = corners(cam, s.cam_T_target(0), 0.143);
  out[2] = {700.0, 100.0};
  const TargetPose bad = cam_T_target_from_corners(cam, out, 0.143);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.failure.find("P3"), std::string::npos) << bad.failure;
}

TEST(Extrinsics, NoisyCornersGiveCentimetreAccuracyAndMoreRotationsHelp) {
  // The paper's camera, target 143 mm at ~0.8 m from the camera, corner noise 0.3 px. The rotations
  // must keep the target in view (half field of view 20 deg, less the target's half-width).
  const camera::Camera cam = camera::paper_camera();
  Scene s;
  s.wall_distance = 0.9;
  s.lateral = 0.0;
  std::mt19937 rng(41);
  auto run = [&](const std::vector<double>& angles, double& t_rms, double& r_rms) {
    double st = 0, sr = 0;
    const int trials = 60;
    for (int k = 0; k < trials; ++k) {
      ExtrinsicsInput in = s.input(angles);
      const TargetPose b =
          cam_T_target_from_corners(cam, corners(cam, s.cam_T_target(0), 0.143, &rng, 0.3), 0.143);
      ASSERT_TRUE(b.ok()) << b.failure;
      in.cam_T_target_before = b.cam_T_target;
      for (size_t i = 0; i < angles.size(); ++i) {
        const TargetPose a =
            cam_T_target_from_corners(cam, corners(cam, s.cam_T_target(angles[i]), 0.143, &rng, 0.3), 0.143);
        ASSERT_TRUE(a.ok()) << a.failure;
        in.after[i].cam_T_target = a.cam_T_target;
      }
      const ExtrinsicsResult r = calibrate_extrinsics(in);
      st += (r.robot_T_cam.translation() - s.robot_T_cam.translation()).squaredNorm();
      sr += std::pow(rot_err(r.robot_T_cam.linear(), s.robot_T_cam.linear()), 2);
    }
    t_rms = std::sqrt(st / trials);
    r_rms = std::sqrt(sr / trials);
  };
  double t1, r1, t3, r3;
  run({deg2rad(10)}, t1, r1);
  run({deg2rad(-10), deg2rad(5), deg2rad(10)}, t3, r3);
  RecordProperty("one_rotation_translation_rms_mm", std::to_string(t1 * 1e3));
  RecordProperty("three_rotations_translation_rms_mm", std::to_string(t3 * 1e3));
  std::printf(
      "extrinsics, corner noise 0.3 px: 1 rotation t %.2f mm r %.3f deg; 3 rotations t %.2f mm r %.3f deg\n",
      t1 * 1e3, rad2deg(r1), t3 * 1e3, rad2deg(r3));
  EXPECT_LT(t1, 0.03);
  EXPECT_LT(t3, t1);
  EXPECT_LT(r3, deg2rad(2.0));
}

TEST(Rpy, RoundTripAndUrdfLine) {
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> u(-3.0, 3.0), p(-1.5, 1.5);
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d rpy(u(rng), p(rng), u(rng));
    const Eigen::Matrix3d R = rotation_from_rpy(rpy);
    EXPECT_LT((rotation_from_rpy(rpy_from_rotation(R)) - R).norm(), 1e-12);
    EXPECT_LT((rpy_from_rotation(R) - rpy).norm(), 1e-9);
  }
  // Gimbal lock still reproduces the rotation.
  const Eigen::Matrix3d lock = rotation_from_rpy({0.3, kPi / 2, -0.4});
  EXPECT_LT((rotation_from_rpy(rpy_from_rotation(lock)) - lock).norm(), 1e-9);
  // The usual forward-looking optical frame: rpy = (-90, 0, -90) deg.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T.translation() << 0.1, 0, 0.45;
  EXPECT_EQ(urdf_origin(T),
            "<origin xyz=\"0.100000 0.000000 0.450000\" rpy=\"-1.570796 0.000000 -1.570796\"/>");
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("qrl_extr_test_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(ExtrinsicsFile, WritesAndReadsBack) {
  Scene s;
  const ExtrinsicsInput in = s.input({deg2rad(25), deg2rad(-10)});
  const ExtrinsicsResult r = calibrate_extrinsics(in);
  const fs::path dir = temp_dir("io");
  write_extrinsics(dir / "extrinsics.yaml", r, in);
  const Eigen::Isometry3d back = read_extrinsics(dir / "extrinsics.yaml");
  EXPECT_LT((back.matrix() - r.robot_T_cam.matrix()).norm(), 1e-15);
  const std::string text = read_file(dir / "extrinsics.yaml");
  EXPECT_NE(text.find("urdf: '" + urdf_origin(r.robot_T_cam) + "'"), std::string::npos);
  EXPECT_NE(text.find("robot_origin: floor"), std::string::npos);
  EXPECT_NE(text.find("angles_deg: [25, -10]"), std::string::npos) << text;

  auto expect_error = [&](const std::string& yaml, const std::string& needle) {
    write_file_atomic(dir / "bad.yaml", yaml);
    try {
      read_extrinsics(dir / "bad.yaml");
      ADD_FAILURE() << "no throw for: " << yaml;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  };
  expect_error("child_frame: x\n", "'robot_T_cam': missing");
  expect_error(
      "robot_T_cam:\n  translation: [1, 2]\n  rotation: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n",
      "bad.yaml:2:");
  expect_error(
      "robot_T_cam:\n  translation: [1, 2, 3]\n  rotation: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,2]}\n",
      "not a rotation");
  expect_error(
      "robot_T_cam:\n  translation: [1, x, 3]\n  rotation: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n",
      "value 2 is not a number");
  expect_error("robot_T_cam: [1, 2\n", "bad.yaml:");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace qrl::calib

namespace qrl::calib {
namespace {

TEST(ExtrinsicsRefinement, ExactWhenNoiselessAndBetterThanTheClosedFormWithNoise) {
  const camera::Camera cam = camera::paper_camera();
  Scene s;
  s.wall_distance = 0.9;
  s.lateral = 0.0;
  for (const std::vector<double>& angles :
       {std::vector<double>{deg2rad(10)}, std::vector<double>{deg2rad(-10), deg2rad(5), deg2rad(10)}}) {
    std::mt19937 rng(43);
    double closed_t = 0, closed_r = 0, ref_t = 0, ref_r = 0;
    const int trials = 60;
    for (int k = 0; k <= trials; ++k) {
      const double sigma = k == 0 ? 0.0 : 0.3;  // trial 0: noiseless
      std::vector<CornerView> views;
      ExtrinsicsInput in = s.input(angles);
      for (size_t v = 0; v <= angles.size(); ++v) {
        const double a = v == 0 ? 0.0 : angles[v - 1];
        CornerView cv{a, corners(cam, s.cam_T_target(a), 0.143, &rng, sigma)};
        const TargetPose tp = cam_T_target_from_corners(cam, cv.corners_px, 0.143);
        ASSERT_TRUE(tp.ok()) << tp.failure;
        if (v == 0) {
          in.cam_T_target_before = tp.cam_T_target;
        } else {
          in.after[v - 1].cam_T_target = tp.cam_T_target;
        }
        views.push_back(cv);
      }
      const ExtrinsicsResult closed = calibrate_extrinsics(in);
      const ExtrinsicsRefinement ref = refine_extrinsics(cam, views, 0.143, in, closed);
      EXPECT_LE(ref.rms_px, ref.initial_rms_px + 1e-12);
      const double et = (ref.robot_T_cam.translation() - s.robot_T_cam.translation()).norm();
      const double er = rot_err(ref.robot_T_cam.linear(), s.robot_T_cam.linear());
      if (k == 0) {
        EXPECT_LT(et, 1e-7);
        EXPECT_LT(er, 1e-7);
        EXPECT_LT(ref.rms_px, 1e-6);
        EXPECT_TRUE(ref.converged);
        continue;
      }
      closed_t += (closed.robot_T_cam.translation() - s.robot_T_cam.translation()).squaredNorm();
      closed_r += std::pow(rot_err(closed.robot_T_cam.linear(), s.robot_T_cam.linear()), 2);
      ref_t += et * et;
      ref_r += er * er;
    }
    closed_t = std::sqrt(closed_t / trials), ref_t = std::sqrt(ref_t / trials);
    closed_r = std::sqrt(closed_r / trials), ref_r = std::sqrt(ref_r / trials);
    std::printf("%zu rotation(s), 0.3 px: closed form t %.2f mm r %.3f deg; refined t %.2f mm r %.3f deg\n",
                angles.size(), closed_t * 1e3, rad2deg(closed_r), ref_t * 1e3, rad2deg(ref_r));
    EXPECT_LT(ref_t, closed_t);
    EXPECT_LT(ref_r, closed_r);
  }
}

}  // namespace
}  // namespace qrl::calib
