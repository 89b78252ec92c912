// The bad-input matrix (issue 9): every command of `qrlandmark --help` against missing and unreadable
// files, truncated / empty / huge / wrongly sized images, NaN and negative numbers, wrong camera files
// and malformed payloads. Each case must give the documented exit code (1 runtime failure: an input
// that cannot be used; 2 usage error: a bad flag value), a message on stderr that names the culprit,
// no crash or sanitizer report, and no output file (not even a partial or temporary one).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "qrlandmark/common.hpp"

namespace {
namespace fs = std::filesystem;

const std::string kFridge =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";
const std::string kRoom = "xy:0500,0400w10000 0000 0500 0000b10100 0200 0050 0030000";

struct CliRun {
  int code = -1;
  std::string err;  // stderr
};

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliRun run(const std::string& args, const fs::path& dir) {
  const fs::path err = dir / "stderr.txt";
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " >/dev/null 2>" + quote(err.string()) + " </dev/null";
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = qrl::read_file(err);
  fs::remove(err);
  return r;
}

std::uint32_t crc32(const unsigned char* p, std::size_t n, std::uint32_t crc = 0xffffffffu) {
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return crc;
}

void put32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s += static_cast<char>((v >> (8 * k)) & 0xff);
}

void chunk(std::string& png, const std::string& type, const std::string& data) {
  put32(png, static_cast<std::uint32_t>(data.size()));
  const std::string body = type + data;
  png += body;
  put32(png, crc32(reinterpret_cast<const unsigned char*>(body.data()), body.size()) ^ 0xffffffffu);
}

// A well-formed PNG header announcing a width x height 8-bit grey image, with one tiny IDAT.
std::string huge_png(std::uint32_t width, std::uint32_t height) {
  std::string png = "\x89PNG\r\n\x1a\n";
  std::string ihdr;
  put32(ihdr, width);
  put32(ihdr, height);
  ihdr += std::string("\x08\x00\x00\x00\x00", 5);
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", std::string("\x78\x9c\x03\x00\x00\x00\x00\x01", 8));
  chunk(png, "IEND", "");
  return png;
}

void write(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("qrl_bad_input_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(std::random_device{}()));
    fs::create_directories(dir_ / "out");
    fs::create_directories(dir_ / "a_folder");
    // Images: a landmark rendered by the CLI, then damaged copies of it.
    const CliRun r = run("render --payload " + quote(kFridge) + " --view 1.0,0 -o " + quote(p("good.png")), dir_);
    ASSERT_EQ(r.code, 0) << r.err;
    const cv::Mat good = cv::imread(p("good.png"), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(good.empty());
    std::vector<uchar> jpg;
    ASSERT_TRUE(cv::imencode(".jpg", good, jpg));
    const std::string png = qrl::read_file(p("good.png"));
    write(dir_ / "truncated.png", png.substr(0, png.size() / 2));
    write(dir_ / "truncated.jpg", std::string(jpg.begin(), jpg.begin() + static_cast<long>(jpg.size() / 3)));
    write(dir_ / "empty.png", "");
    write(dir_ / "empty.jpg", "");
    write(dir_ / "huge.png", huge_png(40000, 40000));
    write(dir_ / "notimage.png", "this is text, not a PNG\n");
    cv::Mat small;
    cv::resize(good, small, cv::Size(320, 240));
    ASSERT_TRUE(cv::imwrite(p("small.png"), small));
    // Files for --camera / payload / map inputs.
    write(dir_ / "garbage.yaml", "image_width: [1, 2\n  : ::\n");
    write(dir_ / "wrongcam.yaml", "version: 1\nlandmarks: []\n");  // a registry, not a camera
    write(dir_ / "nancam.yaml",
          "image_width: 640\nimage_height: 480\ncamera_name: x\ncamera_matrix: {rows: 3, cols: 3, data: [.nan, 0, "
          "319.5, 0, 857, 239.5, 0, 0, 1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, "
          "data: [0, 0, 0, 0, 0]}\n");
    write(dir_ / "bad_payload.txt", "Ob_Mark:001fridge  060*07x*180\n");
    write(dir_ / "nav.txt", kRoom + "\n");
    write(dir_ / "bad_readings.jsonl", "{\"payload\": \"" + kFridge + "\", \"map_T_landmark\": {\"xyz\": [1, 2]}}\n");
    write(dir_ / "bad_map.json", "{\"version\": 1, \"objects\": [");
    write(dir_ / "bad.json", "{\"kind\": \"object\", \"id\": -3}");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string p(const std::string& name) const { return (dir_ / name).string(); }
  std::string q(const std::string& name) const { return quote(p(name)); }
  std::string out(const std::string& name) const { return quote((dir_ / "out" / name).string()); }

  fs::path dir_;
};

struct Case {
  std::string args;     // after the program name; {D} = the test folder
  int code;             // the documented exit code
  std::string expect;   // must appear in stderr (names the culprit)
};

TEST_F(BadInput, EveryCommandFailsCleanly) {
  const std::string D = dir_.string() + "/";
  const std::string O = D + "out/";
  const std::string corners = " --corners-before 300,220,300,260,340,260,340,220";
  const std::string ext = "calibrate extrinsics --camera paper --target-height 0.5 --angle 20 "
                          "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml";
  const std::vector<Case> cases = {
      // ---------------------------------------------------------------- generate
      {"generate object --id 1 --name fridge --size 60x70x-1 --room kitchen -o " + O + "a.pdf", 2, "size"},
      {"generate object --id -5 --name fridge --size 60x70x180 --room kitchen -o " + O + "a.pdf", 2, "id"},
      {"generate object --id 1 --name fridge --size 60x70x180 --room kitchen --scale nan -o " + O + "a.pdf", 2, "scale"},
      {"generate object --id 1 --name fridge --size 60x70x180 --room kitchen --scale -1 -o " + O + "a.pdf", 2, "scale"},
      {"generate object --id 1 --name fridge --size 60x70x180 --room kitchen --dpi nan -o " + O + "a.png", 2, "dpi"},
      {"generate nav --room 500x400 --item w1:0,0,900,0 -o " + O + "a.svg", 2, "item"},
      {"generate nav --room nanx400 -o " + O + "a.svg", 2, "room"},
      {"generate text -f " + D + "missing.txt -o " + O + "a.pdf", 1, "missing.txt"},
      {"generate text -f " + D + "a_folder -o " + O + "a.pdf", 1, "a_folder"},
      {"generate text -f " + D + "bad_payload.txt -o " + O + "a.pdf", 1, "size"},
      {"generate text -f " + D + "empty.png -o " + O + "a.pdf", 1, "empty.png"},
      // ---------------------------------------------------------------- payload
      {"payload parse 'Ob_Mark:001fridge' -o " + O + "a.json", 1, "field 'name'"},
      {"payload parse 'xy:0500,0400w10000 0000 0900 0000000' -o " + O + "a.json", 1, "item"},
      {"payload encode --json " + D + "missing.json -o " + O + "a.txt", 1, "missing.json"},
      {"payload encode --json " + D + "bad.json -o " + O + "a.txt", 1, "bad.json"},
      {"payload encode --json " + D + "garbage.yaml -o " + O + "a.txt", 1, "garbage.yaml"},
      {"payload encode object --id 1 --name x --size 1x1x1000 --room r -o " + O + "a.txt", 2, "size"},
      {"payload encode nav --room 0x400 -o " + O + "a.txt", 2, "room"},
      // ---------------------------------------------------------------- render
      {"render --payload 'Ob_Mark:xx' --view 1,0 -o " + O + "a.png", 2, "payload"},
      {"render --payload-file " + D + "missing.txt --view 1,0 -o " + O + "a.png", 1, "missing.txt"},
      {"render --payload-file " + D + "bad_payload.txt --view 1,0 -o " + O + "a.png", 1, "bad_payload.txt"},
      {"render --payload " + quote(kFridge) + " --view nan,0 -o " + O + "a.png", 2, "view"},
      {"render --payload " + quote(kFridge) + " --view -1,0 -o " + O + "a.png", 2, "view"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --blur -1 -o " + O + "a.png", 2, "blur"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --noise nan -o " + O + "a.png", 2, "noise"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --scale 0 -o " + O + "a.png", 2, "scale"},
      // A --camera value that is neither 'paper' nor a file is a bad flag value (2), in every command.
      {"render --payload " + quote(kFridge) + " --view 1,0 --camera " + D + "missing.yaml -o " + O + "a.png", 2,
       "missing.yaml"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --camera " + D + "garbage.yaml -o " + O + "a.png", 1,
       "garbage.yaml"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --camera " + D + "wrongcam.yaml -o " + O + "a.png", 1,
       "wrongcam.yaml"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --camera " + D + "nancam.yaml -o " + O + "a.png", 1,
       "nancam.yaml"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --background " + D + "truncated.png -o " + O + "a.png",
       1, "truncated.png"},
      {"render --payload " + quote(kFridge) + " --view 1,0 --background " + D + "huge.png -o " + O + "a.png", 1,
       "huge.png"},
      // ---------------------------------------------------------------- locate
      {"locate " + D + "missing.png --annotate " + O + "ann", 1, "missing.png"},
      {"locate " + D + "truncated.png", 1, "truncated.png"},
      {"locate " + D + "truncated.jpg", 1, "truncated.jpg"},
      {"locate " + D + "empty.png", 1, "empty.png"},
      {"locate " + D + "empty.jpg", 1, "empty.jpg"},
      {"locate " + D + "huge.png", 1, "huge.png"},
      {"locate " + D + "notimage.png", 1, "notimage.png"},
      {"locate " + D + "small.png", 1, "320x240"},  // the paper camera is 640x480
      {"locate " + D + "good.png --scale nan", 2, "scale"},
      {"locate " + D + "good.png --scale -0.7", 2, "scale"},
      {"locate " + D + "good.png --camera " + D + "missing.yaml", 2, "missing.yaml"},
      {"locate " + D + "good.png --camera " + D + "garbage.yaml", 1, "garbage.yaml"},
      {"locate " + D + "good.png --camera " + D + "wrongcam.yaml", 1, "wrongcam.yaml"},
      {"locate " + D + "good.png --camera " + D + "nancam.yaml", 1, "nancam.yaml"},
      // ---------------------------------------------------------------- calibrate
      {"calibrate intrinsics --chessboard 7x7 --square 0.02 " + D + "missing.png -o " + O + "cam.yaml", 1,
       "missing.png"},
      {"calibrate intrinsics --chessboard 7x7 --square 0.02 " + D + "truncated.png -o " + O + "cam.yaml", 1,
       "truncated.png"},
      {"calibrate intrinsics --chessboard 7x7 --square 0.02 " + D + "empty.png -o " + O + "cam.yaml", 1,
       "empty.png"},
      {"calibrate intrinsics --chessboard 7x7 --square 0.02 " + D + "huge.png -o " + O + "cam.yaml", 1,
       "huge.png"},
      {"calibrate intrinsics --chessboard 7x7 --square 0.02 " + D + "good.png " + D + "small.png -o " + O +
           "cam.yaml",
       1, "same size"},
      {"calibrate intrinsics --chessboard 7x7 --square nan " + D + "good.png -o " + O + "cam.yaml", 2, "square"},
      {"calibrate intrinsics --chessboard 7x7 --square -0.02 " + D + "good.png -o " + O + "cam.yaml", 2, "square"},
      {"calibrate intrinsics --chessboard -7x7 --square 0.02 " + D + "good.png -o " + O + "cam.yaml", 2,
       "chessboard"},
      {ext + corners + " --before " + D + "truncated.jpg", 1, "truncated.jpg"},
      {ext + corners + " --before " + D + "small.png", 1, "320x240"},
      {ext + corners + " --before " + D + "huge.png", 1, "huge.png"},
      {ext + corners + " --before " + D + "missing.png", 1, "missing.png"},
      {"calibrate extrinsics --camera " + D + "missing.yaml --target-height 0.5 --angle 20 "
       "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 2, "missing.yaml"},
      {"calibrate extrinsics --camera " + D + "wrongcam.yaml --target-height 0.5 --angle 20 "
       "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 1, "wrongcam.yaml"},
      {"calibrate extrinsics --camera paper --target-height nan --angle 20 "
       "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 2, "target height"},
      {"calibrate extrinsics --camera paper --target-height -0.5 --angle 20 "
       "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 2, "target height"},
      {"calibrate extrinsics --camera paper --target-height 0.5 --angle nan "
       "--corners-after 290,220,290,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 2, "angle"},
      {"calibrate extrinsics --camera paper --target-height 0.5 --angle 20 "
       "--corners-after 290,220,nan,260,330,260,330,220 -o " + O + "ext.yaml" + corners, 2, "corners-after"},
      {ext + corners + " --target-side -0.1", 2, "target-side"},
      {ext + corners + " --corner-sigma nan", 2, "corner-sigma"},
      // ---------------------------------------------------------------- map
      {"map grid 'xy:0500,04x0' -o " + O + "g", 1, "malformed payload"},
      {"map grid " + D + "missing.txt -o " + O + "g", 1, "missing.txt"},
      {"map grid " + D + "a_folder -o " + O + "g", 1, "a_folder"},
      {"map grid " + D + "bad_payload.txt -o " + O + "g", 1, "bad_payload.txt"},
      {"map grid " + D + "nav.txt --resolution nan -o " + O + "g", 2, "resolution"},
      {"map grid " + D + "nav.txt --resolution -0.05 -o " + O + "g", 2, "resolution"},
      {"map grid " + D + "nav.txt --resolution 0.00001 -o " + O + "g", 1, "too large"},
      {"map grid " + D + "nav.txt --wall-thickness nan -o " + O + "g", 2, "wall_thickness"},
      {"map grid " + D + "nav.txt --border -1 -o " + O + "g", 2, "border"},
      {"map grid " + D + "nav.txt --robot nan,1,0 -o " + O + "g", 2, "robot"},
      {"map build " + D + "missing.txt -o " + O + "m.json", 1, "missing.txt"},
      {"map build " + D + "bad_payload.txt -o " + O + "m.json", 1, "bad_payload.txt"},
      {"map build " + D + "bad_readings.jsonl -o " + O + "m.json", 1, "bad_readings.jsonl"},
      {"map build " + D + "good.png -o " + O + "m.json", 1, "good.png"},
      {"map build " + D + "nav.txt --approach-distance nan -o " + O + "m.json", 2, "approach"},
      {"map build " + D + "nav.txt --position-tolerance -1 -o " + O + "m.json", 2, "position"},
      {"map build " + D + "nav.txt --angle-tolerance nan -o " + O + "m.json", 2, "angle"},
      {"map query fridge --map " + D + "missing.json", 1, "missing.json"},
      {"map query fridge --map " + D + "bad_map.json", 1, "bad_map.json"},
      {"map query fridge --map " + D + "good.png", 1, "good.png"},
      {"map query fridge --map " + D + "bad_map.json --id -1", 2, "id"},
      // ---------------------------------------------------------------- eval, demo (fail before any work)
      {"eval detect --images-per-cell -1 -o " + O + "ed", 2, "images-per-cell"},
      {"eval detect --threads 0 -o " + O + "ed", 2, "threads"},
      {"eval detect --quick -o " + D + "good.png/x", 1, "good.png"},
      {"eval pose --trials -3 -o " + O + "ep", 2, "trials"},
      {"eval pose --trials 1 -o " + D + "good.png/x", 1, "good.png"},
      {"demo -o " + D + "good.png/x", 1, "good.png"},
      // ---------------------------------------------------------------- video input and output
      {"locate", 2, "--device"},
      {"locate --device 97 --annotate-video " + O + "a.avi", 1, "device 97"},
      {"locate " + D + "good.png --annotate-video " + O + "a.avi --video-codec XY", 2, "XY"},
      {"locate " + D + "good.png --annotate-video " + O + "nofolder/a.avi", 1, "nofolder"},
      {"locate " + D + "good.png --temporal --temporal-alpha 0", 2, "alpha"},
      {"locate " + D + "missing.avi --annotate-video " + O + "a.avi", 1, "missing.avi"},
      {"eval video --seconds 1 -o " + O + "ev", 2, "seconds"},
      {"eval video --distance 9 -o " + O + "ev", 2, "distance"},
      {"eval video --codec QQQQ -o " + O + "ev", 1, "QQQQ"},
      {"eval video --seconds 2 -o " + D + "good.png/x", 1, "good.png"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const auto t0 = std::chrono::steady_clock::now();
    const CliRun r = run(c.args, dir_);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(seconds, 20.0) << "a bad input must fail fast";
    EXPECT_EQ(r.code, c.code) << r.err;
    EXPECT_NE(r.err.find(c.code == 2 ? "usage error" : "error"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << "the message should name '" << c.expect << "': " << r.err;
    for (const char* bad : {"terminate called", "Sanitizer", "runtime error:", "Assertion", "Segmentation"}) {
      EXPECT_EQ(r.err.find(bad), std::string::npos) << r.err;
    }
    // No output, not even a partial or temporary file.
    std::vector<std::string> left;
    for (const auto& e : fs::recursive_directory_iterator(dir_ / "out")) left.push_back(e.path().string());
    EXPECT_TRUE(left.empty()) << "left behind: " << (left.empty() ? "" : left.front());
    fs::remove_all(dir_ / "out");
    fs::create_directories(dir_ / "out");
  }
  // The inputs themselves are never modified.
  EXPECT_EQ(qrl::read_file(dir_ / "nav.txt"), kRoom + "\n");
}

}  // namespace
