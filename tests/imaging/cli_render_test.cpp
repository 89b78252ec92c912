// `qrlandmark render`: outputs, ground truth JSON, and exit codes 0 / 1 / 2.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "imaging_test_support.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

namespace fs = std::filesystem;

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("qrl_render_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs the CLI; returns its exit code; stderr goes to dir_/stderr.txt.
  int run(const std::string& args) {
    const std::string cmd =
        std::string(QRL_CLI_PATH) + " render " + args + " 2>" + (dir_ / "stderr.txt").string();
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string err() const { return read_file(dir_ / "stderr.txt"); }
  std::string payload() const { return "'" + test::kObjectPayload + "'"; }

  fs::path dir_;
};

TEST_F(RenderCli, WritesTheImageAndItsGroundTruth) {
  const fs::path png = dir_ / "frame.png";
  ASSERT_EQ(run("--payload " + payload() + " --view 1.5,30,10,5 --offset 20,-10 --seed 3 -o " + png.string()),
            0)
      << err();
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(img.type(), CV_8UC1);
  EXPECT_EQ(img.size(), cv::Size(640, 480));
  const nlohmann::json j = nlohmann::json::parse(read_file(dir_ / "frame.json"));
  EXPECT_EQ(j["payload"], test::kObjectPayload);
  EXPECT_EQ(j["camera"]["width"], 640);
  EXPECT_DOUBLE_EQ(j["camera"]["K"][0][0].get<double>(), 865.1114);
  // The same render in-process: identical image and ground truth.
  const marker::Pattern pattern(test::kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const Eigen::Isometry3d pose = view_pose(1.5, deg2rad(30), deg2rad(10), deg2rad(5), {20, -10}, &cam);
  const Rendered r = render(cam, {&pattern, pose});
  EXPECT_EQ(cv::countNonZero(r.image != img), 0);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(j["corners_px"][k][0].get<double>(), r.truth[0].corners_px[k].x(), 1e-9);
    EXPECT_NEAR(j["corners_px"][k][1].get<double>(), r.truth[0].corners_px[k].y(), 1e-9);
  }
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col)
      EXPECT_NEAR(j["cam_T_landmark"]["R"][row][col].get<double>(), pose.linear()(row, col), 1e-12);
    EXPECT_NEAR(j["cam_T_landmark"]["t"][row].get<double>(), pose.translation()[row], 1e-12);
  }
  EXPECT_NEAR(j["ring_center_px"][0].get<double>(), 319.5 + 20, 1e-6);
  EXPECT_TRUE(j["in_view"].get<bool>());
  // Nothing else (no temporary files) is left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.path().extension() == ".txt" ? 0 : 1;
  EXPECT_EQ(files, 2);
}

TEST_F(RenderCli, PoseCameraFileAndEffects) {
  camera::Camera cam = camera::paper_camera();
  cam.name = "test";
  cam.dist = {-0.1, 0.02, 0, 0, 0};
  write_camera_info(cam, dir_ / "cam.yaml");
  const fs::path png = dir_ / "fx.png";
  ASSERT_EQ(
      run("--payload " + payload() + " --camera " + (dir_ / "cam.yaml").string() +
          " --pose 0.05,-0.02,2.0,3.0,0.2,0.1 --blur 1 --motion-blur 4,30 --noise 2 --gamma 1.2 --exposure "
          "0.9"
          " --gradient 0.2,0.1 --vignette 0.2 --jpeg 90 --background clutter --color --ring-color red -o " +
          png.string()),
      0)
      << err();
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(img.type(), CV_8UC3);
  const nlohmann::json j = nlohmann::json::parse(read_file(dir_ / "fx.json"));
  EXPECT_EQ(j["camera"]["name"], "test");
  EXPECT_DOUBLE_EQ(j["camera"]["D"][0].get<double>(), -0.1);
  EXPECT_DOUBLE_EQ(j["cam_T_landmark"]["t"][2].get<double>(), 2.0);
  EXPECT_EQ(j["options"]["jpeg_quality"], 90);
}

// Each case costs a process start (~1 s here); the option checks themselves are shared code.
TEST_F(RenderCli, BadOptionsExitTwoNamingTheOption) {
  const std::string out = " -o " + (dir_ / "x.png").string();
  const std::pair<std::string, std::string> cases[] = {
      {"--payload " + payload() + " --view 1" + out, "--view"},
      {"--payload " + payload() + " --view 1,0 --pose 0,0,1,0,0,0" + out, "--pose"},
      {"--payload " + payload() + " --view 1,0 --noise -2" + out, "--noise"},
      {"--payload " + payload() + " --view 1,0 --jpeg 200" + out, "--jpeg"},
      {"--payload " + payload() + " --view 1,0 --camera nosuchcam" + out, "--camera"},
      {"--payload " + payload() + " --view 1,0 --background nosuchfile.png" + out, "--background"},
      {"--payload " + payload() + " --view 1,0 -o " + (dir_ / "x.jpg").string(), "--output"},
      {"--payload 'Ob_Mark:nonsense' --view 1,0" + out, "--payload"},
      {"--view 1,0" + out, "--payload"},
  };
  for (const auto& [args, flag] : cases) {
    EXPECT_EQ(run(args), 2) << args << "\n" << err();
    EXPECT_NE(err().find(flag), std::string::npos) << args << "\n" << err();
  }
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
  EXPECT_FALSE(fs::exists(dir_ / "x.json"));
}

TEST_F(RenderCli, RuntimeFailuresExitOne) {
  const std::string out = " -o " + (dir_ / "x.png").string();
  { std::ofstream(dir_ / "bad.yaml") << "image_width: 640\n"; }
  EXPECT_EQ(run("--payload " + payload() + " --view 1,0 --camera " + (dir_ / "bad.yaml").string() + out), 1);
  EXPECT_NE(err().find("bad.yaml"), std::string::npos) << err();
  { std::ofstream(dir_ / "payload.txt") << "not a payload\n"; }
  EXPECT_EQ(run("--payload-file " + (dir_ / "payload.txt").string() + " --view 1,0" + out), 1);
  EXPECT_NE(err().find("payload.txt"), std::string::npos) << err();
  EXPECT_EQ(run("--payload " + payload() + " --view 1,0 -o " + (dir_ / "no" / "such" / "dir.png").string()),
            1);
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
}

}  // namespace
}  // namespace qrl::imaging
