// The PNG writer, checked against the standard by decoding and by sub-pixel measurement.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "marker/marker_test_util.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using testing::edge_position;
using testing::TempDir;

// A grey PNG read back, with the grid it was written on; positions in mm on the print.
struct Print {
  cv::Mat grey;
  PngGrid grid;
  double dark(int row, int col) const { return (255.0 - grey.at<std::uint8_t>(row, col)) / 255.0; }
  int col_of(double right_mm) const {
    return grid.centre() + static_cast<int>(std::lround(right_mm / 1000 / grid.pitch));
  }
  int row_of(double up_mm) const {
    return grid.centre() - static_cast<int>(std::lround(up_mm / 1000 / grid.pitch));
  }
  double right_mm(double col) const { return (col - grid.centre()) * grid.pitch * 1000; }
  double up_mm(double row) const { return (grid.centre() - row) * grid.pitch * 1000; }
  // Edge on row `row` between print x positions a..b (mm), as a print x position (mm).
  double edge_x(int row, double a_mm, double b_mm) const {
    return right_mm(edge_position([&](int k) { return dark(row, k); }, col_of(a_mm), col_of(b_mm)));
  }
  // Edge on column `col` between print heights a..b (mm, a above b), as a height (mm).
  double edge_y(int col, double a_mm, double b_mm) const {
    return up_mm(edge_position([&](int k) { return dark(k, col); }, row_of(a_mm), row_of(b_mm)));
  }
};

Print write_and_read(const Pattern& pattern, const TempDir& dir, double dpi) {
  const auto path = dir / "landmark.png";
  write_png(pattern, path, dpi);
  Print p{cv::imread(path.string(), cv::IMREAD_GRAYSCALE), png_grid(pattern.geometry(), dpi)};
  EXPECT_EQ(p.grey.rows, p.grid.size);
  EXPECT_EQ(p.grey.cols, p.grid.size);
  return p;
}

class Png600 : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    pattern_ = new Pattern(testing::fridge_payload());
    print_ = new Print(write_and_read(*pattern_, *dir_, 600));
  }
  static void TearDownTestSuite() {
    delete print_;
    delete pattern_;
    delete dir_;
  }
  static TempDir* dir_;
  static Pattern* pattern_;
  static Print* print_;
};
TempDir* Png600::dir_ = nullptr;
Pattern* Png600::pattern_ = nullptr;
Print* Png600::print_ = nullptr;

TEST_F(Png600, DecodesToExactlyTheObjectPayload) {
  const auto decoded = testing::decode_qr(print_->grey);
  ASSERT_TRUE(decoded) << "zxing-cpp found no QR code";
  EXPECT_EQ(decoded->bytes, pattern_->payload_text());
  EXPECT_EQ(decoded->text, pattern_->payload_text());
  EXPECT_EQ(decoded->ec_level, "M");
  EXPECT_EQ(decoded->orientation, 0);  // printed upright
}

TEST_F(Png600, FrameOuterSideIs143mm) {
  const Print& p = *print_;
  // Left/right outer edges on rows clear of the ring, top/bottom on columns: white paper from the
  // frame to 80 mm, black stroke from 71.5 mm to 63.5 mm.
  double worst = 0;
  for (double at : {-60.0, -30.0, 0.0, 25.0, 55.0}) {
    const double left = p.edge_x(p.row_of(at), -80, -67), right = p.edge_x(p.row_of(at), 67, 80);
    const double top = p.edge_y(p.col_of(at), 80, 67), bottom = p.edge_y(p.col_of(at), -67, -80);
    worst = std::max({worst, std::fabs(right - left - 143), std::fabs(top - bottom - 143)});
    EXPECT_NEAR(right - left, 143.0, 0.2) << "row at " << at << " mm";
    EXPECT_NEAR(top - bottom, 143.0, 0.2) << "column at " << at << " mm";
    EXPECT_NEAR((right + left) / 2, 0.0, 0.05);
    EXPECT_NEAR((top + bottom) / 2, 0.0, 0.05);
    // Inner edges of the 8 mm stroke.
    EXPECT_NEAR(p.edge_x(p.row_of(at), -67, -60) - left, 8.0, 0.1);
    EXPECT_NEAR(top - p.edge_y(p.col_of(at), 67, 60), 8.0, 0.1);
  }
  std::printf("[ measured ] 600 dpi PNG: frame side 143 mm, worst of 10 scan lines off by %.4f mm\n", worst);
}

TEST_F(Png600, RingRadiiCentreAndNotch) {
  const Print& p = *print_;
  const int mid_row = p.grid.centre(), mid_col = p.grid.centre();
  const double out_l = p.edge_x(mid_row, -146, -135), out_r = p.edge_x(mid_row, 135, 146);
  const double in_l = p.edge_x(mid_row, -115, -105), in_r = p.edge_x(mid_row, 105, 115);
  const double out_b = p.edge_y(mid_col, -146, -135), in_b = p.edge_y(mid_col, -115, -105);
  const double out_t = p.edge_y(mid_col, 146, 135);
  std::printf("[ measured ] 600 dpi PNG: ring radii %.4f / %.4f mm, centre offset %.4f mm\n",
              (in_r - in_l) / 2, (out_r - out_l) / 2, (out_r + out_l) / 2);
  EXPECT_NEAR((out_r - out_l) / 2, 140.0, 0.2);
  EXPECT_NEAR((in_r - in_l) / 2, 110.0, 0.2);
  EXPECT_NEAR((out_r + out_l) / 2, 0.0, 0.1);  // the rings' centre is the image centre
  EXPECT_NEAR((in_r + in_l) / 2, 0.0, 0.1);
  EXPECT_NEAR((out_t + out_b) / 2, 0.0, 0.1);
  EXPECT_NEAR(-in_b, 110.0, 0.2);
  // At the top, the notch leaves paper up to 125 mm.
  EXPECT_NEAR(p.edge_y(mid_col, 105, 132), 125.0, 0.2);
  // The notch's side edges are radial at +-15 deg: measured on the row 115 mm up.
  const double up = 115.0, x = up * std::tan(deg2rad(15));
  const int row = p.row_of(up);
  EXPECT_NEAR(p.edge_x(row, x - 6, x + 6), x, 0.2);
  EXPECT_NEAR(p.edge_x(row, -x - 6, -x + 6), -x, 0.2);
}

TEST(Png, TransparentBeyondThePaperDisc) {
  const TempDir dir;
  write_png(Pattern(testing::fridge_payload()), dir / "t.png", 50);
  const cv::Mat rgba = cv::imread((dir / "t.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(rgba.channels(), 4);  // OpenCV expands grey + alpha to BGRA
  const int n = rgba.rows - 1, c = png_grid(Geometry{}, 50).centre();
  EXPECT_EQ(rgba.at<cv::Vec4b>(0, 0), cv::Vec4b(255, 255, 255, 0));
  EXPECT_EQ(rgba.at<cv::Vec4b>(n, n), cv::Vec4b(255, 255, 255, 0));
  EXPECT_EQ(rgba.at<cv::Vec4b>(c, 2), cv::Vec4b(255, 255, 255, 255));  // margin: opaque paper
  EXPECT_EQ(rgba.at<cv::Vec4b>(c, c - 250), cv::Vec4b(0, 0, 0, 255));  // ring, 127 mm left of the centre
  // The PNG records its resolution (pHYs, pixels per metre) for printing at true size.
  const std::string bytes = read_file(dir / "t.png");
  const std::size_t at = bytes.find("pHYs");
  ASSERT_NE(at, std::string::npos);
  auto be32 = [&](std::size_t i) {
    return (static_cast<unsigned>(static_cast<unsigned char>(bytes[i])) << 24) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[i + 1])) << 16) |
           (static_cast<unsigned>(static_cast<unsigned char>(bytes[i + 2])) << 8) |
           static_cast<unsigned>(static_cast<unsigned char>(bytes[i + 3]));
  };
  EXPECT_EQ(be32(at + 4), 1969u);  // 50 dpi = 1968.5 px/m
  EXPECT_EQ(bytes[at + 12], 1);    // unit: metre
}

TEST(Png, NineItemNavigationPayloadDecodesAt600Dpi) {
  const std::string text = testing::nine_item_payload();
  ASSERT_EQ(text.size(), 204u);
  const TempDir dir;
  const Pattern pattern(text);
  EXPECT_EQ(pattern.qr().version, 10);
  const Print p = write_and_read(pattern, dir, 600);
  const auto decoded = testing::decode_qr(p.grey);
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->bytes, text);
}

TEST(Png, EveryVersionDecodesAtLowResolution) {
  // Versions 1..10 (14..213 bytes): the quiet zone shrinks to 1.6 modules at version 1 and the
  // frame sits right beyond it; zxing-cpp must still read every one (150 dpi: >= 11 px per module).
  const TempDir dir;
  for (std::size_t bytes : {14u, 26u, 42u, 62u, 84u, 106u, 122u, 152u, 180u, 213u}) {
    std::string text;
    for (std::size_t i = 0; i < bytes; ++i) text += static_cast<char>('A' + (i * 7) % 26);
    const Pattern pattern(text);
    const Print p = write_and_read(pattern, dir, 150);
    const auto decoded = testing::decode_qr(p.grey);
    ASSERT_TRUE(decoded) << "version " << pattern.qr().version;
    EXPECT_EQ(decoded->bytes, text) << "version " << pattern.qr().version;
  }
}

// Every pixel whose neighbourhood holds one ink only has exactly that ink's colour; every other
// pixel has the coverage that supersampling the pattern predicts (to 1/16 px per edge: 24/255).
void expect_png_matches_ink(const Pattern& pattern, double dpi) {
  const TempDir dir;
  const auto path = dir / "ink.png";
  write_png(pattern, path, dpi);
  const cv::Mat img = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  const PngGrid grid = png_grid(pattern.geometry(), dpi);
  ASSERT_EQ(img.rows, grid.size);
  ASSERT_EQ(img.type(), CV_8UC4);
  const Rgb ring = pattern.ring_colour();
  auto colour_of = [&](Pattern::Ink ink) {
    switch (ink) {
      case Pattern::Ink::Black:
        return cv::Vec4b(0, 0, 0, 255);
      case Pattern::Ink::Ring:
        return cv::Vec4b(ring.b, ring.g, ring.r, 255);
      case Pattern::Ink::Paper:
        return cv::Vec4b(255, 255, 255, 255);
      case Pattern::Ink::Outside:
        break;
    }
    return cv::Vec4b(255, 255, 255, 0);
  };
  const double c = grid.centre(), pitch = grid.pitch;
  // {o} at pixel coordinates (col u, row v): x = (c - v) pitch, y = (c - u) pitch.
  auto ink = [&](double u, double v) { return pattern.ink((c - v) * pitch, (c - u) * pitch); };
  long interior = 0, edge = 0, bad = 0;
  double worst = 0;  // largest edge-pixel difference, grey levels
  for (int i = 0; i < grid.size; ++i) {
    for (int j = 0; j < grid.size; ++j) {
      const cv::Vec4b got = img.at<cv::Vec4b>(i, j);
      const Pattern::Ink centre = ink(j, i);
      bool uniform = true;  // samples over the pixel grown by half a pixel
      for (int a = -2; a <= 2 && uniform; ++a) {
        for (int b = -2; b <= 2 && uniform; ++b) uniform = ink(j + 0.5 * a, i + 0.5 * b) == centre;
      }
      if (uniform) {
        ++interior;
        const cv::Vec4b want = colour_of(centre);
        if (got != want && ++bad <= 5)
          ADD_FAILURE() << "pixel (" << i << ", " << j << ") " << got << " != " << want;
        continue;
      }
      // Edge pixel: compare the premultiplied coverage with 16 x 16 supersampling of ink().
      ++edge;
      constexpr int kSs = 16;
      double want[4] = {0, 0, 0, 0};
      for (int a = 0; a < kSs; ++a) {
        for (int b = 0; b < kSs; ++b) {
          const cv::Vec4b s = colour_of(ink(j - 0.5 + (a + 0.5) / kSs, i - 0.5 + (b + 0.5) / kSs));
          for (int k = 0; k < 3; ++k) want[k] += s[k] * (s[3] / 255.0) / (kSs * kSs);
          want[3] += s[3] / double(kSs * kSs);
        }
      }
      for (int k = 0; k < 4; ++k) {
        const double premultiplied = k < 3 ? got[k] * (got[3] / 255.0) : got[3];
        worst = std::max(worst, std::fabs(premultiplied - want[k]));
        if (std::fabs(premultiplied - want[k]) > 24 && ++bad <= 5) {
          ADD_FAILURE() << "edge pixel (" << i << ", " << j << ") channel " << k << ": " << premultiplied
                        << " vs supersampled " << want[k];
        }
      }
    }
  }
  std::printf(
      "[ measured ] %g dpi PNG vs ink(): %ld interior pixels exact, %ld edge pixels within %.1f/255 of 16x16 "
      "supersampling, %ld bad\n",
      dpi, interior, edge, worst, bad);
  EXPECT_EQ(bad, 0);
  EXPECT_GT(interior, 10 * edge) << "the check must cover most of the image";
}

TEST(Png, AgreesWithInkPixelByPixel) { expect_png_matches_ink(Pattern(testing::fridge_payload()), 75); }

TEST(Png, ColouredRingAgreesWithInkPixelByPixel) {
  Geometry g;
  g.scale = 0.7;
  expect_png_matches_ink(Pattern(testing::nine_item_payload(), g, Rgb{0, 160, 0}), 100);
}

TEST(Png, FailedWriteLeavesNoFile) {
  const TempDir dir;
  EXPECT_THROW(write_png(Pattern("hello"), dir / "missing" / "x.png", 50), Error);
  EXPECT_THROW(write_png(Pattern("hello"), dir / "x.png", 0), UsageError);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace qrl::marker
