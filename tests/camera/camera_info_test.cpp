// ROS camera_info YAML: round trips, a file as ROS writes it, and every kind of malformed file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::camera {
namespace {

namespace fs = std::filesystem;

// As written by ROS's camera_calibration (camera_calibration_parsers), for a distorted camera
// whose P holds the rectified (new) camera matrix.
constexpr const char* kRosFile = R"(image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [875.70126, 0.00000, 196.82475, 0.00000, 871.03186, 222.42105, 0.00000, 0.00000, 1.00000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.067834, 0.473571, -0.001393, -0.005371, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.00000, 0.00000, 0.00000, 0.00000, 1.00000, 0.00000, 0.00000, 0.00000, 1.00000]
projection_matrix:
  rows: 3
  cols: 4
  data: [874.18207, 0.00000, 194.19362, 0.00000, 0.00000, 876.13464, 221.61765, 0.00000, 0.00000, 0.00000, 1.00000, 0.00000]
)";

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("qrl_camera_info_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

using CameraInfoFile = TempDir;

TEST(CameraInfo, ReadsTheRosFormat) {
  const Camera c = parse_camera_info(kRosFile, "ros.yaml");
  EXPECT_EQ(c.name, "narrow_stereo");
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_DOUBLE_EQ(c.fx(), 875.70126);
  EXPECT_DOUBLE_EQ(c.cy(), 222.42105);
  EXPECT_DOUBLE_EQ(c.dist[1], 0.473571);
  EXPECT_DOUBLE_EQ(c.dist[3], -0.005371);
  ASSERT_TRUE(c.projection.has_value());
  EXPECT_DOUBLE_EQ((*c.projection)(0, 0), 874.18207);  // P is kept as read, not replaced by K
  EXPECT_TRUE(c.rectification.isIdentity());
}

TEST_F(CameraInfoFile, RoundTripIsExactAndAtomic) {
  Camera c = paper_camera();
  c.name = "my cam: front";  // needs quoting in YAML
  c.K << 801.123456789012, 0.25, 320.75, 0, 799.5, 241.125, 0, 0, 1;
  c.dist = {-0.123456789, 0.0987654321, 1e-4, -2.5e-5, 0.01};
  const fs::path path = dir_ / "cam.yaml";
  write_camera_info(c, path);
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename(), "cam.yaml");  // no temp left
  const Camera back = read_camera_info(path);
  EXPECT_EQ(back.name, c.name);
  EXPECT_EQ(back.width, c.width);
  EXPECT_EQ(back.height, c.height);
  EXPECT_EQ(back.K, c.K);  // bit-exact: shortest round-trip formatting
  EXPECT_EQ(back.dist, c.dist);
  ASSERT_TRUE(back.projection.has_value());
  EXPECT_EQ(back.projection->leftCols<3>(), c.K);
  EXPECT_TRUE(back.projection->col(3).isZero());
  // And a file as ROS wrote it survives a round trip through our writer.
  const Camera ros = parse_camera_info(kRosFile, "ros.yaml");
  write_camera_info(ros, path);
  const Camera ros2 = read_camera_info(path);
  EXPECT_EQ(ros2.K, ros.K);
  EXPECT_EQ(ros2.dist, ros.dist);
  EXPECT_EQ(*ros2.projection, *ros.projection);
}

TEST_F(CameraInfoFile, ResolveCamera) {
  EXPECT_EQ(resolve_camera("paper").K, paper_camera().K);
  const fs::path path = dir_ / "ros.yaml";
  { std::ofstream(path) << kRosFile; }
  EXPECT_EQ(resolve_camera(path.string()).name, "narrow_stereo");
  try {
    resolve_camera((dir_ / "missing.yaml").string());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.yaml"), std::string::npos) << e.what();
  }
}

TEST_F(CameraInfoFile, WritingAnInvalidCameraFails) {
  Camera c = paper_camera();
  c.K(0, 0) = -1;
  EXPECT_THROW(write_camera_info(c, dir_ / "bad.yaml"), Error);
  EXPECT_FALSE(fs::exists(dir_ / "bad.yaml"));
}

// Each malformed variant of kRosFile: what to replace, and what the error must name.
struct Malformed {
  const char* what;
  std::string from, to;
  const char* key;  // the key named in the message
  int line;         // the 1-based line named in the message
  const char* problem;
};

std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(CameraInfo, MalformedFilesNameFileKeyAndLine) {
  const std::string k_data =
      "data: [875.70126, 0.00000, 196.82475, 0.00000, 871.03186, 222.42105, 0.00000, 0.00000, 1.00000]";
  const Malformed cases[] = {
      {"missing key", "camera_matrix:\n  rows: 3\n  cols: 3\n  " + k_data + "\n", "", "camera_matrix", 1,
       "missing"},
      {"wrong rows", "camera_matrix:\n  rows: 3", "camera_matrix:\n  rows: 4", "camera_matrix.rows", 5,
       "expected 3"},
      {"wrong cols", "distortion_coefficients:\n  rows: 1\n  cols: 5",
       "distortion_coefficients:\n  rows: 1\n  cols: 4", "distortion_coefficients.cols", 11, "expected 5"},
      {"wrong count", "1.00000]\ndistortion_model", "]\ndistortion_model", "camera_matrix.data", 7,
       "expected 9 values, found 8"},
      {"non-numeric", "875.70126, 0.00000", "eight-seven-five, 0.00000", "camera_matrix.data[0]", 7,
       "a number"},
      {"unknown model", "plumb_bob", "fisheye", "distortion_model", 8, "unknown model 'fisheye'"},
      {"K22", "0.00000, 0.00000, 1.00000]\ndistortion", "0.00000, 0.00000, 2.00000]\ndistortion",
       "camera_matrix", 7, "K[2][2]"},
      {"principal point", "196.82475", "996.82475", "camera_matrix", 7, "principal point"},
      {"non-integer width", "image_width: 640", "image_width: 640.5", "image_width", 1, "an integer"},
      {"negative height", "image_height: 480", "image_height: -480", "image_height", 2, "positive"},
      {"missing data", "  data: [-0.067834, 0.473571, -0.001393, -0.005371, 0.000000]\n", "",
       "distortion_coefficients.data", 10, "missing"},
      {"rectification not a rotation", "data: [1.00000, 0.00000, 0.00000, 0.00000, 1.00000",
       "data: [1.00000, 0.50000, 0.00000, 0.00000, 1.00000", "rectification_matrix", 16, "not a rotation"},
  };
  for (const Malformed& m : cases) {
    const std::string text = replace_once(kRosFile, m.from, m.to);
    try {
      parse_camera_info(text, "bad_camera.yaml");
      ADD_FAILURE() << m.what << ": no error";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("bad_camera.yaml:" + std::to_string(m.line) + ":"), std::string::npos)
          << m.what << ": " << msg;
      EXPECT_NE(msg.find("key '" + std::string(m.key) + "'"), std::string::npos) << m.what << ": " << msg;
      EXPECT_NE(msg.find(m.problem), std::string::npos) << m.what << ": " << msg;
    }
  }
}

TEST(CameraInfo, ProjectionMustBeKWithoutRectificationOrDistortion) {
  std::string text = replace_once(kRosFile, "data: [-0.067834, 0.473571, -0.001393, -0.005371, 0.000000]",
                                  "data: [0, 0, 0, 0, 0]");
  // Distortion-free and unrectified: P = [K | 0] is required, and P here holds other numbers.
  try {
    parse_camera_info(text, "p.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("p.yaml:20:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("projection_matrix"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[K | 0]"), std::string::npos) << msg;
  }
  text = replace_once(text, "874.18207, 0.00000, 194.19362", "875.70126, 0.00000, 196.82475");
  text = replace_once(text, "876.13464, 221.61765", "871.03186, 222.42105");
  EXPECT_NO_THROW(parse_camera_info(text, "p.yaml"));
}

TEST(CameraInfo, SyntaxErrorsNameTheLine) {
  try {
    parse_camera_info("image_width: 640\nimage_height: [480\n", "syntax.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_TRUE(
        std::regex_search(std::string(e.what()), std::regex(R"(syntax\.yaml:\d+:\d+: not valid YAML)")))
        << e.what();
  }
  EXPECT_THROW(parse_camera_info("- 1\n- 2\n", "list.yaml"), Error);
  EXPECT_THROW(read_camera_info("/nonexistent/dir/camera.yaml"), Error);
}

}  // namespace
}  // namespace qrl::camera
