// Step 4 (read): the QR code through the frame's homography.
//
// The frame gives the exact homography of the landmark plane, so the QR modules need not be found in
// the image: for each possible version the module centres are sampled (bilinear, through the lens
// model), classified by a two-class threshold (global, then blended with the local neighbourhood for
// blurred images), redrawn as a clean symbol and decoded by zxing-cpp as a pure code. This reads
// codes at under 2 px per module and at steep angles, where zxing-cpp's own detector gives up.
// Three passes, cheapest first: the modules sampled one by one; for a blurred image the same on the
// symbol's region deconvolved by the measured blur (Wiener); for modules under 3 px the joint
// least-squares solve of all modules (docs/detect.md, step 4).
#define ZX_USE_UTF8 1
#include <ZXing/ReadBarcode.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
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
  // zxing-cpp 1.4 throws (std::out_of_range from BitSource::readBits) for some module patterns that
  // the joint read produces from a noisy image; a failed read is a value, never an exception.
  ZXing::Result res;
  try {
    res = ZXing::ReadBarcode(view, hints);
  } catch (const std::exception&) {
    return {};
  }
  if (!res.isValid()) return {};
  const auto& b = res.bytes();
  return std::string(b.begin(), b.end());
}

// The pixel box blurred by a Gaussian of `sigma`, integrated over [d - h/2, d + h/2] on one axis.
double box_gauss(double d, double h, double sigma) {
  if (sigma < 1e-3) return std::max(0.0, std::min(d + h / 2, 0.5) - std::max(d - h / 2, -0.5));
  const auto F = [sigma](double x) {  // integral of (box * Gaussian) up to x, box [-1/2, 1/2]
    const double s2 = sigma * std::sqrt(2.0);
    const auto G = [s2, sigma](double t) {  // integral of Phi(t / sigma)
      return t * 0.5 * (1 + std::erf(t / s2)) + sigma / std::sqrt(2 * M_PI) * std::exp(-t * t / (2 * sigma * sigma));
    };
    return G(x + 0.5) - G(x - 0.5);
  };
  return F(d + h / 2) - F(d - h / 2);
}

// The modules' reflectances by least squares when they are too small to sample one by one (below ~3
// pixels): every pixel of the symbol is modelled as the area average of the modules its footprint
// covers (3x3 sub-samples through the inverse homography), ink + (paper - ink) * sum_m w_pm x_m,
// with the quiet zone's white beyond a one-module border, and x solved with a small Tikhonov pull
// towards grey. This undoes the mixing of neighbouring modules in each pixel that makes centre
// samples lose their contrast at 1-2 pixels per module. Returns x (0 ink, 1 paper), row-major n x n.
template <class ToPlane>
std::vector<double> deconvolved_modules(const cv::Mat& gray, const ToPlane& to_plane, const cv::Rect& box, double half,
                                        int n, double ink, double paper, double blur_sigma) {
  // Sub-samples of each pixel's footprint with the blur: a grid of step h over the pixel plus
  // 2 sigma, each weighted by the blurred box over its cell.
  const double h = blur_sigma > 0.3 ? 0.5 : 1.0 / 3;
  const int reach = static_cast<int>(std::ceil((0.5 + 2 * blur_sigma) / h - 0.5));
  std::vector<double> axis_w;
  for (int i = -reach; i <= reach; ++i) axis_w.push_back(box_gauss(i * h, h, blur_sigma));
  const int nb = n + 2;  // with the one-module border
  const double m = 2 * half / n;
  std::vector<Eigen::Triplet<double>> triplets;
  std::vector<double> rhs;
  std::vector<std::pair<int, double>> w;
  int row = 0;
  for (int v = box.y; v < box.y + box.height; ++v) {
    for (int u = box.x; u < box.x + box.width; ++u) {
      w.clear();
      double outside = 0;
      int inside_symbol = 0;
      double total = 0;
      for (int j = -reach; j <= reach; ++j) {
        for (int i = -reach; i <= reach; ++i) {
          const double wt = axis_w[static_cast<std::size_t>(i + reach)] * axis_w[static_cast<std::size_t>(j + reach)];
          total += wt;
          const Eigen::Vector2d q = to_plane(Eigen::Vector2d(u + i * h, v + j * h));  // (right, up)
          const int c = static_cast<int>(std::floor((q.x() + half) / m)), r = static_cast<int>(std::floor((half - q.y()) / m));
          if (c < -1 || r < -1 || c > n || r > n) {
            outside += wt;
            continue;
          }
          if (c >= 0 && r >= 0 && c < n && r < n) ++inside_symbol;
          const int idx = (r + 1) * nb + (c + 1);
          auto it = std::find_if(w.begin(), w.end(), [idx](const auto& e) { return e.first == idx; });
          if (it == w.end()) w.emplace_back(idx, wt);
          else it->second += wt;
        }
      }
      for (auto& e : w) e.second /= total;
      outside /= total;
      if (inside_symbol == 0) continue;
      for (const auto& [idx, wt] : w) triplets.emplace_back(row, idx, wt);
      rhs.push_back((gray.at<uint8_t>(v, u) - ink) / (paper - ink) - outside);
      ++row;
    }
  }
  if (row < nb * nb / 2) return {};
  Eigen::SparseMatrix<double> A(row, nb * nb);
  A.setFromTriplets(triplets.begin(), triplets.end());
  const Eigen::Map<const Eigen::VectorXd> y(rhs.data(), row);
  const double lambda = 0.02;
  Eigen::SparseMatrix<double> N = A.transpose() * A;
  for (int k = 0; k < nb * nb; ++k) N.coeffRef(k, k) += lambda;
  Eigen::VectorXd b = A.transpose() * y;
  b.array() += lambda * 0.5;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(N);
  if (solver.info() != Eigen::Success) return {};
  const Eigen::VectorXd x = solver.solve(b);
  std::vector<double> out(static_cast<std::size_t>(n) * n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) out[static_cast<std::size_t>(r) * n + c] = x((r + 1) * nb + (c + 1));
  return out;
}


// Blur below this (Gaussian sigma, px) is left to the local threshold; above it the symbol's region
// is also read deconvolved.
constexpr double kMinDeblurSigmaPx = 0.7;
// The Wiener filter's noise-to-signal power ratio: the gain at a frequency whose blur transfer is h
// is h / (h^2 + K), at most 1 / (2 sqrt K) = 5 for 0.01.
constexpr double kWienerNoiseToSignal = 0.01;
// The joint solve of the modules is not tried where the blur (sigma) exceeds this many modules: the
// module pattern's contrast at its fundamental frequency is then under exp(-pi^2 / 2 x 0.65^2) = 12%
// of the ink-paper step. In the probes no such image read (1 px of blur at 1.6-1.8 m, 0.69-0.78
// modules; 2 px at 0.9-1.8 m, 0.78-1.6), and the sparse solve grew to 0.2-1 s a frame; at 0.54
// modules (SmallBlurredModulesAreReadByTheJointSolve) it reads.
constexpr double kMaxJointBlurModules = 0.65;
// Nor for a version whose timing patterns do not correlate with their alternation by at least this
// many standard deviations of the correlation over a region without them (1 / sqrt(samples)):
// where the true version's modules are too small to sample (under 0.9 px), the two best-scoring
// smaller versions' correlations are noise, and their joint solves cannot read. In the detector
// sweep (seed 2) 768 of 1324 failed solves fell under 1 and none of the 165 that read (the lowest
// at 1.45, the next at 2.4).
constexpr double kMinTimingEvidence = 1.0;

// `roi` deconvolved by a Gaussian point-spread function of `sigma` px (Wiener filter, on a copy
// mirrored at the borders so the region's edges do not ring), 8-bit, the same size.
cv::Mat wiener_deblur(const cv::Mat& roi, double sigma, double nsr) {
  const int pad = static_cast<int>(std::ceil(3 * sigma)) + 2;
  cv::Mat f;
  roi.convertTo(f, CV_32F);
  cv::copyMakeBorder(f, f, pad, pad, pad, pad, cv::BORDER_REFLECT);
  const int W = cv::getOptimalDFTSize(f.cols), Ht = cv::getOptimalDFTSize(f.rows);
  cv::copyMakeBorder(f, f, 0, Ht - f.rows, 0, W - f.cols, cv::BORDER_REFLECT);
  cv::Mat F;
  cv::dft(f, F, cv::DFT_COMPLEX_OUTPUT);
  const double k = -2 * M_PI * M_PI * sigma * sigma;
  for (int y = 0; y < Ht; ++y) {
    const double fy = static_cast<double>(std::min(y, Ht - y)) / Ht;
    auto* row = F.ptr<cv::Vec2f>(y);
    for (int x = 0; x < W; ++x) {
      const double fx = static_cast<double>(std::min(x, W - x)) / W;
      const double h = std::exp(k * (fx * fx + fy * fy));
      const float gain = static_cast<float>(h / (h * h + nsr));
      row[x] *= gain;
    }
  }
  cv::Mat back;
  cv::dft(F, back, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
  cv::Mat out;
  back(cv::Rect(pad, pad, roi.cols, roi.rows)).convertTo(out, CV_8U);  // (saturating)
  return out;
}
}  // namespace

// The image's blur (Gaussian sigma, px) from the ring's outer edge (ink inside, the white margin
// outside): the half width at half maximum of the edge's derivative on its ink side, over 32
// normals, median; the pixel's own box and the bilinear sampling (sigma 0.5 px, measured on sharp
// renders) taken out in quadrature.
double estimate_blur(const cv::Mat& gray, const Ellipse& outer) {
  std::vector<double> widths;
  for (int k = 0; k < 32; ++k) {
    Eigen::Vector2d nrm;
    const Eigen::Vector2d p = ellipse_point(outer, 2 * M_PI * (k + 0.5) / 32, &nrm);
    constexpr double step = 0.125;
    constexpr int half = 40;  // +-5 px
    double prof[2 * half + 1];
    bool ok = true;
    for (int i = -half; i <= half; ++i) {
      const Eigen::Vector2d q = p + (i * step) * nrm;
      prof[i + half] = sample(gray, q.x(), q.y());
      if (std::isnan(prof[i + half])) ok = false;
    }
    if (!ok) continue;
    double d[2 * half + 1] = {};
    int best = -1;
    for (int i = 4; i <= 2 * half - 4; ++i) {
      d[i] = (prof[i + 4] - prof[i - 4]) / (8 * step);
      if (best < 0 || d[i] > d[best]) best = i;
    }
    if (best < 8 || best > 2 * half - 8 || d[best] <= 0) continue;
    int j = best;
    while (j > 4 && d[j] > 0.5 * d[best]) --j;
    if (j <= 4) continue;
    const double frac = (d[j + 1] - 0.5 * d[best]) / std::max(1e-9, d[j + 1] - d[j]);
    widths.push_back((best - (j + 1) + frac) * step);
  }
  if (widths.size() < 8) return 0.0;
  std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
  const double sigma_total = widths[widths.size() / 2] / 1.1774;
  return std::sqrt(std::max(0.0, sigma_total * sigma_total - 0.5 * 0.5));
}

ReadResult read_qr(const cv::Mat& gray, const camera::Camera& cam, const Eigen::Matrix3d& H,
                   const RingCandidate& ring, const Options& options, std::optional<double>& blur) {
  const marker::Geometry& g = options.geometry;
  const double half = 0.5 * g.s(g.qr_side);
  auto to_px = [&](double right, double up) {
    Eigen::Vector3d x = H * Eigen::Vector3d(up, -right, 1.0);
    Eigen::Vector2d p = x.head<2>() / x.z();
    if (cam.has_distortion()) p = cam.to_pixel(cam.distort(cam.to_normalised(p)));
    return p;
  };
  // Pixel (distorted) -> (right, up) on the plane.
  const Eigen::Matrix3d Hinv = H.inverse();
  auto to_plane = [&](const Eigen::Vector2d& px) {
    Eigen::Vector2d q = px;
    if (cam.has_distortion()) q = cam.undistort_pixel(px).point;
    const Eigen::Vector3d X = Hinv * Eigen::Vector3d(q.x(), q.y(), 1.0);
    return Eigen::Vector2d(-X.y() / X.z(), X.x() / X.z());
  };
  ReadResult out;
  std::vector<double> s;
  // Which versions are worth the joint solve: the timing patterns (row and column 6 between the
  // finder patterns alternate dark, light) correlate with the samples at their module centres
  // even where the modules are too small to classify one by one. The two best are tried.
  std::vector<std::pair<double, int>> timing_score;
  // Per version: that correlation, and the same in standard deviations of a region without timing
  // patterns (correlation x sqrt(samples)).
  std::array<double, marker::kMaxQrVersion + 1> timing_corr{}, timing_evidence{};
  for (int v = 1; v <= marker::kMaxQrVersion; ++v) {
    const int n = 17 + 4 * v;
    const double m = 2 * half / n;
    std::vector<double> vals, expect;
    for (int i = 8; i < n - 8; ++i) {
      for (int axis = 0; axis < 2; ++axis) {
        const int r = axis ? i : 6, c = axis ? 6 : i;
        const Eigen::Vector2d p = to_px(-half + (c + 0.5) * m, half - (r + 0.5) * m);
        const double val = sample(gray, p.x(), p.y());
        if (std::isnan(val)) continue;
        vals.push_back(val);
        expect.push_back(i % 2 == 0 ? -1.0 : 1.0);
      }
    }
    if (vals.size() < 4) continue;
    const double mean = std::accumulate(vals.begin(), vals.end(), 0.0) / static_cast<double>(vals.size());
    double sxy = 0, sxx = 0;
    for (std::size_t k = 0; k < vals.size(); ++k) {
      sxy += (vals[k] - mean) * expect[k];
      sxx += (vals[k] - mean) * (vals[k] - mean);
    }
    const double corr = sxx > 0 ? sxy / std::sqrt(sxx * static_cast<double>(vals.size())) : 0.0;
    timing_score.emplace_back(corr, v);
    timing_corr[static_cast<std::size_t>(v)] = corr;
    timing_evidence[static_cast<std::size_t>(v)] = corr * std::sqrt(static_cast<double>(vals.size()));
  }
  std::sort(timing_score.rbegin(), timing_score.rend());
  const auto worth_trying = [&](int v, std::size_t best) {
    for (std::size_t k = 0; k < std::min<std::size_t>(best, timing_score.size()); ++k)
      if (timing_score[k].second == v) return true;
    return false;
  };
  std::vector<uint8_t> dark;
  double best_px_per_module = 0;
  // One version's module samples from `img`, two-class threshold, decode; then the same blended with
  // the local mean. Empty when it does not decode.
  const auto sampled_read = [&](const cv::Mat& img, int v, double mpx) -> std::string {
    ++out.sampled_reads;
    const int n = 17 + 4 * v;
    const double m = 2 * half / n;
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
          const double val = sample(img, p.x(), p.y());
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
    return text;
  };
  // The symbol's bounding box in the image, with `border` (symbol units) and `pad` pixels around it.
  const auto symbol_box = [&](double border, double pad) {
    const double mb = half + border;
    double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
    for (double sx : {-1.0, 1.0})
      for (double sy : {-1.0, 1.0}) {
        const Eigen::Vector2d p = to_px(sx * mb, sy * mb);
        u0 = std::min(u0, p.x()), u1 = std::max(u1, p.x()), v0 = std::min(v0, p.y()), v1 = std::max(v1, p.y());
      }
    cv::Rect box(static_cast<int>(std::floor(u0 - pad)), static_cast<int>(std::floor(v0 - pad)),
                 static_cast<int>(u1 - u0 + 2 * pad) + 2, static_cast<int>(v1 - v0 + 2 * pad) + 2);
    return box & cv::Rect(0, 0, gray.cols, gray.rows);
  };
  const auto module_px = [&](int v) {
    const double m = 2 * half / (17 + 4 * v);
    return (to_px(m, 0) - to_px(0, 0)).norm();
  };
  const auto done = [&](std::string text, int v) {
    out.text = std::move(text);
    out.version = v;
    return out;
  };
  // Pass 1: the modules sampled one by one, the versions whose modules are large enough to sample
  // in the order of their timing patterns' scores (the true version's is nearly always the best: one
  // decode instead of one per smaller version, each of which fails).
  std::vector<int> sampled_versions;
  for (int v = 1; v <= marker::kMaxQrVersion; ++v) {
    // Module size in pixels at the centre: too small to sample means no larger version either.
    const double mpx = module_px(v);
    best_px_per_module = std::max(best_px_per_module, mpx);
    if (mpx < 0.9) break;
    sampled_versions.push_back(v);
  }
  std::stable_sort(sampled_versions.begin(), sampled_versions.end(), [&](int a, int b) {
    return timing_corr[static_cast<std::size_t>(a)] > timing_corr[static_cast<std::size_t>(b)];
  });
  for (int v : sampled_versions) {
    if (std::string text = sampled_read(gray, v, module_px(v)); !text.empty()) return done(std::move(text), v);
  }
  // Pass 2, for a blurred image: the same samples from the symbol's region deconvolved (Wiener, with
  // the Gaussian point-spread function measured on the ring's edge). Blur of half a module or more
  // merges the modules' samples into grey, and the local threshold cannot undo it where the modules
  // are several pixels wide (the joint solve below is for modules under 3 px and costs ~100 ms).
  if (best_px_per_module >= 0.9) {
    if (!blur) blur = estimate_blur(gray, ring.outer);
    if (*blur >= kMinDeblurSigmaPx) {
      const cv::Rect box = symbol_box(2 * half / 21, 3 * *blur + 4);
      if (box.area() > 0 && box.area() < 400000) {
        cv::Mat sharp = gray.clone();
        wiener_deblur(gray(box), *blur, kWienerNoiseToSignal).copyTo(sharp(box));
        for (int v = 1; v <= marker::kMaxQrVersion; ++v) {
          const double mpx = module_px(v);
          if (mpx < 0.9) break;
          if (!worth_trying(v, 3)) continue;
          if (std::string text = sampled_read(sharp, v, mpx); !text.empty()) return done(std::move(text), v);
        }
      }
    }
  }
  // Pass 3: too small to sample one by one: solve for the modules jointly.
  for (int v = 1; v <= marker::kMaxQrVersion && options.joint_read; ++v) {
    const int n = 17 + 4 * v;
    const double m = 2 * half / n;
    const double mpx = module_px(v);
    if (mpx < 0.9) break;
    if (mpx >= 3.0 || !worth_trying(v, 2) || timing_evidence[static_cast<std::size_t>(v)] < kMinTimingEvidence) continue;
    const cv::Rect box = symbol_box(m, 0);
    if (!blur) blur = estimate_blur(gray, ring.outer);
    if (*blur >= kMaxJointBlurModules * mpx) continue;
    if (box.area() > 0 && box.area() < 200000) {
      ++out.joint_solves;
      const std::vector<double> x = deconvolved_modules(gray, to_plane, box, half, n, ring.ink_level, ring.paper_level, *blur);
      if (!x.empty()) {
        dark.assign(x.size(), 0);
        for (std::size_t i = 0; i < x.size(); ++i) dark[i] = x[i] < 0.5;
        if (std::string text = decode_pure(dark, v); !text.empty()) return done(std::move(text), v);
      }
    }
  }
  out.error = best_px_per_module < 0.9 ? "QR modules too small to sample" : "QR code not decoded";
  return out;
}

}  // namespace qrl::detect::internal
