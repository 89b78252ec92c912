// `qrlandmark localize`: global localization from a rendered image of a registered landmark, end to
// end through the CLI (render -> detect -> extrinsics -> registry -> map_T_robot).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <unistd.h>

#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const std::string kObject =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

struct Fixture {
  fs::path dir;
  Eigen::Isometry3d map_T_landmark = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d robot_T_cam = Eigen::Isometry3d::Identity();

  Fixture() {
    dir = fs::path(testing::TempDir()) / ("localize_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    // The landmark on a wall at x = 3 m, its z axis (out of the print) towards -x, its x axis up.
    Eigen::Matrix3d R;
    R.col(0) = Eigen::Vector3d::UnitZ();
    R.col(2) = -Eigen::Vector3d::UnitX();
    R.col(1) = R.col(2).cross(R.col(0));
    map_T_landmark.linear() = R;
    map_T_landmark.translation() = Eigen::Vector3d(3.0, 0.0, 0.5);
    // The camera 0.1 m ahead of the robot's origin, 0.5 m up, looking along the robot's x axis.
    Eigen::Matrix3d C;
    C.col(0) = -Eigen::Vector3d::UnitY();
    C.col(1) = -Eigen::Vector3d::UnitZ();
    C.col(2) = Eigen::Vector3d::UnitX();
    robot_T_cam.linear() = C;
    robot_T_cam.translation() = Eigen::Vector3d(0.1, 0.0, 0.5);
    write_inputs();
  }
  ~Fixture() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }

  void write_inputs() const {
    const Eigen::Quaterniond q(map_T_landmark.linear());
    std::ofstream(dir / "registry.yaml") << "version: 1\nframe: map\nlandmarks:\n"
                                         << "  - id: 1\n    kind: object\n    name: fridge\n"
                                         << "    map_T_landmark:\n      xyz: [3, 0, 0.5]\n"
                                         << "      quat: [" << q.x() << ", " << q.y() << ", " << q.z() << ", "
                                         << q.w() << "]\n";
    std::ofstream e(dir / "extrinsics.yaml");
    e.precision(17);
    e << "robot_T_cam:\n  translation: [0.1, 0, 0.5]\n  rotation:\n    rows: 3\n    cols: 3\n    data: [";
    for (int i = 0; i < 9; ++i) e << (i ? ", " : "") << robot_T_cam.linear()(i / 3, i % 3);
    e << "]\n";
  }

  // Renders the view of a robot at (x, y, yaw) on the floor.
  fs::path render(double x, double y, double yaw, const std::string& name) const {
    Eigen::Isometry3d map_T_robot = Eigen::Isometry3d::Identity();
    map_T_robot.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    map_T_robot.translation() = Eigen::Vector3d(x, y, 0);
    const Eigen::Isometry3d cam_T_landmark = (map_T_robot * robot_T_cam).inverse() * map_T_landmark;
    static const qrl::marker::Pattern pattern(kObject);
    qrl::imaging::RenderOptions o;
    o.defocus_sigma_px = 0.7;
    o.noise_sigma = 2.0;
    o.background = qrl::imaging::Background::Clutter;
    o.seed = 11;
    const auto r = qrl::imaging::render(qrl::camera::paper_camera(), qrl::imaging::SceneLandmark{&pattern, cam_T_landmark}, o);
    const fs::path png = dir / name;
    cv::imwrite(png.string(), r.image);
    return png;
  }

  int run(const std::string& args, json* out = nullptr) const {
    const fs::path log = dir / "out.json";
    const std::string cmd = std::string(QRL_CLI_PATH) + " localize " + args + " --registry " +
                            (dir / "registry.yaml").string() + " --extrinsics " + (dir / "extrinsics.yaml").string() +
                            " -o " + log.string() + " 2>" + (dir / "err.txt").string();
    fs::remove(log);
    const int status = std::system(cmd.c_str());
    if (out && fs::exists(log)) {
      std::ifstream in(log);
      *out = json::parse(in);
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string stderr_text() const {
    std::ifstream in(dir / "err.txt");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
};

TEST(Localize, RobotPoseFromARenderedRegisteredLandmarkIsWithinTheReportedError) {
  const Fixture f;
  struct Start {
    double x, y, yaw_deg;
  };
  for (const Start s : {Start{1.8, 0.3, -10.0}, Start{2.0, -0.35, 12.0}, Start{1.6, 0.1, 0.0}}) {
    const fs::path png = f.render(s.x, s.y, qrl::deg2rad(s.yaw_deg), "view.png");
    json out;
    ASSERT_EQ(f.run(png.string(), &out), 0) << f.stderr_text();
    ASSERT_TRUE(out.contains("floor")) << out.dump(2);
    EXPECT_EQ(out["from_registry_id"].get<int>(), 1);
    const double ex = out["floor"]["x"].get<double>() - s.x;
    const double ey = out["floor"]["y"].get<double>() - s.y;
    double eyaw = out["floor"]["yaw"].get<double>() - qrl::deg2rad(s.yaw_deg);
    eyaw = std::atan2(std::sin(eyaw), std::cos(eyaw));
    const auto& C = out["floor_covariance"];
    const double sx = std::sqrt(C[0].get<double>()), sy = std::sqrt(C[4].get<double>()),
                 syaw = std::sqrt(C[8].get<double>());
    // Within 4 standard deviations of the reported covariance (plus 1 mm / 0.05 deg for the
    // renderer's and the detector's sub-pixel biases, which no noise model covers).
    EXPECT_LT(std::abs(ex), 4 * sx + 1e-3) << "x error " << ex << " sigma " << sx;
    EXPECT_LT(std::abs(ey), 4 * sy + 1e-3) << "y error " << ey << " sigma " << sy;
    EXPECT_LT(std::abs(eyaw), 4 * syaw + qrl::deg2rad(0.05)) << "yaw error " << eyaw << " sigma " << syaw;
    // And useful: a centimetre-level fix at 1-1.5 m.
    EXPECT_LT(std::hypot(ex, ey), 0.02);
    EXPECT_LT(sx, 0.02);
    std::cout << "[ figure ] start (" << s.x << ", " << s.y << ", " << s.yaw_deg << " deg): error (" << ex * 1e3
              << ", " << ey * 1e3 << ") mm, " << qrl::rad2deg(eyaw) << " deg; sigma (" << sx * 1e3 << ", "
              << sy * 1e3 << ") mm, " << qrl::rad2deg(syaw) << " deg\n";
  }
}

TEST(Localize, ErrorsAreNamedAndNothingIsWritten) {
  const Fixture f;
  const fs::path png = f.render(1.8, 0.3, qrl::deg2rad(-10.0), "view.png");
  json out;
  // No landmark in view: exit 1 and a message.
  cv::imwrite((f.dir / "blank.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  EXPECT_EQ(f.run((f.dir / "blank.png").string()), 1);
  EXPECT_NE(f.stderr_text().find("no landmark"), std::string::npos) << f.stderr_text();
  // A missing image.
  EXPECT_EQ(f.run((f.dir / "nope.png").string()), 1);
  EXPECT_NE(f.stderr_text().find("nope.png"), std::string::npos);
  EXPECT_FALSE(fs::exists(f.dir / "out.json"));
  // An image of the wrong size for the camera.
  cv::imwrite((f.dir / "small.png").string(), cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)));
  EXPECT_EQ(f.run((f.dir / "small.png").string()), 1);
  EXPECT_NE(f.stderr_text().find("320x240"), std::string::npos) << f.stderr_text();
  // An --id that is not in the registry.
  EXPECT_EQ(f.run(png.string() + " --id 42"), 0);  // the decoded object's own id wins
  EXPECT_EQ(f.run((f.dir / "blank.png").string() + " --id 42"), 1);
  // A usage error.
  EXPECT_EQ(f.run(png.string() + " --id -3"), 2);
}

}  // namespace
