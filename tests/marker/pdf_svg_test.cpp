// The vector writers: page sizes and the drawing's true scale, measured after rendering back
// (PDF, with poppler's pdftoppm) or parsed from the file (SVG).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "marker/marker_test_util.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using testing::edge_position;
using ::testing::HasSubstr;
using testing::TempDir;

std::string slurp(const std::filesystem::path& p) { return read_file(p); }

// The page's MediaBox in points (cairo writes "/MediaBox [ 0 0 841.889764 1190.551181 ]").
std::array<double, 4> media_box(const std::string& pdf) {
  const std::size_t at = pdf.find("/MediaBox");
  EXPECT_NE(at, std::string::npos) << "no MediaBox";
  if (at == std::string::npos) return {};
  std::istringstream in(pdf.substr(pdf.find('[', at) + 1, 100));
  std::array<double, 4> box{};
  for (double& v : box) in >> v;
  EXPECT_TRUE(in) << pdf.substr(at, 100);
  return box;
}

// The value of attribute `name` in the first `tag` element, e.g. attribute(svg, "svg", "width").
std::string attribute(const std::string& xml, const std::string& tag, const std::string& name) {
  const std::size_t start = xml.find("<" + tag + " ");
  if (start == std::string::npos) return {};
  const std::string element = xml.substr(start, xml.find('>', start) - start);
  const std::size_t at = element.find(" " + name + "=\"");
  if (at == std::string::npos) return {};
  const std::size_t value = at + name.size() + 3;
  return element.substr(value, element.find('"', value) - value);
}

// Renders page 1 at `dpi` in grey with pdftoppm.
cv::Mat render_pdf(const std::filesystem::path& pdf, int dpi, const TempDir& dir) {
  const auto prefix = dir / "page";
  const std::string cmd = "pdftoppm -r " + std::to_string(dpi) + " -gray -singlefile '" + pdf.string() +
                          "' '" + prefix.string() + "' 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return cv::imread(prefix.string() + ".pgm", cv::IMREAD_GRAYSCALE);
}

// Frame side and centre measured on a page rendering: scan lines across the four sides.
struct FrameMeasure {
  double side_x = 0, side_y = 0, centre_x = 0, centre_y = 0;  // mm from the page's top-left
};

FrameMeasure measure_frame(const cv::Mat& img, int dpi, double scale) {
  const double mm_per_px = 25.4 / dpi;
  // pdftoppm: pixel k covers [k, k + 1) px from the page edge; edge_position is in pixel-centre units.
  auto to_mm = [&](double k) { return (k + 0.5) * mm_per_px; };
  auto px = [&](double mm) { return static_cast<int>(std::lround(mm / mm_per_px - 0.5)); };
  auto dark = [&](int r, int c) { return (255.0 - img.at<std::uint8_t>(r, c)) / 255.0; };
  const double cx = img.cols * mm_per_px / 2, cy = img.rows * mm_per_px / 2;
  const double h = 71.5 * scale, in = 6 * scale, out = 9 * scale;  // scan from paper to inside the stroke
  FrameMeasure f;
  int n = 0;
  for (double t : {-40.0, -10.0, 20.0, 45.0}) {
    const int row = px(cy + t * scale), col = px(cx + t * scale);
    const double l =
        to_mm(edge_position([&](int k) { return dark(row, k); }, px(cx - h - out), px(cx - h + in)));
    const double r =
        to_mm(edge_position([&](int k) { return dark(row, k); }, px(cx + h - in), px(cx + h + out)));
    const double top =
        to_mm(edge_position([&](int k) { return dark(k, col); }, px(cy - h - out), px(cy - h + in)));
    const double bot =
        to_mm(edge_position([&](int k) { return dark(k, col); }, px(cy + h - in), px(cy + h + out)));
    f.side_x += r - l;
    f.side_y += bot - top;
    f.centre_x += (r + l) / 2;
    f.centre_y += (top + bot) / 2;
    ++n;
  }
  f.side_x /= n;
  f.side_y /= n;
  f.centre_x /= n;
  f.centre_y /= n;
  return f;
}

TEST(Pdf, A3PageAtTrueScaleWithCaption) {
  const TempDir dir;
  const std::string text = testing::fridge_payload();
  const auto path = dir / "fridge.pdf";
  write_pdf(Pattern(text), path);
  const std::string pdf = slurp(path);
  ASSERT_EQ(pdf.rfind("%PDF-", 0), 0u);
  const auto box = media_box(pdf);
  EXPECT_NEAR(box[2] - box[0], 297.0 / 25.4 * 72, 0.01);  // 841.89 pt
  EXPECT_NEAR(box[3] - box[1], 420.0 / 25.4 * 72, 0.01);  // 1190.55 pt

  const cv::Mat page = render_pdf(path, 300, dir);
  ASSERT_FALSE(page.empty());
  const FrameMeasure f = measure_frame(page, 300, 1.0);
  std::printf("[ measured ] A3 PDF at 300 dpi: frame %.3f x %.3f mm, centre (%.3f, %.3f) mm\n", f.side_x,
              f.side_y, f.centre_x, f.centre_y);
  EXPECT_NEAR(f.side_x, 143.0, 0.2);
  EXPECT_NEAR(f.side_y, 143.0, 0.2);
  EXPECT_NEAR(f.centre_x, 148.5, 0.2);  // centred on the sheet
  EXPECT_NEAR(f.centre_y, 210.0, 0.2);

  // The 10 cm bar: the longest dark run in the top band, 100 mm end to end.
  const double mm_per_px = 25.4 / 300;
  double best = 0;
  for (int r = 0; r < static_cast<int>(60 / mm_per_px); ++r) {
    int run = 0;
    for (int c = 0; c < page.cols; ++c) {
      run = page.at<std::uint8_t>(r, c) < 128 ? run + 1 : 0;
      best = std::max(best, run * mm_per_px);
    }
  }
  std::printf("[ measured ] A3 PDF at 300 dpi: scale bar %.3f mm\n", best);
  EXPECT_NEAR(best, 100.0, 0.3);

  // The caption holds the standard, the scale, the decoded fields and the raw text.
  const std::string cmd = "pdftotext -raw '" + path.string() + "' '" + (dir / "caption.txt").string() + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string caption = slurp(dir / "caption.txt");
  EXPECT_THAT(caption, HasSubstr(std::string(kStandardName)));
  EXPECT_THAT(caption, HasSubstr("Scale 1: frame 143.0 mm"));
  EXPECT_THAT(caption, HasSubstr("10 cm"));
  EXPECT_THAT(caption, HasSubstr("Object landmark 001: fridge, 60 x 70 x 180 cm"));
  EXPECT_THAT(caption, HasSubstr("room kitchen"));
  EXPECT_THAT(caption, HasSubstr("cup, bottle, milk"));
  EXPECT_THAT(caption, HasSubstr("Ob_Mark:001fridge"));
  EXPECT_THAT(caption, HasSubstr("QR version 6-M"));
}

TEST(Pdf, RenderedBackTheQrDecodes) {
  const TempDir dir;
  const std::string text = testing::nine_item_payload();
  const auto path = dir / "room.pdf";
  write_pdf(Pattern(text), path, PrintOptions{"A3", false, false});
  const cv::Mat page = render_pdf(path, 150, dir);
  const auto decoded = testing::decode_qr(page);
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->bytes, text);
}

TEST(Pdf, A4VariantAtScale07FitsA4AndMeasures100_1mm) {
  const TempDir dir;
  Geometry g;
  g.scale = 0.7;
  const auto path = dir / "a4.pdf";
  write_pdf(Pattern(testing::nine_item_payload(), g), path, PrintOptions{"A4"});
  const auto box = media_box(slurp(path));
  EXPECT_NEAR(box[2] - box[0], 210.0 / 25.4 * 72, 0.01);
  EXPECT_NEAR(box[3] - box[1], 297.0 / 25.4 * 72, 0.01);
  const cv::Mat page = render_pdf(path, 300, dir);
  const FrameMeasure f = measure_frame(page, 300, 0.7);
  std::printf("[ measured ] A4 PDF (scale 0.7) at 300 dpi: frame %.3f x %.3f mm\n", f.side_x, f.side_y);
  EXPECT_NEAR(f.side_x, 100.1, 0.2);
  EXPECT_NEAR(f.side_y, 100.1, 0.2);
  EXPECT_NEAR(f.centre_x, 105.0, 0.2);
  EXPECT_NEAR(f.centre_y, 148.5, 0.2);
}

TEST(Pdf, LandscapeAndCustomPaper) {
  const TempDir dir;
  write_pdf(Pattern("hello"), dir / "l.pdf", PrintOptions{"A3", true, true});
  auto box = media_box(slurp(dir / "l.pdf"));
  EXPECT_NEAR(box[2], 420.0 / 25.4 * 72, 0.01);
  EXPECT_NEAR(box[3], 297.0 / 25.4 * 72, 0.01);
  write_pdf(Pattern("hello"), dir / "c.pdf", PrintOptions{"320x500", false, true});
  box = media_box(slurp(dir / "c.pdf"));
  EXPECT_NEAR(box[2], 320.0 / 25.4 * 72, 0.01);
  EXPECT_NEAR(box[3], 500.0 / 25.4 * 72, 0.01);
}

TEST(Pdf, PaperTooSmallIsRefusedSuggestingTheA4Variant) {
  const TempDir dir;
  const Pattern full(testing::fridge_payload());
  try {
    write_pdf(full, dir / "x.pdf", PrintOptions{"A4"});
    FAIL() << "a 297 mm disc accepted on A4";
  } catch (const UsageError& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not fit paper A4"));
    EXPECT_THAT(e.what(), HasSubstr("--scale 0.7"));
  }
  EXPECT_THROW(write_pdf(full, dir / "x.pdf", PrintOptions{"Letter"}), UsageError);
  Geometry g;
  g.scale = 0.7;
  try {
    write_pdf(Pattern("hello", g), dir / "x.pdf", PrintOptions{"A5"});
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_THAT(e.what(), HasSubstr("at most --scale 0.49"));
  }
  EXPECT_THROW(write_pdf(full, dir / "x.pdf", PrintOptions{"B7"}), UsageError);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(Pdf, CaptionThatCannotFitIsRefused) {
  const TempDir dir;
  // A 297 x 300 mm sheet leaves 1.5 mm above and below the disc.
  EXPECT_THROW(write_pdf(Pattern("hello"), dir / "x.pdf", PrintOptions{"297x300"}), UsageError);
  EXPECT_NO_THROW(write_pdf(Pattern("hello"), dir / "x.pdf", PrintOptions{"297x300", false, false}));
}

// Bounding boxes of the SVG's paths, in viewBox units.
struct Box {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
};
// The paths' extents, cubic Beziers sampled along the curve (control points lie off it). Hand-parsed:
// libstdc++'s recursive std::regex overflows the stack on long path data.
std::vector<Box> path_boxes(const std::string& svg) {
  std::vector<Box> boxes;
  for (std::size_t at = svg.find("<path"); at != std::string::npos; at = svg.find("<path", at + 1)) {
    const std::size_t end_tag = svg.find('>', at);
    const std::size_t d = svg.find(" d=\"", at);
    if (d == std::string::npos || d > end_tag) continue;
    std::istringstream in(svg.substr(d + 4, svg.find('"', d + 4) - d - 4));
    Box b;
    auto add = [&](double x, double y) {
      b.x0 = std::min(b.x0, x);
      b.x1 = std::max(b.x1, x);
      b.y0 = std::min(b.y0, y);
      b.y1 = std::max(b.y1, y);
    };
    double cx = 0, cy = 0;  // current point
    std::string token;
    char command = 'M';
    std::vector<double> nums;
    while (in >> token) {
      if (std::isalpha(static_cast<unsigned char>(token[0]))) {
        command = token[0];
        nums.clear();
        continue;
      }
      nums.push_back(std::stod(token));
      if ((command == 'M' || command == 'L') && nums.size() == 2) {
        cx = nums[0];
        cy = nums[1];
        add(cx, cy);
        nums.clear();
      } else if (command == 'C' && nums.size() == 6) {
        for (int k = 1; k <= 64; ++k) {
          const double t = k / 64.0, u = 1 - t;
          const double w0 = u * u * u, w1 = 3 * u * u * t, w2 = 3 * u * t * t, w3 = t * t * t;
          add(w0 * cx + w1 * nums[0] + w2 * nums[2] + w3 * nums[4],
              w0 * cy + w1 * nums[1] + w2 * nums[3] + w3 * nums[5]);
        }
        cx = nums[4];
        cy = nums[5];
        nums.clear();
      }
    }
    boxes.push_back(b);
  }
  return boxes;
}

void expect_svg_true_scale(double scale) {
  const TempDir dir;
  Geometry g;
  g.scale = scale;
  write_svg(Pattern(testing::fridge_payload(), g), dir / "x.svg");
  const std::string svg = slurp(dir / "x.svg");
  const double page = 297.0 * scale;
  const std::string width = attribute(svg, "svg", "width"), height = attribute(svg, "svg", "height");
  ASSERT_GT(width.size(), 2u);
  ASSERT_GT(height.size(), 2u);
  EXPECT_EQ(width.substr(width.size() - 2), "mm");
  EXPECT_EQ(height.substr(height.size() - 2), "mm");
  EXPECT_NEAR(std::stod(width), page, 1e-3);
  EXPECT_NEAR(std::stod(height), page, 1e-3);
  std::istringstream view_box(attribute(svg, "svg", "viewBox"));
  double vb[4] = {-1, -1, -1, -1};
  view_box >> vb[0] >> vb[1] >> vb[2] >> vb[3];
  EXPECT_EQ(vb[0], 0.0);
  EXPECT_EQ(vb[1], 0.0);
  EXPECT_NEAR(vb[2], page, 1e-3);  // so one user unit is one millimetre
  EXPECT_NEAR(vb[3], page, 1e-3);
  // The frame path and the ring path, by their bounding boxes (cairo stores 1/256 unit).
  bool frame = false, ring = false;
  for (const Box& b : path_boxes(svg)) {
    auto is_square = [&](double side) {
      return std::fabs(b.x1 - b.x0 - side) < 0.01 && std::fabs(b.y1 - b.y0 - side) < 0.01 &&
             std::fabs((b.x0 + b.x1) / 2 - page / 2) < 0.01 && std::fabs((b.y0 + b.y1) / 2 - page / 2) < 0.01;
    };
    frame = frame || is_square(143.0 * scale);
    ring = ring || is_square(280.0 * scale);
  }
  EXPECT_TRUE(frame) << "no path of 143 mm x scale centred on the page";
  EXPECT_TRUE(ring) << "no path of 280 mm x scale centred on the page";
  // QR modules as rectangles, runs merged: far fewer rectangles than dark modules.
  const Pattern p(testing::fridge_payload(), g);
  long dark = 0;
  for (auto v : p.qr().dark) dark += v;
  long rects = 0;
  for (std::size_t at = svg.find(" Z M "); at != std::string::npos; at = svg.find(" Z M ", at + 1)) ++rects;
  EXPECT_LT(rects, dark * 2 / 3);
}

TEST(Svg, TrueScaleInMillimetres) { expect_svg_true_scale(1.0); }
TEST(Svg, A4VariantTrueScale) { expect_svg_true_scale(0.7); }

}  // namespace
}  // namespace qrl::marker
