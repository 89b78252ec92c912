// Optics, lighting and sensor effects on the rendered float image, in physical order.
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "internal.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging::detail {

// A line segment of `length_px` centred on the kernel's centre (so the ground truth sits at the
// middle of the exposure), drawn by splatting many points bilinearly: anti-aliased at any angle
// and sub-pixel length, sum 1.
cv::Mat linear_blur_kernel(double length_px, double angle_rad) {
  const int half = static_cast<int>(std::ceil(length_px / 2.0)) + 1;
  const int size = 2 * half + 1;
  cv::Mat k(size, size, CV_32F, cv::Scalar(0));
  const int steps = std::max(2, static_cast<int>(std::ceil(length_px * 16.0)));
  const double dx = std::cos(angle_rad), dy = std::sin(angle_rad);
  for (int i = 0; i < steps; ++i) {
    const double t = length_px * ((i + 0.5) / steps - 0.5);
    const double x = half + t * dx, y = half + t * dy;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    k.at<float>(y0, x0) += static_cast<float>((1 - fx) * (1 - fy));
    k.at<float>(y0, x0 + 1) += static_cast<float>(fx * (1 - fy));
    k.at<float>(y0 + 1, x0) += static_cast<float>((1 - fx) * fy);
    k.at<float>(y0 + 1, x0 + 1) += static_cast<float>(fx * fy);
  }
  k /= cv::sum(k)[0];
  return k;
}

namespace {

// Multiplies every pixel by f(u, v) (all channels).
template <class F>
void scale_pixels(cv::Mat& image, F&& f) {
  const int ch = image.channels();
  for (int v = 0; v < image.rows; ++v) {
    float* row = image.ptr<float>(v);
    for (int u = 0; u < image.cols; ++u) {
      const auto s = static_cast<float>(f(u, v));
      for (int c = 0; c < ch; ++c) row[u * ch + c] *= s;
    }
  }
}

// Standard normal deviates from a table of 2^16 quantiles, picked by a fast counter-based hash:
// ~1 ns per value against ~8 for cv::RNG's Gaussian, deterministic for the seed; the table's tails
// end at 4.3 sigma, which no test of image noise can tell from a Gaussian.
// Inverse of the standard normal CDF: P. J. Acklam's rational approximation (relative error
// 1.15e-9), polished by one Halley step on erfc.
double inverse_normal_cdf(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                                 1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                                 6.680131188771972e+01, -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                                 -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                                 3.754408661907416e+00};
  double x;
  if (p < 0.02425) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else if (p > 1 - 0.02425) {
    const double q = std::sqrt(-2 * std::log(1 - p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2 * kPi) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

// Standard normal deviates from a table of 2^16 quantiles, picked by a fast counter-based hash:
// ~1 ns per value against ~8 for cv::RNG's Gaussian, deterministic for the seed; the table's tails
// end at 4.3 sigma, which no test of image noise can tell from a Gaussian.
const std::vector<float>& normal_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(1 << 16);
    for (std::size_t i = 0; i < t.size(); ++i) {
      t[i] = static_cast<float>(
          inverse_normal_cdf((static_cast<double>(i) + 0.5) / static_cast<double>(t.size())));
    }
    return t;
  }();
  return table;
}

void add_noise(cv::Mat& image, const RenderOptions& o) {
  const std::vector<float>& table = normal_table();
  const int count = image.cols * image.channels();
  const auto sigma = static_cast<float>(o.noise_sigma);
  const double var0 = o.noise_sigma * o.noise_sigma, k = o.shot_noise;
  std::uint64_t state = mix(o.seed ^ 0x6e6f697365ull);  // the "noise" stream
  for (int v = 0; v < image.rows; ++v) {
    float* row = image.ptr<float>(v);
    for (int i = 0; i < count; i += 4) {
      // One 64-bit hash gives four 16-bit table indices.
      std::uint64_t bits = mix(state++);
      for (int j = i; j < std::min(i + 4, count); ++j, bits >>= 16) {
        const float z = table[bits & 0xffffu];
        if (k <= 0.0) {
          row[j] += sigma * z;
        } else {
          row[j] += static_cast<float>(std::sqrt(var0 + k * std::max(0.0f, row[j]))) * z;
        }
      }
    }
  }
}

}  // namespace

void apply_optics(cv::Mat& image, const camera::Camera& camera, const RenderOptions& o, const cv::Rect& blur_region) {
  const double w = camera.width, h = camera.height;
  const double uc = (w - 1) / 2, vc = (h - 1) / 2;
  // Scene: uneven illumination.
  if (o.illumination_gradient.squaredNorm() > 0.0) {
    const double gx = o.illumination_gradient.x(), gy = o.illumination_gradient.y();
    scale_pixels(image, [&](int u, int v) { return 1.0 + gx * (u - uc) / w + gy * (v - vc) / h; });
  }
  // Optics: defocus, then motion over the exposure. On a flat surround only the region the blurs
  // can reach is filtered: a filter on a sub-matrix reads its neighbours from the whole image (the
  // borders reflect at the image's edges only), so the result there is the whole image's.
  const cv::Rect whole(0, 0, image.cols, image.rows);
  cv::Rect region = blur_region.area() > 0 ? (blur_region & whole) : whole;
  const bool partial = region != whole;
  if (o.defocus_sigma_px > 0.0) {
    // OpenCV's kernel for a float image: size round(8 sigma + 1) | 1, so a radius of ~4 sigma.
    const int r = static_cast<int>(std::ceil(4.0 * o.defocus_sigma_px)) + 1;
    if (partial) region = cv::Rect(region.x - r, region.y - r, region.width + 2 * r, region.height + 2 * r) & whole;
    cv::Mat sub = image(region);
    cv::GaussianBlur(sub, sub, cv::Size(0, 0), o.defocus_sigma_px, o.defocus_sigma_px, cv::BORDER_REFLECT);
  }
  if (o.motion_blur_px > 0.0) {
    const cv::Mat kernel = linear_blur_kernel(o.motion_blur_px, o.motion_blur_angle_rad);
    const int r = kernel.rows / 2;
    if (partial) region = cv::Rect(region.x - r, region.y - r, region.width + 2 * r, region.height + 2 * r) & whole;
    cv::Mat sub = image(region);
    cv::filter2D(sub, sub, -1, kernel, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  }
  // Lens fall-off and exposure.
  if (o.vignette > 0.0) {
    const double rc2 = (w * w + h * h) / 4.0;
    const double g = o.exposure_gain, vig = o.vignette;
    scale_pixels(image, [&](int u, int v) {
      const double du = u - uc, dv = v - vc;
      return g * (1.0 - vig * (du * du + dv * dv) / rc2);
    });
  } else if (o.exposure_gain != 1.0) {
    image *= o.exposure_gain;
  }
}

void apply_sensor(cv::Mat& image, const RenderOptions& o) {
  // Shot noise (Gaussian approximation of Poisson, variance proportional to the signal) and read
  // noise.
  if (o.noise_sigma > 0.0 || o.shot_noise > 0.0) add_noise(image, o);
}

cv::Mat to_8bit(const cv::Mat& image, double gamma) {
  cv::Mat out;
  if (gamma == 1.0) {
    image.convertTo(out, CV_8U);  // rounds to nearest and saturates
    return out;
  }
  // Tone curve through a table on 1/16 grey-level steps (error < 0.02 levels before rounding).
  constexpr int kSteps = 16;
  std::vector<std::uint8_t> lut(256 * kSteps + 1);
  for (std::size_t i = 0; i < lut.size(); ++i) {
    const double in = static_cast<double>(i) / kSteps / 255.0;
    lut[i] = cv::saturate_cast<std::uint8_t>(255.0 * std::pow(in, 1.0 / gamma));
  }
  out.create(image.size(), CV_MAKETYPE(CV_8U, image.channels()));
  const int count = image.cols * image.channels();
  for (int v = 0; v < image.rows; ++v) {
    const float* in = image.ptr<float>(v);
    std::uint8_t* o = out.ptr<std::uint8_t>(v);
    for (int i = 0; i < count; ++i) {
      const float x = std::clamp(in[i], 0.0f, 255.0f);
      o[i] = lut[static_cast<std::size_t>(std::lround(x * kSteps))];
    }
  }
  return out;
}

cv::Mat jpeg_round_trip(const cv::Mat& image8, int quality) {
  std::vector<std::uint8_t> bytes;
  if (!cv::imencode(".jpg", image8, bytes, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    throw Error("render: JPEG encoding failed");
  }
  cv::Mat out = cv::imdecode(bytes, image8.channels() == 3 ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  if (out.empty()) throw Error("render: JPEG decoding failed");
  return out;
}

}  // namespace qrl::imaging::detail
