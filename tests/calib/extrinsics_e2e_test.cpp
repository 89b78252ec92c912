// Extrinsics by pure rotation end to end: rendered camera images of a landmark on a wall, taken from a
// known robot_T_cam while the robot turns in place, through `qrlandmark calibrate extrinsics` (the
// detector finds the target in every image) back to robot_T_cam.
#include <fstream>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::calib {
namespace {
namespace fs = std::filesystem;

const std::string kObject =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

Eigen::Isometry3d rz_iso(double a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

// A forward-looking camera pitched down 5 deg, yawed 2 deg, rolled 1 deg; 12 cm ahead of the turning
// axis, 3 cm right, 42 cm up.
Eigen::Isometry3d true_robot_T_cam() {
  Eigen::Matrix3d forward;
  forward << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg2rad(2), Eigen::Vector3d::UnitZ()) *
               Eigen::AngleAxisd(deg2rad(5), Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(deg2rad(1), Eigen::Vector3d::UnitX()) * forward;
  T.translation() << 0.12, -0.03, 0.42;
  return T;
}

struct Rig {
  fs::path dir;
  Eigen::Isometry3d robot_T_cam = true_robot_T_cam();
  Eigen::Isometry3d robot_T_target = Eigen::Isometry3d::Identity();  // at the first pose, floor frame
  double H_o = 0.45;
  marker::Pattern pattern{kObject};

  Rig() {
    dir = fs::path(testing::TempDir()) / ("ext_e2e_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    // The landmark upright on a wall 1.62 m ahead, 0.33 m to the left (about 12 deg off the axis, so
    // that a 25 deg turn keeps it in the +-20 deg field of view).
    robot_T_target.linear() = upright_landmark_robot_R_target();
    robot_T_target.translation() << 1.62, 0.33, H_o;
  }
  ~Rig() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path render(double theta, int seed) const {
    const Eigen::Isometry3d cam_T_target = robot_T_cam.inverse() * rz_iso(theta).inverse() * robot_T_target;
    imaging::RenderOptions o;
    o.defocus_sigma_px = 0.6;
    o.noise_sigma = 2.0;
    o.seed = static_cast<std::uint64_t>(seed);
    o.background = imaging::Background::Clutter;
    o.clutter_seed = 5;
    const auto r = imaging::render(camera::paper_camera(), imaging::SceneLandmark{&pattern, cam_T_target}, o);
    EXPECT_TRUE(r.truth[0].in_view) << "theta " << rad2deg(theta);
    const fs::path p = dir / ("view_" + std::to_string(seed) + ".png");
    cv::imwrite(p.string(), r.image);
    return p;
  }
  // Runs the CLI on a turn sequence; returns robot_T_cam read back from the written file.
  Eigen::Isometry3d calibrate(const std::vector<double>& angles_deg) const {
    std::ostringstream cmd;
    cmd << QRL_CLI_PATH << " calibrate extrinsics --camera paper --target upright --target-height " << H_o
        << " --before " << render(0.0, 1).string();
    int seed = 2;
    for (double a : angles_deg) cmd << " --after " << render(deg2rad(a), seed++).string() << " --angle " << a;
    cmd << " -o " << (dir / "ext.yaml").string() << " >" << (dir / "log.txt").string()
        << " 2>&1";
    const int status = std::system(cmd.str().c_str());
    std::ifstream log(dir / "log.txt");
    const std::string log_text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd.str() << "\n" << log_text;
    return read_extrinsics(dir / "ext.yaml");
  }
};

double rot_err(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear() * b.linear().transpose()).angle();
}

TEST(ExtrinsicsEndToEnd, RenderedImagesThroughTheDetectorRecoverRobotTCam) {
  const Rig rig;
  struct Case {
    std::vector<double> angles;
    double max_t, max_r_deg;
  };
  // One turn of 25 deg (the paper's) within 5 mm and 0.3 deg; four turns within 2 mm and 0.1 deg.
  for (const Case& c : {Case{{25.0}, 0.005, 0.3}, Case{{6.0, 12.0, 19.0, 25.0}, 0.002, 0.1}}) {
    const Eigen::Isometry3d est = rig.calibrate(c.angles);
    const double et = (est.translation() - rig.robot_T_cam.translation()).norm();
    const double er = rad2deg(rot_err(est, rig.robot_T_cam));
    std::printf("[ figure ] %zu turn(s): translation error %.2f mm, rotation error %.3f deg\n", c.angles.size(),
                et * 1e3, er);
    EXPECT_LT(et, c.max_t) << c.angles.size() << " turn(s)";
    EXPECT_LT(er, c.max_r_deg) << c.angles.size() << " turn(s)";
  }
}

}  // namespace
}  // namespace qrl::calib
