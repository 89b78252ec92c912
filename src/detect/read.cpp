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

std::string decode_raw(const cv::Mat& gray, const cv::Rect& roi) {
  cv::Mat crop = gray(roi).clone();
  // zxing-cpp's detector needs ~2 px per module or more; upsample small regions.
  if (crop.cols < 200) cv::resize(crop, crop, cv::Size(), 2.0, 2.0, cv::INTER_CUBIC);
  ZXing::DecodeHints hints;
  hints.setFormats(ZXing::BarcodeFormat::QRCode).setTryHarder(true);
  ZXing::ImageView view(crop.data, crop.cols, crop.rows, ZXing::ImageFormat::Lum, static_cast<int>(crop.step));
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
  if (options.decode_raw) {
    // The frame's bounding box in the image.
    double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
    for (double sx : {-1.0, 1.0})
      for (double sy : {-1.0, 1.0}) {
        const Eigen::Vector2d p = to_px(sx * 0.5 * g.side(), sy * 0.5 * g.side());
        u0 = std::min(u0, p.x());
        u1 = std::max(u1, p.x());
        v0 = std::min(v0, p.y());
        v1 = std::max(v1, p.y());
      }
    cv::Rect roi(static_cast<int>(u0) - 4, static_cast<int>(v0) - 4, static_cast<int>(u1 - u0) + 9,
                 static_cast<int>(v1 - v0) + 9);
    roi &= cv::Rect(0, 0, gray.cols, gray.rows);
    if (roi.width > 16 && roi.height > 16) {
      std::string text = decode_raw(gray, roi);
      if (!text.empty()) {
        out.text = std::move(text);
        return out;
      }
    }
  }
  out.error = best_px_per_module < 0.9 ? "QR modules too small to sample" : "QR code not decoded";
  return out;
}

}  // namespace qrl::detect::internal
