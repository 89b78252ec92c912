// Small geometric helpers of the detector: bilinear sampling, ellipses and their conics.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"

namespace qrl::detect::internal {

double sample(const cv::Mat& gray, double u, double v) {
  if (!(u >= 0.0 && v >= 0.0 && u <= gray.cols - 1.0 && v <= gray.rows - 1.0)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  int x0 = std::min(static_cast<int>(u), gray.cols - 2);
  int y0 = std::min(static_cast<int>(v), gray.rows - 2);
  if (gray.cols < 2 || gray.rows < 2) return gray.at<uint8_t>(0, 0);
  double fx = u - x0, fy = v - y0;
  const uint8_t* r0 = gray.ptr<uint8_t>(y0) + x0;
  const uint8_t* r1 = gray.ptr<uint8_t>(y0 + 1) + x0;
  double top = r0[0] + fx * (r0[1] - r0[0]);
  double bot = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bot - top);
}

Eigen::Matrix3d ellipse_conic(const Ellipse& e) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  Eigen::Matrix2d R;
  R << c, -s, s, c;
  Eigen::Matrix2d M = R * Eigen::Vector2d(1.0 / (e.semi_major * e.semi_major), 1.0 / (e.semi_minor * e.semi_minor))
                              .asDiagonal() *
                      R.transpose();
  Eigen::Matrix3d C;
  C.topLeftCorner<2, 2>() = M;
  Eigen::Vector2d mc = -M * e.center;
  C.topRightCorner<2, 1>() = mc;
  C.bottomLeftCorner<1, 2>() = mc.transpose();
  C(2, 2) = e.center.dot(M * e.center) - 1.0;
  return C;
}

Eigen::Vector2d ellipse_point(const Ellipse& e, double phi, Eigen::Vector2d* normal) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  const Eigen::Vector2d u(c, s), w(-s, c);
  const double x = e.semi_major * std::cos(phi), y = e.semi_minor * std::sin(phi);
  if (normal) {
    Eigen::Vector2d n = u * (x / (e.semi_major * e.semi_major)) + w * (y / (e.semi_minor * e.semi_minor));
    *normal = n.normalized();
  }
  return e.center + u * x + w * y;
}

double ellipse_distance(const Ellipse& e, const Eigen::Vector2d& p) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  const Eigen::Vector2d d = p - e.center;
  const double x = c * d.x() + s * d.y(), y = -s * d.x() + c * d.y();
  const double q = std::sqrt((x * x) / (e.semi_major * e.semi_major) + (y * y) / (e.semi_minor * e.semi_minor));
  if (q < 1e-12) return e.semi_minor;
  return (q - 1.0) * d.norm() / q;
}

std::optional<EdgeHit> find_edge(const cv::Mat& gray, const Eigen::Vector2d& p, const Eigen::Vector2d& n, double s0,
                                 double s1, double step) {
  const int n_samples = static_cast<int>(std::floor((s1 - s0) / step)) + 1;
  if (n_samples < 5 || n_samples > 4096) return std::nullopt;
  double buf[4096];
  for (int k = 0; k < n_samples; ++k) {
    const Eigen::Vector2d q = p + (s0 + k * step) * n;
    buf[k] = sample(gray, q.x(), q.y());
    if (std::isnan(buf[k])) return std::nullopt;
  }
  // Derivative over one pixel: samples k - h and k + h with h = 1 / (2 step).
  const int h = std::max(1, static_cast<int>(std::lround(0.5 / step)));
  int best = -1;
  double best_d = 0;
  std::vector<double> d(n_samples, 0.0);
  for (int k = h; k < n_samples - h; ++k) {
    d[k] = (buf[k + h] - buf[k - h]) / (2.0 * h * step);
    if (d[k] > best_d) {
      best_d = d[k];
      best = k;
    }
  }
  if (best < 0) return std::nullopt;
  // Centroid of the derivative's peak (where it stays above a quarter of its maximum): unbiased for
  // a symmetric blur, and unlike a parabola it is not fooled by the flat top that bilinear
  // interpolation gives an edge aligned with the pixel grid.
  int lo = best, hi = best;
  while (lo - 1 >= h && d[lo - 1] > 0.25 * best_d) --lo;
  while (hi + 1 < n_samples - h && d[hi + 1] > 0.25 * best_d) ++hi;
  double sw = 0, sk = 0;
  for (int k = lo; k <= hi; ++k) {
    const double w = d[k] - 0.25 * best_d;
    sw += w;
    sk += w * k;
  }
  const double offset = sw > 0 ? sk / sw - best : 0.0;
  return EdgeHit{s0 + (best + offset) * step, best_d};
}

namespace {
std::optional<Ellipse> direct_fit(const std::vector<Eigen::Vector2d>& pts) {
  if (pts.size() < 6) return std::nullopt;
  std::vector<cv::Point2f> cv_pts;
  cv_pts.reserve(pts.size());
  for (const auto& p : pts) cv_pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  cv::RotatedRect box = cv::fitEllipseDirect(cv_pts);
  if (!(box.size.width > 0 && box.size.height > 0) || !std::isfinite(box.center.x)) return std::nullopt;
  Ellipse e;
  e.center = Eigen::Vector2d(box.center.x, box.center.y);
  double a = box.size.width / 2.0, b = box.size.height / 2.0;
  double ang = box.angle * M_PI / 180.0;
  if (b > a) {
    std::swap(a, b);
    ang += M_PI / 2.0;
  }
  e.semi_major = a;
  e.semi_minor = b;
  e.angle = std::remainder(ang, M_PI);
  return e;
}
}  // namespace

std::optional<Ellipse> fit_ellipse(std::vector<Eigen::Vector2d>& points, double max_residual_px,
                                   std::vector<Eigen::Vector2d>* inliers) {
  std::vector<Eigen::Vector2d> cur = points;
  std::optional<Ellipse> e;
  for (int iter = 0; iter < 4; ++iter) {
    e = direct_fit(cur);
    if (!e) return std::nullopt;
    // Residuals against the fit; robust scale from the median.
    std::vector<double> r;
    r.reserve(points.size());
    for (const auto& p : points) r.push_back(std::abs(ellipse_distance(*e, p)));
    std::vector<double> sorted = r;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double med = sorted[sorted.size() / 2];
    const double thresh = std::min(max_residual_px, std::max(3.0 * 1.4826 * med, 0.15));
    std::vector<Eigen::Vector2d> next;
    for (size_t i = 0; i < points.size(); ++i)
      if (r[i] <= thresh) next.push_back(points[i]);
    if (next.size() < 6) return std::nullopt;
    if (next.size() == cur.size()) break;
    cur.swap(next);
  }
  e = direct_fit(cur);
  if (!e) return std::nullopt;
  double ss = 0;
  for (const auto& p : cur) ss += std::pow(ellipse_distance(*e, p), 2);
  e->fit_rms_px = std::sqrt(ss / cur.size());
  e->points = static_cast<int>(cur.size());
  if (inliers) *inliers = cur;
  return e;
}

std::optional<Eigen::Vector2d> concentric_center(const Eigen::Matrix3d& outer, const Eigen::Matrix3d& inner) {
  // Normalise the conics' scale so that the eigenvalues are comparable.
  Eigen::Matrix3d C1 = outer / outer.norm(), C2 = inner / inner.norm();
  Eigen::FullPivLU<Eigen::Matrix3d> lu(C1);
  if (!lu.isInvertible()) return std::nullopt;
  Eigen::Matrix3d C1inv = lu.inverse();
  Eigen::EigenSolver<Eigen::Matrix3d> es(C1inv * C2);
  Eigen::Vector3d ev = es.eigenvalues().real();
  // The double eigenvalue: the closest pair.
  int bi = 0, bj = 1;
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (std::abs(ev[i] - ev[j]) < best) {
        best = std::abs(ev[i] - ev[j]);
        bi = i;
        bj = j;
      }
  const double lambda = 0.5 * (ev[bi] + ev[bj]);
  Eigen::Matrix3d D = C2 - lambda * C1;
  D = 0.5 * (D + D.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> sd(D);
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(sd.eigenvalues()[i]) > std::abs(sd.eigenvalues()[k])) k = i;
  Eigen::Vector3d l = sd.eigenvectors().col(k);  // vanishing line
  Eigen::Vector3d c = C1inv * l;                 // its pole
  if (std::abs(c.z()) < 1e-12) return std::nullopt;
  Eigen::Vector2d center = c.head<2>() / c.z();
  if (!center.allFinite()) return std::nullopt;
  return center;
}

}  // namespace qrl::detect::internal
