// `qrlandmark calibrate intrinsics|extrinsics` end to end: outputs, messages and exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::calib {
namespace {
namespace fs = std::filesystem;

struct CliRun {
  int code = -1;
  std::string out;  // stdout and stderr together
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " 2>&1";
  CliRun r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("qrl_cmdcal_test_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::string images(int n) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(QRL_SHARED_DATA_DIR) / "chessboard-7x7")) {
    if (e.path().extension() == ".jpg") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::string s;
  for (int i = 0; i < n && i < static_cast<int>(files.size()); ++i)
    s += " '" + files[static_cast<size_t>(i)].string() + "'";
  return s;
}

TEST(CmdCalibrate, IntrinsicsWritesCameraInfoAndReports) {
  const fs::path dir = temp_dir("intr");
  const CliRun r = run("calibrate intrinsics --chessboard 7x7 --square 0.0195" + images(18) + " -o '" +
                       (dir / "camera.yaml").string() + "'");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("RMS reprojection error: 0.56"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("views without a board: none"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("left19.jpg"), std::string::npos) << r.out;
  const camera::Camera cam = camera::read_camera_info(dir / "camera.yaml");
  EXPECT_NEAR(cam.fx(), 875.7, 0.02 * 875.7);
  EXPECT_EQ(cam.width, 640);
  fs::remove_all(dir);
}

TEST(CmdCalibrate, IntrinsicsUsageAndRuntimeErrors) {
  const fs::path dir = temp_dir("intr_err");
  const std::string out = " -o '" + (dir / "c.yaml").string() + "'";
  CliRun r = run("calibrate intrinsics --chessboard 7by7 --square 0.0195" + images(3) + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--chessboard: '7by7'"), std::string::npos) << r.out;
  r = run("calibrate intrinsics --chessboard 7x7 --square -1" + images(3) + out);
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("calibrate intrinsics --chessboard 7x7 --square 0.0195" + out);  // no images
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("calibrate intrinsics --chessboard 7x7 --square 0.0195" + images(2) + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("only 2 of 2 views"), std::string::npos) << r.out;
  r = run("calibrate intrinsics --chessboard 7x7 --square 0.0195" + images(3) + " '" +
          (dir / "nope.jpg").string() + "'" + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("nope.jpg"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "c.yaml"));
  fs::remove_all(dir);
}

// The target 0.9 m ahead of the robot, the camera 12 cm ahead of the axis, 42 cm up, looking forward.
struct WallSetup {
  Eigen::Isometry3d robot_T_cam = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d robot_T_target = Eigen::Isometry3d::Identity();
  WallSetup() {
    robot_T_cam.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
    robot_T_cam.translation() << 0.12, -0.03, 0.42;
    robot_T_target.linear() = paper_robot_R_target();
    robot_T_target.translation() << 0.9, 0.0, 0.5;
  }
  std::string corners(double angle_deg) const {
    const Eigen::Isometry3d turn(Eigen::AngleAxisd(deg2rad(angle_deg), Eigen::Vector3d::UnitZ()));
    const Eigen::Isometry3d cam_T_target = robot_T_cam.inverse() * turn.inverse() * robot_T_target;
    const camera::Camera cam = camera::paper_camera();
    std::ostringstream s;
    s.precision(10);
    const auto P = pose::square_corners(0.143);
    for (size_t i = 0; i < 4; ++i) {
      const Eigen::Vector2d px = cam.project(cam_T_target * P[i]);
      s << (i ? "," : "") << px.x() << "," << px.y();
    }
    return s.str();
  }
};

TEST(CmdCalibrate, ExtrinsicsFromCornersRecoversTheCamera) {
  const fs::path dir = temp_dir("extr");
  const WallSetup s;
  const CliRun r =
      run("calibrate extrinsics --camera paper --corners-before " + s.corners(0) + " --corners-after " +
          s.corners(10) + " --angle 10 --corners-after " + s.corners(-8) + " --angle -8" +
          " --target-height 0.5 --robot-height 0.3 -o '" + (dir / "ext.yaml").string() + "'");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("urdf: <origin xyz=\"0.120000 -0.030000 0.420000\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("above the robot's top 0.1200 m"), std::string::npos) << r.out;
  const Eigen::Isometry3d T = read_extrinsics(dir / "ext.yaml");
  EXPECT_LT((T.translation() - s.robot_T_cam.translation()).norm(), 1e-6);
  EXPECT_LT(Eigen::AngleAxisd(T.linear() * s.robot_T_cam.linear().transpose()).angle(), 1e-6);
  // Top-surface origin: z relative to the top.
  const CliRun top =
      run("calibrate extrinsics --camera paper --corners-before " + s.corners(0) + " --corners-after " +
          s.corners(10) + " --angle 10 --target-height 0.5 --robot-height 0.3 --origin top -o '" +
          (dir / "top.yaml").string() + "'");
  ASSERT_EQ(top.code, 0) << top.out;
  EXPECT_NEAR(read_extrinsics(dir / "top.yaml").translation().z(), 0.12, 1e-6);
  fs::remove_all(dir);
}

TEST(CmdCalibrate, ExtrinsicsBadInputs) {
  const fs::path dir = temp_dir("extr_err");
  const WallSetup s;
  const std::string out = " -o '" + (dir / "e.yaml").string() + "'";
  const std::string views = " --corners-before " + s.corners(0) + " --corners-after " + s.corners(10);
  CliRun r = run("calibrate extrinsics --camera paper" + views + " --angle 0 --target-height 0.5" + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("rotation angle 0"), std::string::npos) << r.out;
  r = run("calibrate extrinsics --camera paper" + views + " --angle 10" + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("target height H_o is missing"), std::string::npos) << r.out;
  r = run("calibrate extrinsics --camera paper" + views + " --angle 10 --target-height 0.5 --origin top" +
          out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("robot height H_R is missing"), std::string::npos) << r.out;
  r = run("calibrate extrinsics --camera paper" + views + " --target-height 0.5" + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--angle"), std::string::npos) << r.out;
  r = run("calibrate extrinsics --camera paper --corners-before 1,2,3 --corners-after " + s.corners(10) +
          " --angle 10 --target-height 0.5" + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--corners-before: expected 8 numbers"), std::string::npos) << r.out;
  // A camera file whose size does not match the images.
  camera::Camera small = camera::paper_camera().scaled(320, 240);
  camera::write_camera_info(small, dir / "small.yaml");
  const std::string img = (fs::path(QRL_SHARED_DATA_DIR) / "chessboard-7x7" / "left01.jpg").string();
  r = run("calibrate extrinsics --camera '" + (dir / "small.yaml").string() + "' --before '" + img + "'" +
          views + " --angle 10 --target-height 0.5" + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("is 640x480 but the camera"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("320x240"), std::string::npos) << r.out;
  // An image without corners and without a landmark in it: the detector finds no target; the message
  // names the view and the image and says what to give instead.
  r = run("calibrate extrinsics --camera paper --before '" + img + "' --corners-after " + s.corners(10) +
          " --angle 10 --target-height 0.5" + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("before: no landmark frame found in '" + img + "'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("corners by hand"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "e.yaml"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace qrl::calib
