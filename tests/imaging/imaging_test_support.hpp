// Measurements on rendered images for the imaging tests: sub-pixel edges, line fits, areas.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::imaging::test {

// A 93-byte object payload (the paper's table 1): QR version 6, 41 modules.
inline const std::string kObjectPayload =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

inline double shoelace(const std::vector<Eigen::Vector2d>& poly) {
  double a = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const auto& p = poly[i];
    const auto& q = poly[(i + 1) % poly.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return std::abs(a) / 2;
}

// Projected square of half side h (plane z = 0) in the image, with distortion-free camera.
inline std::vector<Eigen::Vector2d> projected_square(const camera::Camera& cam,
                                                     const Eigen::Isometry3d& c_T_o, double h) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& [x, y] : {std::pair{-h, -h}, {-h, h}, {h, h}, {h, -h}})
    out.push_back(cam.project(c_T_o * Eigen::Vector3d(x, y, 0)));
  return out;
}

// Plane point (o frame) seen through pixel (u, v) of a distortion-free camera.
inline Eigen::Vector2d plane_point(const camera::Camera& cam, const Eigen::Isometry3d& c_T_o, double u,
                                   double v) {
  const Eigen::Vector3d ray(cam.to_normalised({u, v}).x(), cam.to_normalised({u, v}).y(), 1.0);
  const Eigen::Vector3d n = c_T_o.linear().col(2);
  const double lambda = n.dot(c_T_o.translation()) / n.dot(ray);
  const Eigen::Vector3d p = c_T_o.inverse() * (lambda * ray);
  return p.head<2>();
}

// Total least-squares line through points, refitted once without > 3 sigma residuals.
struct Line {
  Eigen::Vector2d point, dir;  // dir unit
  double rms = 0;
};
inline Line fit_line(const std::vector<Eigen::Vector2d>& pts) {
  std::vector<Eigen::Vector2d> use = pts;
  Line l;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : use) mean += p;
    mean /= static_cast<double>(use.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& p : use) cov += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
    l.point = mean;
    l.dir = es.eigenvectors().col(1);
    const Eigen::Vector2d normal(-l.dir.y(), l.dir.x());
    double ss = 0;
    for (const auto& p : use) ss += std::pow(normal.dot(p - mean), 2);
    l.rms = std::sqrt(ss / static_cast<double>(use.size()));
    if (pass == 0) {
      std::vector<Eigen::Vector2d> kept;
      for (const auto& p : use) {
        if (std::abs(normal.dot(p - mean)) <= 3 * l.rms + 1e-12) kept.push_back(p);
      }
      use = kept;
    }
  }
  return l;
}

inline Eigen::Vector2d intersect(const Line& a, const Line& b) {
  Eigen::Matrix2d m;
  m << a.dir, -b.dir;
  const Eigen::Vector2d st = m.colPivHouseholderQr().solve(b.point - a.point);
  return a.point + st.x() * a.dir;
}

// Sub-pixel positions of the frame's outer edge along the side from corner a to corner b, one per
// scan line (rows for a steep side, columns otherwise), by integrating the coverage across the edge:
// exact for a straight edge between uniform paper and uniform ink. `inner_a/b` are the ends of the
// matching inner edge (limits the window to the stroke). `predict` (optional) gives the expected
// crossing of each scan line (defaults to the straight line a-b).
inline std::vector<Eigen::Vector2d> edge_points(const cv::Mat& img, const Eigen::Vector2d& a,
                                                const Eigen::Vector2d& b, const Eigen::Vector2d& inner_a,
                                                const Eigen::Vector2d& inner_b, const Eigen::Vector2d& centre,
                                                double paper, double ink, double trim = 0.15) {
  std::vector<Eigen::Vector2d> out;
  const Eigen::Vector2d d = b - a;
  const bool rows = std::abs(d.y()) >= std::abs(d.x());  // scan along x on each row
  const int i0 = static_cast<int>(std::ceil(rows ? std::min(a.y(), b.y()) : std::min(a.x(), b.x())));
  const int i1 = static_cast<int>(std::floor(rows ? std::max(a.y(), b.y()) : std::max(a.x(), b.x())));
  const int len = i1 - i0;
  for (int i = i0 + static_cast<int>(trim * len); i <= i1 - static_cast<int>(trim * len); ++i) {
    // Crossing of the scan line with the outer and inner edges (straight-line prediction).
    const auto cross = [&](const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
      const Eigen::Vector2d e = q - p;
      const double t = rows ? (i - p.y()) / e.y() : (i - p.x()) / e.x();
      return rows ? p.x() + t * e.x() : p.y() + t * e.y();
    };
    const double outer = cross(a, b), inner = cross(inner_a, inner_b);
    const double c = rows ? centre.x() : centre.y();
    const int sgn = inner > outer ? 1 : -1;  // direction from paper into the stroke
    (void)c;
    // Window: 3 px of paper before the edge to the middle of the stroke.
    const double mid = (outer + inner) / 2;
    const int start = static_cast<int>(std::lround(outer)) - 3 * sgn;
    const int stop = static_cast<int>(std::lround(mid));
    double covered = 0;
    for (int j = start; j != stop + sgn; j += sgn) {
      const double v = rows ? img.at<std::uint8_t>(i, j) : img.at<std::uint8_t>(j, i);
      covered += (paper - v) / (paper - ink);
    }
    // Ink spans from the edge to the far side of pixel `stop`.
    const double edge = stop + 0.5 * sgn - sgn * covered;
    out.push_back(rows ? Eigen::Vector2d(edge, i) : Eigen::Vector2d(i, edge));
  }
  return out;
}

// The 4 outer corners measured from a sharp render: edge points on each side, line fits,
// intersections. Returns them in the order of truth.corners_px (P1..P4).
inline std::array<Eigen::Vector2d, 4> measure_corners(const cv::Mat& img, const camera::Camera& cam,
                                                      const marker::Pattern& pattern,
                                                      const Eigen::Isometry3d& c_T_o, double paper,
                                                      double ink, double* worst_rms = nullptr) {
  const marker::Geometry& g = pattern.geometry();
  const double h_out = g.side() / 2, h_in = g.s(g.frame_side - 2 * g.frame_stroke) / 2;
  const auto outer = projected_square(cam, c_T_o, h_out);
  const auto inner = projected_square(cam, c_T_o, h_in);
  const Eigen::Vector2d centre = cam.project(c_T_o.translation());
  std::array<Line, 4> lines;
  for (int s = 0; s < 4; ++s) {
    const int t = (s + 1) % 4;
    const auto pts = edge_points(img, outer[s], outer[t], inner[s], inner[t], centre, paper, ink);
    lines[s] = fit_line(pts);
    if (worst_rms) *worst_rms = std::max(*worst_rms, lines[s].rms);
  }
  std::array<Eigen::Vector2d, 4> corners;
  for (int k = 0; k < 4; ++k)
    corners[k] = intersect(lines[(k + 3) % 4], lines[k]);  // sides k-1 and k meet at corner k
  return corners;
}

}  // namespace qrl::imaging::test
