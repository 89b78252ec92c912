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

std::string decode_pure(const std::vector<uint8_t>& dark, int n) {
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

// The raw region, rectified: the inside of the frame resampled through the frame's homography (and
// the lens model) into an upright square image, given to zxing-cpp's own binarizer and pure-symbol
// sampler. Not its finder-pattern detector: Debian's zxing-cpp 1.4 is built with assertions, and
// that detector aborts the process on some images (zxing-cpp issue #308), which a robot reading
// untrusted scenes cannot afford. The rectification already did that detector's job.
template <class ToPx>
std::string decode_rectified(const cv::Mat& gray, const ToPx& to_px, double half_inside, int px) {
  cv::Mat map_x(px, px, CV_32F), map_y(px, px, CV_32F);
  for (int r = 0; r < px; ++r) {
    for (int c = 0; c < px; ++c) {
      const double right = -half_inside + 2 * half_inside * (c + 0.5) / px;
      const double up = half_inside - 2 * half_inside * (r + 0.5) / px;
      const Eigen::Vector2d p = to_px(right, up);
      map_x.at<float>(r, c) = static_cast<float>(p.x());
      map_y.at<float>(r, c) = static_cast<float>(p.y());
    }
  }
  cv::Mat rect;
  cv::remap(gray, rect, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  ZXing::DecodeHints hints;
  hints.setFormats(ZXing::BarcodeFormat::QRCode).setIsPure(true).setTryRotate(false).setTryHarder(false);
  for (const ZXing::Binarizer b : {ZXing::Binarizer::LocalAverage, ZXing::Binarizer::GlobalHistogram}) {
    hints.setBinarizer(b);
    const ZXing::ImageView view(rect.data, rect.cols, rect.rows, ZXing::ImageFormat::Lum, static_cast<int>(rect.step));
    const ZXing::Result res = ZXing::ReadBarcode(view, hints);
    if (res.isValid()) {
      const auto& bytes = res.bytes();
      return std::string(bytes.begin(), bytes.end());
    }
  }
  return {};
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
    std::string text = decode_pure(dark, n);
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
      text = decode_pure(dark, n);
    }
    if (!text.empty()) {
      out.text = std::move(text);
      out.version = v;
      return out;
    }
  }
  if (options.decode_raw && best_px_per_module >= 0.9) {
    // The inside of the frame's stroke (the QR code and its quiet zone) at 6 output pixels per module
    // of the densest version the standard allows (version 10, 57 modules), whatever the view.
    const double half_inside = 0.5 * g.s(g.frame_side - 2 * g.frame_stroke) - 0.1 * g.s(g.frame_stroke);
    const int n10 = 17 + 4 * marker::kMaxQrVersion;
    const int px = static_cast<int>(std::ceil(6.0 * n10 * half_inside / half));
    std::string text = decode_rectified(gray, to_px, half_inside, px);
    if (!text.empty()) {
      out.text = std::move(text);
      return out;
    }
  }
  out.error = best_px_per_module < 0.9 ? "QR modules too small to sample" : "QR code not decoded";
  return out;
}

}  // namespace qrl::detect::internal
