// Step 2 (near): the square frame inside the ring.
//
// Inside the ring's inner edge, the frame (with the QR code merged into it at a distance) is the
// dark component around the centre; its convex hull reduced to 4 vertices gives the sides. Each side
// is then measured properly: sub-pixel edge points along its normal (paper outside, black stroke
// inside), undistorted, a robust total-least-squares line per side, corners as the intersections of
// adjacent lines. The labels P1..P4 come from the ring's orientation notch, sampled through the
// homography of each of the 4 cyclic labellings.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"

namespace qrl::detect::internal {
namespace {

// The notch's place is taken from the homography test when its contrast leads the other three
// labellings' places by this much (1 for paper against ink; blur and a coarse far frame lower it).
constexpr double kNotchPlaceMargin = 0.3;
// ... and when the notch is at least this deep in the image at each place (foreshortened): a far
// notch is a pixel or two deep, blurred into the ring, and the corners' homography extrapolated to
// the ring places it less exactly than the ring's own affine search does.
constexpr double kMinNotchPlaceDepthPx = 4.0;

struct Line {  // n . x = d, |n| = 1
  Eigen::Vector2d n = Eigen::Vector2d::UnitX();
  double d = 0;
  double rms = 0;
  double var_offset_at(const Eigen::Vector2d& p) const {  // variance of the line's offset at p
    const Eigen::Vector2d t(-n.y(), n.x());
    const double s = t.dot(p - mean);
    return rms * rms * (1.0 / std::max(1, count) + s * s / std::max(1e-9, spread)) + common_var;
  }
  // Variance of an offset shared by all the points (the levels fitted along a side by area placement).
  double common_var = 0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double spread = 0;  // sum of squared positions along the line
  int count = 0;
};

// Total least squares with Tukey reweighting.
std::optional<Line> fit_line(const std::vector<Eigen::Vector2d>& pts) {
  if (pts.size() < 4) return std::nullopt;
  std::vector<double> w(pts.size(), 1.0);
  Line line;
  for (int iter = 0; iter < 5; ++iter) {
    double sw = 0;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < pts.size(); ++i) {
      sw += w[i];
      m += w[i] * pts[i];
    }
    if (sw < 3) return std::nullopt;
    m /= sw;
    Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
    for (size_t i = 0; i < pts.size(); ++i) C += w[i] * (pts[i] - m) * (pts[i] - m).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
    line.n = es.eigenvectors().col(0);
    line.d = line.n.dot(m);
    line.mean = m;
    // Robust scale.
    std::vector<double> r(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) r[i] = std::abs(line.n.dot(pts[i]) - line.d);
    std::vector<double> s = r;
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    const double sigma = std::max(0.02, 1.4826 * s[s.size() / 2]);
    const double c = 4.685 * sigma;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double u = r[i] / c;
      w[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    }
  }
  double ss = 0, sw = 0, spread = 0;
  const Eigen::Vector2d t(-line.n.y(), line.n.x());
  int cnt = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (w[i] <= 0) continue;
    const double r = line.n.dot(pts[i]) - line.d;
    ss += w[i] * r * r;
    sw += w[i];
    const double s = t.dot(pts[i] - line.mean);
    spread += s * s;
    ++cnt;
  }
  line.rms = std::sqrt(ss / std::max(1e-9, sw));
  line.spread = spread;
  line.count = cnt;
  if (cnt < 4) return std::nullopt;
  return line;
}

std::optional<Eigen::Vector2d> intersect(const Line& a, const Line& b) {
  Eigen::Matrix2d A;
  A << a.n.transpose(), b.n.transpose();
  if (std::abs(A.determinant()) < 1e-6) return std::nullopt;
  return A.inverse() * Eigen::Vector2d(a.d, b.d);
}

// The frame's outline from a threshold between the ring's ink and paper levels: the dark component
// around the centre inside the ring's inner edge, its convex hull reduced to 4 vertices.
std::optional<std::array<Eigen::Vector2d, 4>> outline_quad(const cv::Mat& gray, const RingCandidate& ring,
                                                           const marker::Geometry& g, std::string* why_not) {
  auto fail_q = [&](const char* why) -> std::optional<std::array<Eigen::Vector2d, 4>> {
    if (why_not) *why_not = why;
    return std::nullopt;
  };
  const double ratio_in = g.ring_inner_radius / g.ring_outer_radius;
  // --- the dark component around the centre, inside the ring's inner edge
  const double mask_ratio = 0.5 * (ratio_in + g.frame_side / std::sqrt(2.0) / g.ring_outer_radius) + 0.01;
  const Ellipse& o = ring.outer;
  cv::Rect roi(static_cast<int>(std::floor(o.center.x() - o.semi_major * mask_ratio - 2)),
               static_cast<int>(std::floor(o.center.y() - o.semi_major * mask_ratio - 2)),
               static_cast<int>(std::ceil(2 * o.semi_major * mask_ratio + 5)),
               static_cast<int>(std::ceil(2 * o.semi_major * mask_ratio + 5)));
  roi &= cv::Rect(0, 0, gray.cols, gray.rows);
  if (roi.width < 6 || roi.height < 6) return fail_q("frame: region outside the image");
  const double thresh = 0.5 * (ring.ink_level + ring.paper_level);
  cv::Mat bin;
  cv::threshold(gray(roi), bin, thresh, 255, cv::THRESH_BINARY_INV);
  cv::Mat mask = cv::Mat::zeros(roi.size(), CV_8U);
  const Eigen::Vector2d mc = ring.center_px + (o.center - ring.center_px) * mask_ratio -
                             Eigen::Vector2d(roi.x, roi.y);
  cv::ellipse(mask, cv::RotatedRect(cv::Point2f(mc.x(), mc.y()),
                                    cv::Size2f(2 * o.semi_major * mask_ratio, 2 * o.semi_minor * mask_ratio),
                                    o.angle * 180 / M_PI),
              cv::Scalar(255), cv::FILLED);
  bin &= mask;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  const cv::Point2f centre(ring.center_px.x() - roi.x, ring.center_px.y() - roi.y);
  int best = -1;
  double best_area = 0;
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    const double a = cv::contourArea(contours[i]);
    if (a > best_area && cv::pointPolygonTest(contours[i], centre, false) >= 0) {
      best_area = a;
      best = i;
    }
  }
  if (best < 0) return fail_q("frame: no dark square around the centre");
  // Affine-invariant area check: frame area / ring outer ellipse area.
  const double expected_area =
      g.frame_side * g.frame_side / (M_PI * g.ring_outer_radius * g.ring_outer_radius) * M_PI * o.semi_major * o.semi_minor;
  if (best_area < 0.6 * expected_area || best_area > 1.35 * expected_area) return fail_q("frame: wrong size");
  std::vector<cv::Point> hull;
  cv::convexHull(contours[best], hull);
  std::vector<cv::Point> quad;
  const double perim = cv::arcLength(hull, true);
  for (double eps = 0.02; eps <= 0.2; eps += 0.01) {
    cv::approxPolyDP(hull, quad, eps * perim, true);
    if (quad.size() <= 4) break;
  }
  if (quad.size() != 4) return fail_q("frame: not a quadrilateral");

  std::array<Eigen::Vector2d, 4> q;
  for (int i = 0; i < 4; ++i) q[i] = Eigen::Vector2d(quad[i].x + roi.x, quad[i].y + roi.y);
  return q;
}

// The frame predicted from the ring alone, for landmarks too small for a clean outline: the outer
// ellipse is the affine image of the circle (far away the projection is nearly affine), the notch
// fixes the rotation, and the orientation of a front view (det < 0 from {o} to the image) fixes the
// reflection. Corners P1..P4.
struct Notch {
  double psi = 0;        // angle in the ring's circle space (see affine_of)
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // image point of the notch's middle
  double contrast = 0;   // (notch arc - median of the ring) / (paper - ink)
  double second_contrast = 0;  // the same for the brightest arc at least 60 deg from the notch
};

// The affine map of the unit circle onto the outer ellipse.
Eigen::Matrix2d affine_of(const Ellipse& e) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  Eigen::Matrix2d A;
  A << c * e.semi_major, -s * e.semi_minor, s * e.semi_major, c * e.semi_minor;
  return A;
}

// The notch as the brightest arc of the notch's width along the middle of the ring's inner half.
Notch find_notch(const cv::Mat& gray, const RingCandidate& ring, const marker::Geometry& g) {
  const Ellipse& e = ring.outer;
  const Eigen::Matrix2d A = affine_of(e);
  const double rho = 0.5 * (g.ring_inner_radius + g.notch_outer_radius) / g.ring_outer_radius;
  constexpr int kSteps = 360;
  std::array<double, kSteps> prof{};
  for (int i = 0; i < kSteps; ++i) {
    const double psi = 2 * M_PI * i / kSteps;
    const Eigen::Vector2d p = e.center + rho * A * Eigen::Vector2d(std::cos(psi), std::sin(psi));
    const double v = sample(gray, p.x(), p.y());
    prof[i] = std::isnan(v) ? ring.ink_level : v;
  }
  const int half = std::max(1, static_cast<int>(std::lround(0.7 * g.notch_half_angle / (2 * M_PI) * kSteps)));
  std::array<double, kSteps> arc{};  // sum over the notch's width centred at each step
  for (int i = 0; i < kSteps; ++i)
    for (int k = -half; k <= half; ++k) arc[i] += prof[(i + k + kSteps) % kSteps];
  const int best = static_cast<int>(std::max_element(arc.begin(), arc.end()) - arc.begin());
  const double best_sum = arc[best];
  std::array<double, kSteps> sorted = prof;
  std::nth_element(sorted.begin(), sorted.begin() + kSteps / 2, sorted.end());
  // The brightest arc at least 60 deg away from the notch: the ring's inner half is ink there.
  double second_sum = -1;
  for (int i = 0; i < kSteps; ++i) {
    const int dist = std::min((i - best + kSteps) % kSteps, (best - i + kSteps) % kSteps);
    if (dist >= kSteps / 6) second_sum = std::max(second_sum, arc[i]);
  }
  Notch n;
  n.psi = 2 * M_PI * best / kSteps;
  n.px = e.center + rho * A * Eigen::Vector2d(std::cos(n.psi), std::sin(n.psi));
  n.contrast = (best_sum / (2 * half + 1) - sorted[kSteps / 2]) / std::max(1.0, ring.paper_level - ring.ink_level);
  n.second_contrast =
      (second_sum / (2 * half + 1) - sorted[kSteps / 2]) / std::max(1.0, ring.paper_level - ring.ink_level);
  return n;
}

// The notch's place under a labelling, seen through its homography H ({o} metres -> undistorted
// px): the mean grey over the middle of the notch (half its depth, 0.6 of its width) as a share of
// the ring's paper - ink, 0 for ink and 1 for paper; NaN when fewer than 3/4 of the samples are in
// view or the notch is too shallow in the image (kMinNotchPlaceDepthPx).
double notch_place_contrast(const cv::Mat& gray, const camera::Camera& cam, const Eigen::Matrix3d& H,
                            const RingCandidate& ring, const marker::Geometry& g) {
  constexpr int kRadii = 3, kAngles = 7;
  const double r0 = g.s(g.ring_inner_radius), r1 = g.s(g.notch_outer_radius);
  const auto image_of = [&](double x, double y) -> std::optional<Eigen::Vector2d> {
    const Eigen::Vector3d p = H * Eigen::Vector3d(x, y, 1.0);
    if (!(p.z() > 0)) return std::nullopt;
    return to_image(cam, p.head<2>() / p.z());
  };
  const auto inner = image_of(r0, 0), outer = image_of(r1, 0);
  if (!inner || !outer || (*outer - *inner).norm() < kMinNotchPlaceDepthPx) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  int n = 0;
  for (int i = 0; i < kRadii; ++i) {
    const double r = r0 + (r1 - r0) * (0.25 + 0.5 * i / (kRadii - 1));
    for (int j = 0; j < kAngles; ++j) {
      const double a = g.notch_half_angle * 0.6 * (2.0 * j / (kAngles - 1) - 1.0);
      const auto p = image_of(r * std::cos(a), r * std::sin(a));
      if (!p) continue;
      const double v = sample(gray, p->x(), p->y());
      if (std::isnan(v)) continue;
      sum += v;
      ++n;
    }
  }
  if (4 * n < 3 * kRadii * kAngles) return std::numeric_limits<double>::quiet_NaN();
  return (sum / n - ring.ink_level) / std::max(1.0, ring.paper_level - ring.ink_level);
}

// The frame predicted from the ring alone, for landmarks too small for a clean outline: the outer
// ellipse is the affine image of the circle (far away the projection is nearly affine), the notch
// fixes the rotation, and the orientation of a front view (det < 0 from {o} to the image) fixes the
// reflection. Corners P1..P4.
std::array<Eigen::Vector2d, 4> predict_quad(const RingCandidate& ring, const Notch& notch, const marker::Geometry& g) {
  const Eigen::Matrix2d A = affine_of(ring.outer);
  Eigen::Matrix2d Q;  // {o} -> circle space: a reflection whose +x goes to the notch
  Q << std::cos(notch.psi), std::sin(notch.psi), std::sin(notch.psi), -std::cos(notch.psi);
  const auto P = g.corners();
  std::array<Eigen::Vector2d, 4> q;
  for (int i = 0; i < 4; ++i) q[i] = ring.outer.center + A * Q * (P[i].head<2>() / g.s(g.ring_outer_radius));
  return q;
}

// An edge point of a frame side: where it was searched (p, at fraction f along the side) and the
// edge's offset s along the side's outward normal.
struct SideHit {
  Eigen::Vector2d p;
  double f, s;
};

// Sharp edges and a wide stroke: the side's edges by area (docs/detect.md, "Edges by area"), with
// the levels fitted along the side (a straight line in f, for uneven light) instead of each point's
// own, whose noise the window's half-width multiplies. `sigmas`: each hit's blur estimate;
// `across_px`: the stroke across the side. Moves the hits' offsets where the rule allows and returns
// the variance of the line offset the fitted levels share (0 where the centroids are kept).
double place_by_area(const cv::Mat& gray, const Eigen::Vector2d& n, std::vector<SideHit>& hits,
                     std::vector<double> sigmas, double across_px, double ink, double paper) {
  if (hits.size() < 6) return 0;
  std::nth_element(sigmas.begin(), sigmas.begin() + static_cast<std::ptrdiff_t>(sigmas.size() / 2), sigmas.end());
  const double sigma = sigmas[sigmas.size() / 2];
  const double spread = kAreaEdgeSpreadPx + kAreaEdgeSpreadSigmas * sigma;
  const double w = std::max(spread, kAreaEdgeMinHalfWidthPx);
  const double lo_width = std::min(kAreaEdgeMaxLevelWidthPx, across_px - w - spread);
  if (sigma > kAreaEdgeMaxSigmaPx || lo_width < 1.0) return 0;
  std::vector<AreaProfile> profiles;
  for (const SideHit& h : hits) {
    auto pr = area_profile(gray, h.p, n, h.s, w, lo_width, kAreaEdgeMaxLevelWidthPx);
    if (!pr) return 0;
    profiles.push_back(*pr);
  }
  const auto m = static_cast<Eigen::Index>(hits.size());
  Eigen::MatrixXd A(m, 2), y(m, 2);  // levels lo, hi = x(0) + x(1) (f - 0.5)
  for (Eigen::Index k = 0; k < m; ++k) {
    A.row(k) << 1.0, hits[static_cast<size_t>(k)].f - 0.5;
    y.row(k) << profiles[static_cast<size_t>(k)].lo, profiles[static_cast<size_t>(k)].hi;
  }
  const Eigen::MatrixXd x = A.colPivHouseholderQr().solve(y);
  const Eigen::MatrixXd fitted = A * x;
  // The fitted levels' error is common to the side's points: it moves the line by w / contrast per
  // grey level. Its variance at the side's ends (the corners), from the fit's residuals.
  const double count = static_cast<double>(m);
  const double level_var = (fitted - y).squaredNorm() / std::max(1.0, count - 2) *
                           (1.0 / count + 0.25 / std::max(1e-9, A.col(1).squaredNorm()));
  const double gain = profiles[0].half_width / std::max(1.0, paper - ink);
  const double common_var = gain * gain * level_var;
  // Sensor noise: where that shared error would exceed the centroid's pixel-phase error on a side
  // (0.01-0.03 px on sharp edges), the centroids are kept.
  if (common_var > kAreaEdgeMaxCommonSdPx * kAreaEdgeMaxCommonSdPx) return 0;
  for (Eigen::Index k = 0; k < m; ++k) {
    SideHit& h = hits[static_cast<size_t>(k)];
    const double lo = fitted(k, 0), hi = fitted(k, 1);
    const double e = profiles[static_cast<size_t>(k)].edge(lo, hi);
    if (hi - lo >= 0.5 * (paper - ink) && std::abs(e - h.s) < 0.5 * profiles[static_cast<size_t>(k)].half_width) h.s = e;
  }
  return common_var;
}

}  // namespace

Eigen::Vector2d to_image(const camera::Camera& cam, const Eigen::Vector2d& undist) {
  if (!cam.has_distortion()) return undist;
  return cam.to_pixel(cam.distort(cam.to_normalised(undist)));
}
Eigen::Vector2d to_undistorted(const camera::Camera& cam, const Eigen::Vector2d& px) {
  if (!cam.has_distortion()) return px;
  return cam.undistort_pixel(px).point;
}

double shoelace_area2(const std::array<Eigen::Vector2d, 4>& q) {
  double a = 0;
  for (int i = 0; i < 4; ++i) a += q[i].x() * q[(i + 1) % 4].y() - q[(i + 1) % 4].x() * q[i].y();
  return a;
}

Eigen::Matrix3d corner_homography(const std::array<Eigen::Vector2d, 4>& img, const marker::Geometry& geometry) {
  const auto P = geometry.corners();
  Eigen::Matrix<double, 8, 8> A;
  Eigen::Matrix<double, 8, 1> b;
  for (int i = 0; i < 4; ++i) {
    const double X = P[i].x(), Y = P[i].y(), u = img[i].x(), v = img[i].y();
    A.row(2 * i) << X, Y, 1, 0, 0, 0, -u * X, -u * Y;
    A.row(2 * i + 1) << 0, 0, 0, X, Y, 1, -v * X, -v * Y;
    b(2 * i) = u;
    b(2 * i + 1) = v;
  }
  Eigen::Matrix<double, 8, 1> h = A.fullPivLu().solve(b);
  Eigen::Matrix3d H;
  H << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), 1.0;
  return H;
}

// The frame's sides measured about the quad q (image px, in order around the frame): sub-pixel
// points of each side's outer edge (ink inside, paper outside), robust lines in undistorted pixels,
// and the corners c[i] between sides i-1 and i (at q[i]) with their sigmas. `predicted`: q is a
// prediction (a wider search); ink and paper: the landmark's grey levels.
std::optional<Sides> fit_sides(const cv::Mat& gray, const camera::Camera& cam, const std::array<Eigen::Vector2d, 4>& q,
                               bool predicted, double expected_side, double ink, double paper, const marker::Geometry& g,
                               std::string* why_not) {
  auto fail = [&](const char* why) -> std::optional<Sides> {
    if (why_not) *why_not = why;
    return std::nullopt;
  };
  // --- sub-pixel edges of each side, lines in undistorted pixels
  Eigen::Vector2d qc = 0.25 * (q[0] + q[1] + q[2] + q[3]);
  const double stroke_px = expected_side * g.frame_stroke / g.frame_side;
  double search = std::clamp(0.6 * stroke_px + 1.0, 1.5, 8.0);
  if (predicted) search = std::max(search, 0.08 * expected_side + 1.0);
  // A thin stroke (far away): the crossing of the level halfway between ink and paper instead of
  // find_edge's centroid, which the stroke's inner edge pulls outward (as the ring's margin, rings.cpp).
  const bool thin_stroke = stroke_px < kThinBandPx && stroke_px >= kMinBandPx;
  std::array<Line, 4> lines, level_lines;
  bool use_level_lines = thin_stroke;
  const double level = 0.5 * (ink + paper);
  Sides fit;
  double rms_sum = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d a = q[i], b = q[(i + 1) % 4];
    const double len = (b - a).norm();
    Eigen::Vector2d t = (b - a) / len;
    Eigen::Vector2d n(-t.y(), t.x());
    if (n.dot(0.5 * (a + b) - qc) < 0) n = -n;  // outward
    const int k = std::clamp(static_cast<int>(len / 1.0), 6, 80);
    // The stroke's width across this side, from the length of the sides next to it.
    const Eigen::Vector2d next = q[(i + 2) % 4] - b;
    const double side_stroke_px = next.norm() * g.frame_stroke / g.frame_side;
    const bool thin = thin_stroke && side_stroke_px >= kMinForeshortenedBandPx;
    std::vector<Eigen::Vector2d> pts, level_pts;
    std::vector<SideHit> hits;
    std::vector<double> sigmas;
    for (int j = 0; j < k; ++j) {
      const double f = 0.12 + 0.76 * (j + 0.5) / k;
      const Eigen::Vector2d p = a + f * (b - a);
      // Outward the paper is bright: a dark-to-bright edge along +n.
      auto hit = find_edge(gray, p, n, -search, search, 0.25);
      if (!hit || hit->strength < 0.1 * (paper - ink)) continue;
      hits.push_back({p, f, hit->s});
      // The edge's blur (px) from its steepest step, as a Gaussian's: contrast / (sigma sqrt(2 pi)).
      sigmas.push_back((paper - ink) / (hit->strength * std::sqrt(2 * M_PI)));
      if (thin_stroke) {
        const auto x = thin ? level_crossing(gray, p, n, hit->s, 1.0, level) : std::nullopt;
        level_pts.push_back(to_undistorted(cam, p + (x ? *x : hit->s) * n));
      }
    }
    // The stroke across the side for the area placement: the next side's extent across this one (the
    // image quad is skewed under perspective, and the next side's length overstates it; the thin
    // rule above still uses the length).
    const double across_px = std::abs(t.x() * next.y() - t.y() * next.x()) * g.frame_stroke / g.frame_side;
    const double common_var = place_by_area(gray, n, hits, std::move(sigmas), across_px, ink, paper);
    for (const SideHit& h : hits) pts.push_back(to_undistorted(cam, h.p + h.s * n));
    auto line = fit_line(pts);
    if (!line) return fail("frame: a side has too few edge points");
    lines[i] = *line;
    lines[i].common_var = common_var;
    rms_sum += line->rms * line->rms;
    fit.edge_points += line->count;
    if (use_level_lines) {
      auto level_line = fit_line(level_pts);
      if (level_line && level_line->rms <= std::max(0.3, 1.5 * line->rms)) {
        level_lines[i] = *level_line;
      } else {
        use_level_lines = false;
      }
    }
  }
  fit.line_rms_px = std::sqrt(rms_sum / 4);
  // A frame's straight sides give edge points within a few tenths of a pixel of their lines (at most
  // 0.2 px in 300 random scenes with blur to 1.5 px and noise to 6 levels); a quad laid over the
  // QR modules from a misfitted ring (a close ring running out of view) is off by pixels.
  if (fit.line_rms_px > 1.0) return fail("frame: the sides' edge points are not on lines (rms above 1 px)");
  if (use_level_lines) lines = level_lines;
  for (int i = 0; i < 4; ++i) {
    auto p = intersect(lines[(i + 3) % 4], lines[i]);
    if (!p) return fail("frame: parallel sides");
    fit.c[i] = *p;
    fit.csig[i] = std::sqrt(0.5 * (lines[(i + 3) % 4].var_offset_at(*p) + lines[i].var_offset_at(*p)));
    if ((fit.c[i] - to_undistorted(cam, q[i])).norm() > 0.25 * expected_side + 3) return fail("frame: corner far from the outline");
  }
  return fit;
}

std::optional<FrameFit> find_frame(const cv::Mat& gray, const camera::Camera& cam, const RingCandidate& ring,
                                   const Options& options, std::string* why_not) {
  auto fail = [&](const char* why) -> std::optional<FrameFit> {
    if (why_not) *why_not = why;
    return std::nullopt;
  };
  const marker::Geometry& g = options.geometry;
  const double r_out = 0.5 * (ring.outer.semi_major + ring.outer.semi_minor);
  const double expected_side = r_out * g.frame_side / g.ring_outer_radius;
  // (Searched down to the frontal frames' limit; the detector keeps those under min_frame_side_px
  // only frontal, from their pose.)
  if (ring.outer.semi_major * g.frame_side / g.ring_outer_radius < options.min_frontal_frame_side_px) {
    return fail("frame: too small for corners");
  }

  const Notch notch = find_notch(gray, ring, g);
  if (notch.contrast < options.min_notch_contrast) return fail("frame: orientation notch not found");
  std::array<Eigen::Vector2d, 4> q;
  bool predicted = false;
  if (auto quad = outline_quad(gray, ring, g, why_not)) {
    q = *quad;
  } else {
    q = predict_quad(ring, notch, g);
    predicted = true;
  }

  std::string sides_why;
  const auto sides = fit_sides(gray, cam, q, predicted, expected_side, ring.ink_level, ring.paper_level, g, &sides_why);
  if (!sides) return fail(sides_why.c_str());
  FrameFit fit;
  fit.line_rms_px = sides->line_rms_px;
  fit.edge_points = sides->edge_points;
  std::array<Eigen::Vector2d, 4> c = sides->c;  // corner i between sides i-1 and i, i.e. at q[i]
  std::array<double, 4> csig = sides->csig;
  // Order with a positive shoelace area (P1 -> P2 -> P3 -> P4 runs that way in image coordinates).
  if (shoelace_area2(c) < 0) {
    std::reverse(c.begin(), c.end());
    std::reverse(csig.begin(), csig.end());
  }

  // --- labels: of the 4 cyclic labellings, the one whose +x of {o} points at the ring's notch.
  // With the corners known, the notch's place under each labelling is sampled through the corners'
  // homography (exact under perspective); the ring's affine notch search above is only a first cue.
  // Close up and strongly tilted, the affine circle at the notch's radius leaves the ring on the
  // foreshortened side and finds the paper inside it "brighter" than the notch (a half turn off in
  // 11 of about 1000 sweep poses under 1 m, yaw 60-70 deg). Where the notch's place under some
  // labelling is out of view or under kMinNotchPlaceDepthPx deep, or no place leads by
  // kNotchPlaceMargin, the labelling nearest to the affine notch, as before.
  const double r_mid = 0.5 * (g.s(g.ring_inner_radius) + g.s(g.notch_outer_radius));
  std::array<double, 4> place_contrast;
  bool all_places_measured = true;
  int kbest = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 4; ++k) {
    std::array<Eigen::Vector2d, 4> lab;
    for (int i = 0; i < 4; ++i) lab[i] = c[(i + k) % 4];
    const Eigen::Matrix3d H = corner_homography(lab, g);
    const Eigen::Vector3d x = H * Eigen::Vector3d(r_mid, 0, 1.0);
    const double d = (to_image(cam, x.head<2>() / x.z()) - notch.px).norm();
    if (d < best_d) {
      best_d = d;
      kbest = k;
    }
    place_contrast[k] = notch_place_contrast(gray, cam, H, ring, g);
    all_places_measured = all_places_measured && !std::isnan(place_contrast[k]);
  }
  if (all_places_measured) {
    const int kb = static_cast<int>(std::max_element(place_contrast.begin(), place_contrast.end()) - place_contrast.begin());
    double second = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < 4; ++k)
      if (k != kb) second = std::max(second, place_contrast[k]);
    // The notch is paper in an ink ring: about 1 at its place, about 0 at the other three.
    if (place_contrast[kb] - second >= kNotchPlaceMargin) kbest = kb;
  }
  fit.notch_contrast = notch.contrast;
  fit.notch_second_contrast = notch.second_contrast;
  for (int i = 0; i < 4; ++i) {
    fit.corners_undistorted[i] = c[(i + kbest) % 4];
    fit.corner_sigma_px[i] = csig[(i + kbest) % 4];
    fit.corners_px[i] = to_image(cam, fit.corners_undistorted[i]);
  }
  return fit;
}

}  // namespace qrl::detect::internal
