// Procedural clutter: the kind of straight-edged and round things a home scene holds, never rings.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "internal.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

constexpr int kShift = 4;  // sub-pixel bits for OpenCV's drawing functions
constexpr double kOne = 1 << kShift;

cv::Point fixed(double x, double y) {
  return {static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne))};
}

struct Disc {
  double x, y, r;
};

}  // namespace

cv::Mat make_clutter(int width, int height, std::uint64_t seed, int shapes, bool color) {
  if (width <= 0 || height <= 0) throw Error("make_clutter: image size must be positive");
  if (shapes < 0) throw Error("make_clutter: shapes must be >= 0");
  std::mt19937_64 rng(detail::mix(seed ^ 0x636c7574ull));  // "clut" stream
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const auto u = [&](double a, double b) { return a + (b - a) * uni(rng); };
  const double scale = std::sqrt(static_cast<double>(width) * height) / 550.0;  // ~1 at 640x480

  const auto colour = [&]() {
    const double grey = u(20, 235);
    if (!color) return cv::Scalar::all(grey);
    // Muted colours around the grey level, so colour segmentation is tested too.
    return cv::Scalar(std::clamp(grey + u(-60, 60), 0.0, 255.0), std::clamp(grey + u(-60, 60), 0.0, 255.0),
                      std::clamp(grey + u(-60, 60), 0.0, 255.0));
  };
  cv::Mat img(height, width, color ? CV_8UC3 : CV_8UC1, colour());
  // Large soft-edged regions first (walls, furniture), then smaller things on top.
  std::vector<Disc> discs;
  for (int i = 0; i < shapes; ++i) {
    const double kind = uni(rng);
    const double cx = u(-0.1, 1.1) * width, cy = u(-0.1, 1.1) * height;
    const double size = scale * (i < shapes / 5 ? u(80, 250) : u(8, 90));
    const cv::Scalar c = colour();
    if (kind < 0.30) {  // rectangle, often rotated
      const double a = uni(rng) < 0.5 ? 0.0 : u(0, kPi);
      const double w2 = size / 2, h2 = size * u(0.2, 1.2) / 2;
      std::vector<cv::Point> poly;
      for (const auto& [sx, sy] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
        const double x = sx * w2, y = sy * h2;
        poly.push_back(fixed(cx + x * std::cos(a) - y * std::sin(a), cy + x * std::sin(a) + y * std::cos(a)));
      }
      cv::fillConvexPoly(img, poly, c, cv::LINE_AA, kShift);
    } else if (kind < 0.42) {  // axis-aligned filled square
      cv::rectangle(img, fixed(cx - size / 2, cy - size / 2), fixed(cx + size / 2, cy + size / 2), c,
                    cv::FILLED, cv::LINE_AA, kShift);
    } else if (kind < 0.55) {  // disc, never concentric with another disc
      const double r = size / 2;
      const bool near_centre = std::any_of(discs.begin(), discs.end(), [&](const Disc& d) {
        return std::hypot(d.x - cx, d.y - cy) < 0.5 * std::max(d.r, r) + 4.0;
      });
      if (near_centre) continue;
      discs.push_back({cx, cy, r});
      cv::circle(img, fixed(cx, cy), static_cast<int>(std::lround(r * kOne)), c, cv::FILLED, cv::LINE_AA,
                 kShift);
    } else if (kind < 0.75) {  // thick straight line (edges of shelves, cables, door frames)
      const double a = u(0, kPi), len = size * u(1.5, 4.0);
      const double dx = std::cos(a) * len / 2, dy = std::sin(a) * len / 2;
      const int thick = std::max(1, static_cast<int>(std::lround(u(1, 6) * scale)));
      cv::line(img, fixed(cx - dx, cy - dy), fixed(cx + dx, cy + dy), c, thick, cv::LINE_AA, kShift);
    } else {  // text-like: rows of small blocks (words) on a line
      const int rows = 1 + static_cast<int>(u(0, 4));
      const double glyph_h = scale * u(5, 12), line_h = glyph_h * 1.6;
      for (int row = 0; row < rows; ++row) {
        double x = cx;
        const double y = cy + row * line_h;
        const int words = 1 + static_cast<int>(u(0, 5));
        for (int w = 0; w < words; ++w) {
          const int glyphs = 2 + static_cast<int>(u(0, 6));
          for (int g = 0; g < glyphs; ++g) {
            const double gw = glyph_h * u(0.35, 0.8), gh = glyph_h * u(0.6, 1.0);
            cv::rectangle(img, fixed(x, y + glyph_h - gh), fixed(x + gw, y + glyph_h), c, cv::FILLED,
                          cv::LINE_AA, kShift);
            x += gw + glyph_h * 0.2;
          }
          x += glyph_h * 0.7;
        }
      }
    }
  }
  return img;
}

}  // namespace qrl::imaging
