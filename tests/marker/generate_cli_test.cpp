// `qrlandmark generate`: exit codes 0 / 1 / 2 as documented, outputs only on success.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "marker/marker_test_util.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using ::testing::HasSubstr;
using testing::run_cli;
using testing::TempDir;

const char* kFridge =
    "generate object --id 1 --name fridge --size 60x70x180 --items cup,bottle,milk --room kitchen "
    "--attrs cold,white,tall";
const char* kRoom =
    "generate nav --room 500x400 --item w1:0,0,500,0 --item d1:250,0,90,0 --item b1:100,200,50,30";

TEST(GenerateCli, WritesEachFormat) {
  const TempDir dir;
  const auto log = dir / "log";
  ASSERT_EQ(run_cli(std::string(kFridge) + " -o " + (dir / "fridge.pdf").string(), log), 0) << read_file(log);
  EXPECT_THAT(read_file(log), HasSubstr(testing::fridge_payload()));  // the payload text on stderr
  EXPECT_EQ(read_file(dir / "fridge.pdf").rfind("%PDF-", 0), 0u);

  ASSERT_EQ(run_cli(std::string(kRoom) + " -o " + (dir / "room.svg").string(), log), 0) << read_file(log);
  EXPECT_THAT(read_file(dir / "room.svg"), HasSubstr("width=\"297mm\""));

  ASSERT_EQ(
      run_cli(std::string(kRoom) + " --scale 0.7 --ring-color '#0000c8' -o " + (dir / "room.svg").string(),
              log),
      0);
  EXPECT_THAT(read_file(dir / "room.svg"), HasSubstr("width=\"207.9mm\""));
  EXPECT_THAT(read_file(dir / "room.svg"), HasSubstr("fill:rgb(0%,0%,78.431373%)"));

  ASSERT_EQ(
      run_cli(std::string(kFridge) + " --paper A4 --scale 0.7 --no-caption -o " + (dir / "a4.pdf").string(),
              log),
      0)
      << read_file(log);

  // generate text: a payload file with a trailing newline, to PNG at a chosen DPI.
  write_file_atomic(dir / "payload.txt", testing::fridge_payload() + "\n");
  ASSERT_EQ(run_cli("generate text --file " + (dir / "payload.txt").string() + " --dpi 100 -o " +
                        (dir / "x.png").string(),
                    log),
            0)
      << read_file(log);
  const cv::Mat png = cv::imread((dir / "x.png").string(), cv::IMREAD_GRAYSCALE);
  EXPECT_EQ(png.rows, png_grid(Geometry{}, 100).size);
  const auto decoded = testing::decode_qr(png);
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->bytes, testing::fridge_payload());
}

TEST(GenerateCli, AbbreviationWarningsOnStderr) {
  const TempDir dir;
  const auto log = dir / "log";
  ASSERT_EQ(run_cli("generate object --id 7 --name refrigerator --size 60x70x180 --room kitchen -o " +
                        (dir / "x.svg").string(),
                    log),
            0)
      << read_file(log);
  EXPECT_THAT(read_file(log), HasSubstr("warning"));
  EXPECT_THAT(read_file(log), HasSubstr("refrigerator"));
}

TEST(GenerateCli, RuntimeFailuresExit1) {
  const TempDir dir;
  const auto log = dir / "log";
  // 10 navigation items: 228 bytes, more than the standard's 213.
  std::string ten = "generate nav --room 500x400";
  for (int k = 0; k < 10; ++k) ten += " --item w" + std::to_string(k) + ":0,0,500," + std::to_string(k * 10);
  EXPECT_EQ(run_cli(ten + " -o " + (dir / "x.pdf").string(), log), 1);
  EXPECT_THAT(read_file(log), HasSubstr("exceeds the standard's capacity of 213 bytes"));
  // Payload files: missing, malformed (named field and byte), or not a payload at all.
  EXPECT_EQ(
      run_cli("generate text --file " + (dir / "none.txt").string() + " -o " + (dir / "x.png").string(), log),
      1);
  write_file_atomic(dir / "bad.txt", "Ob_Mark:0x1fridge");
  EXPECT_EQ(
      run_cli("generate text --file " + (dir / "bad.txt").string() + " -o " + (dir / "x.png").string(), log),
      1);
  EXPECT_THAT(read_file(log), HasSubstr("bad.txt"));
  EXPECT_THAT(read_file(log), HasSubstr("byte"));
  // Output folder missing.
  EXPECT_EQ(run_cli(std::string(kFridge) + " -o " + (dir / "no" / "x.pdf").string(), log), 1);
  std::filesystem::remove(log);
  std::filesystem::remove(dir / "bad.txt");
  EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "a failed run left a file";
}

TEST(GenerateCli, UsageErrorsExit2) {
  const TempDir dir;
  const auto log = dir / "log";
  const std::string pdf = " -o " + (dir / "x.pdf").string();
  const std::string png = " -o " + (dir / "x.png").string();
  const std::pair<std::string, const char*> cases[] = {
      {std::string(kFridge) + " --ring-color mauve" + pdf, "mauve"},
      {std::string(kFridge) + " --scale 0" + pdf, "--scale"},
      {std::string(kFridge) + " --scale -1" + pdf, "--scale"},
      {std::string(kFridge) + " -o " + (dir / "x.jpg").string(), ".pdf, .svg or .png"},
      {std::string(kFridge) + " --dpi 300" + pdf, "--dpi"},
      {std::string(kFridge) + " --paper A4" + png, "--paper"},
      {std::string(kFridge) + " --dpi 5" + png, "dpi"},
      {std::string(kFridge) + " --paper A4" + pdf, "--scale 0.7"},
      {std::string(kFridge) + " --paper B9" + pdf, "unknown paper"},
      {std::string(kFridge) + " --bogus" + pdf, "bogus"},
      {"generate object --id 1 --name fridge --size 60x70 --room kitchen" + pdf, "--size"},
      {"generate object --id 1000 --name fridge --size 60x70x180 --room kitchen" + pdf, "--id"},
      {"generate object --name fridge --size 60x70x180 --room kitchen" + pdf, "--id"},
      {"generate object --id 1 --name fridge --size 1x2x3 --room kitchen --items a,b,c,d" + pdf, "--items"},
      {"generate nav --room 500x400 --item q:1,2,3,4" + pdf, "--item #1"},
      {"generate nav --room 0x400" + pdf, "--room"},
      {"generate text" + pdf, "--file"},
  };
  for (const auto& [args, says] : cases) {
    EXPECT_EQ(run_cli(args, log), 2) << args << "\n" << read_file(log);
    EXPECT_THAT(read_file(log), HasSubstr(says)) << args;
  }
  std::filesystem::remove(log);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "a refused run left a file";
}

}  // namespace
}  // namespace qrl::marker
