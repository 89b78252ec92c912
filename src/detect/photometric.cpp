// Step 3's photometric refinement, for rings under kPhotometricMaxRadiusPx: the pose that best
// explains the pixels of the printed disc themselves, not edge points found in them.
//
// Far away the bands that carry the pose are 1-4 px wide (the ring's 30 mm, the margin's 8.5 mm, the
// frame's 8 mm stroke) and the blur is of the same size: every edge locator is pulled by the next
// edge (the ring's outer edge 4.7 mm inward at 5 m with 2 px of blur, the inner edge 1 mm outward
// by the notch), and these biases are as large as what tells the two planar-ambiguity branches apart
// (where the inner ellipse sits against the outer one: 0.16 px at 6 m, 30 deg). The printed pattern
// is known exactly, so instead its image is predicted: each pixel of the disc (outside the QR symbol,
// whose modules are unknown) is paper + (ink - paper) * c_ink + (background - paper) * c_bg, where
// c_ink is the ink of the ring (minus the notch) and of the frame, and c_bg the surroundings beyond
// the disc, each seen through a Gaussian point-spread function of sigma px and the pixel's box
// (variance sigma^2 + 1/12 px^2), mapped into the plane through the pose's local Jacobian:
//   ring: Phi((R_o - r) / s_r) - Phi((R_i - r) / s_r), s_r the footprint's spread along the radius;
//   notch: the same band from R_i to R_n, times Phi(angular distance inside the +-15 deg wedge / s_n);
//   frame: the blurred outer square minus the inner one, each a product of two Phi differences;
//   background: Phi((r - R_p) / s_r).
// The three levels are solved linearly at every evaluation (variable projection); the pose and sigma
// by Levenberg-Marquardt (the pose's Jacobian analytic, sigma's a forward difference), with a
// Huber-like weight (residuals beyond 6% of the
// ink-paper contrast count linearly) for specular spots and for clutter bleeding into the margin.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "internal.hpp"

namespace qrl::detect::internal {
namespace {

inline double Phi(double z) { return 0.5 * std::erfc(-z * M_SQRT1_2); }
inline double phi(double z) { return 0.3989422804014327 * std::exp(-0.5 * z * z); }

// The homography from the landmark plane (x, y, 1) to pixels under the pose, and its inverse.
Eigen::Matrix3d plane_to_pixel(const Eigen::Matrix3d& K, const Eigen::Isometry3d& T) {
  Eigen::Matrix3d H;
  H.col(0) = T.linear().col(0);
  H.col(1) = T.linear().col(1);
  H.col(2) = T.translation();
  return K * H;
}

struct Model {
  const cv::Mat& gray;
  const Eigen::Matrix3d& K;
  const marker::Geometry& g;
  const std::vector<Eigen::Vector2i>& px;
  std::vector<double> grey;  // the pixels' grey levels
  double huber = 10;

  // Ink and background fractions of every pixel under (T, sigma); false if a pixel's ray misses the
  // plane or meets it behind the camera.
  // With `grad`, also d(ink)/dx, d(ink)/dy, d(bg)/dx, d(bg)/dy per pixel (plane coordinates, the
  // footprint held fixed), 4 numbers a pixel.
  bool fractions(const Eigen::Isometry3d& T, double sigma, std::vector<double>& ink, std::vector<double>& bg,
                 std::vector<double>* grad = nullptr, std::vector<Eigen::Vector2d>* plane = nullptr) const {
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Matrix3d Hinv = plane_to_pixel(K, T).inverse();
    ink.resize(px.size());
    bg.resize(px.size());
    if (grad) grad->assign(4 * px.size(), 0.0);
    if (plane) plane->resize(px.size());
    const double s2 = sigma * sigma + 1.0 / 12;
    const double Ro = g.s(g.ring_outer_radius), Ri = g.s(g.ring_inner_radius), Rn = g.s(g.notch_outer_radius);
    const double Rp = g.extent_radius();
    const double ao = 0.5 * g.side(), ai = ao - g.s(g.frame_stroke);
    const double sn = std::sin(g.notch_half_angle), cn = std::cos(g.notch_half_angle);
    constexpr double kReach = 5;  // in footprint sigmas: beyond it a term is 0 or 1
    for (std::size_t k = 0; k < px.size(); ++k) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(px[k].x(), px[k].y(), 1.0);
      if (std::abs(w.z()) < 1e-12) return false;
      const double x = w.x() / w.z(), y = w.y() / w.z();
      // In front of the camera: the point's depth (R (x, y, 0) + t).z > 0.
      if (R(2, 0) * x + R(2, 1) * y + T.translation().z() <= 0) return false;
      // d(plane)/d(pixel) of the homography, and the footprint's covariance in the plane.
      Eigen::Matrix2d J;
      J << Hinv(0, 0) - x * Hinv(2, 0), Hinv(0, 1) - x * Hinv(2, 1), Hinv(1, 0) - y * Hinv(2, 0), Hinv(1, 1) - y * Hinv(2, 1);
      J /= w.z();
      const Eigen::Matrix2d S = s2 * J * J.transpose();
      const double r = std::hypot(x, y);
      const double cr = r > 1e-12 ? x / r : 1, sr_ = r > 1e-12 ? y / r : 0;
      const double s_r = std::sqrt(std::max(1e-30, cr * cr * S(0, 0) + 2 * cr * sr_ * S(0, 1) + sr_ * sr_ * S(1, 1)));
      if (plane) (*plane)[k] = Eigen::Vector2d(x, y);
      // A radial band [lo, hi] and its derivative along r.
      const auto band = [&](double lo, double hi, double* d_dr) {
        if (r > hi + kReach * s_r || r < lo - kReach * s_r) {
          if (d_dr) *d_dr = 0;
          return 0.0;
        }
        const double zh = (hi - r) / s_r, zl = (lo - r) / s_r;
        if (d_dr) *d_dr = (phi(zl) - phi(zh)) / s_r;
        return Phi(zh) - Phi(zl);
      };
      double dc_dr = 0, dc_dx = 0, dc_dy = 0;
      double* want = grad ? &dc_dr : nullptr;
      double c = band(Ri, Ro, want);
      if (x > 0) {
        double dn_dr = 0;
        const double notch_band = band(Ri, Rn, grad ? &dn_dr : nullptr);
        if (notch_band > 0) {
          const double ny = y >= 0 ? cn : -cn;  // normal of the wedge's nearer side, pointing inside
          const double dn = x * sn - std::abs(y) * cn;
          const double s_n = std::sqrt(std::max(1e-30, sn * sn * S(0, 0) - 2 * sn * ny * S(0, 1) + ny * ny * S(1, 1)));
          const double wedge = Phi(dn / s_n);
          c -= notch_band * wedge;
          if (grad) {
            dc_dr -= dn_dr * wedge;
            const double f = notch_band * phi(dn / s_n) / s_n;
            dc_dx -= f * sn;
            dc_dy -= f * (y >= 0 ? -cn : cn);
          }
        }
      }
      const double sx = std::sqrt(S(0, 0)), sy = std::sqrt(S(1, 1));
      if (std::max(std::abs(x), std::abs(y)) < ao + kReach * std::max(sx, sy)) {
        const auto square = [&](double a, double sign) {
          const double fx = Phi((a - x) / sx) - Phi((-a - x) / sx), fy = Phi((a - y) / sy) - Phi((-a - y) / sy);
          if (grad) {
            dc_dx += sign * (phi((-a - x) / sx) - phi((a - x) / sx)) / sx * fy;
            dc_dy += sign * fx * (phi((-a - y) / sy) - phi((a - y) / sy)) / sy;
          }
          return fx * fy;
        };
        c += square(ao, 1.0) - square(ai, -1.0);
      }
      ink[k] = c;
      const bool near_rim = r > Rp - kReach * s_r;
      bg[k] = near_rim ? Phi((r - Rp) / s_r) : 0.0;
      if (grad) {
        const double db_dr = near_rim ? phi((r - Rp) / s_r) / s_r : 0.0;
        double* gk = grad->data() + 4 * k;
        gk[0] = dc_dx + dc_dr * cr;
        gk[1] = dc_dy + dc_dr * sr_;
        gk[2] = db_dr * cr;
        gk[3] = db_dr * sr_;
      }
    }
    return true;
  }

  // Weighted residuals after the linear levels (paper, ink - paper, background - paper).
  bool residuals(const Eigen::Isometry3d& T, double sigma, Eigen::VectorXd& res, std::vector<double>& ink,
                 std::vector<double>& bg, Eigen::Vector3d* levels = nullptr, std::vector<double>* dres_de = nullptr,
                 std::vector<double>* grad = nullptr, std::vector<Eigen::Vector2d>* plane = nullptr) const {
    if (!fractions(T, sigma, ink, bg, grad, plane)) return false;
    const int n = static_cast<int>(px.size());
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3d a(1.0, ink[k], bg[k]);
      A += a * a.transpose();
      b += a * grey[k];
    }
    A.diagonal() += Eigen::Vector3d::Constant(1e-9 * n);
    const Eigen::Vector3d lv = A.ldlt().solve(b);
    res.resize(n);
    if (levels) *levels = lv;
    if (dres_de) dres_de->resize(n);
    for (int k = 0; k < n; ++k) {
      double e = lv(0) + lv(1) * ink[k] + lv(2) * bg[k] - grey[k];
      const double a = std::abs(e);
      double de = 1.0;
      if (a > huber) {
        e *= std::sqrt(huber / a);
        de = 0.5 * std::sqrt(huber / a);
      }
      if (dres_de) (*dres_de)[k] = de;
      res(k) = e;
    }
    return true;
  }
};

}  // namespace

std::vector<Eigen::Vector2i> photometric_pixels(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                                const Eigen::Isometry3d& cam_T_landmark, double sigma_px, int max_pixels) {
  std::vector<Eigen::Vector2i> out;
  const Eigen::Vector3d t = cam_T_landmark.translation();
  if (t.z() <= 0) return out;
  const Eigen::Matrix3d H = plane_to_pixel(K, cam_T_landmark);
  const Eigen::Matrix3d Hinv = H.inverse();
  // The disc's bounding box in the image.
  double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
  const double Rp = g.extent_radius();
  for (int k = 0; k < 32; ++k) {
    const double a = 2 * M_PI * k / 32;
    const Eigen::Vector3d p = H * Eigen::Vector3d(1.1 * Rp * std::cos(a), 1.1 * Rp * std::sin(a), 1.0);
    if (p.z() <= 0) return out;
    u0 = std::min(u0, p.x() / p.z()), u1 = std::max(u1, p.x() / p.z());
    v0 = std::min(v0, p.y() / p.z()), v1 = std::max(v1, p.y() / p.z());
  }
  const int iu0 = std::max(0, static_cast<int>(std::floor(u0))), iu1 = std::min(gray.cols - 1, static_cast<int>(std::ceil(u1)));
  const int iv0 = std::max(0, static_cast<int>(std::floor(v0))), iv1 = std::min(gray.rows - 1, static_cast<int>(std::ceil(v1)));
  if (iu0 > iu1 || iv0 > iv1) return out;
  // Outside the QR symbol by 2.5 footprint sigmas (its modules are not modelled), inside the disc.
  const double m_per_px = t.norm() / K(0, 0);
  const double clear = 0.5 * g.s(g.qr_side) + 2.5 * std::max(1.0, sigma_px) * m_per_px;
  const long area = static_cast<long>(iu1 - iu0 + 1) * (iv1 - iv0 + 1);
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(0.6 * area / std::max(1, max_pixels)))));
  for (int v = iv0; v <= iv1; v += stride) {
    for (int u = iu0; u <= iu1; u += stride) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(u, v, 1.0);
      if (w.z() == 0) continue;
      const double x = w.x() / w.z(), y = w.y() / w.z();
      if (std::hypot(x, y) < Rp && std::max(std::abs(x), std::abs(y)) > clear) out.emplace_back(u, v);
    }
  }
  return out;
}

PhotometricResult refine_photometric(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                     const std::vector<Eigen::Vector2i>& pixels, double contrast,
                                     const Eigen::Isometry3d& initial, double sigma_px, int max_iterations) {
  PhotometricResult out;
  if (pixels.size() < 30) return out;
  Model m{gray, K, g, pixels, {}, std::max(2.0, 0.06 * contrast)};
  m.grey.reserve(pixels.size());
  for (const auto& p : pixels) m.grey.push_back(gray.at<uint8_t>(p.y(), p.x()));
  Eigen::Isometry3d T = initial;
  double sigma = std::max(0.3, sigma_px);
  std::vector<double> ink, bg;
  Eigen::VectorXd r, r2;
  if (!m.residuals(T, sigma, r, ink, bg)) return out;
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  const int n = static_cast<int>(pixels.size());
  Eigen::MatrixXd J(n, 7);
  // J: the pose's 6 columns analytically through the plane points (each pixel's plane point under
  // the 6 perturbed homographies, times the model's gradient there; the levels held fixed), the
  // blur's by a forward difference. r must hold the residuals at (T, sigma).
  std::vector<double> grad, dres;
  std::vector<Eigen::Vector2d> plane;
  Eigen::Vector3d lv;
  const auto jacobian = [&]() {
    if (!m.residuals(T, sigma, r, ink, bg, &lv, &dres, &grad, &plane)) return false;
    for (int j = 0; j < 6; ++j) {
      pose::Vector6d d = pose::Vector6d::Zero();
      const double h = j < 3 ? 1e-6 * T.translation().norm() : 1e-6;
      d(j) = h;
      const Eigen::Matrix3d Hj = plane_to_pixel(K, pose::perturbed(T, d)).inverse();
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d w = Hj * Eigen::Vector3d(pixels[k].x(), pixels[k].y(), 1.0);
        const double dx = (w.x() / w.z() - plane[k].x()) / h, dy = (w.y() / w.z() - plane[k].y()) / h;
        const double* gk = grad.data() + 4 * k;
        J(k, j) = dres[k] * (lv(1) * (gk[0] * dx + gk[1] * dy) + lv(2) * (gk[2] * dx + gk[3] * dy));
      }
    }
    const double h = 1e-3;
    if (!m.residuals(T, sigma + h, r2, ink, bg)) return false;
    J.col(6) = (r2 - r) / h;
    return true;
  };
  Eigen::Matrix<double, 7, 7> A;
  for (int iter = 0; iter < max_iterations; ++iter) {
    if (!jacobian()) return out;
    A = J.transpose() * J;
    const Eigen::Matrix<double, 7, 1> gradient = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 8; ++tries) {
      Eigen::Matrix<double, 7, 7> Ad = A;
      Ad.diagonal() += lambda * A.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 7, 1> step = -Ad.ldlt().solve(gradient);
      const Eigen::Isometry3d Tn = pose::perturbed(T, step.head<6>());
      const double sn = std::clamp(sigma + step(6), 0.05, 6.0);
      if (m.residuals(Tn, sn, r2, ink, bg) && r2.squaredNorm() < cost) {
        const double rel = (cost - r2.squaredNorm()) / std::max(cost, 1e-30);
        T = Tn;
        sigma = sn;
        r = r2;
        cost = r2.squaredNorm();
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        out.iterations = iter + 1;
        if (rel < 1e-6) iter = max_iterations;
        break;
      }
      lambda *= 10;
    }
    if (!improved) break;
  }
  // The covariance from the last iteration's J^T J (at most one small step away: not recomputed).
  if (out.iterations == 0) {
    if (!jacobian()) return out;
    A = J.transpose() * J;
  }
  Eigen::FullPivLU<Eigen::Matrix<double, 7, 7>> lu(A);
  if (!lu.isInvertible()) return out;
  const double dof = std::max(1, n - 10);
  out.noise_variance = cost / dof;
  out.covariance = (lu.inverse() * out.noise_variance).topLeftCorner<6, 6>();
  out.cam_T_landmark = T;
  out.cost = cost;
  out.sigma_px = sigma;
  out.pixels = n;
  out.ok = true;
  return out;
}

}  // namespace qrl::detect::internal
