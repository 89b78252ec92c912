// Shared helpers of the marker tests: payloads, temporary folders, QR decoding, sub-pixel edges.
#pragma once

#define ZX_USE_UTF8
#include <ZXing/ReadBarcode.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>

#include "qrlandmark/payload.hpp"

namespace qrl::marker::testing {

namespace fs = std::filesystem;

inline std::string fridge_payload() {
  payload::ObjectLandmark ob;
  ob.id = 1;
  ob.name = "fridge";
  ob.length_cm = 60;
  ob.width_cm = 70;
  ob.height_cm = 180;
  ob.related = {"cup", "bottle", "milk"};
  ob.room = "kitchen";
  ob.attributes = {"cold", "white", "tall"};
  const auto enc = payload::encode(ob);
  EXPECT_TRUE(enc) << enc.error.to_string();
  return enc ? enc.value->text : std::string();
}

// A 9-item navigation payload: 12 + 9 * 21 + 3 = 204 bytes, QR version 10.
inline std::string nine_item_payload() {
  payload::NavigationLandmark nav;
  nav.room_length_cm = 500;
  nav.room_width_cm = 400;
  nav.items = {{'w', 1, {0, 0, 500, 0}},     {'w', 2, {500, 0, 500, 400}}, {'w', 3, {500, 400, 0, 400}},
               {'w', 4, {0, 400, 0, 0}},     {'d', 1, {250, 0, 90, 1}},    {'b', 1, {100, 200, 50, 30}},
               {'t', 1, {300, 250, 60, 40}}, {'c', 1, {380, 120, 25, 25}}, {'P', 1, {0, 200, 150, 0}}};
  const auto enc = payload::encode(nav);
  EXPECT_TRUE(enc) << enc.error.to_string();
  return enc ? enc.value->text : std::string();
}

// A unique temporary folder, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    // In SetUpTestSuite there is a current suite but no current test.
    const auto* unit = ::testing::UnitTest::GetInstance();
    const auto* info = unit->current_test_info();
    const std::string name = info ? std::string(info->test_suite_name()) + "_" + info->name()
                                  : std::string(unit->current_test_suite()->name()) + "_suite";
    path_ = fs::temp_directory_path() / ("qrl_marker_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

struct Decoded {
  std::string bytes;     // raw content, no character set conversion
  std::string text;      // UTF-8 text as zxing reports it
  std::string ec_level;  // "M"
  int orientation = 0;   // degrees: 0 = printed upright
};

inline std::optional<Decoded> decode_qr(const cv::Mat& grey) {
  EXPECT_EQ(grey.type(), CV_8UC1);
  const ZXing::ImageView view(grey.data, grey.cols, grey.rows, ZXing::ImageFormat::Lum,
                              static_cast<int>(grey.step));
  const ZXing::Result r =
      ZXing::ReadBarcode(view, ZXing::DecodeHints().setFormats(ZXing::BarcodeFormat::QRCode));
  if (!r.isValid()) return std::nullopt;
  Decoded d;
  d.bytes.assign(r.bytes().begin(), r.bytes().end());
  d.text = r.text();
  d.ec_level = r.ecLevel();
  d.orientation = r.orientation();
  return d;
}

// Sub-pixel position of a step edge on a scan line of an area-sampled image, in pixel coordinates
// (pixel k covers [k - 1/2, k + 1/2]). `darkness(k)` in [0, 1]; the scan runs over k in [a, b] and
// must start fully on one side of the edge and end fully on the other. Exact for area sampling:
// the summed darkness is the length of the dark part of the window.
template <class Darkness>
double edge_position(Darkness darkness, int a, int b) {
  if (a > b) std::swap(a, b);
  double sum = 0;
  for (int k = a; k <= b; ++k) sum += darkness(k);
  const bool light_to_dark = darkness(a) < darkness(b);
  return light_to_dark ? (b + 0.5) - sum : (a - 0.5) + sum;
}

// Runs the CLI with `args` (shell words), stderr/stdout to `log`; returns its exit code.
inline int run_cli(const std::string& args, const fs::path& log) {
  if (!fs::exists(QRL_CLI_PATH)) {
    ADD_FAILURE() << "the CLI is not built: " << QRL_CLI_PATH << " (build the target qrlandmark_cli)";
    return -1;
  }
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " >" + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace qrl::marker::testing
