// Step 3's photometric refinement: the pose that best explains the pixels of the printed disc
// themselves, not edge points found in them.
//
// The blur bends every edge's profile by the next edge's. Far away the bands that carry the pose
// are 1-4 px wide (the ring's 30 mm, the margin's 8.5 mm, the frame's 8 mm stroke) and the blur is of
// the same size: the ring's outer edge points lie 4.7 mm inward at 5 m with 2 px of blur, the inner
// ones 1 mm outward by the notch, and these biases are as large as what tells the two
// planar-ambiguity branches apart (where the inner ellipse sits against the outer one: 0.16 px at
// 6 m, 30 deg). Near, with 2 px of blur, the edge points' pose is still 3-10x off what the pixels
// give. The printed pattern is known exactly, so instead its image is predicted: each pixel of the
// disc (outside the QR symbol, whose modules are unknown) is
//   paper + ring_ink * c_ring + frame_ink * c_frame + background * c_bg  (+ qr * c_qr, below)
// (each level against the paper's; with `shading`, the paper and the inks also vary linearly across
// the disc: a light gradient), where c_ring is the ring's ink (minus the notch), c_frame the frame's
// and c_bg the surroundings beyond the disc, each seen through a Gaussian point-spread function of
// sigma px and the pixel's box (variance sigma^2 + 1/12 px^2), mapped into the plane through the
// pose's local Jacobian:
//   ring: Phi((R_o - r) / s_r) - Phi((R_i - r) / s_r), s_r the footprint's spread along the radius;
//   notch: the same band from R_i to R_n, times Phi(angular distance inside the +-15 deg wedge / s_n);
//   frame: the blurred outer square minus the inner one, each a product of two Phi differences;
//   background: Phi((r - R_p) / s_r);
// each circle's edge drawn s_t^2 / (2 R) inside it, s_t the footprint's spread along the tangent (a
// blurred circle's curvature; Model::fractions).
// Far away (`qr_level`) the QR symbol's modules are finer than a pixel and blur into one grey: the
// symbol is then one more term, a blurred square of half-side qr_side / 2 with its own level
// (c_qr), and the symbol's and the frame's pixels join the fit. Without it the pixels within 2.5
// footprint sigmas of the symbol (at least 1 px) are left out, which beyond ~5 m is the whole frame:
// the branch then rests on the ring and the margin alone. With it, in the detector sweep, the wrong
// planar branch at yaw >= 15 fell from 27 to 12 of 3601 poses (seed 2) and from 44 to 27 of 3598
// (seed 3), and the rotation error from 6 m on by a quarter.
// The levels are solved linearly at every evaluation (variable projection); the pose and sigma by
// Levenberg-Marquardt (the Jacobian analytic, projected off the levels' basis), with a Huber-like
// weight (residuals beyond 6% of the ink-paper contrast count linearly) for specular spots and for
// clutter bleeding into the margin.
// The surroundings are not one level but 8 around the rim (`background_sectors`; linear in the
// angle between nodes 45 deg apart), and the fit takes the pixels out to 2 footprint sigmas beyond
// the rim too, whose own levels pin them (kPhotometricBeyondRimSigmas): over clutter the rim meets
// light and dark shapes, and one level for all of them bent the ring's outer edge where they
// differ. In the detector sweep (session 12) the clutter series' median rotation error fell by a
// quarter and the wrong branch at 6.3-10 m from 10 to 3 poses (seed 3; docs/results.md). Without
// the pixels beyond the rim, the sectors alone absorbed the rim's place (0.17 deg off at 2 m and
// 35 deg, test Photometric.FitsTheBlurItIsShown, which one level passes under 0.08).
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>

#include "internal.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::detect::internal {
namespace {

// The standard normal's CDF and density, which the model evaluates ~10 times a pixel: cubic Hermite
// interpolation in a table of both (step 1/64 on [-7, 7]; the interpolant's error is under 1e-9, and
// Phi's interpolant has phi's table values as its slopes, so the two stay consistent for the
// Jacobian) instead of erfc and exp, a quarter of the cost; beyond 7 sigmas exactly 0 or 1.
struct NormalTable {
  static constexpr double kLo = -7, kHi = 7, kStepsPerUnit = 64;
  static constexpr int kN = static_cast<int>((kHi - kLo) * kStepsPerUnit) + 2;
  std::array<double, kN> cdf{}, pdf{};
  NormalTable() {
    for (int i = 0; i < kN; ++i) {
      const double z = kLo + i / kStepsPerUnit;
      cdf[i] = 0.5 * std::erfc(-z * M_SQRT1_2);
      pdf[i] = 0.3989422804014327 * std::exp(-0.5 * z * z);
    }
  }
  // f at s = (z - kLo) * kStepsPerUnit, from node values v and slopes dv (per unit of z).
  static double hermite(const std::array<double, kN>& v, double dv0, double dv1, int i, double t) {
    const double h = 1.0 / kStepsPerUnit, u = 1 - t;
    return (1 + 2 * t) * u * u * v[i] + t * u * u * h * dv0 + t * t * (3 - 2 * t) * v[i + 1] - t * t * u * h * dv1;
  }
};
const NormalTable& normal_table() {
  static const NormalTable table;
  return table;
}
inline double Phi(double z) {
  if (z >= NormalTable::kHi) return 1.0;
  if (!(z > NormalTable::kLo)) return 0.0;  // also NaN (a degenerate footprint): no index from it
  const NormalTable& nt = normal_table();
  const double s = (z - NormalTable::kLo) * NormalTable::kStepsPerUnit;
  const int i = static_cast<int>(s);
  return NormalTable::hermite(nt.cdf, nt.pdf[i], nt.pdf[i + 1], i, s - i);
}
inline double phi(double z) {
  if (!(z > NormalTable::kLo && z < NormalTable::kHi)) return 0.0;
  const NormalTable& nt = normal_table();
  const double s = (z - NormalTable::kLo) * NormalTable::kStepsPerUnit;
  const int i = static_cast<int>(s);
  const double z0 = NormalTable::kLo + i / NormalTable::kStepsPerUnit, z1 = z0 + 1 / NormalTable::kStepsPerUnit;
  return NormalTable::hermite(nt.pdf, -z0 * nt.pdf[i], -z1 * nt.pdf[i + 1], i, s - i);
}

// Phi(z) and phi(z) from one table lookup.
inline void Phi_phi(double z, double& P, double& p) {
  if (!(z > NormalTable::kLo && z < NormalTable::kHi)) {
    P = z >= NormalTable::kHi ? 1.0 : 0.0;
    p = 0.0;
    return;
  }
  const NormalTable& nt = normal_table();
  const double s = (z - NormalTable::kLo) * NormalTable::kStepsPerUnit;
  const int i = static_cast<int>(s);
  const double t = s - i;
  const double z0 = NormalTable::kLo + i / NormalTable::kStepsPerUnit, z1 = z0 + 1 / NormalTable::kStepsPerUnit;
  P = NormalTable::hermite(nt.cdf, nt.pdf[i], nt.pdf[i + 1], i, t);
  p = NormalTable::hermite(nt.pdf, -z0 * nt.pdf[i], -z1 * nt.pdf[i + 1], i, t);
}

// A pixel's footprint across an edge whose unit normal in the plane is m: the pixel's square (uniform
// over it) and the blur's Gaussian (sigma px), mapped into the plane by J = d(plane)/d(pixel). Along m
// that is a U1 + b U2 + s N, U uniform on [-1/2, 1/2] and N standard normal, with (a, b) the absolute
// components of g = J^T m and s = sigma |g|.
struct Spread {
  double a, b, s, g;
};
// The least blur the fit takes with the pixel's box (px): the footprint is then the box to 1e-4 of a
// pixel, and its CDF's arguments (d / s) stay finite.
constexpr double kPixelBoxMinSigma = 0.01;
Spread spread(const Eigen::Matrix2d& J, double mx, double my, double sigma) {
  const double gx = J(0, 0) * mx + J(1, 0) * my, gy = J(0, 1) * mx + J(1, 1) * my;
  const double g = std::sqrt(gx * gx + gy * gy);  // (not std::hypot: a pixel's J never overflows, and hypot was 4% of a frame)
  return {std::abs(gx), std::abs(gy), sigma * g, g};
}
// P(a U1 + b U2 + s N <= d), its density in d and its derivative in s: the square's footprint is a
// trapezoid (a box where the edge runs along the pixel grid) blurred. With Psi and Psi2 the first and
// second antiderivatives of Phi (Psi(t) = t Phi + phi, Psi2(t) = ((t^2 + 1) Phi + t phi) / 2), the
// trapezoid's CDF is s^2 / (a b) times the second difference of Psi2 at (d +- a/2 +- b/2) / s, its
// density the same of Psi times s / (a b), and d/ds that of Phi times s / (a b) (d/ds of s^2 Psi2(u / s)
// is s Phi(u / s)).
double edge_cdf(double d, const Spread& sp, double* dens, double* d_ds) {
  const double a = std::max(sp.a, sp.b), b = std::min(sp.a, sp.b), s = sp.s;
  // Beyond the footprint's reach (half the trapezoid's base and Phi's table, 7 sigmas) exactly 0 or 1.
  if (const double reach = 0.5 * (a + b) + NormalTable::kHi * s; std::abs(d) >= reach) {
    if (dens) *dens = 0, *d_ds = 0;
    return d > 0 ? 1.0 : 0.0;
  }
  if (b < 1e-4 * a) {  // a box of width a: its CDF is s / a times the difference of Psi
    const double t1 = (d + 0.5 * a) / s, t0 = (d - 0.5 * a) / s;
    double P1, P0, p1, p0;
    Phi_phi(t1, P1, p1);
    Phi_phi(t0, P0, p0);
    if (dens) {
      *dens = (P1 - P0) / a;
      *d_ds = (p1 - p0) / a;
    }
    return s / a * ((t1 * P1 + p1) - (t0 * P0 + p0));
  }
  const double h1 = 0.5 * (a + b), h0 = 0.5 * (a - b);
  const double t[4] = {(d + h1) / s, (d + h0) / s, (d - h0) / s, (d - h1) / s};
  constexpr double c[4] = {1, -1, -1, 1};
  double G = 0, D = 0, S = 0;
  for (int i = 0; i < 4; ++i) {
    double P, p;
    Phi_phi(t[i], P, p);
    G += c[i] * 0.5 * ((t[i] * t[i] + 1) * P + t[i] * p);
    D += c[i] * (t[i] * P + p);
    S += c[i] * P;
  }
  const double k = s / (a * b);
  if (dens) {
    *dens = k * D;
    *d_ds = k * S;
  }
  return k * s * G;
}

// The homography from the landmark plane (x, y, 1) to pixels under the pose, and its inverse.
Eigen::Matrix3d plane_to_pixel(const Eigen::Matrix3d& K, const Eigen::Isometry3d& T) {
  Eigen::Matrix3d H;
  H.col(0) = T.linear().col(0);
  H.col(1) = T.linear().col(1);
  H.col(2) = T.translation();
  return K * H;
}

// d(output)/d(input) of the homography M at the input point whose image (homogeneous) is w = M (in, 1).
Eigen::Matrix2d homography_jacobian(const Eigen::Matrix3d& M, const Eigen::Vector3d& w) {
  const double x = w.x() / w.z(), y = w.y() / w.z();
  Eigen::Matrix2d J;
  J << M(0, 0) - x * M(2, 0), M(0, 1) - x * M(2, 1), M(1, 0) - y * M(2, 0), M(1, 1) - y * M(2, 1);
  return J / w.z();
}

// The smallest and the largest singular value of a 2x2 matrix, from its Frobenius norm and determinant.
std::pair<double, double> singular_values(const Eigen::Matrix2d& J) {
  const double f2 = J.squaredNorm(), det = J.determinant();
  const double root = std::sqrt(std::max(0.0, f2 * f2 - 4 * det * det));
  return {std::sqrt(std::max(0.0, 0.5 * (f2 - root))), std::sqrt(0.5 * (f2 + root))};
}

// The surroundings beyond the disc, seen through the blur at its rim, as Model::sectors levels around
// it (a level per node, linear in the angle between nodes): over clutter the rim meets light and
// dark shapes, and one level for all of it bends the ring's outer edge where they differ.
constexpr int kMaxBgSectors = 8;  // refine_photometric's background_sectors at most
constexpr int kLevels = 8 + kMaxBgSectors;  // paper, 2 shading, ring, frame, 2 inks' shading, qr, bg...
constexpr int kBg0 = 8;                   // the first background level's index
using Basis = Eigen::Matrix<double, kLevels, 1>;
struct Fractions {
  std::vector<double> ring, frame, bg, qr;
};
// A pixel's point in the landmark plane and d(plane)/d(pixel) there, for the pose's Jacobian.
struct PlanePoint {
  Eigen::Vector2d p;
  Eigen::Matrix2d J;
};

constexpr int kGrad = 12;  // derivatives a pixel (Model::fractions)

struct Model {
  const cv::Mat& gray;
  const Eigen::Matrix3d& K;
  const marker::Geometry& g;
  const std::vector<Eigen::Vector2i>& px;
  std::vector<double> grey{};  // the pixels' grey levels
  double huber = 10;
  bool shading = false;
  bool qr_level = false;  // the QR symbol as a square of one unknown grey (its modules unresolved)
  // The pixel's footprint as its square blurred (edge_cdf), not as a Gaussian of the same variance.
  bool pixel_box = false;
  std::vector<double> du{}, dv{};  // with shading: the pixels' offsets from the disc's centre / its radius
  // The background node before each pixel's angle about the disc's centre in the plane, and the
  // weight of the node after it (the one before: 1 - it); set once from the initial pose (a node
  // spans 45 deg: the fit's steps do not move a pixel's angle by a fraction of it that matters).
  int sectors = kMaxBgSectors;
  std::vector<int> sector{};
  std::vector<double> sector_w{};
  // Pixel k's two background nodes, as level indices, and the weight of the second.
  struct Nodes {
    int i0, i1;
    double w;
  };
  Nodes nodes(int k) const { return {kBg0 + sector[k], kBg0 + (sector[k] + 1) % sectors, sector_w[k]}; }

  // The ring's ink, the frame's ink and the background fractions of every pixel under (T, sigma);
  // false if a pixel's ray misses the plane or meets it behind the camera.
  // Also their derivatives along the plane's x and y (the footprint held fixed) and along sigma,
  // kGrad numbers a pixel in `grad` (below), and each pixel's plane point with d(plane)/d(pixel).
  // Every footprint spread is sqrt(sigma^2 + 1/12) times a fixed factor, so each term's argument z
  // has dz/dsigma = -z sigma / (sigma^2 + 1/12).
  bool fractions(const Eigen::Isometry3d& T, double sigma, Fractions& fr, std::vector<double>& grad,
                 std::vector<PlanePoint>& plane) const {
    std::vector<double>&ring = fr.ring, &frame = fr.frame, &bg = fr.bg, &qr = fr.qr;
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Matrix3d Hinv = plane_to_pixel(K, T).inverse();
    ring.resize(px.size());
    frame.resize(px.size());
    bg.resize(px.size());
    qr.resize(px.size());
    grad.resize(kGrad * px.size());  // (every pixel's kGrad numbers are written below)
    plane.resize(px.size());
    const double s2 = sigma * sigma + 1.0 / 12;
    const double q = -sigma / s2;  // dz/dsigma = q z
    const double Ro = g.s(g.ring_outer_radius), Ri = g.s(g.ring_inner_radius), Rn = g.s(g.notch_outer_radius);
    const double Rp = g.extent_radius();
    const double ao = 0.5 * g.side(), ai = ao - g.s(g.frame_stroke), aq = 0.5 * g.s(g.qr_side);
    const double sn = std::sin(g.notch_half_angle), cn = std::cos(g.notch_half_angle);
    constexpr double kReach = 5;  // in footprint sigmas: beyond it a term is 0 or 1
    for (std::size_t k = 0; k < px.size(); ++k) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(px[k].x(), px[k].y(), 1.0);
      if (std::abs(w.z()) < 1e-12) return false;
      const double x = w.x() / w.z(), y = w.y() / w.z();
      // In front of the camera: the point's depth (R (x, y, 0) + t).z > 0.
      if (R(2, 0) * x + R(2, 1) * y + T.translation().z() <= 0) return false;
      // d(plane)/d(pixel) of the homography, and the footprint's covariance in the plane.
      const Eigen::Matrix2d J = homography_jacobian(Hinv, w);
      const Eigen::Matrix2d S = s2 * J * J.transpose();
      const double r = std::hypot(x, y);
      const double cr = r > 1e-12 ? x / r : 1, sr_ = r > 1e-12 ? y / r : 0;
      const double s_r = std::sqrt(std::max(1e-30, cr * cr * S(0, 0) + 2 * cr * sr_ * S(0, 1) + sr_ * sr_ * S(1, 1)));
      plane[k] = {Eigen::Vector2d(x, y), J};
      // The footprint's variance along the tangent, for the circles' curvature: blurred, a disc of
      // radius rho is not Phi((rho - r) / s_r): the circle bends away from its tangent by
      // v^2 / (2 rho) at a tangential offset v, whose variance is s_t^2, so the blurred edge lies
      // d = s_t^2 / (2 rho) inside, to first order in the footprint over rho: Phi((rho - d - r) / s_r).
      // Far away that is a tenth of a pixel (16 m, 1 px of blur: 0.07 px on the outer edge, 0.09 px
      // on the inner), several grey levels on the edges, which the fit otherwise absorbed into a
      // smaller, flatter ring and a paper 2-3% too dark. Against the exact blurred disc (a Marcum Q
      // integral) the error is 0.15% of the contrast at rho = 7 footprint sigmas and 1.3% at 3
      // (without the shift 2.9% and 7%; docs/detect.md, "photometric pose").
      const double st2 = std::max(0.0, sr_ * sr_ * S(0, 0) - 2 * cr * sr_ * S(0, 1) + cr * cr * S(1, 1));
      const bool box = pixel_box;  // (captured by the lambdas below)
      const Spread sp_r = box ? spread(J, cr, sr_, sigma) : Spread{};
      // A disc of radius rho and its derivatives along r and sigma (s_r scales with
      // sqrt(sigma^2 + 1/12), the shift d with sigma^2 + 1/12: d(d / s_r)/dsigma = -q d / s_r).
      const auto disc = [&](double rho, double& d_dr, double& d_ds) {
        if (box) {  // (the shift in the plane's units; d(shift)/dsigma = -2 q shift)
          const double sh = st2 / (2 * rho);
          double dens = 0, dgs = 0;
          const double G = edge_cdf(rho - r - sh, sp_r, &dens, &dgs);
          d_dr = -dens;
          d_ds = 2 * q * sh * dens + sp_r.g * dgs;
          return G;
        }
        const double shift = st2 / (2 * rho * s_r), z = (rho - r) / s_r - shift;
        double P, p;
        Phi_phi(z, P, p);
        d_dr = -p / s_r;
        d_ds = q * p * (z + 2 * shift);
        return P;
      };
      // A radial band [lo, hi] and its derivatives along r and sigma.
      const auto band = [&](double lo, double hi, double& d_dr, double& d_ds) {
        if (r > hi + kReach * s_r || r < lo - kReach * s_r) {
          d_dr = 0, d_ds = 0;
          return 0.0;
        }
        double dh_dr, dh_ds, dl_dr, dl_ds;
        const double v = disc(hi, dh_dr, dh_ds) - disc(lo, dl_dr, dl_ds);
        d_dr = dh_dr - dl_dr;
        d_ds = dh_ds - dl_ds;
        return v;
      };
      double dc_dr = 0, dc_dx = 0, dc_dy = 0, dc_ds = 0;
      double c = band(Ri, Ro, dc_dr, dc_ds);
      if (x > 0) {
        double dn_dr = 0, dn_ds = 0;
        const double notch_band = band(Ri, Rn, dn_dr, dn_ds);
        if (notch_band > 0) {
          const double ny = y >= 0 ? cn : -cn;  // normal of the wedge's nearer side, pointing inside
          const double dn = x * sn - std::abs(y) * cn;
          const double s_n = std::sqrt(std::max(1e-30, sn * sn * S(0, 0) - 2 * sn * ny * S(0, 1) + ny * ny * S(1, 1)));
          const double zn = dn / s_n;
          double wedge, dens_n = 0, ds_n = 0;  // the wedge's fraction, its density across its side and d/dsigma
          if (box) {
            const Spread sp_n = spread(J, sn, -ny, sigma);
            double dgs = 0;
            wedge = edge_cdf(dn, sp_n, &dens_n, &dgs);
            ds_n = sp_n.g * dgs;
          } else {
            wedge = Phi(zn);
            const double pn = phi(zn);
            dens_n = pn / s_n;
            ds_n = pn * q * zn;
          }
          c -= notch_band * wedge;
          dc_dr -= dn_dr * wedge;
          dc_ds -= dn_ds * wedge + notch_band * ds_n;
          const double f = notch_band * dens_n;
          dc_dx -= f * sn;
          dc_dy -= f * (y >= 0 ? -cn : cn);
        }
      }
      const double sx = std::sqrt(S(0, 0)), sy = std::sqrt(S(1, 1));
      double f = 0, df_dx = 0, df_dy = 0, df_ds = 0;
      double fq = 0, dq_dx = 0, dq_dy = 0, dq_ds = 0;
      if (std::max(std::abs(x), std::abs(y)) < ao + kReach * std::max(sx, sy)) {
        // The blurred square of half-side a, and its derivatives times `sign` added to d_*.
        const Spread sp_x = box ? spread(J, 1, 0, sigma) : Spread{}, sp_y = box ? spread(J, 0, 1, sigma) : Spread{};
        const auto square = [&](double a, double sign, double& d_dx, double& d_dy, double& d_ds) {
          if (box) {
            double ex1 = 0, ex0 = 0, ey1 = 0, ey0 = 0, sx1 = 0, sx0 = 0, sy1 = 0, sy0 = 0;
            const double fx = edge_cdf(a - x, sp_x, &ex1, &sx1) - edge_cdf(-a - x, sp_x, &ex0, &sx0);
            const double fy = edge_cdf(a - y, sp_y, &ey1, &sy1) - edge_cdf(-a - y, sp_y, &ey0, &sy0);
            d_dx += sign * (ex0 - ex1) * fy;
            d_dy += sign * fx * (ey0 - ey1);
            d_ds += sign * (sp_x.g * (sx1 - sx0) * fy + fx * sp_y.g * (sy1 - sy0));
            return fx * fy;
          }
          const double zx1 = (a - x) / sx, zx0 = (-a - x) / sx, zy1 = (a - y) / sy, zy0 = (-a - y) / sy;
          double Px1, Px0, Py1, Py0, px1, px0, py1, py0;
          Phi_phi(zx1, Px1, px1);
          Phi_phi(zx0, Px0, px0);
          Phi_phi(zy1, Py1, py1);
          Phi_phi(zy0, Py0, py0);
          const double fx = Px1 - Px0, fy = Py1 - Py0;
          d_dx += sign * (px0 - px1) / sx * fy;
          d_dy += sign * fx * (py0 - py1) / sy;
          d_ds += sign * q * ((zx1 * px1 - zx0 * px0) * fy + fx * (zy1 * py1 - zy0 * py0));
          return fx * fy;
        };
        f = square(ao, 1.0, df_dx, df_dy, df_ds) - square(ai, -1.0, df_dx, df_dy, df_ds);
        if (qr_level) fq = square(aq, 1.0, dq_dx, dq_dy, dq_ds);
      }
      ring[k] = c;
      frame[k] = f;
      qr[k] = fq;
      const bool near_rim = r > Rp - kReach * s_r;
      // The surroundings: 1 - the paper disc (its rim's curvature as above).
      const double kb = st2 / (2 * Rp * s_r), zb = (r - Rp) / s_r + kb;
      double db_dr = 0, db_ds = 0;
      if (box && near_rim) {  // P(beyond the rim, moved in by the shift): the symmetric footprint's CDF
        const double sh = st2 / (2 * Rp);
        double dgs = 0;
        bg[k] = edge_cdf(r - Rp + sh, sp_r, &db_dr, &dgs);
        db_ds = -2 * q * sh * db_dr + sp_r.g * dgs;
      } else {
        bg[k] = near_rim ? Phi(zb) : 0.0;
        if (near_rim) {
          const double pb = phi(zb);
          db_dr = pb / s_r;
          db_ds = q * pb * (zb - 2 * kb);
        }
      }
      double* gk = grad.data() + kGrad * k;
      gk[0] = dc_dx + dc_dr * cr;
      gk[1] = dc_dy + dc_dr * sr_;
      gk[2] = df_dx;
      gk[3] = df_dy;
      gk[4] = db_dr * cr;
      gk[5] = db_dr * sr_;
      gk[6] = dc_ds;
      gk[7] = df_ds;
      gk[8] = db_ds;
      gk[9] = dq_dx;
      gk[10] = dq_dy;
      gk[11] = dq_ds;
    }
    return true;
  }

  // The linear levels' basis at pixel k: paper, the ring's ink and the frame's ink (each ink's
  // contrast against the paper), the QR symbol's grey, the background's (Model::sectors around the rim);
  // with `shading`, a planar light gradient across the disc, on the paper and on the inks
  // (illumination multiplies: (paper + ink) (1 + g . d) to first order).
  // Stored sparse: the kBg0 pattern levels dense, and at most two background nodes.
  struct Row {
    Eigen::Matrix<double, kBg0, 1> d;
    int s0, s1;     // level indices of the two nodes
    double b0, b1;  // and their basis values (0 away from the rim)
    double dot(const Basis& lv) const { return lv.head<kBg0>().dot(d) + lv(s0) * b0 + lv(s1) * b1; }
  };
  Row basis(int k, const Fractions& fr) const {
    const double ring = fr.ring[k], frame = fr.frame[k];
    Row a;
    a.d.setZero();
    a.d(0) = 1;
    a.d(3) = ring;
    a.d(4) = frame;
    a.d(7) = fr.qr[k];
    const Nodes n = nodes(k);
    a.s0 = n.i0;
    a.s1 = n.i1;
    a.b0 = fr.bg[k] * (1 - n.w);
    a.b1 = fr.bg[k] * n.w;
    if (a.s1 == a.s0) a.b0 += a.b1, a.b1 = 0;  // (one node)
    if (shading) {
      a.d(1) = du[k], a.d(2) = dv[k];
      a.d(5) = (ring + frame) * du[k], a.d(6) = (ring + frame) * dv[k];
    }
    return a;
  }
  // A += a a^T (its lower triangle only), and with `b`, *b += a y.
  // (The dense block's columns by hand, skipping the levels a pixel does not touch: without
  // shading, or away from the frame and the QR symbol, half of a.d is 0. Eigen's rankUpdate on the
  // block took 5% of a 3 m frame's detection; the sums are the same, term by term.)
  static void accumulate(const Row& a, double y, Eigen::Matrix<double, kLevels, kLevels>& A, Basis* b) {
    for (int j = 0; j < kBg0; ++j) {
      const double dj = a.d(j);
      if (dj == 0) continue;
      for (int i = j; i < kBg0; ++i) A(i, j) += dj * a.d(i);
    }
    if (b) b->head<kBg0>() += a.d * y;
    if (a.b0 == 0 && a.b1 == 0) return;
    for (const auto& [s, v] : {std::pair{a.s0, a.b0}, std::pair{a.s1, a.b1}}) {
      if (v == 0) continue;
      A.row(s).head<kBg0>() += v * a.d.transpose();
      if (b) (*b)(s) += v * y;
    }
    A(a.s0, a.s0) += a.b0 * a.b0;
    A(a.s1, a.s1) += a.b1 * a.b1;
    if (a.s1 > a.s0) A(a.s1, a.s0) += a.b0 * a.b1;
    else A(a.s0, a.s1) += a.b0 * a.b1;
  }

  // Weighted residuals after the linear levels (basis()).
  // With the levels, d(res)/d(unweighted residual) a pixel (the Huber weight's), and fractions()'s
  // gradient and plane points, which the Jacobian takes.
  bool residuals(const Eigen::Isometry3d& T, double sigma, Eigen::VectorXd& res, Fractions& fr, Basis& levels,
                 std::vector<double>& dres_de, std::vector<double>& grad,
                 std::vector<PlanePoint>& plane) const {
    if (!fractions(T, sigma, fr, grad, plane)) return false;
    const int n = static_cast<int>(px.size());
    Eigen::Matrix<double, kLevels, kLevels> A = Eigen::Matrix<double, kLevels, kLevels>::Zero();
    Basis b = Basis::Zero();
    for (int k = 0; k < n; ++k) accumulate(basis(k, fr), grey[k], A, &b);
    A = A.selfadjointView<Eigen::Lower>();
    A.diagonal() += Basis::Constant(1e-9 * n);  // the unused columns' levels come out 0
    const Basis lv = A.ldlt().solve(b);
    res.resize(n);
    levels = lv;
    dres_de.resize(n);
    for (int k = 0; k < n; ++k) {
      double e = basis(k, fr).dot(lv) - grey[k];
      const double a = std::abs(e);
      double de = 1.0;
      if (a > huber) {
        e *= std::sqrt(huber / a);
        de = 0.5 * std::sqrt(huber / a);
      }
      dres_de[k] = de;
      res(k) = e;
    }
    return true;
  }
};

// The model at (T, sigma) with what the Jacobian takes from it (Model::residuals' outputs), for the
// fit's pose and for a step being tried: every step is evaluated with the model's gradient, so that
// an accepted one (nearly all are) needs no second evaluation for the next Jacobian. (Each
// iteration was one evaluation with the gradient and one without.)
struct Eval {
  Fractions fr;
  Eigen::VectorXd r;
  Basis lv;
  std::vector<double> dres, grad;
  std::vector<PlanePoint> plane;
  bool at(const Model& m, const Eigen::Isometry3d& T, double sigma) {
    return m.residuals(T, sigma, r, fr, lv, dres, grad, plane);
  }
};
// refine_photometric's buffers, kept per thread from call to call: at 4800 pixels the gradients
// alone are 0.46 MB, and fresh buffers of that size are fresh pages (glibc maps them, or trims the
// heap they were freed to), whose faults took a tenth of a 3 m frame's detection.
struct Workspace {
  Eval now, next;
  std::vector<double> J, c_ring, c_frame, c_bg;
};
Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

}  // namespace

double pixel_footprint_cdf(double d, double a, double b, double s, double* density, double* d_ds) {
  return edge_cdf(d, Spread{a, b, s, std::sqrt(a * a + b * b)}, density, d_ds);
}

double thinnest_band_px(const Eigen::Matrix3d& K, const marker::Geometry& g, const Eigen::Isometry3d& cam_T_landmark) {
  const Eigen::Matrix3d H = plane_to_pixel(K, cam_T_landmark);
  const Eigen::Vector3d c = H.col(2);  // the centre's image (homogeneous)
  if (c.z() <= 0) return 0;
  // d(pixel)/d(plane) at the centre and its smallest singular value.
  const double smin = singular_values(homography_jacobian(H, c)).first;
  return std::min(g.s(g.frame_stroke), g.s(g.margin)) * smin;
}

std::vector<Eigen::Vector2i> photometric_pixels(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                                const Eigen::Isometry3d& cam_T_landmark, double sigma_px, int max_pixels,
                                                bool qr_level) {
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
  // (Padded by the pixels beyond the rim, below: kPhotometricBeyondRimSigmas footprints, at least 1 px each.)
  const double footprint_px = std::max(1.0, std::sqrt(sigma_px * sigma_px + 1.0 / 12));
  const double pad = std::ceil(kPhotometricBeyondRimSigmas * footprint_px) + 1;
  u0 -= pad, v0 -= pad, u1 += pad, v1 += pad;
  const int iu0 = std::max(0, static_cast<int>(std::floor(u0))), iu1 = std::min(gray.cols - 1, static_cast<int>(std::ceil(u1)));
  const int iv0 = std::max(0, static_cast<int>(std::floor(v0))), iv1 = std::min(gray.rows - 1, static_cast<int>(std::ceil(v1)));
  if (iu0 > iu1 || iv0 > iv1) return out;
  // Outside the QR symbol by 2.5 footprint sigmas (its modules are not modelled) and inside the disc.
  // Where there are more such pixels than max_pixels, those nearest to the pattern's edges: the flat
  // parts of the bands only set the levels, and a uniform subsample of a large disc (every 5th-7th
  // row and column at 100 px) keeps too few of the edges' pixels; where even the pixels within
  // kEdgeBandSigmas footprint sigmas (at least 1 px) of an edge are more, a uniform random sample of
  // those. Distances are measured in the plane against the coarsest footprint over the disc (the
  // largest singular value of d(plane)/d(pixel) on its rim): in the image they are then at least as
  // near as said, nearer across the foreshortened direction.
  const double m_per_px = t.norm() / K(0, 0);
  const double aq = 0.5 * g.s(g.qr_side);
  const double clear = qr_level ? -1.0 : aq + 2.5 * std::max(1.0, sigma_px) * m_per_px;
  double smax = 0;
  for (int k = 0; k < 16; ++k) {
    const double a = 2 * M_PI * k / 16;
    const Eigen::Vector3d p = H * Eigen::Vector3d(Rp * std::cos(a), Rp * std::sin(a), 1.0);
    smax = std::max(smax, singular_values(homography_jacobian(Hinv, Hinv * (p / p.z()))).second);
  }
  const double Ro = g.s(g.ring_outer_radius), Ri = g.s(g.ring_inner_radius), Rn = g.s(g.notch_outer_radius);
  const double ao = 0.5 * g.side(), ai = ao - g.s(g.frame_stroke);
  const double sn = std::sin(g.notch_half_angle), cn = std::cos(g.notch_half_angle);
  // And beyond the rim by kPhotometricBeyondRimSigmas footprint sigmas (at least as many pixels):
  // the surroundings' own pixels fix the background levels (Model), which the rim's blurred tail
  // alone confounds with the rim's place.
  const double beyond = kPhotometricBeyondRimSigmas * footprint_px * smax;
  struct Candidate {
    Eigen::Vector2i at;
    double edge_px;  // distance to the nearest edge
  };
  std::vector<Candidate> disc;
  for (int v = iv0; v <= iv1; ++v) {
    for (int u = iu0; u <= iu1; ++u) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(u, v, 1.0);
      if (w.z() == 0) continue;
      const double x = w.x() / w.z(), y = w.y() / w.z();
      const double r = std::sqrt(x * x + y * y), cheb = std::max(std::abs(x), std::abs(y));
      if (r >= Rp + beyond || cheb <= clear) continue;
      double d = std::min({std::abs(r - Ro), std::abs(r - Ri), std::abs(Rp - r), std::abs(cheb - ao), std::abs(cheb - ai)});
      if (qr_level) d = std::min(d, std::abs(cheb - aq));
      if (x > 0) {
        const double dn = x * sn - std::abs(y) * cn;  // > 0 inside the notch's wedge
        if (dn > -d) d = std::min(d, std::abs(r - Rn));
        if (r > Ri - d && r < Rn + d) d = std::min(d, std::abs(dn));
      }
      disc.push_back({Eigen::Vector2i(u, v), d / smax});
    }
  }
  const auto n_max = static_cast<std::size_t>(std::max(0, max_pixels));
  if (disc.size() > n_max) {
    const double band_px = std::max(1.0, kEdgeBandSigmas * std::sqrt(sigma_px * sigma_px + 1.0 / 12));
    const auto in_band = std::partition(disc.begin(), disc.end(), [&](const Candidate& c) { return c.edge_px <= band_px; });
    const auto n_band = static_cast<std::size_t>(in_band - disc.begin());
    if (n_band <= n_max) {
      std::nth_element(in_band, disc.begin() + n_max, disc.end(),
                       [](const Candidate& a, const Candidate& b) { return a.edge_px < b.edge_px; });
      disc.resize(n_max);
    } else {
      // A fixed hash of the pixel's position: the same pixels for every call (both branches are
      // compared on one sample), and no regular pattern to alias with the rows.
      const double keep = static_cast<double>(n_max) / n_band;
      const auto threshold = static_cast<std::uint64_t>(keep * 18446744073709551615.0);
      disc.erase(std::remove_if(disc.begin(), disc.end(),
                                [&](const Candidate& c) {
                                  if (c.edge_px > band_px) return true;
                                  std::uint64_t h = (static_cast<std::uint64_t>(c.at.x()) << 32) ^ static_cast<std::uint64_t>(c.at.y());
                                  h += 0x9e3779b97f4a7c15ULL;  // splitmix64's finaliser
                                  h = (h ^ (h >> 30)) * 0xbf58476d1ce4e5b9ULL;
                                  h = (h ^ (h >> 27)) * 0x94d049bb133111ebULL;
                                  h ^= h >> 31;
                                  return h > threshold;
                                }),
                 disc.end());
    }
  }
  out.reserve(disc.size());
  for (const auto& c : disc) out.push_back(c.at);
  return out;
}

PhotometricResult refine_photometric(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                     const std::vector<Eigen::Vector2i>& pixels, double contrast,
                                     const Eigen::Isometry3d& initial, double sigma_px,
                                     const PhotometricOptions& options) {
  const bool shading = options.shading, pixel_box = options.pixel_box;
  PhotometricResult out;
  if (options.background_sectors < 1 || options.background_sectors > kMaxBgSectors) {
    throw qrl::Error("refine_photometric: background_sectors must be 1.." + std::to_string(kMaxBgSectors));
  }
  if (pixels.size() < 30 || initial.translation().z() <= 0) return out;
  Model m{gray, K, g, pixels};
  m.sectors = options.background_sectors;
  m.huber = std::max(2.0, 0.06 * contrast);
  m.grey.reserve(pixels.size());
  for (const auto& p : pixels) m.grey.push_back(gray.at<uint8_t>(p.y(), p.x()));
  m.shading = shading;
  m.qr_level = options.qr_level;
  m.pixel_box = pixel_box;
  if (shading) {
    const Eigen::Vector3d c = K * initial.translation();
    const double radius_px = K(0, 0) * g.extent_radius() / initial.translation().z();
    for (const auto& p : pixels) {
      m.du.push_back((p.x() - c.x() / c.z()) / radius_px);
      m.dv.push_back((p.y() - c.y() / c.z()) / radius_px);
    }
  }
  {
    const Eigen::Matrix3d Hinv = plane_to_pixel(K, initial).inverse();
    m.sector.reserve(pixels.size());
    m.sector_w.reserve(pixels.size());
    for (const auto& p : pixels) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(p.x(), p.y(), 1.0);
      const double at = (std::atan2(w.y(), w.x()) + M_PI) * (m.sectors / (2 * M_PI));
      const int s0 = std::clamp(static_cast<int>(at), 0, m.sectors - 1);
      m.sector.push_back(s0);
      m.sector_w.push_back(std::clamp(at - s0, 0.0, 1.0));
    }
  }
  Eigen::Isometry3d T = initial;
  // The fit starts from a blur of 0.3 px at least (a smoother cost, a wider basin); with the pixel's
  // box a sharp image's blur is 0, and the fit may take it there.
  const double sigma_min = pixel_box ? kPixelBoxMinSigma : 0.05;
  double sigma = std::max(0.3, sigma_px);
  Workspace& ws = workspace();
  Eval &now = ws.now, &next = ws.next;
  if (!now.at(m, T, sigma)) return out;
  const Fractions& fr = now.fr;
  const Eigen::VectorXd& r = now.r;
  const Basis& lv = now.lv;
  const std::vector<double>&dres = now.dres, &grad = now.grad;
  const std::vector<PlanePoint>& plane = now.plane;
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  const int n = static_cast<int>(pixels.size());
  // (Row-major: the levels' projection below works a pixel's row at a time.)
  ws.J.resize(7 * static_cast<std::size_t>(n));
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor>> J(ws.J.data(), n, 7);
  // J at (T, sigma), from `now`: the pose's 6 columns from the model's gradient in the plane, each
  // pixel's plane point moving with the pose (plane_gradient_along_pose), the blur's from
  // Model::fractions. (The pose's columns were finite differences through 6 perturbed homographies:
  // 0.4-0.5 ms of the 5 ms photometric pose at 3 and 8 m, for the same columns.)
  const auto jacobian = [&]() {
    // d(model)/d(fraction) per pixel: each ink's level (with its shading), the background's.
    std::vector<double>&c_ring = ws.c_ring, &c_frame = ws.c_frame, &c_bg = ws.c_bg;
    c_ring.resize(n), c_frame.resize(n), c_bg.resize(n);
    for (int k = 0; k < n; ++k) {
      const double light = shading ? lv(5) * m.du[k] + lv(6) * m.dv[k] : 0.0;
      c_ring[k] = lv(3) + light;
      c_frame[k] = lv(4) + light;
      const Model::Nodes nd = m.nodes(k);
      c_bg[k] = lv(nd.i0) * (1 - nd.w) + lv(nd.i1) * nd.w;
    }
    for (int k = 0; k < n; ++k) {
      const double* gk = grad.data() + kGrad * k;
      const PlanePoint& pp = plane[k];
      const Eigen::RowVector2d G(c_ring[k] * gk[0] + c_frame[k] * gk[2] + c_bg[k] * gk[4] + lv(7) * gk[9],
                                 c_ring[k] * gk[1] + c_frame[k] * gk[3] + c_bg[k] * gk[5] + lv(7) * gk[10]);
      J.row(k).head<6>() = plane_gradient_along_pose(K, T, pixels[k].cast<double>(), pp.p, pp.J, G);
      J(k, 6) = c_ring[k] * gk[6] + c_frame[k] * gk[7] + c_bg[k] * gk[8] + lv(7) * gk[11];
    }
    // The levels follow the pose and the blur (variable projection): to first order the columns
    // lose their part that the levels' basis can absorb (Kaufman's approximation; without it the
    // columns were 10-50% off the finite differences of the projected residuals, with it 0.1-1%).
    // The levels are a plain least-squares fit, so the projection is unweighted, then the Huber
    // weights' derivatives apply.
    // (B sparse: Model::Row.)
    Eigen::Matrix<double, kLevels, kLevels> BtB = Eigen::Matrix<double, kLevels, kLevels>::Zero();
    Eigen::Matrix<double, kLevels, 7> BtJ = Eigen::Matrix<double, kLevels, 7>::Zero();
    // (Each row made twice rather than stored: a buffer of them, ~0.5 MB at 4800 pixels, is a fresh
    // mmap and its page faults on every call, 2-3 ms a frame under glibc's default thresholds.)
    for (int k = 0; k < n; ++k) {
      const Model::Row a = m.basis(k, fr);
      Model::accumulate(a, 0.0, BtB, nullptr);
      BtJ.topRows<kBg0>() += a.d * J.row(k);
      if (a.b0 != 0) BtJ.row(a.s0) += a.b0 * J.row(k);
      if (a.b1 != 0) BtJ.row(a.s1) += a.b1 * J.row(k);
    }
    BtB = BtB.selfadjointView<Eigen::Lower>();
    BtB.diagonal() += Basis::Constant(1e-9 * n);
    const Eigen::Matrix<double, kLevels, 7> X = BtB.ldlt().solve(BtJ);
    for (int k = 0; k < n; ++k) {
      const Model::Row a = m.basis(k, fr);
      J.row(k) -= a.d.transpose() * X.topRows<kBg0>() + a.b0 * X.row(a.s0) + a.b1 * X.row(a.s1);
    }
    for (int k = 0; k < n; ++k) J.row(k) *= dres[k];
  };
  Eigen::Matrix<double, 7, 7> A;
  bool have_A = false;
  // Converged: a step whose decrease of the cost, predicted by the linearised model or achieved, is
  // under `converged` noise variances (kPhotometricConverged: a step under 0.1 standard deviations
  // of the fit's own covariance, itself under the correlated residuals' true error). A smaller step
  // is not tried: at the optimum every try failed (a fit's last iteration took 8 residual
  // evaluations, each at a larger damping, for a predicted gain of 5e-4 noise variances).
  const double dof = std::max(1, n - 10);
  const double converged = options.converged;
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    jacobian();
    A = J.transpose() * J;
    have_A = true;
    const Eigen::Matrix<double, 7, 1> gradient = J.transpose() * r;
    bool improved = false, done = false;
    for (int tries = 0; tries < 8; ++tries) {
      Eigen::Matrix<double, 7, 7> Ad = A;
      Ad.diagonal() += lambda * A.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 7, 1> step = -Ad.ldlt().solve(gradient);
      // |r + J step|^2 = cost + 2 g.step + step' A step, to first order in the step.
      const double predicted = -(2 * gradient.dot(step) + step.dot(A * step));
      if (predicted < converged * cost / dof) {
        done = true;
        break;
      }
      const Eigen::Isometry3d Tn = pose::perturbed(T, step.head<6>());
      const double sn = std::clamp(sigma + step(6), sigma_min, 6.0);
      ++out.tried_steps;
      if (next.at(m, Tn, sn) && next.r.squaredNorm() < cost) {
        done = cost - next.r.squaredNorm() < converged * cost / dof;
        T = Tn;
        sigma = sn;
        std::swap(now, next);
        cost = r.squaredNorm();
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        out.iterations = iter + 1;
        break;
      }
      lambda *= 10;
    }
    if (!improved || done) break;
  }
  // The covariance from the last iteration's J^T J (at the pose, or one small step away: not
  // recomputed).
  if (!have_A) {
    jacobian();
    A = J.transpose() * J;
  }
  Eigen::FullPivLU<Eigen::Matrix<double, 7, 7>> lu(A);
  if (!lu.isInvertible()) return out;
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
