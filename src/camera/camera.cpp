// Pinhole + plumb_bob camera model (see include/qrlandmark/camera.hpp for the equations).
#include "qrlandmark/camera.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <sstream>

#include "qrlandmark/common.hpp"

namespace qrl::camera {
namespace {

bool all_finite(const auto& m) { return m.allFinite(); }

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// The affine map taking pixels of a width x height image to pixels of new_w x new_h, keeping the
// image's outer corner (-0.5, -0.5) fixed (pixel centres at integers).
Eigen::Matrix3d resize_map(int w, int h, int new_w, int new_h) {
  const double sx = static_cast<double>(new_w) / w, sy = static_cast<double>(new_h) / h;
  Eigen::Matrix3d a;
  a << sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1;
  return a;
}

// True when the radial part r (1 + k1 r^2 + k2 r^4 + k3 r^6) increases monotonically on [0, r]: its
// derivative g(s) = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 (s = r^2) stays positive on [0, r^2]. A cubic
// is positive on an interval iff it is at the ends and at the critical points inside.
bool radial_monotonic(const std::array<double, 5>& d, double r2) {
  const double k1 = d[0], k2 = d[1], k3 = d[4];
  const auto g = [&](double s) { return 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + 7.0 * k3 * s)); };
  if (!(g(r2) > 0.0)) return false;
  // g'(s) = 3 k1 + 10 k2 s + 21 k3 s^2.
  const double a = 21.0 * k3, b = 10.0 * k2, c = 3.0 * k1;
  double roots[2];
  int n = 0;
  if (a == 0.0) {
    if (b != 0.0) roots[n++] = -c / b;
  } else {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      if (q != 0.0) roots[n++] = q / a;
      roots[n++] = q != 0.0 ? c / q : -b / (2.0 * a);
    }
  }
  for (int i = 0; i < n; ++i) {
    if (roots[i] > 0.0 && roots[i] < r2 && !(g(roots[i]) > 0.0)) return false;
  }
  return true;
}

}  // namespace

bool Camera::has_distortion() const {
  for (double d : dist) {
    if (d != 0.0) return true;
  }
  return false;
}

std::string Camera::validate() const {
  if (width <= 0 || height <= 0) {
    return "image size " + std::to_string(width) + "x" + std::to_string(height) + " is not positive";
  }
  if (!all_finite(K)) return "camera matrix K has a NaN or infinite entry";
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0) {
    return "camera matrix K is not upper triangular (K[1][0], K[2][0], K[2][1] must be 0)";
  }
  if (K(2, 2) != 1.0) return "camera matrix K[2][2] is " + num(K(2, 2)) + ", not 1";
  if (!(fx() > 0.0)) return "focal length fx = " + num(fx()) + " is not positive";
  if (!(fy() > 0.0)) return "focal length fy = " + num(fy()) + " is not positive";
  if (cx() < -0.5 || cx() > width - 0.5 || cy() < -0.5 || cy() > height - 0.5) {
    return "principal point (" + num(cx()) + ", " + num(cy()) + ") lies outside the " +
           std::to_string(width) + "x" + std::to_string(height) + " image";
  }
  for (std::size_t i = 0; i < dist.size(); ++i) {
    if (!std::isfinite(dist[i])) return "distortion coefficient " + std::to_string(i) + " is NaN or infinite";
  }
  if (!all_finite(rectification)) return "rectification matrix has a NaN or infinite entry";
  if (!(rectification.transpose() * rectification).isApprox(Eigen::Matrix3d::Identity(), 1e-6) ||
      rectification.determinant() <= 0.0) {
    return "rectification matrix is not a rotation";
  }
  if (projection) {
    const auto& p = *projection;
    if (!all_finite(p)) return "projection matrix has a NaN or infinite entry";
    if (p(2, 0) != 0.0 || p(2, 1) != 0.0 || p(2, 2) != 1.0 || p(2, 3) != 0.0) {
      return "projection matrix's last row is not (0, 0, 1, 0)";
    }
    if (!(p(0, 0) > 0.0) || !(p(1, 1) > 0.0)) return "projection matrix has a non-positive focal length";
    // Without rectification or distortion the image is already rectified: P must be [K | 0].
    if (rectification.isIdentity(1e-12) && !has_distortion()) {
      const double tol = 1e-6 * std::max(1.0, fx());
      if ((p.leftCols<3>() - K).cwiseAbs().maxCoeff() > tol || std::abs(p(0, 3)) > tol ||
          std::abs(p(1, 3)) > tol) {
        return "projection matrix is not [K | 0] although the camera has no rectification and no distortion";
      }
    }
  }
  return {};
}

Eigen::Vector2d Camera::to_pixel(const Eigen::Vector2d& n) const {
  return {fx() * n.x() + skew() * n.y() + cx(), fy() * n.y() + cy()};
}

Eigen::Vector2d Camera::to_normalised(const Eigen::Vector2d& px) const {
  const double y = (px.y() - cy()) / fy();
  return {(px.x() - cx() - skew() * y) / fx(), y};
}

Eigen::Vector2d Camera::distort(const Eigen::Vector2d& n) const {
  const auto [k1, k2, p1, p2, k3] = dist;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

Eigen::Matrix2d Camera::distort_jacobian(const Eigen::Vector2d& n) const {
  const auto [k1, k2, p1, p2, k3] = dist;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
  Eigen::Matrix2d j;
  const double cross = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
  j(0, 0) = radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x;
  j(0, 1) = cross;
  j(1, 0) = cross;
  j(1, 1) = radial + 2.0 * y * y * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x;
  return j;
}

Undistorted Camera::undistort(const Eigen::Vector2d& xd) const {
  Undistorted out;
  out.point = xd;
  if (!has_distortion()) {
    out.converged = xd.allFinite();
    return out;
  }
  if (!xd.allFinite()) return out;
  constexpr int kMaxIterations = 50;
  constexpr double kTolerance = 1e-12;
  Eigen::Vector2d x = xd;
  Eigen::Vector2d f = distort(x) - xd;
  double residual = f.norm();
  int it = 0;
  for (; it < kMaxIterations && residual > 1e-15; ++it) {
    const Eigen::Matrix2d j = distort_jacobian(x);
    const double det = j.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-300) break;
    const Eigen::Vector2d step = j.inverse() * f;
    // Backtracking keeps each step a descent on |f| (plain Newton can overshoot at large radii).
    double t = 1.0;
    Eigen::Vector2d x_new;
    double r_new = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 30; ++k, t *= 0.5) {
      x_new = x - t * step;
      r_new = (distort(x_new) - xd).norm();
      if (r_new < residual) break;
    }
    if (!(r_new < residual)) break;  // no progress: stalled at the numerical floor or at a fold
    x = x_new;
    f = distort(x) - xd;
    residual = r_new;
  }
  out.point = x;
  out.iterations = it;
  out.residual = residual;
  // A root beyond the radius where the lens model folds back is not the physical inverse.
  out.converged = residual <= kTolerance && distort_jacobian(x).determinant() > 0.0 &&
                  radial_monotonic(dist, x.squaredNorm());
  return out;
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& p) const {
  if (!(p.z() > 0.0)) {
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan};
  }
  return to_pixel(distort(p.head<2>() / p.z()));
}

std::optional<Eigen::Vector2d> Camera::try_project(const Eigen::Vector3d& p) const {
  if (!(p.z() > 0.0) || !p.allFinite()) return std::nullopt;
  return project(p);
}

Eigen::Matrix<double, 2, 3> Camera::project_jacobian(const Eigen::Vector3d& p) const {
  const double iz = 1.0 / p.z();
  const Eigen::Vector2d n = p.head<2>() * iz;
  Eigen::Matrix<double, 2, 3> dn_dp;
  dn_dp << iz, 0, -n.x() * iz, 0, iz, -n.y() * iz;
  Eigen::Matrix2d dpx_dd;
  dpx_dd << fx(), skew(), 0, fy();
  return dpx_dd * distort_jacobian(n) * dn_dp;
}

Undistorted Camera::undistort_pixel(const Eigen::Vector2d& px) const {
  Undistorted u = undistort(to_normalised(px));
  u.point = to_pixel(u.point);
  return u;
}

Eigen::Vector3d Camera::unproject(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d n = undistort(to_normalised(px)).point;
  return Eigen::Vector3d(n.x(), n.y(), 1.0).normalized();
}

bool Camera::is_inside(const Eigen::Vector2d& px, double margin) const {
  return px.x() >= margin - 0.5 && px.x() <= width - 0.5 - margin && px.y() >= margin - 0.5 &&
         px.y() <= height - 0.5 - margin;
}

double Camera::horizontal_fov() const {
  const Eigen::Vector3d a = unproject({-0.5, cy()}), b = unproject({width - 0.5, cy()});
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0));
}

double Camera::vertical_fov() const {
  const Eigen::Vector3d a = unproject({cx(), -0.5}), b = unproject({cx(), height - 0.5});
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0));
}

Camera Camera::scaled(int new_width, int new_height) const {
  if (new_width <= 0 || new_height <= 0) {
    throw Error("Camera::scaled: size " + std::to_string(new_width) + "x" + std::to_string(new_height) +
                " is not positive");
  }
  const Eigen::Matrix3d a = resize_map(width, height, new_width, new_height);
  Camera c = *this;
  c.width = new_width;
  c.height = new_height;
  c.K = a * K;
  c.K(1, 0) = c.K(2, 0) = c.K(2, 1) = 0.0;  // exact zeros, not rounding residue
  c.K(2, 2) = 1.0;
  if (projection) c.projection = a * *projection;
  return c;
}

Camera paper_camera() { return Camera{}; }

}  // namespace qrl::camera
