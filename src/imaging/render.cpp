// The renderer: area integration of the analytic landmark pattern through the camera model.
//
// Per frame: (1) every landmark's projected bounding box; (2) the rays of the pixel-corner lattice
// over the union of the boxes (undistorted once per corner); (3) per landmark, the homogeneous plane
// point of every lattice ray, and per lattice point the nearest hit (class = landmark and ink);
// (4) per pixel: one value when the four corners agree and nothing can hide between them; the exact
// coverage of a single (straight or gently curved) edge; sub-cells treated the same way when the
// pixel's footprint exceeds the coarse features; correlated multi-jittered samples otherwise.
// Landmark coverage carries its ink level, background coverage the background pixel, so the pixel
// is the area average of the scene. docs/imaging.md explains why each step is exact.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "internal.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

using detail::cmj_pattern;
using detail::kPatternVariants;

constexpr int kInks = 3;  // Paper, Black, Ring (Outside is "no hit")

struct Prepared {
  const marker::Pattern* pattern = nullptr;
  int scene_index = 0;
  Eigen::Matrix3d plane_from_norm;           // (X, Y, W) = M (x_n, y_n, 1): plane point (X/W, Y/W), depth 1/W
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;      // pixel box, inclusive, clipped to the image
  double fine_feature = 0;                   // QR module
  double coarse_feature = 0;                 // the smallest feature outside the QR symbol
  double qr_half = 0;                        // half side of the QR symbol (plane, metres)
  double inner_half = 0;                     // half side of the frame's inner square (plane, metres)
  double frame_half = 0;                     // half side of the frame's outer square (plane, metres)
  bool footprint_test = true;                // false when no pixel's footprint can exceed the finest feature
  // Homogeneous plane point M (n, 1) of a normalised ray.
  Eigen::Vector3d plane_point(const Eigen::Vector2d& n) const {
    return plane_from_norm.col(0) * n.x() + plane_from_norm.col(1) * n.y() + plane_from_norm.col(2);
  }
};

// Radius (normalised) beyond which the radial distortion folds back (d r_d / d r <= 0); inf if never
// within the range a camera can see.
double fold_radius(const camera::Camera& cam) {
  const auto [k1, k2, p1, p2, k3] = cam.dist;
  for (double r = 0.0; r < 10.0; r += 1e-3) {
    const double r2 = r * r;
    if (1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + 7.0 * k3 * r2)) <= 0.0) return r;
  }
  return std::numeric_limits<double>::infinity();
}

Eigen::Isometry3d se3_exp(const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const double theta = w.norm();
  Eigen::Matrix3d wx;
  wx << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  Eigen::Matrix3d v_mat = Eigen::Matrix3d::Identity();
  if (theta > 1e-9) {
    out.linear() = Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
    v_mat += (1.0 - std::cos(theta)) / (theta * theta) * wx +
             (theta - std::sin(theta)) / (theta * theta * theta) * wx * wx;
  } else {
    out.linear() = Eigen::Matrix3d::Identity() + wx;
    v_mat += 0.5 * wx;
  }
  out.translation() = v_mat * v;
  return out;
}

// Conservative pixel box of the landmark's paper disc; false when nothing of it can be seen.
bool pixel_box(const camera::Camera& cam, const Eigen::Isometry3d& c_T_o, double radius, double fold_r,
               Prepared& p) {
  constexpr int kOutline = 64;
  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  bool any_front = false, whole_image = false;
  for (int i = 0; i < kOutline; ++i) {
    const double a = 2.0 * kPi * i / kOutline;
    const Eigen::Vector3d q = c_T_o * Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0.0);
    if (q.z() > 1e-9) any_front = true;
    if (q.z() <= 1e-6) {  // the disc reaches the camera plane: its image is unbounded
      whole_image = true;
      continue;
    }
    const Eigen::Vector2d n = q.head<2>() / q.z();
    if (n.norm() > fold_r) whole_image = true;
    const Eigen::Vector2d px = cam.to_pixel(cam.distort(n));
    umin = std::min(umin, px.x());
    umax = std::max(umax, px.x());
    vmin = std::min(vmin, px.y());
    vmax = std::max(vmax, px.y());
  }
  if (!any_front) return false;
  if (whole_image) {
    p.x0 = 0, p.y0 = 0, p.x1 = cam.width - 1, p.y1 = cam.height - 1;
    return true;
  }
  // Inscribed 64-gon: the ellipse bulges out by at most 0.12% of its size; lens curvature is
  // covered by the percent, pixel-corner sampling by the 2 px.
  const double pad = 2.0 + 0.01 * std::max(umax - umin, vmax - vmin);
  p.x0 = std::max(0, static_cast<int>(std::floor(umin - pad)));
  p.y0 = std::max(0, static_cast<int>(std::floor(vmin - pad)));
  p.x1 = std::min(cam.width - 1, static_cast<int>(std::ceil(umax + pad)));
  p.y1 = std::min(cam.height - 1, static_cast<int>(std::ceil(vmax + pad)));
  return p.x0 <= p.x1 && p.y0 <= p.y1;
}

double smallest_coarse_feature(const marker::Pattern& pattern) {
  const marker::Geometry& g = pattern.geometry();
  const double corner_r = g.side() / std::sqrt(2.0);
  const double quiet = g.s(g.frame_side - 2 * g.frame_stroke - g.qr_side) / 2;
  const double notch_width = g.s(g.ring_inner_radius) * 2.0 * std::sin(g.notch_half_angle);
  return std::min(
      {g.s(g.frame_stroke), quiet, g.s(g.ring_inner_radius) - corner_r,
       g.s(g.ring_outer_radius - g.ring_inner_radius), g.s(g.notch_outer_radius - g.ring_inner_radius),
       g.s(g.ring_outer_radius - g.notch_outer_radius), notch_width, g.margin > 0 ? g.s(g.margin) : 1e300});
}

// What is known about one side of a pixel (shared by the two pixels it separates).
struct SideCache {
  std::uint32_t run = 0;   // the Rasteriser run that filled it (older: unknown, without clearing)
  std::uint16_t mid = 0;   // class at the side's midpoint
  std::uint8_t state = 0;  // 0 unknown, 1 midpoint known, 2 crossing known too
  float t = 0;             // crossing, along +x or +y from the side's first lattice point
};

// Reused between calls (per thread): big buffers allocated once instead of page-faulted per frame.
struct Workspace {
  std::vector<std::uint16_t> cls;
  std::vector<double> best_w;
  std::vector<std::uint8_t> edge;
  std::vector<Eigen::Vector2d> lattice_n;
  std::vector<std::uint8_t> lattice_valid;
  std::vector<SideCache> hside, vside;  // per lattice point: the side to the right and the side below
  std::uint32_t run = 0;                // counts Rasteriser runs (SideCache::run)
  std::vector<std::array<std::int16_t, 2>> code_cell;  // per lattice point: module (row, col), or kNoCell
  std::vector<std::uint8_t> code_inner;                // per lattice point: inside the frame's inner square
  cv::Mat image, layer, alpha;
};
Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

// The rays of the pixel-corner lattice over the union box U, as normalised image points.
struct Lattice {
  int ux0 = 0, uy0 = 0, ux1 = -1, uy1 = -1;  // union of the boxes, pixels, inclusive
  int stride = 0;                            // lattice points per row = ux1 - ux0 + 2
  std::vector<Eigen::Vector2d>& n;
  std::vector<std::uint8_t>& valid;  // 0 where undistortion did not converge
  bool distorted = false;            // else a plane's points are projective-linear across a pixel
  std::size_t at(int lx, int ly) const { return static_cast<std::size_t>(ly - uy0) * stride + (lx - ux0); }
};

Lattice make_lattice(const camera::Camera& cam, int ux0, int uy0, int ux1, int uy1,
                     std::vector<Eigen::Vector2d>& n_buffer, std::vector<std::uint8_t>& valid_buffer) {
  Lattice l{.n = n_buffer, .valid = valid_buffer};
  l.ux0 = ux0, l.uy0 = uy0, l.ux1 = ux1, l.uy1 = uy1;
  l.stride = ux1 - ux0 + 2;
  const int rows = uy1 - uy0 + 2;
  l.n.resize(static_cast<std::size_t>(l.stride) * rows);
  l.valid.assign(l.n.size(), 1);
  const bool distorted = cam.has_distortion();
  l.distorted = distorted;
  for (int ly = uy0; ly <= uy1 + 1; ++ly) {
    // Camera::to_normalised, row by row: y = (v - cy) / fy, x = (u - cx - skew y) / fx.
    const double y = (ly - 0.5 - cam.cy()) / cam.fy(), x0 = cam.cx() + cam.skew() * y;
    for (int lx = ux0; lx <= ux1 + 1; ++lx) {
      const std::size_t i = l.at(lx, ly);
      const Eigen::Vector2d n((lx - 0.5 - x0) / cam.fx(), y);  // pixel (lx, ly)'s top-left
      if (!distorted) {
        l.n[i] = n;
      } else {
        const camera::Undistorted u = cam.undistort(n);
        l.n[i] = u.point;
        l.valid[i] = u.converged ? 1 : 0;
      }
    }
  }
  return l;
}

// Bilinear interpolation of a homogeneous plane point across a pixel from its 4 corners (exact
// without distortion, where the plane point is projective-linear in the pixel coordinates).
struct PixelMap {
  double x0, y0, z0, xa, ya, za, xb, yb, zb, xab, yab, zab;
  void set(const Eigen::Vector3d& c00, const Eigen::Vector3d& c10, const Eigen::Vector3d& c01,
           const Eigen::Vector3d& c11) {
    x0 = c00.x(), y0 = c00.y(), z0 = c00.z();
    xa = c10.x() - x0, ya = c10.y() - y0, za = c10.z() - z0;
    xb = c01.x() - x0, yb = c01.y() - y0, zb = c01.z() - z0;
    xab = c11.x() - c10.x() - c01.x() + x0, yab = c11.y() - c10.y() - c01.y() + y0;
    zab = c11.z() - c10.z() - c01.z() + z0;
  }
  double w(double a, double b) const { return z0 + a * za + b * (zb + a * zab); }
  double x(double a, double b) const { return x0 + a * xa + b * (xb + a * xab); }
  double y(double a, double b) const { return y0 + a * ya + b * (yb + a * yab); }
  Eigen::Vector3d corner(int i) const {  // 0: (0,0), 1: (1,0), 2: (0,1), 3: (1,1)
    const double a = i & 1, b = i >> 1;
    return {x(a, b), y(a, b), w(a, b)};
  }
};

constexpr std::uint16_t class_of(int scene_index, marker::Pattern::Ink ink) {
  return static_cast<std::uint16_t>(1 + kInks * scene_index + static_cast<int>(ink));
}

class Rasteriser {
 public:
  Rasteriser(const Lattice& lattice, std::vector<Prepared>& landmarks, const RenderOptions& options,
             Workspace& ws)
      : lat_(lattice), lm_(landmarks), opt_(options), ws_(ws), maps_(landmarks.size()) {}

  // Accumulates, over the union box, `weight` times the landmark layer (premultiplied levels, the
  // landmark samples' share of `levels`) into `layer` and the background's share into `alpha`.
  void run(const std::vector<std::array<float, 3>>& levels, int channels, float weight, cv::Mat& layer,
           cv::Mat& alpha) {
    const int uw = lat_.ux1 - lat_.ux0 + 1, uh = lat_.uy1 - lat_.uy0 + 1;
    // Step 3: plane points of the lattice rays per landmark, nearest hit per lattice point.
    auto& cls = ws_.cls;
    cls.assign(lat_.n.size(), 0);
    const bool depth_test = lm_.size() > 1;  // the nearest hit among overlapping landmarks
    auto& best_w = ws_.best_w;
    if (depth_test) best_w.assign(lat_.n.size(), 0.0);
    // For code_pixel (no distortion): each lattice point's module row and column inside the nearest
    // landmark's inner square, as marker::Pattern::ink counts them (row from the top, x = +qr_half;
    // column from the left, y = +qr_half).
    code_cells_ = !lat_.distorted;
    if (code_cells_) {
      ws_.code_cell.assign(lat_.n.size(), {kNoCell, kNoCell});
      ws_.code_inner.assign(lat_.n.size(), 0);
    }
    for (std::size_t k = 0; k < lm_.size(); ++k) {
      const Prepared& p = lm_[k];
      const double qh = p.qr_half, inv_module = 1.0 / p.fine_feature;
      for (int ly = p.y0; ly <= p.y1 + 1; ++ly) {
        const std::size_t row = lat_.at(p.x0, ly);
        for (int i = 0; i <= p.x1 + 1 - p.x0; ++i) {
          const std::size_t at = row + static_cast<std::size_t>(i);
          const Eigen::Vector3d h = p.plane_point(lat_.n[at]);
          if (!lat_.valid[at] || !(h.z() > (depth_test ? best_w[at] : 0.0))) continue;
          const double iw = 1.0 / h.z();
          const double X = h.x() * iw, Y = h.y() * iw;
          const auto ink = p.pattern->ink(X, Y);
          if (ink == marker::Pattern::Ink::Outside) continue;
          if (depth_test) best_w[at] = h.z();
          cls[at] = class_of(p.scene_index, ink);
          if (code_cells_) {  // the nearest hit's cell, as its class
            const bool in_frame = std::abs(X) < p.frame_half && std::abs(Y) < p.frame_half;
            // floor, as truncation above an offset: inside the frame rows and columns are within +-100.
            const auto cell = [](double v) { return static_cast<std::int16_t>(static_cast<int>(v + 4096.0) - 4096); };
            ws_.code_cell[at] = {in_frame ? cell((qh - X) * inv_module) : kNoCell,
                                 in_frame ? cell((qh - Y) * inv_module) : kNoCell};
            ws_.code_inner[at] = std::abs(X) < p.inner_half && std::abs(Y) < p.inner_half;
          }
        }
      }
    }
    if (++ws_.run == 0) {  // wrapped: forget everything once
      std::fill(ws_.hside.begin(), ws_.hside.end(), SideCache{});
      std::fill(ws_.vside.begin(), ws_.vside.end(), SideCache{});
      ws_.run = 1;
    }
    if (ws_.hside.size() < lat_.n.size()) {
      ws_.hside.resize(lat_.n.size());
      ws_.vside.resize(lat_.n.size());
    }
    // Edge flags: the pixel's corners disagree.
    auto& edge = ws_.edge;
    edge.assign(static_cast<std::size_t>(uw) * uh, 0);
    for (int y = lat_.uy0; y <= lat_.uy1; ++y) {
      std::uint8_t* erow = &edge[static_cast<std::size_t>(y - lat_.uy0) * uw];
      const std::uint16_t* c0 = &cls[lat_.at(lat_.ux0, y)];
      const std::uint16_t* c1 = c0 + lat_.stride;
      for (int ex = 0; ex < uw; ++ex) {
        const std::uint16_t c = c0[ex];
        erow[ex] = (c0[ex + 1] != c || c1[ex] != c || c1[ex + 1] != c) ? 1 : 0;
      }
    }
    // Step 4: the pixels, in runs of one candidate set (the landmarks whose box holds the pixel).
    const bool all_valid = std::find(lat_.valid.begin(), lat_.valid.end(), 0) == lat_.valid.end();
    std::vector<int> row_cand, cuts;
    for (int y = lat_.uy0; y <= lat_.uy1; ++y) {
      row_cand.clear();
      cuts.assign({lat_.ux0, lat_.ux1 + 1});
      for (std::size_t k = 0; k < lm_.size(); ++k) {
        if (y < lm_[k].y0 || y > lm_[k].y1) continue;
        row_cand.push_back(static_cast<int>(k));
        cuts.push_back(lm_[k].x0);
        cuts.push_back(lm_[k].x1 + 1);
      }
      std::sort(cuts.begin(), cuts.end());
      cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
      float* lrow = layer.ptr<float>(y - lat_.uy0);
      float* arow = alpha.ptr<float>(y - lat_.uy0);
      const int ey = y - lat_.uy0;
      const std::uint8_t* e0 = &edge[static_cast<std::size_t>(ey) * uw];
      const std::uint8_t* em = ey > 0 ? e0 - uw : nullptr;
      const std::uint8_t* ep = ey + 1 < uh ? e0 + uw : nullptr;
      const std::uint16_t* crow = &cls[lat_.at(lat_.ux0, y)];
      for (std::size_t s = 0; s + 1 < cuts.size(); ++s) {
        const int xa = cuts[s], xb = cuts[s + 1];
        if (xa < lat_.ux0 || xb > lat_.ux1 + 1) continue;
        cand_.clear();
        bool footprint_test = false;
        for (int k : row_cand) {
          if (xa >= lm_[k].x0 && xa <= lm_[k].x1) {
            cand_.push_back(k);
            footprint_test = footprint_test || lm_[k].footprint_test;
          }
        }
        for (int x = xa; x < xb; ++x) {
          const int ex = x - lat_.ux0;
          const std::size_t i00 = lat_.at(x, y);
          const bool corners_valid = all_valid || (lat_.valid[i00] && lat_.valid[i00 + 1] &&
                                                   lat_.valid[i00 + lat_.stride] && lat_.valid[i00 + lat_.stride + 1]);
          const bool is_edge = e0[ex] != 0;
          const bool near_edge = !is_edge && ((ex > 0 && e0[ex - 1]) || (ex + 1 < uw && e0[ex + 1]) ||
                                              (em && em[ex]) || (ep && ep[ex]));
          float* lpx = lrow + static_cast<std::ptrdiff_t>(ex) * channels;
          if (cand_.empty() || !corners_valid || (!is_edge && !near_edge && !footprint_test)) {
            // The common case: one value for the whole pixel.
            const std::uint16_t c = cand_.empty() || !corners_valid ? 0 : crow[ex];
            if (c == 0) {
              arow[ex] += weight;
            } else {
              for (int ch = 0; ch < channels; ++ch) lpx[ch] += weight * levels[c][ch];
            }
            continue;
          }
          cur_ = i00;
          Mix mix;
          pixel_ = {x, y};
          const std::uint16_t corner[4] = {cls[i00], cls[i00 + 1], cls[i00 + lat_.stride + 1],
                                           cls[i00 + lat_.stride]};
          shade(corner, is_edge, near_edge, mix);
          for (int i = 0; i < mix.n; ++i) {
            const double f = weight * mix.w[i];
            if (mix.cls[i] == 0) {
              arow[ex] += static_cast<float>(f);
            } else {
              for (int ch = 0; ch < channels; ++ch) lpx[ch] += static_cast<float>(f * levels[mix.cls[i]][ch]);
            }
          }
        }
      }
    }
  }

 private:
  // Area fractions of the classes in one pixel.
  struct Mix {
    static constexpr int kMax = 4 * kInks + 1;
    std::uint16_t cls[kMax];
    double w[kMax];
    int n = 0;
    void add(std::uint16_t c, double f) {
      for (int i = 0; i < n; ++i) {
        if (cls[i] == c) {
          w[i] += f;
          return;
        }
      }
      if (n < kMax) {
        cls[n] = c;
        w[n++] = f;
      } else {
        w[0] += f;  // more classes than ever meet in one pixel: keep the total
      }
    }
  };

  // A square part of the current pixel: origin (a, b) and side h in pixel-local units.
  struct Cell {
    double a = 0, b = 0, h = 1;
    Eigen::Vector2d at(double u, double v) const { return {a + h * u, b + h * v}; }
  };

  // The pixel's shading, from its corner classes: one value, an exact edge, sub-cells or samples.
  void shade(const std::uint16_t corner[4], bool is_edge, bool neighbour_edge, Mix& mix) {
    // Footprint: how far the pixel spreads on the planes it may see, against their finest features.
    Footprint fp;
    for (int k : cand_) {
      const Prepared& p = lm_[k];
      maps_[k].set(p.plane_point(lat_.n[cur_]), p.plane_point(lat_.n[cur_ + 1]),
                   p.plane_point(lat_.n[cur_ + lat_.stride]), p.plane_point(lat_.n[cur_ + lat_.stride + 1]));
      if (p.footprint_test) fp.merge(footprint(p, maps_[k]));
    }
    if (code_pixel(mix)) return;
    const Cell pixel;
    if (fp.fine_samples > 0) {  // features smaller than the pixel (a far landmark)
      if (fp.cells > 0 && fp.cells <= kMaxCells) {
        cells(fp.cells, corner, mix);
      } else {
        supersample(pixel, std::clamp(fp.fine_samples, opt_.min_samples_per_axis, opt_.max_samples_per_axis),
                    1.0, mix);
      }
      return;
    }
    if (is_edge) {
      if (!single_edge(pixel, corner, true, 1.0, mix))
        supersample(pixel, opt_.min_samples_per_axis, 1.0, mix);
      return;
    }
    if (neighbour_edge && !pixel_midpoints_agree(corner[0])) {
      supersample(pixel, opt_.min_samples_per_axis, 1.0, mix);
      return;
    }
    mix.add(corner[0], 1.0);
  }

  // The pixel split in m x m cells, each small enough on the plane for the corner test; each cell is
  // then shaded like a pixel (one value, an exact edge, or samples).
  void cells(int m, const std::uint16_t corner[4], Mix& mix) {
    std::uint16_t q[(kMaxCells + 1) * (kMaxCells + 1)];
    const int st = m + 1;
    for (int j = 0; j <= m; ++j) {
      for (int i = 0; i <= m; ++i) {
        const bool ci = i == 0 || i == m, cj = j == 0 || j == m;
        q[j * st + i] = ci && cj ? corner[(j == 0 ? (i == 0 ? 0 : 1) : (i == 0 ? 3 : 2))]
                                 : classify(static_cast<double>(i) / m, static_cast<double>(j) / m);
      }
    }
    bool cell_edge[kMaxCells * kMaxCells];
    for (int j = 0; j < m; ++j) {
      for (int i = 0; i < m; ++i) {
        const std::uint16_t c = q[j * st + i];
        cell_edge[j * m + i] =
            q[j * st + i + 1] != c || q[(j + 1) * st + i] != c || q[(j + 1) * st + i + 1] != c;
      }
    }
    const double h = 1.0 / m, area = h * h;
    for (int j = 0; j < m; ++j) {
      for (int i = 0; i < m; ++i) {
        const Cell cell{i * h, j * h, h};
        const std::uint16_t cc[4] = {q[j * st + i], q[j * st + i + 1], q[(j + 1) * st + i + 1],
                                     q[(j + 1) * st + i]};
        if (cell_edge[j * m + i]) {
          if (!single_edge(cell, cc, false, area, mix))
            supersample(cell, opt_.min_samples_per_axis, area, mix);
          continue;
        }
        // A vertex can poke in from a neighbour cell with an edge, or from the next pixel.
        const bool border = i == 0 || j == 0 || i == m - 1 || j == m - 1;
        const bool near_edge =
            (i > 0 && cell_edge[j * m + i - 1]) || (i + 1 < m && cell_edge[j * m + i + 1]) ||
            (j > 0 && cell_edge[(j - 1) * m + i]) || (j + 1 < m && cell_edge[(j + 1) * m + i]);
        if ((border || near_edge) && !midpoints_agree(cell, cc[0])) {
          supersample(cell, opt_.min_samples_per_axis, area, mix);
        } else {
          mix.add(cc[0], area);
        }
      }
    }
  }

  struct Footprint {
    int fine_samples = 0;  // > 0: the pixel needs this many samples per axis (0: corner test suffices)
    int cells = 0;         // > 0: or m x m cells, when only coarse features (not the QR code) are near
    void merge(const Footprint& o) {
      if (o.fine_samples == 0) return;
      cells = fine_samples == 0 ? o.cells : ((cells == 0 || o.cells == 0) ? 0 : std::max(cells, o.cells));
      fine_samples = std::max(fine_samples, o.fine_samples);
    }
  };

  // Whether the pixel's footprint on the plane is larger than the pattern's finest feature nearby
  // (which could then fit between the corners), and how finely to shade it then.
  Footprint footprint(const Prepared& p, const PixelMap& m) const {
    Eigen::Vector2d q[4];
    int front = 0;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d h = m.corner(i);
      if (h.z() > 0.0) {
        ++front;
        q[i] = h.head<2>() / h.z();
      }
    }
    if (front == 0) return {};
    if (front < 4) return {opt_.max_samples_per_axis, 0};  // the plane's horizon crosses the pixel
    double extent = 0.0;                                   // the footprint's diameter
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) extent = std::max(extent, (q[i] - q[j]).squaredNorm());
    }
    extent = std::sqrt(extent);
    if (extent <= p.coarse_feature && extent <= p.fine_feature) return {};
    // Far from the disc: no feature there at all.
    const double r = p.pattern->geometry().extent_radius() + extent;
    if (std::min({q[0].squaredNorm(), q[1].squaredNorm(), q[2].squaredNorm(), q[3].squaredNorm()}) > r * r) {
      return {};
    }
    const bool near_qr = std::abs(q[0].x()) < p.qr_half + extent && std::abs(q[0].y()) < p.qr_half + extent;
    const double feature = near_qr ? std::min(p.fine_feature, p.coarse_feature) : p.coarse_feature;
    if (extent <= feature) return {};
    return {static_cast<int>(std::ceil(kSamplesPerFeature * extent / feature)),
            near_qr ? 0 : static_cast<int>(std::ceil(extent / feature))};
  }

  // Side i of the current pixel (0 top, 1 right, 2 bottom, 3 left) in the lattice's side cache.
  SideCache& side_cache(int i) const {
    const std::size_t at = cur_ + (i == 1 ? 1 : 0) + (i == 2 ? static_cast<std::size_t>(lat_.stride) : 0);
    SideCache& sc = (i == 0 || i == 2) ? ws_.hside[at] : ws_.vside[at];
    if (sc.run != ws_.run) sc = SideCache{.run = ws_.run};
    return sc;
  }

  // Exact coverage of a cell crossed by one edge (straight or gently curved: the rings): the edge's
  // crossings with the cell's sides by bisection, its sagitta by bisection along the chord's
  // perpendicular bisector, area = polygon + 2/3 chord x sagitta (parabolic segment). Returns false,
  // for supersampling instead, when the cell is not that simple (a feature's corner inside, two
  // edges, a third class), as shown by the side midpoints and the centre. Cell corners P0 (0,0),
  // P1 (1,0), P2 (1,1), P3 (0,1) in cell units; `corner` holds their classes in that order. With
  // `cached` (whole pixels only), side results are shared with the neighbours through the lattice.
  bool single_edge(const Cell& cell, const std::uint16_t corner[4], bool cached, double area,
                   Mix& mix) const {
    static constexpr double kP[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    const auto f = [&](const Eigen::Vector2d& q) {
      const Eigen::Vector2d p = cell.at(q.x(), q.y());
      return classify(p.x(), p.y());
    };
    const auto P = [](int i) { return Eigen::Vector2d(kP[i & 3][0], kP[i & 3][1]); };
    int sides[2], n = 0;
    for (int i = 0; i < 4; ++i) {
      if (corner[i] != corner[(i + 1) & 3]) {
        if (n == 2) return false;
        sides[n++] = i;
      }
    }
    if (n != 2) return false;
    const std::uint16_t a = corner[(sides[0] + 1) & 3], b = corner[sides[0]];  // a after the 1st crossing
    // The pattern's line between a and b where it is one circle or one side of the frame: the
    // crossings are then solved for, not bisected.
    const Boundary bd = boundary(cell, corner, a, b);
    // Side midpoints: one crossing per transition side, none on the others.
    Eigen::Vector2d e[2];
    int k = 0;
    for (int i = 0; i < 4; ++i) {
      // Canonical direction of side i: +x for the horizontal sides 0 (top) and 2, +y for 1 and 3.
      static constexpr int kStart[4] = {0, 1, 3, 0}, kEnd[4] = {1, 2, 2, 3};
      const std::uint16_t c0 = corner[kStart[i]], c1 = corner[kEnd[i]];
      const auto point = [i](double t) {
        return i == 0   ? Eigen::Vector2d(t, 0)
               : i == 1 ? Eigen::Vector2d(1, t)
               : i == 2 ? Eigen::Vector2d(t, 1)
                        : Eigen::Vector2d(0, t);
      };
      SideCache local;
      SideCache& sc = cached ? side_cache(i) : local;
      if (sc.state == 0) {
        sc.mid = f(point(0.5));
        sc.state = 1;
      }
      if (c0 == c1) {
        if (sc.mid != c0) return false;
        continue;
      }
      if (sc.mid != c0 && sc.mid != c1) return false;
      if (sc.state == 1) {
        double lo = sc.mid == c0 ? 0.5 : 0.0, hi = sc.mid == c0 ? 1.0 : 0.5;  // class c0 at lo
        double t = 0.0;
        const Eigen::Vector2d pa = point(0.0), pb = point(1.0);
        if (bd.kind != Boundary::None && crossing(bd, cell.at(pa.x(), pa.y()), cell.at(pb.x(), pb.y()), lo, hi, t)) {
          sc.t = static_cast<float>(t);
        } else {
          for (int it = 0; it < 9; ++it) {  // to 1/1024 of the side
            const double m = (lo + hi) / 2;
            (f(point(m)) == c0 ? lo : hi) = m;
          }
          sc.t = static_cast<float>((lo + hi) / 2);
        }
        sc.state = 2;
      }
      e[k++] = point(sc.t);
    }
    const Eigen::Vector2d chord = e[1] - e[0];
    const double len = chord.norm();
    if (len < 1e-3) return false;
    // Unit normal pointing into class b.
    Eigen::Vector2d nrm(-chord.y() / len, chord.x() / len);
    const int corner_a = (sides[0] + 1) & 3;
    if (nrm.dot(P(corner_a) - e[0]) > 0) nrm = -nrm;
    // Sagitta: where the edge crosses the perpendicular bisector, within +-0.3 of the chord.
    const Eigen::Vector2d mid = (e[0] + e[1]) / 2;
    const std::uint16_t c_mid = f(mid);
    if (c_mid != a && c_mid != b) return false;
    constexpr double kMaxSagitta = 0.3;
    const double toward = c_mid == a ? 1.0 : -1.0;  // search direction
    if (f(mid + toward * kMaxSagitta * nrm) == c_mid) return false;
    double sagitta = 0.0;  // > 0: the edge bulges into b
    double s_root = 0.0;
    // Without distortion the bisector is a line of the plane too (the pixel map is projective).
    if (bd.kind != Boundary::None && !lat_.distorted &&
        crossing(bd, cell.at(mid.x(), mid.y()), cell.at(mid.x() + toward * kMaxSagitta * nrm.x(), mid.y() + toward * kMaxSagitta * nrm.y()),
                 0.0, 1.0, s_root)) {
      sagitta = toward * kMaxSagitta * s_root;
    } else {
      double lo = 0, hi = kMaxSagitta;  // along `toward`; class c_mid at lo
      for (int it = 0; it < 7; ++it) {  // to 0.3/128
        const double m = (lo + hi) / 2;
        (f(mid + toward * m * nrm) == c_mid ? lo : hi) = m;
      }
      sagitta = toward * (lo + hi) / 2;
    }
    // The centre must lie on the side the model says.
    const Eigen::Vector2d centre(0.5, 0.5);
    const double along = (centre - e[0]).dot(chord) / (len * len);
    const double curve = 4.0 * sagitta * along * (1.0 - along);
    const double side = (centre - e[0]).dot(nrm) - curve;  // < 0: class a
    if (std::abs(side) > 0.02 && f(centre) != (side < 0 ? a : b)) return false;
    // Area of class a: the polygon of a's corners and the crossings, plus the parabolic segment.
    Eigen::Vector2d poly[6];
    int m = 0;
    for (int i = 0; i < 4; ++i) {
      if (corner[i] == a) poly[m++] = P(i);
      if (i == sides[0]) poly[m++] = e[0];
      if (i == sides[1]) poly[m++] = e[1];
    }
    double area2 = 0;
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector2d& p = poly[i];
      const Eigen::Vector2d& q = poly[(i + 1) % m];
      area2 += p.x() * q.y() - q.x() * p.y();
    }
    const double cov = std::clamp(std::abs(area2) / 2 + 2.0 / 3.0 * len * sagitta, 0.0, 1.0);
    mix.add(a, area * cov);
    mix.add(b, area * (1.0 - cov));
    return true;
  }

  // A line of the pattern between two inks: a circle about the landmark's centre (the rings, the
  // paper disc's edge) or a side of the frame's outer square (x = value or y = value).
  struct Boundary {
    enum Kind { None, Circle, LineX, LineY } kind = None;
    double value = 0;  // radius, or the line's coordinate (plane, metres)
  };

  // The boundary between classes a and b in the current cell, when the pattern there has one: from
  // the inks on either side and where the cell lies on the plane (away from the notch, whose sides
  // are radial, and from the frame's corners). The cell must be small against the features (half
  // the smallest coarse one) so that no second line fits in it.
  Boundary boundary(const Cell& cell, const std::uint16_t corner[4], std::uint16_t a, std::uint16_t b) const {
    if (cand_.size() != 1 || a == b) return {};
    const Prepared& p = lm_[cand_[0]];
    const PixelMap& m = maps_[cand_[0]];
    Eigen::Vector2d q[4];
    int ia = -1, ib = -1;
    static constexpr double kP[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2d c = cell.at(kP[i][0], kP[i][1]);
      const double w = m.w(c.x(), c.y());
      if (!(w > 0.0)) return {};
      q[i] = {m.x(c.x(), c.y()) / w, m.y(c.x(), c.y()) / w};
      if (corner[i] == a) ia = i;
      if (corner[i] == b) ib = i;
    }
    double extent = 0.0;
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) extent = std::max(extent, (q[i] - q[j]).norm());
    if (!(extent < 0.5 * p.coarse_feature)) return {};
    using Ink = marker::Pattern::Ink;
    const auto ink_of = [](std::uint16_t c) { return c == 0 ? Ink::Outside : static_cast<Ink>((c - 1) % kInks); };
    const Ink ka = ink_of(a), kb = ink_of(b);
    const marker::Geometry& g = p.pattern->geometry();
    const auto pair = [&](Ink x, Ink y) { return (ka == x && kb == y) || (ka == y && kb == x); };
    const Eigen::Vector2d& pa = q[ia];
    const Eigen::Vector2d& pb = q[ib];
    if (pair(Ink::Paper, Ink::Outside)) return {Boundary::Circle, g.extent_radius()};
    if (pair(Ink::Ring, Ink::Paper)) {
      // Away from the notch (the sector of +-notch_half_angle about +x, widened by the cell).
      const double tn = std::tan(g.notch_half_angle);
      for (const Eigen::Vector2d& v : q)
        if (v.x() > -2 * extent && std::abs(v.y()) < v.x() * tn + 2 * extent * (1 + tn)) return {};
      const double r = (ka == Ink::Paper ? pa : pb).norm();
      if (r < g.s(g.ring_inner_radius)) return {Boundary::Circle, g.s(g.ring_inner_radius)};
      if (r > g.s(g.ring_outer_radius)) return {Boundary::Circle, g.s(g.ring_outer_radius)};
      return {};
    }
    if (pair(Ink::Black, Ink::Paper)) {
      // The frame's outer edge: the paper side outside the square, by one coordinate only.
      const Eigen::Vector2d& pp = ka == Ink::Paper ? pa : pb;
      const double h = p.frame_half;
      if (pp.norm() > g.s(g.ring_inner_radius)) return {};
      if (std::abs(pp.x()) >= h && std::abs(pp.y()) < h - 2 * extent) return {Boundary::LineX, pp.x() > 0 ? h : -h};
      if (std::abs(pp.y()) >= h && std::abs(pp.x()) < h - 2 * extent) return {Boundary::LineY, pp.y() > 0 ? h : -h};
    }
    return {};
  }

  // Where the pixel-local segment u -> v crosses the boundary, as its fraction t in [lo, hi]: along a
  // straight segment the plane's homogeneous point is linear, (x, y, w)(t), so a circle is the
  // quadratic x^2 + y^2 = R^2 w^2 and a line the linear x = c w. False when no (or more than one)
  // root lies in [lo, hi].
  bool crossing(const Boundary& bd, const Eigen::Vector2d& u, const Eigen::Vector2d& v, double lo, double hi,
                double& t) const {
    const PixelMap& m = maps_[cand_[0]];
    const double x0 = m.x(u.x(), u.y()), y0 = m.y(u.x(), u.y()), w0 = m.w(u.x(), u.y());
    const double dx = m.x(v.x(), v.y()) - x0, dy = m.y(v.x(), v.y()) - y0, dw = m.w(v.x(), v.y()) - w0;
    if (bd.kind == Boundary::LineX || bd.kind == Boundary::LineY) {
      const double c = bd.value, p0 = bd.kind == Boundary::LineX ? x0 : y0, dp = bd.kind == Boundary::LineX ? dx : dy;
      const double den = dp - c * dw;
      if (den == 0.0) return false;
      t = (c * w0 - p0) / den;
      return t >= lo && t <= hi;
    }
    const double R2 = bd.value * bd.value;
    const double A = dx * dx + dy * dy - R2 * dw * dw, B = 2.0 * (x0 * dx + y0 * dy - R2 * w0 * dw);
    const double C = x0 * x0 + y0 * y0 - R2 * w0 * w0;
    double r1, r2;
    if (std::abs(A) <= 1e-12 * (std::abs(B) + std::abs(C))) {
      if (B == 0.0) return false;
      r1 = r2 = -C / B;
    } else {
      const double disc = B * B - 4.0 * A * C;
      if (disc < 0.0) return false;
      const double qq = -0.5 * (B + std::copysign(std::sqrt(disc), B));  // the stable pair of roots
      r1 = qq / A;
      r2 = qq != 0.0 ? C / qq : r1;
    }
    const bool in1 = r1 >= lo && r1 <= hi, in2 = r2 >= lo && r2 <= hi;
    if (in1 == in2 && !(in1 && std::abs(r1 - r2) < 1e-12)) return false;  // none, or two crossings
    t = in1 ? r1 : r2;
    return true;
  }

  // The exact coverage of a pixel inside the frame's outer square, where the pattern is the frame's
  // black stroke around the inner square, and inside that the code's module grid on paper: without
  // distortion the pixel's plane point is projective in its local coordinates, so a line X = c is
  // the image line x - c w = 0, and a module (or the inner square) is the pixel square clipped by
  // four half-planes. Paper = the part in the inner square less the dark modules' parts; the rest
  // is black. False (shade by edges and samples) with lens distortion, several candidate landmarks,
  // a pixel reaching out of the frame, or one that spans more than kMaxCodeCells modules.
  bool code_pixel(Mix& mix) const {
    if (!code_cells_ || cand_.size() != 1) return false;
    const Prepared& p = lm_[cand_[0]];
    const PixelMap& m = maps_[cand_[0]];
    const double h = p.qr_half, mod = p.fine_feature;
    int r0 = 1 << 30, r1 = -(1 << 30), c0 = 1 << 30, c1 = -(1 << 30);
    bool all_inner = true;
    for (const std::size_t at : {cur_, cur_ + 1, cur_ + lat_.stride, cur_ + lat_.stride + 1}) {
      const auto [r, c] = ws_.code_cell[at];
      // A corner outside the frame, or on another landmark.
      if (r == kNoCell || (ws_.cls[at] - 1) / kInks != p.scene_index) return false;
      all_inner = all_inner && ws_.code_inner[at];
      r0 = std::min<int>(r0, r), r1 = std::max<int>(r1, r), c0 = std::min<int>(c0, c), c1 = std::max<int>(c1, c);
    }
    if ((r1 - r0 + 1) * (c1 - c0 + 1) > kMaxCodeCells) return false;
    const marker::QrSymbol& qr = p.pattern->qr();
    const auto dark = [&](int r, int c) { return r >= 0 && r < qr.size && c >= 0 && c < qr.size && qr.at(r, c); };
    if (all_inner && r0 == r1 && c0 == c1) {  // inside one module
      mix.add(class_of(p.scene_index, dark(r0, c0) ? marker::Pattern::Ink::Black : marker::Pattern::Ink::Paper), 1.0);
      return true;
    }
    // The part inside the inner square (all of it when its corners are: the footprint is convex).
    double paper = 1.0;
    if (!all_inner) {
      const double q = p.inner_half;
      Polygon poly;
      poly.clip(m.x0 + q * m.z0, m.xa + q * m.za, m.xb + q * m.zb);  // X >= -q
      poly.clip(q * m.z0 - m.x0, q * m.za - m.xa, q * m.zb - m.xb);  // X <= q
      poly.clip(m.y0 + q * m.z0, m.ya + q * m.za, m.yb + q * m.zb);  // Y >= -q
      poly.clip(q * m.z0 - m.y0, q * m.za - m.ya, q * m.zb - m.yb);  // Y <= q
      paper = poly.area();
    }
    // The rows and columns the footprint meets are those of its corners.
    double black = 0.0;
    for (int r = r0; r <= r1; ++r) {
      for (int c = c0; c <= c1; ++c) {
        if (!dark(r, c)) continue;  // paper (a light module or the quiet zone)
        // X in [h - (r + 1) mod, h - r mod], Y in [h - (c + 1) mod, h - c mod].
        const double xl = h - (r + 1) * mod, xh = h - r * mod, yl = h - (c + 1) * mod, yh = h - c * mod;
        Polygon poly;
        poly.clip(m.x0 - xl * m.z0, m.xa - xl * m.za, m.xb - xl * m.zb);  // X >= xl
        poly.clip(xh * m.z0 - m.x0, xh * m.za - m.xa, xh * m.zb - m.xb);  // X <= xh
        poly.clip(m.y0 - yl * m.z0, m.ya - yl * m.za, m.yb - yl * m.zb);  // Y >= yl
        poly.clip(yh * m.z0 - m.y0, yh * m.za - m.ya, yh * m.zb - m.yb);  // Y <= yh
        black += poly.area();
      }
    }
    black = std::clamp(1.0 - paper + black, 0.0, 1.0);  // the stroke's part, and the dark modules'
    if (black > 0.0) mix.add(class_of(p.scene_index, marker::Pattern::Ink::Black), black);
    if (black < 1.0) mix.add(class_of(p.scene_index, marker::Pattern::Ink::Paper), 1.0 - black);
    return true;
  }

  // A convex polygon in pixel-local coordinates, from the unit square, clipped by half-planes.
  struct Polygon {
    static constexpr int kMax = 8;  // 4 + one vertex per clip
    double a[kMax], b[kMax];
    int n = 4;
    Polygon() : a{0, 1, 1, 0}, b{0, 0, 1, 1} {}
    // Keeps k0 + ka a + kb b >= 0 (Sutherland-Hodgman).
    void clip(double k0, double ka, double kb) {
      bool all_in = true, all_out = true;
      for (int i = 0; i < n; ++i) {
        const bool in = k0 + ka * a[i] + kb * b[i] >= 0.0;
        all_in = all_in && in;
        all_out = all_out && !in;
      }
      if (all_in) return;
      if (all_out) {
        n = 0;
        return;
      }
      double na[kMax], nb[kMax];
      int m = 0;
      for (int i = 0; i < n; ++i) {
        const int j = i + 1 == n ? 0 : i + 1;
        const double di = k0 + ka * a[i] + kb * b[i], dj = k0 + ka * a[j] + kb * b[j];
        if (di >= 0.0) na[m] = a[i], nb[m++] = b[i];
        if ((di >= 0.0) != (dj >= 0.0) && m < kMax) {
          const double t = di / (di - dj);
          na[m] = a[i] + t * (a[j] - a[i]), nb[m++] = b[i] + t * (b[j] - b[i]);
        }
      }
      n = m;
      std::copy(na, na + m, a);
      std::copy(nb, nb + m, b);
    }
    double area() const {
      double s = 0.0;
      for (int i = 0; i < n; ++i) {
        const int j = i + 1 == n ? 0 : i + 1;
        s += a[i] * b[j] - a[j] * b[i];
      }
      return n >= 3 ? std::abs(s) / 2.0 : 0.0;
    }
  };

  // s x s correlated multi-jittered samples over the cell.
  void supersample(const Cell& cell, int s, double area, Mix& mix) {
    const auto pattern = pattern_for(s, pixel_.x(), pixel_.y());
    const double w = area / static_cast<double>(pattern.size());
    if (cand_.size() == 1) {  // the hot loop: counts per ink of one landmark
      const Prepared& p = lm_[cand_[0]];
      const PixelMap& m = maps_[cand_[0]];
      int counts[4] = {0, 0, 0, 0};  // Paper, Black, Ring, Outside (= background)
      for (const Eigen::Vector2f& ab : pattern) {
        const double a = cell.a + cell.h * ab.x(), b = cell.b + cell.h * ab.y();
        const double hw = m.w(a, b);
        if (!(hw > 0.0)) {
          ++counts[3];
          continue;
        }
        const double iw = 1.0 / hw;
        ++counts[static_cast<int>(p.pattern->ink(m.x(a, b) * iw, m.y(a, b) * iw))];
      }
      for (int ink = 0; ink < kInks; ++ink) {
        if (counts[ink])
          mix.add(class_of(p.scene_index, static_cast<marker::Pattern::Ink>(ink)), w * counts[ink]);
      }
      if (counts[3]) mix.add(0, w * counts[3]);
      return;
    }
    for (const Eigen::Vector2f& ab : pattern)
      mix.add(classify(cell.a + cell.h * ab.x(), cell.b + cell.h * ab.y()), w);
  }

  // midpoints_agree for the whole current pixel, its side midpoints shared through the side cache.
  bool pixel_midpoints_agree(std::uint16_t c) const {
    static constexpr double kMid[4][2] = {{0.5, 0.0}, {1.0, 0.5}, {0.5, 1.0}, {0.0, 0.5}};  // sides 0-3
    for (int i = 0; i < 4; ++i) {
      SideCache& sc = side_cache(i);
      if (sc.state == 0) {
        sc.mid = classify(kMid[i][0], kMid[i][1]);
        sc.state = 1;
      }
      if (sc.mid != c) return false;
    }
    return classify(0.5, 0.5) == c;
  }

  // A feature's vertex can poke into a cell through one side without covering a corner; the
  // neighbour then holds an edge. Side midpoints and the centre catch all but slivers < 1/2 cell.
  bool midpoints_agree(const Cell& cell, std::uint16_t c) const {
    static constexpr double kPts[5][2] = {{0.5, 0.0}, {0.0, 0.5}, {1.0, 0.5}, {0.5, 1.0}, {0.5, 0.5}};
    for (const auto& pt : kPts) {
      const Eigen::Vector2d q = cell.at(pt[0], pt[1]);
      if (classify(q.x(), q.y()) != c) return false;
    }
    return true;
  }

  // Class (0 = background, else landmark and ink) at pixel-local point (a, b) of the current pixel:
  // the nearest landmark hit among the candidates.
  std::uint16_t classify(double a, double b) const {
    if (cand_.size() == 1) {  // the common case, without the depth test
      const PixelMap& m = maps_[cand_[0]];
      const double w = m.w(a, b);
      if (!(w > 0.0)) return 0;
      const double iw = 1.0 / w;
      const auto ink = lm_[cand_[0]].pattern->ink(m.x(a, b) * iw, m.y(a, b) * iw);
      return ink == marker::Pattern::Ink::Outside ? 0 : class_of(lm_[cand_[0]].scene_index, ink);
    }
    double best = 0.0;
    std::uint16_t cls = 0;
    for (int k : cand_) {
      const PixelMap& m = maps_[k];
      const double w = m.w(a, b);
      if (!(w > best)) continue;
      const double iw = 1.0 / w;
      const auto ink = lm_[k].pattern->ink(m.x(a, b) * iw, m.y(a, b) * iw);
      if (ink == marker::Pattern::Ink::Outside) continue;
      best = w;
      cls = class_of(lm_[k].scene_index, ink);
    }
    return cls;
  }

  std::span<const Eigen::Vector2f> pattern_for(int s, int x, int y) {
    const auto variant = static_cast<std::size_t>(
        detail::mix((static_cast<std::uint64_t>(y) << 32) ^ static_cast<std::uint64_t>(x)) %
        kPatternVariants);
    if (patterns_.size() <= static_cast<std::size_t>(s)) patterns_.resize(static_cast<std::size_t>(s) + 1);
    auto& bank = patterns_[static_cast<std::size_t>(s)];
    if (bank.empty()) {
      for (int v = 0; v < kPatternVariants; ++v) bank.push_back(cmj_pattern(s, v));
    }
    return bank[variant];
  }

  static constexpr int kMaxCells = 8;              // beyond: plain supersampling of the pixel
  static constexpr int kMaxCodeCells = 16;         // modules a pixel may span for code_pixel
  static constexpr std::int16_t kNoCell = std::numeric_limits<std::int16_t>::min();
  static constexpr double kSamplesPerFeature = 4;  // samples per axis across the finest feature

  const Lattice& lat_;
  std::vector<Prepared>& lm_;
  const RenderOptions& opt_;
  Workspace& ws_;
  std::vector<PixelMap> maps_;  // per landmark, valid for the candidates of the current pixel
  std::vector<int> cand_;       // landmarks whose box holds the current pixel
  Eigen::Vector2i pixel_{0, 0};
  std::size_t cur_ = 0;  // lattice index of the current pixel's top-left corner
  bool code_cells_ = false;  // ws_.code_cell holds the lattice's module cells
  std::vector<std::vector<std::span<const Eigen::Vector2f>>> patterns_;
};

// The background as float levels, written into `out` (reused when its size and type match).
void background_for(const camera::Camera& cam, const RenderOptions& o, int channels, cv::Mat& out) {
  const int type = channels == 3 ? CV_32FC3 : CV_32FC1;
  cv::Mat img8;
  switch (o.background) {
    case Background::Flat:
      out.create(cam.height, cam.width, type);
      out.setTo(cv::Scalar::all(o.background_level));
      return;
    case Background::Clutter:
      img8 = make_clutter(cam.width, cam.height, o.clutter_seed, o.clutter_shapes, channels == 3);
      break;
    case Background::Image: {
      cv::Mat src = o.background_image;
      if (src.channels() != channels) {
        cv::cvtColor(src, src, channels == 3 ? cv::COLOR_GRAY2BGR : cv::COLOR_BGR2GRAY);
      }
      if (src.cols != cam.width || src.rows != cam.height) {
        const bool shrink = src.cols > cam.width || src.rows > cam.height;
        cv::resize(src, src, cv::Size(cam.width, cam.height), 0, 0,
                   shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
      }
      img8 = src;
      break;
    }
  }
  img8.convertTo(out, type);
}

std::vector<std::array<float, 3>> make_levels(std::span<const SceneLandmark> scene, const RenderOptions& o) {
  std::vector<std::array<float, 3>> levels(1 + kInks * scene.size());
  const auto lv = [&](double c) {
    return static_cast<float>(o.ink_level + (o.paper_level - o.ink_level) * c / 255.0);
  };
  for (std::size_t k = 0; k < scene.size(); ++k) {
    const marker::Rgb rc = scene[k].pattern->ring_colour();
    auto& paper = levels[1 + kInks * k + static_cast<int>(marker::Pattern::Ink::Paper)];
    auto& black = levels[1 + kInks * k + static_cast<int>(marker::Pattern::Ink::Black)];
    auto& ring = levels[1 + kInks * k + static_cast<int>(marker::Pattern::Ink::Ring)];
    paper.fill(static_cast<float>(o.paper_level));
    black.fill(static_cast<float>(o.ink_level));
    if (o.color) {
      ring = {lv(rc.b), lv(rc.g), lv(rc.r)};  // BGR
    } else {
      ring.fill(lv(0.299 * rc.r + 0.587 * rc.g + 0.114 * rc.b));
    }
  }
  return levels;
}

}  // namespace

LandmarkTruth ground_truth(const camera::Camera& camera, const SceneLandmark& landmark) {
  if (!landmark.pattern) throw Error("ground_truth: scene landmark without a pattern");
  LandmarkTruth t;
  t.cam_T_landmark = landmark.cam_T_landmark;
  const auto corners = landmark.pattern->geometry().corners();
  t.in_front = true;
  bool inside = true;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p = landmark.cam_T_landmark * corners[i];
    t.corners_px[i] = camera.project(p);
    if (!(p.z() > 0.0)) t.in_front = false;
    if (!camera.is_inside(t.corners_px[i])) inside = false;
  }
  t.ring_center_px = camera.project(landmark.cam_T_landmark.translation());
  t.in_view = t.in_front && inside;
  return t;
}

namespace {

// The largest grid optics_supersampling may make (4 bytes a pixel and channel).
constexpr double kMaxFinePixels = 1 << 26;

// Everything up to the sensor into the thread's workspace image (float levels); the truth into `truth`.
cv::Mat& expose_into(const camera::Camera& camera, std::span<const SceneLandmark> landmarks,
                     const RenderOptions& options, std::vector<LandmarkTruth>& truth) {
  if (const std::string why = camera.validate(); !why.empty()) {
    throw Error("render: camera '" + camera.name + "' is invalid: " + why);
  }
  if (const std::string why = options.validate(); !why.empty()) throw Error("render: " + why);
  for (std::size_t k = 0; k < landmarks.size(); ++k) {
    if (!landmarks[k].pattern) throw Error("render: scene landmark " + std::to_string(k) + " has no pattern");
  }
  const int channels = options.color ? 3 : 1;
  truth.clear();
  for (const auto& l : landmarks) truth.push_back(ground_truth(camera, l));

  // Optics before the pixels: the scene exposed on a k-times finer grid (the same camera, its pixels
  // split k x k: fine pixel j's centre is coarse (j + 0.5) / k - 0.5), blurred there, and averaged
  // back over each pixel's k x k fine pixels. The anti-aliasing samples per fine pixel drop by k
  // (the same density on the landmark).
  if (const int k = options.optics_supersampling; k > 1 && (options.defocus_sigma_px > 0.0 || options.motion_blur_px > 0.0)) {
    if (static_cast<double>(camera.width) * camera.height * k * k > kMaxFinePixels) {
      throw Error("render: optics_supersampling " + std::to_string(k) + " makes a " + std::to_string(camera.width * k) +
                  " x " + std::to_string(camera.height * k) + " grid, over " +
                  std::to_string(static_cast<long long>(kMaxFinePixels)) + " pixels");
    }
    const camera::Camera fine = supersampled_camera(camera, k);
    RenderOptions fo = options;
    fo.optics_supersampling = 1;
    fo.defocus_sigma_px = options.defocus_sigma_px * k;
    fo.motion_blur_px = options.motion_blur_px * k;
    fo.min_samples_per_axis = std::max(2, (options.min_samples_per_axis + k - 1) / k);
    fo.max_samples_per_axis = std::max(fo.min_samples_per_axis, (options.max_samples_per_axis + k - 1) / k);
    const bool fine_image = options.background == Background::Image && options.background_image.cols == fine.width &&
                            options.background_image.rows == fine.height;
    if (options.background != Background::Flat && !fine_image) {
      // The surroundings as they are at 1x (clutter is drawn per pixel grid), each pixel k x k fine
      // pixels: only the blur's place changes, not the scene.
      cv::Mat levels1, bg8;
      background_for(camera, options, channels, levels1);
      levels1.convertTo(bg8, channels == 3 ? CV_8UC3 : CV_8UC1);
      fo.background = Background::Image;
      cv::resize(bg8, fo.background_image, cv::Size(fine.width, fine.height), 0, 0, cv::INTER_NEAREST);
    }
    std::vector<LandmarkTruth> fine_truth;
    cv::Mat coarse;
    cv::resize(expose_into(fine, landmarks, fo, fine_truth), coarse, cv::Size(camera.width, camera.height), 0, 0,
               cv::INTER_AREA);
    cv::Mat& image = workspace().image;
    image = coarse;
    return image;
  }

  // Camera motion over the exposure: the instants at which the landmarks are rendered.
  const bool moving = options.exposure_s > 0.0 && (options.camera_velocity_mps.squaredNorm() > 0.0 ||
                                                   options.camera_angular_velocity_radps.squaredNorm() > 0.0);
  const int instants = moving ? options.motion_samples : 1;
  const double fold_r =
      camera.has_distortion() ? fold_radius(camera) : std::numeric_limits<double>::infinity();

  // Step 1: per instant, the landmarks that can be seen and their pixel boxes.
  std::vector<std::vector<Prepared>> frames(static_cast<std::size_t>(instants));
  int ux0 = camera.width, uy0 = camera.height, ux1 = -1, uy1 = -1;
  for (int i = 0; i < instants; ++i) {
    Eigen::Isometry3d c_T_c0 = Eigen::Isometry3d::Identity();
    if (moving) {
      const double t = options.exposure_s * ((i + 0.5) / instants - 0.5);
      c_T_c0 = se3_exp(options.camera_velocity_mps * t, options.camera_angular_velocity_radps * t).inverse();
    }
    for (std::size_t k = 0; k < landmarks.size(); ++k) {
      const marker::Pattern& pat = *landmarks[k].pattern;
      const Eigen::Isometry3d c_T_o = c_T_c0 * landmarks[k].cam_T_landmark;
      Prepared p;
      p.pattern = &pat;
      p.scene_index = static_cast<int>(k);
      Eigen::Matrix3d g;  // [r1 r2 t]: plane (X, Y, 1) -> camera ray scaled by depth
      g << c_T_o.linear().col(0), c_T_o.linear().col(1), c_T_o.translation();
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(g);
      if (!lu.isInvertible()) continue;  // the plane passes through the camera centre: seen edge-on
      p.plane_from_norm = lu.inverse();
      if (!pixel_box(camera, c_T_o, pat.geometry().extent_radius(), fold_r, p)) continue;
      p.fine_feature = pat.module_size();
      p.coarse_feature = smallest_coarse_feature(pat);
      p.qr_half = pat.geometry().s(pat.geometry().qr_side) / 2;
      p.inner_half = pat.geometry().s(pat.geometry().frame_side - 2 * pat.geometry().frame_stroke) / 2;
      p.frame_half = pat.geometry().side() / 2;
      if (!camera.has_distortion()) {
        // A pixel subtends at most 1/f (plus skew) radians, so its footprint at a plane point P is at
        // most sqrt(2) |P| / (f cos(incidence)) = sqrt(2) |P|^2 / (f d), d = the plane's distance from
        // the camera centre; |P| <= |t| + R over the disc.
        const double d = std::abs(c_T_o.linear().col(2).dot(c_T_o.translation()));
        const double f = std::min(camera.fx(), camera.fy()) / (1.0 + std::abs(camera.skew()) / camera.fx());
        const double reach = c_T_o.translation().norm() + pat.geometry().extent_radius();
        const double bound = 1.01 * std::sqrt(2.0) * reach * reach / (f * d);
        p.footprint_test = !(bound <= std::min(p.fine_feature, p.coarse_feature));
      }
      ux0 = std::min(ux0, p.x0), uy0 = std::min(uy0, p.y0), ux1 = std::max(ux1, p.x1),
      uy1 = std::max(uy1, p.y1);
      frames[static_cast<std::size_t>(i)].push_back(std::move(p));
    }
  }

  Workspace& ws = workspace();
  cv::Mat& image = ws.image;
  background_for(camera, options, channels, image);
  if (moving && options.background != Background::Flat) {
    // A scene at infinity moves in the image with the rotation only: d = -w x e_z at the centre.
    const Eigen::Vector3d& w = options.camera_angular_velocity_radps;
    const Eigen::Vector2d vel(-camera.fx() * w.y(), camera.fy() * w.x());
    const double len = vel.norm() * options.exposure_s;
    if (len > 1e-3) {
      cv::filter2D(image, image, -1, detail::linear_blur_kernel(len, std::atan2(vel.y(), vel.x())),
                   cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
    }
  }

  if (ux1 >= ux0 && uy1 >= uy0) {
    // Step 2: the lattice rays of the union box; steps 3-4 per instant.
    const Lattice lattice = make_lattice(camera, ux0, uy0, ux1, uy1, ws.lattice_n, ws.lattice_valid);
    const auto levels = make_levels(landmarks, options);
    const cv::Rect box(ux0, uy0, ux1 - ux0 + 1, uy1 - uy0 + 1);
    cv::Mat& layer = ws.layer;
    cv::Mat& alpha = ws.alpha;
    layer.create(box.size(), channels == 3 ? CV_32FC3 : CV_32FC1);
    alpha.create(box.size(), CV_32FC1);
    layer.setTo(cv::Scalar::all(0));
    alpha.setTo(cv::Scalar::all(0));
    for (auto& frame : frames) {
      Rasteriser r(lattice, frame, options, ws);
      r.run(levels, channels, 1.0f / static_cast<float>(instants), layer, alpha);
    }
    cv::Mat roi = image(box);
    for (int y = 0; y < box.height; ++y) {
      float* o = roi.ptr<float>(y);
      const float* l = layer.ptr<float>(y);
      const float* a = alpha.ptr<float>(y);
      if (channels == 1) {
        for (int x = 0; x < box.width; ++x) o[x] = l[x] + a[x] * o[x];
        continue;
      }
      for (int x = 0; x < box.width; ++x) {
        for (int ch = 0; ch < channels; ++ch) {
          const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(x) * channels + ch;
          o[i] = l[i] + a[x] * o[i];
        }
      }
    }
  }

  // Around the landmarks a flat background stays flat under the blurs: filter the boxes only.
  cv::Rect blur_region;  // empty: the whole image
  if (options.background == Background::Flat && options.illumination_gradient.squaredNorm() == 0.0) {
    blur_region = ux1 >= ux0 && uy1 >= uy0 ? cv::Rect(ux0, uy0, ux1 - ux0 + 1, uy1 - uy0 + 1) : cv::Rect(0, 0, 1, 1);
  }
  detail::apply_optics(image, camera, options, blur_region);
  return image;
}

// The sensor: noise, 8 bits, JPEG; `levels` is changed.
cv::Mat sensor(cv::Mat& levels, const RenderOptions& options) {
  detail::apply_sensor(levels, options);
  cv::Mat image8 = detail::to_8bit(levels, options.gamma);
  if (options.jpeg_quality > 0) image8 = detail::jpeg_round_trip(image8, options.jpeg_quality);
  return image8;
}

}  // namespace

camera::Camera supersampled_camera(const camera::Camera& camera, int k) {
  if (k < 1) throw Error("supersampled_camera: k must be >= 1 (got " + std::to_string(k) + ")");
  camera::Camera fine = camera;
  fine.width = camera.width * k;
  fine.height = camera.height * k;
  // u_fine = k (u + 1/2) - 1/2: each row of K (and of P) that gives a pixel coordinate, times k,
  // plus (k - 1) / 2 times the homogeneous row.
  const double shift = 0.5 * (k - 1);
  fine.K.row(0) = k * camera.K.row(0) + shift * camera.K.row(2);
  fine.K.row(1) = k * camera.K.row(1) + shift * camera.K.row(2);
  if (camera.projection) {
    Eigen::Matrix<double, 3, 4> P = *camera.projection;
    P.row(0) = k * camera.projection->row(0) + shift * camera.projection->row(2);
    P.row(1) = k * camera.projection->row(1) + shift * camera.projection->row(2);
    fine.projection = P;
  }
  return fine;
}

Rendered render(const camera::Camera& camera, std::span<const SceneLandmark> landmarks,
                const RenderOptions& options) {
  Rendered out;
  cv::Mat& levels = expose_into(camera, landmarks, options, out.truth);
  out.image = sensor(levels, options);
  return out;
}

Exposure expose(const camera::Camera& camera, std::span<const SceneLandmark> landmarks,
                const RenderOptions& options) {
  Exposure out;
  out.levels = expose_into(camera, landmarks, options, out.truth).clone();
  return out;
}

Rendered read_out(const Exposure& exposure, const RenderOptions& options) {
  if (exposure.levels.empty() || exposure.levels.depth() != CV_32F ||
      exposure.levels.channels() != (options.color ? 3 : 1)) {
    throw Error("read_out: the exposure is empty or does not match the options' colour setting");
  }
  if (const std::string why = options.validate(); !why.empty()) throw Error("read_out: " + why);
  cv::Mat levels = exposure.levels.clone();
  return {sensor(levels, options), exposure.truth};
}

Rendered render(const camera::Camera& camera, const SceneLandmark& landmark, const RenderOptions& options) {
  return render(camera, std::span<const SceneLandmark>(&landmark, 1), options);
}

Eigen::Isometry3d view_pose(double distance_m, double yaw_rad, double pitch_rad, double roll_rad,
                            const Eigen::Vector2d& offset_px, const camera::Camera* camera) {
  if (!std::isfinite(distance_m) || distance_m <= 0.0) {
    throw Error("view_pose: distance must be > 0 m (got " + std::to_string(distance_m) + ")");
  }
  Eigen::Matrix3d r0;
  r0.col(0) = Eigen::Vector3d(0, -1, 0);  // x_o: image up
  r0.col(1) = Eigen::Vector3d(-1, 0, 0);  // y_o: image left
  r0.col(2) = Eigen::Vector3d(0, 0, -1);  // z_o: towards the camera
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r0 * (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitX()) *
                        Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                        Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()))
                           .toRotationMatrix();
  Eigen::Vector3d dir = Eigen::Vector3d::UnitZ();
  if (offset_px.squaredNorm() > 0.0) {
    const camera::Camera cam = camera ? *camera : camera::paper_camera();
    dir = cam.unproject(Eigen::Vector2d(cam.cx(), cam.cy()) + offset_px);
  }
  pose.translation() = distance_m * dir;
  return pose;
}

}  // namespace qrl::imaging
