// Step 4 (read): the QR code through the frame's homography.
//
// The frame gives the exact homography of the landmark plane, so the QR modules need not be found in
// the image: for each possible version the module centres are sampled (bilinear, through the lens
// model), classified by a two-class threshold (global, then blended with the local neighbourhood for
// blurred images), redrawn as a clean symbol and decoded by zxing-cpp as a pure code. This reads
// codes at under 2 px per module and at steep angles, where zxing-cpp's own detector gives up; the
// raw region is also given to zxing-cpp as a fallback.
#define ZX_USE_UTF8 1
#include <ZXing/ReadBarcode.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"

namespace qrl::detect::internal {
namespace {

// Overwrites the function patterns of a version-v symbol (finder patterns with their separators,
// timing patterns, alignment patterns, the dark module) with their true values: they carry no data,
// so this only removes sampling errors there. It also makes the symbol safe to give to zxing-cpp:
// its pure-symbol detector asserts that the finder patterns' centres are black, and Debian's
// zxing-cpp 1.4 keeps assertions on (an abort of the whole process, zxing-cpp issue #308).
void force_function_patterns(std::vector<uint8_t>& dark, int v) {
  const int n = 17 + 4 * v;
  auto set = [&](int r, int c, bool d) {
    if (r >= 0 && c >= 0 && r < n && c < n) dark[static_cast<size_t>(r) * n + c] = d ? 1 : 0;
  };
  for (const auto& [r0, c0] : {std::pair{0, 0}, {0, n - 7}, {n - 7, 0}}) {
    for (int r = -1; r <= 7; ++r) {
      for (int c = -1; c <= 7; ++c) {
        const int m = std::max(std::abs(2 * r - 6), std::abs(2 * c - 6)) / 2;  // Chebyshev ring 0..4
        set(r0 + r, c0 + c, m == 3 || m <= 1);
      }
    }
  }
  for (int i = 8; i < n - 8; ++i) {
    set(6, i, i % 2 == 0);
    set(i, 6, i % 2 == 0);
  }
  static constexpr int kAlign[11][3] = {{0, 0, 0},   {0, 0, 0},   {6, 18, 0}, {6, 22, 0}, {6, 26, 0}, {6, 30, 0},
                                        {6, 34, 0},  {6, 22, 38}, {6, 24, 42}, {6, 26, 46}, {6, 28, 50}};
  std::vector<int> centres;
  for (int k = 0; k < 3; ++k)
    if (kAlign[v][k]) centres.push_back(kAlign[v][k]);
  for (int ar : centres) {
    for (int ac : centres) {
      const bool on_finder = (ar == 6 && ac == 6) || (ar == 6 && ac == centres.back()) || (ar == centres.back() && ac == 6);
      if (on_finder) continue;
      for (int r = -2; r <= 2; ++r)
        for (int c = -2; c <= 2; ++c) set(ar + r, ac + c, std::max(std::abs(r), std::abs(c)) != 1);
    }
  }
  set(4 * v + 9, 8, true);
}

std::string decode_pure(std::vector<uint8_t> dark, int v) {
  const int n = 17 + 4 * v;
  force_function_patterns(dark, v);
  const int cell = 4, quiet = 4;
  const int side = (n + 2 * quiet) * cell;
  cv::Mat img(side, side, CV_8U, cv::Scalar(255));
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      if (dark[static_cast<size_t>(r) * n + c])
        img(cv::Rect((c + quiet) * cell, (r + quiet) * cell, cell, cell)).setTo(0);
  ZXing::DecodeHints hints;
  hints.setFormats(ZXing::BarcodeFormat::QRCode).setIsPure(true).setTryRotate(false).setTryHarder(false);
  ZXing::ImageView view(img.data, img.cols, img.rows, ZXing::ImageFormat::Lum, static_cast<int>(img.step));
  ZXing::Result res = ZXing::ReadBarcode(view, hints);
  if (!res.isValid()) return {};
  const auto& b = res.bytes();
  return std::string(b.begin(), b.end());
}

}  // namespace

ReadResult read_qr(const cv::Mat& gray, const camera::Camera& cam, const Eigen::Matrix3d& H,
                   const RingCandidate& ring, const Options& options) {
  const marker::Geometry& g = options.geometry;
  const double half = 0.5 * g.s(g.qr_side);
  auto to_px = [&](double right, double up) {
    Eigen::Vector3d x = H * Eigen::Vector3d(up, -right, 1.0);
    Eigen::Vector2d p = x.head<2>() / x.z();
    if (cam.has_distortion()) p = cam.to_pixel(cam.distort(cam.to_normalised(p)));
    return p;
  };
  ReadResult out;
  std::vector<double> s;
  std::vector<uint8_t> dark;
  double best_px_per_module = 0;
  for (int v = 1; v <= marker::kMaxQrVersion; ++v) {
    const int n = 17 + 4 * v;
    const double m = 2 * half / n;
    // Module size in pixels at the centre: too small to sample means no larger version either.
    const double mpx = (to_px(m, 0) - to_px(0, 0)).norm();
    best_px_per_module = std::max(best_px_per_module, mpx);
    if (mpx < 0.9) break;
    s.assign(static_cast<size_t>(n) * n, 0);
    const double off = mpx >= 3 ? 0.2 * m : 0.0;
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        const double x = -half + (c + 0.5) * m, y = half - (r + 0.5) * m;
        double sum = 0;
        int cnt = 0;
        const double d[5][2] = {{0, 0}, {off, 0}, {-off, 0}, {0, off}, {0, -off}};
        for (int k = 0; k < (off > 0 ? 5 : 1); ++k) {
          const Eigen::Vector2d p = to_px(x + d[k][0], y + d[k][1]);
          const double val = sample(gray, p.x(), p.y());
          if (!std::isnan(val)) {
            sum += val;
            ++cnt;
          }
        }
        s[static_cast<size_t>(r) * n + c] = cnt ? sum / cnt : 255.0;
      }
    }
    // Two-class threshold (iterated means), from the ring's levels.
    double t = 0.5 * (ring.ink_level + ring.paper_level);
    for (int it = 0; it < 10; ++it) {
      double s0 = 0, s1 = 0;
      int n0 = 0, n1 = 0;
      for (double val : s) {
        if (val < t) {
          s0 += val;
          ++n0;
        } else {
          s1 += val;
          ++n1;
        }
      }
      if (!n0 || !n1) break;
      t = 0.5 * (s0 / n0 + s1 / n1);
    }
    dark.assign(s.size(), 0);
    for (size_t i = 0; i < s.size(); ++i) dark[i] = s[i] < t;
    std::string text = decode_pure(dark, v);
    if (text.empty()) {
      // Blur lightens isolated dark modules and darkens isolated light ones: blend in the local mean.
      for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c) {
          double sum = 0;
          int cnt = 0;
          for (int dr = -2; dr <= 2; ++dr)
            for (int dc = -2; dc <= 2; ++dc) {
              const int rr = r + dr, cc = c + dc;
              if (rr < 0 || cc < 0 || rr >= n || cc >= n) continue;
              sum += s[static_cast<size_t>(rr) * n + cc];
              ++cnt;
            }
          dark[static_cast<size_t>(r) * n + c] = s[static_cast<size_t>(r) * n + c] < 0.5 * t + 0.5 * sum / cnt;
        }
      text = decode_pure(dark, v);
    }
    if (!text.empty()) {
      out.text = std::move(text);
      out.version = v;
      return out;
    }
  }
  out.error = best_px_per_module < 0.9 ? "QR modules too small to sample" : "QR code not decoded";
  return out;
}

}  // namespace qrl::detect::internal
