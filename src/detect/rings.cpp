// Step 1 (far): the black ring as two concentric ellipses.
//
// A Gaussian pyramid makes the search scale-free: at each level a mean-adaptive threshold (block
// sized to the rings searched at that level) and the outer contours of dark components give ellipse
// candidates whose outer radius is 7-56 px at that level (from 2.5 px at full resolution); level 1
// also votes for circles of 6-20 px (full resolution) and level 0 looks for thin dark arcs (a
// black-hat), for far rings that no contour isolates. Each candidate is then refined on the
// full-resolution image: sub-pixel edge points along the normals of the outer and inner edges,
// robust ellipse fits, a radial-profile test (dark ring, lighter band inside it) that rejects filled
// discs and clutter, and the perspective-corrected centre.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"

namespace qrl::detect::internal {
namespace {

constexpr double kLevelMinRadius = 7.0;   // px at a pyramid level
constexpr double kLevelMaxRadius = 56.0;
// Level 0's second threshold: a block for outer radii up to this (px).
constexpr double kSmallRingRadius = 16.0;
// A hole's coarse candidate of outer radius [min, max) px whose outer edge is not found is tried
// again at these fractions of its size (see the refinement loop; rings of 10-24 px, 5-12 m away
// with the paper's camera, merged with clutter).
constexpr double kRetryMinRadius = 11.0;
constexpr double kRetryMaxRadius = 40.0;
constexpr double kRetryScales[] = {0.85, 0.72, 0.6};
// The circle vote at level 1 (cv::HoughCircles, HOUGH_GRADIENT): radii in level-1 px (6-20 px at full
// resolution), the closest two centres may be, Canny's upper threshold, the votes a centre needs,
// how many of the strongest circles become candidates, and the sizes tried about each (besides an
// ellipse measured about it).
constexpr double kVoteMinRadius = 3.0;
constexpr double kVoteMaxRadius = 10.0;
constexpr double kVoteMinDistance = 4.0;
constexpr double kVoteCannyHigh = 60.0;
constexpr double kVoteAccumulator = 10.0;
constexpr size_t kVoteCandidates = 10;
constexpr double kVoteScales[] = {0.8, 0.9, 1.0, 1.1, 1.2};
// The outer edge's search window about a voted circle, as a fraction of its radius.
constexpr double kVoteEdgeWindow = 0.45;
// The thin dark arcs at level 0 (Options::ring_arcs): the black-hat's square element (px), the
// black-hat's threshold (grey levels), the fewest contour points of an arc, and the outer radii
// (px, full resolution) searched: a ring a few pixels across at the ends of its minor axis.
constexpr int kArcElement = 5;
constexpr double kArcThreshold = 16;
constexpr std::size_t kArcMinPoints = 24;
constexpr double kArcMinRadius = 12.0;
constexpr double kArcMaxRadius = 48.0;
// The largest 4-fold residual of a ring's outer edge: px, and relative to its radius. Measured on
// 953 true rings of 16-28 px (4.5-7.5 m, blur 0-2, noise 0-8, flat and clutter, yaw 0-70): at most
// 0.29 px; QR finder patterns passing as rings close up: 0.41-0.60 px (0.021-0.026 r).
constexpr double kMaxFourfoldPx = 0.35;
constexpr double kMaxFourfoldRel = 0.015;
// The same on corner_window_points(), relative to the ring's mean radius R, and in px. Measured on
// 1216 ring candidates at landmarks (the detector sweep's scenes, seed 7, 2 images a cell): at most
// 0.063 R, 0.03 R at the 99th percentile; on the AprilTag borders that reached the frame stage in
// the tag images of the sweeps (seeds 2, 3, 5): 0.11-0.15 R.
constexpr double kMaxCornerFourfoldRel = 0.08;
constexpr double kMaxCornerFourfoldPx = 0.5;

// From pyramid level coordinates to full resolution: cv::pyrDown's pixel i is the Gaussian centred on
// the finer level's pixel 2i, so a level's coordinates scale by 2^L about pixel 0 (not about the
// image's outer corner, as an area resampling would).
Ellipse scale_ellipse(const Ellipse& e, double f) {
  Ellipse s = e;
  s.center = e.center * f;
  s.semi_major *= f;
  s.semi_minor *= f;
  return s;
}

Ellipse shrink(const Ellipse& e, double ratio, const Eigen::Vector2d& center) {
  Ellipse s = e;
  s.center = center + (e.center - center) * ratio;
  s.semi_major *= ratio;
  s.semi_minor *= ratio;
  return s;
}

// Sub-pixel points of an elliptical edge near `guess`: dark on the inside when `dark_inside`.
int edge_samples(const Ellipse& e) {
  return std::clamp(static_cast<int>(2 * M_PI * 0.5 * (e.semi_major + e.semi_minor) / 1.5), 24, 256);
}

// A ring may run out of the image close up (its 28 cm span fills the view from about 0.55 m on the
// paper camera, while the frame and the code inside still fit): the tests then count the samples in
// view, of which there must be at least this share.
constexpr double kMinInView = 0.6;

// Sub-pixel points along the edge: `in_view` (optional) gets the number of samples whose search
// segment lies inside the image; a sample outside is not a miss. Stops early (returning what it has)
// once more than `max_misses` samples in view found no edge.
std::vector<Eigen::Vector2d> edge_points(const cv::Mat& gray, const Ellipse& guess, bool dark_inside,
                                         double search_px, double min_strength,
                                         int max_misses = std::numeric_limits<int>::max(), int* in_view = nullptr) {
  const int n = edge_samples(guess);
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(n);
  int seen = 0;
  EllipseWalk walk(guess, n);
  for (int i = 0; i < n; ++i) {
    if (seen - static_cast<int>(pts.size()) > max_misses) break;
    Eigen::Vector2d nrm;
    const Eigen::Vector2d p = walk.next(&nrm);
    const Eigen::Vector2d dir = dark_inside ? nrm : Eigen::Vector2d(-nrm);
    if (!in_image(gray, p - search_px * dir) || !in_image(gray, p + search_px * dir)) continue;
    ++seen;
    auto hit = find_edge(gray, p, dir, -search_px, search_px, 0.5);
    if (!hit || hit->strength < min_strength) continue;
    pts.push_back(p + hit->s * dir);
  }
  if (in_view) *in_view = seen;
  return pts;
}

// The ring's outer edge found by the ring's own profile, on rays from the ellipse's centre: at each of
// the ellipse's samples p, along c + t (p - c) for t in [kProfileT0, kProfileT1], the step up outward
// (dark inside) that comes with a step down at the standard's ratio of its distance (the ring's inner
// edge), the weaker of the two the strongest. A window about a coarse ellipse takes the strongest
// edge in it, which is not the ring's where the ellipse is some pixels off and the thin ring, its
// thinner margin and the clutter beyond make several. `in_view` gets the rays inside the image.
constexpr double kProfileT0 = 0.6;
constexpr double kProfileT1 = 1.7;
// The share of the rays that must lie inside the image. Only for rings wholly in view: a pair of
// steps is also what lines of text make, and the tests of a ring cut by the image's border see too
// little of it to tell (a block of text at the border of a clutter image passed every test of the
// ring stage with 60% of its rays in view).
constexpr double kProfileMinInView = 0.9;
// Stops early (returning what it has) once more than `max_misses` rays in view found no profile.
std::vector<Eigen::Vector2d> ring_profile_points(const cv::Mat& gray, const Ellipse& e, double ratio,
                                                 double min_strength, int max_misses, int* in_view) {
  constexpr double kStep = 1.0;  // px along the ray
  constexpr int kMaxSamples = 2048;
  const int n = edge_samples(e);
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(n);
  int seen = 0;
  double v[kMaxSamples];
  EllipseWalk walk(e, n);
  for (int i = 0; i < n; ++i) {
    if (seen - static_cast<int>(pts.size()) > max_misses) break;
    const Eigen::Vector2d p = walk.next();
    const double len = (p - e.center).norm();
    if (len < 2) continue;
    const Eigen::Vector2d u = (p - e.center) / len;
    const double s_lo = ratio * kProfileT0 * len - 1.5, s_hi = kProfileT1 * len + 1.5;
    const int m = static_cast<int>((s_hi - s_lo) / kStep) + 1;
    if (s_lo < 0 || m > kMaxSamples || !in_image(gray, e.center + s_lo * u) ||
        !in_image(gray, e.center + s_hi * u))
      continue;
    ++seen;
    for (int k = 0; k < m; ++k) {
      const Eigen::Vector2d q = e.center + (s_lo + k * kStep) * u;
      v[k] = sample(gray, q.x(), q.y());
    }
    // The derivative (grey levels per px) at sample k, over its two neighbours.
    const auto d = [&](int k) { return k >= 1 && k + 1 < m ? (v[k + 1] - v[k - 1]) / (2 * kStep) : 0.0; };
    double best = min_strength, best_s = 0;
    const int k0 = std::max(2, static_cast<int>(std::ceil((kProfileT0 * len - s_lo) / kStep)));
    const int k1 = std::min(m - 3, static_cast<int>((kProfileT1 * len - s_lo) / kStep));
    for (int k = k0; k <= k1; ++k) {
      const double rise = d(k);
      if (rise < best || rise < d(k - 1) || rise <= d(k + 1)) continue;
      const double s_out = s_lo + k * kStep;
      const int j = static_cast<int>(std::lround((ratio * s_out - s_lo) / kStep));
      double fall = 0;
      constexpr int kFallWindow = static_cast<int>(1.0 / kStep);  // +-1 px about ratio x the rise
      for (int jj = std::max(1, j - kFallWindow); jj <= std::min(m - 2, j + kFallWindow); ++jj)
        fall = std::max(fall, -d(jj));
      if (const double score = std::min(rise, fall); score > best) {
        best = score;
        const double dm = d(k - 1), dp = d(k + 1), den = dm - 2 * rise + dp;
        best_s = s_out + (den < 0 ? 0.5 * (dm - dp) / den : 0.0) * kStep;
      }
    }
    if (best_s > 0) pts.push_back(e.center + best_s * u);
  }
  if (in_view) *in_view = seen;
  return pts;
}

// Mean grey level over an elliptical band [r0, r1] (fractions of the ellipse) sampled on rays.
// `sparse`: rays and samples twice as far apart (and half as many at most), for the loose first test.
void band_stats(const cv::Mat& gray, const Ellipse& e, const Eigen::Vector2d& c, double r0, double r1,
                std::vector<double>& values, bool sparse = false) {
  values.clear();
  const double r = 0.5 * (e.semi_major + e.semi_minor);
  // Rays about 1 px apart along the ellipse and samples about 0.7 px apart along each ray, capped: the
  // medians taken from these are settled long before a large ring's hundreds of rays x dozens of samples.
  const int k = sparse ? 2 : 1;
  const int n = std::clamp(static_cast<int>(2 * M_PI * r / k), 32 / k, 180 / k);
  const int m = std::clamp(static_cast<int>((r1 - r0) * r / (0.7 * k)), 2, 8 / k);
  EllipseWalk walk(e, n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = walk.next();
    double sum = 0;
    int cnt = 0;
    for (int j = 0; j < m; ++j) {
      const double f = r0 + (r1 - r0) * (j + 0.5) / m;
      const Eigen::Vector2d q = c + f * (p - c);
      double v = sample(gray, q.x(), q.y());
      if (!std::isnan(v)) {
        sum += v;
        ++cnt;
      }
    }
    if (cnt) values.push_back(sum / cnt);
  }
}

// The q-quantile of v (nearest rank below), reordering v in place: every caller passes scratch
// values it refills before the next call, so no copy is needed (percentile() with its copy took 6%
// of a landmark-free frame's time).
double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  size_t k = static_cast<size_t>(std::clamp(q, 0.0, 1.0) * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

// Amplitude (px) of the 4-fold harmonic of the points' radial residuals to the ellipse e, as a
// function of the ellipse's parametric angle: about the noise's for a ring, large for a rounded
// square, whose sides fall inside the fitted ellipse and whose corners outside it.
double fourfold_residual(const Ellipse& e, const std::vector<Eigen::Vector2d>& points) {
  if (points.size() < 8) return 0;
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atr = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d d = p - e.center;
    const double x = (c * d.x() + s * d.y()) / e.semi_major, y = (-s * d.x() + c * d.y()) / e.semi_minor;
    const double phi = std::atan2(y, x);
    const double residual = (std::hypot(x, y) - 1) * std::hypot(e.semi_major * std::cos(phi), e.semi_minor * std::sin(phi));
    const Eigen::Vector3d row(1, std::cos(4 * phi), std::sin(4 * phi));
    AtA += row * row.transpose();
    Atr += row * residual;
  }
  const Eigen::Vector3d h = AtA.ldlt().solve(Atr);
  return std::hypot(h[1], h[2]);
}

// The outer edge measured again about the fitted ellipse e (mean radius R), out to
// kCornerWindowOut R outside it: the corners of a square border (an AprilTag's) lie up to
// (sqrt 2 - 1) R outside the ellipse through its sides, beyond the fit's narrow window, so the fit's
// inliers are the sides' points alone. At each sample the edge is taken in the fit's window
// (+- `narrow` px) where one at least kCornerMinStrength times the median strength there is found,
// else the strongest step from there out to kCornerWindowOut R: a square's corners are found, and
// their 4-fold residual is 0.11-0.15 R, while a ring keeps its own edge where it has one (also
// against a dark board behind it, whose square edge beyond the thin margin can be the stronger
// step). Samples whose window runs out of the image are not measured.
constexpr double kCornerWindowOut = 0.35;
constexpr double kCornerMinStrength = 0.7;
std::vector<Eigen::Vector2d> corner_window_points(const cv::Mat& gray, const Ellipse& e, double narrow) {
  const double R = 0.5 * (e.semi_major + e.semi_minor);
  const double far = std::max(narrow, kCornerWindowOut * R);
  const int n = edge_samples(e);
  struct Sample {
    Eigen::Vector2d p, nrm;
    std::optional<EdgeHit> hit;
  };
  std::vector<Sample> samples;
  samples.reserve(n);
  std::vector<double> strengths;
  EllipseWalk walk(e, n);
  for (int i = 0; i < n; ++i) {
    Sample sm;
    sm.p = walk.next(&sm.nrm);
    if (!in_image(gray, sm.p - narrow * sm.nrm) || !in_image(gray, sm.p + far * sm.nrm)) continue;
    sm.hit = find_edge(gray, sm.p, sm.nrm, -narrow, narrow, 0.5);
    if (sm.hit) strengths.push_back(sm.hit->strength);
    samples.push_back(sm);
  }
  std::vector<Eigen::Vector2d> pts;
  if (strengths.empty()) return pts;
  std::nth_element(strengths.begin(), strengths.begin() + static_cast<std::ptrdiff_t>(strengths.size() / 2),
                   strengths.end());
  const double min_strength = std::max(4.0, kCornerMinStrength * strengths[strengths.size() / 2]);
  for (const Sample& sm : samples) {
    std::optional<EdgeHit> hit = sm.hit;
    if (!hit || hit->strength < min_strength) hit = find_edge(gray, sm.p, sm.nrm, narrow, far, 0.5);
    if (hit && hit->strength >= min_strength) pts.push_back(sm.p + hit->s * sm.nrm);
  }
  return pts;
}

// Fraction of the angles (rays from the centre) at which the ring band [0.88, 0.97] is darker than
// ink + 0.45 C and the band [0.58, 0.72] inside it is lighter than the ring band by 0.3 C, with C the
// candidate's contrast, among the rays inside the image (0 when fewer than kMinInView of them are).
double angular_agreement(const cv::Mat& gray, const Ellipse& e, double ratio, double ink, double contrast) {
  const double r = 0.5 * (e.semi_major + e.semi_minor);
  const int n = std::clamp(static_cast<int>(2 * M_PI * r / 1.0), 32, 360);
  const auto mean_on_ray = [&](const Eigen::Vector2d& p, double r0, double r1) {
    const int m = std::clamp(static_cast<int>((r1 - r0) * r / 0.5), 2, 8);
    double sum = 0;
    for (int j = 0; j < m; ++j) {
      const double f = r0 + (r1 - r0) * (j + 0.5) / m;
      const Eigen::Vector2d q = e.center + f * (p - e.center);
      const double v = sample(gray, q.x(), q.y());
      if (std::isnan(v)) return std::nan("");
      sum += v;
    }
    return sum / m;
  };
  const double ring_lo = std::max(0.5 * (1 + ratio), 0.88);
  int good = 0, seen = 0;
  EllipseWalk walk(e, n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = walk.next();
    if (!in_image(gray, e.center + 0.97 * (p - e.center))) continue;
    ++seen;
    const double ring = mean_on_ray(p, ring_lo, 0.97), inside = mean_on_ray(p, 0.58, 0.72);
    if (ring < ink + 0.45 * contrast && inside > ring + 0.3 * contrast) ++good;
  }
  return seen < kMinInView * n ? 0.0 : static_cast<double>(good) / seen;
}

// The points of a closed contour that lie on its convex hull (within `tol` px of a hull edge). The
// hull's vertices are contour points in contour order (cyclically), so each contour point is measured
// against the one hull edge that spans it: O(N), where a point-in-polygon distance per point is O(N H).
void points_on_hull(const std::vector<cv::Point>& c, const std::vector<int>& hull_idx, double tol,
                    std::vector<cv::Point>& out) {
  out.clear();
  const int n = static_cast<int>(c.size()), h = static_cast<int>(hull_idx.size());
  if (h < 3) return;
  // Hull indices in increasing contour order (convexHull returns them in hull order, which runs
  // along the contour in one direction or the other).
  std::vector<int> idx(hull_idx);
  std::sort(idx.begin(), idx.end());
  for (int k = 0; k < h; ++k) {
    const int i0 = idx[k], i1 = idx[(k + 1) % h];
    const cv::Point a = c[i0], b = c[i1];
    const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
    const int span = (i1 - i0 + n) % n;
    out.push_back(a);
    for (int s = 1; s < span; ++s) {
      const cv::Point p = c[(i0 + s) % n];
      const double d = len > 0 ? std::abs(dx * (p.y - a.y) - dy * (p.x - a.x)) / len : std::hypot(p.x - a.x, p.y - a.y);
      if (d < tol) out.push_back(p);
    }
  }
}

struct Coarse {
  Ellipse e;
  int level;
  bool hole = false;   // from a hole's contour (scaled by the standard's ratio)
  bool retry = false;  // a retry (smaller, or a second try) of a candidate whose outer edge failed
  bool vote = false;   // level 1's circle vote or level 0's thin arcs: tried after the contours
  bool recentred = false;  // a second try of a failed candidate (recentre_rings, ring_profile_retry)
};

}  // namespace

void hull_of_contour(const std::vector<cv::Point>& c, std::vector<int>& hull_idx, std::vector<cv::Point>& runs,
                     std::vector<int>& run_idx) {
  const int n = static_cast<int>(c.size());
  runs.clear();
  run_idx.clear();
  for (int i = 0; i < n; ++i) {
    const cv::Point& prev = c[(i + n - 1) % n];
    const cv::Point& next = c[(i + 1) % n];
    if (c[i] - prev != next - c[i]) {
      runs.push_back(c[i]);
      run_idx.push_back(i);
    }
  }
  if (runs.size() < 3) {  // (a degenerate contour: cv::convexHull on all of it)
    cv::convexHull(c, hull_idx, false, false);
    return;
  }
  cv::convexHull(runs, hull_idx, false, false);
  for (int& k : hull_idx) k = run_idx[static_cast<std::size_t>(k)];
}

std::vector<RingCandidate> find_rings(const cv::Mat& gray, const Options& options, std::vector<Rejected>* rejected) {
  const marker::Geometry& g = options.geometry;
  const double ratio = g.ring_inner_radius / g.ring_outer_radius;
  auto reject = [&](const Eigen::Vector2d& where, std::string why) {
    if (rejected) rejected->push_back({where, std::move(why)});
  };

  // --- coarse candidates from every pyramid level
  std::vector<Coarse> coarse;
  // Level 0 is smoothed for the threshold only (sensor noise would fray the contours); the higher
  // levels are smoothed by the pyramid itself. Edges are always measured on the original image.
  cv::Mat level = gray;
  // The levels' images and the threshold's buffers, kept per thread from frame to frame (cv::Mat's
  // create() reuses a buffer of the same size; the threshold's, shared by the levels, are made again
  // at each level's size): freed and made again every frame, these image-sized buffers came back as
  // fresh pages whenever the heap had been trimmed in between, as a landmark frame's later stages
  // make it (at 3 m 400 page faults a frame before, 270 with these kept).
  struct Scratch {
    cv::Mat smoothed, bin, mean;
    std::vector<cv::Mat> pyramid;
  };
  thread_local Scratch scratch;
  const auto next_level = [&](int L) {
    if (scratch.pyramid.size() <= static_cast<std::size_t>(L)) scratch.pyramid.resize(L + 1);
    cv::pyrDown(L == 0 ? gray : level, scratch.pyramid[L]);
    level = scratch.pyramid[L];
  };
  // A level covers outer radii [rmin, 1.15 rmax] 2^L px; one wholly outside the searched range
  // [min_ring_radius_px, max_ring_radius_px] is skipped (its pyramid image is still made, for the
  // next), and coarse candidates outside it are dropped.
  const auto skipped = [&](int L, double rmin, double rmax) {
    const double f = std::ldexp(1.0, L);
    return rmax * 1.15 * f < options.min_ring_radius_px ||
           (options.max_ring_radius_px > 0 && rmin * f > options.max_ring_radius_px);
  };
  // The searched size range, at full resolution (coarse ellipses are within ~15%).
  const auto searched_size = [&](const Ellipse& full) {
    return full.semi_major * 1.15 >= options.min_ring_radius_px &&
           (options.max_ring_radius_px <= 0 || full.semi_major <= 1.15 * options.max_ring_radius_px);
  };
  for (int L = 0;; ++L) {
    // The smallest block adaptiveThreshold takes is 3 px; a level (or image) narrower than 4 px holds
    // no ring anyway. (Found by fuzz_detect_raw: a 1 x 225 image threw from OpenCV.)
    if (std::min(level.cols, level.rows) < 4) break;
    const double f = std::ldexp(1.0, L);
    const double rmin = (L == 0) ? options.min_ring_radius_px : kLevelMinRadius;
    const bool top = std::min(level.cols, level.rows) / 2 < 2 * kLevelMaxRadius + 4;
    // At the top level, anything up to the image's size: a ring whose hole still fits in the image
    // (its outer edge may run out of view, close up) is found by the hole's contour.
    const double rmax = top ? 0.5 * std::min(level.cols, level.rows) / ratio : kLevelMaxRadius;
    // Level 1 also votes for circles (cv::HoughCircles: Canny edges vote along their gradient), for
    // rings with no contour of their own: far away over clutter the threshold joins a ring of 6-20
    // px to the clutter around it (docs/detect.md). The strongest circles become candidates, at
    // several sizes about the voted radius, which is only good to a pixel or two at this level.
    if (L == 1 && !skipped(1, kVoteMinRadius, kVoteMaxRadius)) {
      std::vector<cv::Vec3f> circles;
      cv::HoughCircles(level, circles, cv::HOUGH_GRADIENT, 1, kVoteMinDistance, kVoteCannyHigh, kVoteAccumulator,
                       static_cast<int>(kVoteMinRadius), static_cast<int>(kVoteMaxRadius));
      for (size_t k = 0; k < std::min(circles.size(), kVoteCandidates); ++k) {
        Ellipse circle;
        circle.center = Eigen::Vector2d(circles[k][0], circles[k][1]);
        circle.semi_major = circle.semi_minor = circles[k][2];
        circle.angle = 0;
        const Ellipse full = scale_ellipse(circle, f);
        for (double scale : kVoteScales) {
          Ellipse e = full;
          e.semi_major *= scale;
          e.semi_minor *= scale;
          if (searched_size(e)) coarse.push_back({e, L, false, false, true});
        }
        // And the ellipse of the outer edge measured about the circle in a wide window: a tilted
        // ring's circle is too far from its edge for any of the sizes above.
        const double r = full.semi_major;
        std::vector<Eigen::Vector2d> pts = edge_points(gray, full, true, kVoteEdgeWindow * r, 4.0);
        if (pts.size() < 12) continue;
        const auto fit = fit_ellipse(pts, std::max(1.0, 0.1 * (1 - ratio) * r));
        if (fit && fit->points >= 0.5 * edge_samples(full) && fit->semi_minor > 0.2 * fit->semi_major &&
            (fit->center - full.center).norm() < 0.3 * r && fit->semi_major > 0.6 * r && fit->semi_major < 1.8 * r &&
            searched_size(*fit)) {
          coarse.push_back({*fit, L, false, false, true});
        }
      }
    }
    if (skipped(L, rmin, rmax)) {
      if (top) break;
      next_level(L);
      continue;
    }
    if (L == 0) {  // (into its own buffer: `level` still shares the caller's image)
      cv::GaussianBlur(gray, scratch.smoothed, cv::Size(3, 3), 0.8);
      level = scratch.smoothed;
    }
    // Thin dark arcs (Options::ring_arcs): the black-hat (closing minus image) is high on dark
    // structures narrower than its element and low on broad dark clutter, so a far off-axis ring
    // stays apart from the clutter around it and the frame inside it, as one or two arcs where it is
    // thinnest. The centre line of an arc's pixels (its contour runs along both sides) is an
    // ellipse at the ring's mid radius, tried after the contours' candidates.
    if (L == 0 && options.ring_arcs && !skipped(0, kArcMinRadius, kArcMaxRadius)) {
      cv::Mat &bh = scratch.bin, &closed = scratch.mean;
      const cv::Mat element = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(kArcElement, kArcElement));
      cv::morphologyEx(scratch.smoothed, closed, cv::MORPH_CLOSE, element);
      cv::subtract(closed, scratch.smoothed, bh);
      cv::threshold(bh, bh, kArcThreshold, 255, cv::THRESH_BINARY);
      std::vector<std::vector<cv::Point>> arcs;
      cv::findContours(bh, arcs, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
      const double mid = 0.5 * (1 + ratio);  // the ring's mid radius / its outer radius
      std::vector<Eigen::Vector2d> pts;
      for (const auto& c : arcs) {
        if (c.size() < kArcMinPoints) continue;
        const cv::Rect box = cv::boundingRect(c);
        if (std::max(box.width, box.height) < kArcMinRadius * mid) continue;
        pts.clear();
        for (const cv::Point& q : c) pts.emplace_back(q.x, q.y);
        const auto arc = fit_ellipse(pts, 2.0);
        if (!arc || arc->points < 0.8 * static_cast<double>(c.size()) ||
            arc->semi_minor < 0.2 * arc->semi_major)
          continue;
        Ellipse e = *arc;
        e.semi_major /= mid;
        e.semi_minor /= mid;
        if (e.semi_major < kArcMinRadius || e.semi_major > kArcMaxRadius || !searched_size(e)) continue;
        // (An arc much shorter than its ellipse fixes it poorly: its box spans at least a third of the
        // ellipse's minor axis.)
        if (std::max(box.width, box.height) < 0.66 * mid * e.semi_minor) continue;
        coarse.push_back({e, 0, false, false, true});
      }
    }
    // Level 0 is thresholded twice: with the level's block, and with a block sized for the small
    // rings (under kSmallRingRadius px), which only level 0 sees. Far away (5-12 m) the large
    // block's mean takes in clutter 50 px away and calls a grey surround dark, and the small
    // block's mean, dominated by the ring's own neighbourhood, joins the ring to other clutter:
    // each finds rings the other misses (docs/detect.md). The small block's contours are taken over
    // the level's whole size range: at yaw 60-70 over clutter a ring of 20-45 px, a pixel thin at
    // the ends of its minor axis, breaks at the large block's threshold and stays closed at the
    // small one's.
    const bool small_pass = L == 0 && rmax > kSmallRingRadius && !skipped(0, rmin, kSmallRingRadius);
    const size_t first_pass_begin = coarse.size();
    size_t first_pass_end = coarse.size();
    for (int pass = 0; pass < (small_pass ? 2 : 1); ++pass) {
      if (pass == 1) first_pass_end = coarse.size();
      cv::Mat &bin = scratch.bin, &mean = scratch.mean;
      const int block = 2 * static_cast<int>(std::ceil(pass == 0 ? rmax : kSmallRingRadius)) + 1;
      dark_against_mean(level, bin, std::min(block, 2 * (std::min(level.cols, level.rows) / 2) - 1), 8, mean);
      // Outer contours of dark components, and their holes: the ring's hole (its inner edge) stays a
      // clean ellipse when the ring touches dark surroundings, where its outer contour does not.
      std::vector<std::vector<cv::Point>> contours;
      std::vector<cv::Vec4i> hierarchy;
      cv::findContours(bin, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
      std::vector<cv::Point> hull, outer_pts, runs;
      std::vector<int> hull_idx, run_idx;
      for (size_t ci = 0; ci < contours.size(); ++ci) {
        const auto& c = contours[ci];
        if (c.size() < 8) continue;
        const bool hole = hierarchy[ci][3] >= 0;
        const double size_scale = hole ? ratio : 1.0;  // a hole's radius is the ring's inner radius
        const double rmin_c = rmin * size_scale, rmax_c = rmax * size_scale;
        // The bounding box bounds the hull's area from above and the fitted ellipse's semi-major axis
        // from below (the hull's vertices are contour points on the fitted outline): most contours
        // (noise, text, clutter) are dropped here, before the hull.
        const cv::Rect box_c = cv::boundingRect(c);
        if (static_cast<double>(box_c.width) * box_c.height < M_PI * rmin_c * rmin_c * 0.6) continue;
        if (0.5 * std::max(box_c.width, box_c.height) > 1.3 * rmax_c * 1.15 + 2) continue;
        // The convex hull, not the contour: the blurred notch can open the ring into a C, whose
        // contour runs along both edges; its hull is still the outer ellipse.
        hull_of_contour(c, hull_idx, runs, run_idx);
        hull.clear();
        for (int k : hull_idx) hull.push_back(c[k]);
        const double area = cv::contourArea(hull);
        if (area < M_PI * rmin_c * rmin_c * 0.6 || area > M_PI * rmax_c * rmax_c * 1.3) continue;
        points_on_hull(c, hull_idx, 0.51, outer_pts);
        if (outer_pts.size() < 8) continue;
        // The coarse ellipse from the hull's moments (a filled ellipse's second moments are a^2/4 and
        // b^2/4 along its axes): O(hull size), where a least-squares fit to the contour points costs an
        // SVD per contour. The refinement below re-measures every edge on the full-resolution image.
        const cv::Moments mo = cv::moments(hull);
        if (!(mo.m00 > 0)) continue;
        const double cxx = mo.mu20 / mo.m00, cyy = mo.mu02 / mo.m00, cxy = mo.mu11 / mo.m00;
        const double half_tr = 0.5 * (cxx + cyy);
        const double disc = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
        const double a = 2 * std::sqrt(half_tr + disc);
        const double b = 2 * std::sqrt(std::max(0.0, half_tr - disc));
        if (!(b > 0) || a < rmin_c || a > rmax_c * 1.15) continue;
        if (b / a < 0.2) continue;  // beyond ~78 deg of tilt
        Ellipse e;
        e.center = Eigen::Vector2d(mo.m10 / mo.m00, mo.m01 / mo.m00);
        e.semi_major = a;
        e.semi_minor = b;
        e.angle = 0.5 * std::atan2(2 * cxy, cxx - cyy);
        double ss = 0;
        for (const auto& p : outer_pts) ss += std::pow(ellipse_distance(e, Eigen::Vector2d(p.x, p.y)), 2);
        if (std::sqrt(ss / outer_pts.size()) > 0.6 + 0.06 * a) continue;
        if (hole) {
          e.semi_major /= ratio;
          e.semi_minor /= ratio;
        }
        const Ellipse full = scale_ellipse(e, f);
        if (!searched_size(full)) continue;
        // The second pass sees most contours as the first did: a candidate that repeats one of the
        // first pass's (the same kind, centre and axes within 10%) would refine the same way.
        const auto repeats = [&](const Coarse& u) {
          const double tol = 0.1 * u.e.semi_major;
          return u.hole == hole && (u.e.center - full.center).norm() < tol &&
                 std::abs(u.e.semi_major - full.semi_major) < tol &&
                 std::abs(u.e.semi_minor - full.semi_minor) < tol;
        };
        if (pass == 1 && std::any_of(coarse.begin() + static_cast<std::ptrdiff_t>(first_pass_begin),
                                     coarse.begin() + static_cast<std::ptrdiff_t>(first_pass_end), repeats)) {
          continue;
        }
        coarse.push_back({full, L, hole});
      }
    }
    if (top) break;
    next_level(L);
  }

  // --- refine each on the full-resolution image, largest first: landmarks do not nest, so a
  // candidate centred inside an accepted ring (the QR code's finder patterns and modules, the frame,
  // the same ring seen at another pyramid level: the refinement converges to the same ellipse from
  // either start) is part of it and needs no refinement (the final passes below still merge and
  // order what was refined).
  // The circle vote's and the thin arcs' candidates come last: a ring that a contour found skips them
  // (they lie inside it), and they cannot displace a contour's refinement.
  std::stable_sort(coarse.begin(), coarse.end(), [](const Coarse& a, const Coarse& b) {
    return a.vote != b.vote ? !a.vote : a.e.semi_major > b.e.semi_major;
  });
  std::vector<RingCandidate> out;
  std::vector<double> vals;
  // The band inside the ring (0.58-0.72 of the outer radius) lighter than the ring band by at least
  // `share` of the contrast (at least 20 levels); `sparse`: on band_stats' sparse rays.
  const auto lighter_band_inside = [&](const Ellipse& e, double share, bool sparse) {
    band_stats(gray, e, e.center, 0.5 * (1 + ratio) - 0.03, 0.97, vals, sparse);
    const double ring0 = percentile(vals, 0.5);
    band_stats(gray, e, e.center, 0.58, 0.72, vals, sparse);
    const double inner0 = percentile(vals, 0.5), inner_high0 = percentile(vals, 0.85);
    return inner0 - ring0 >= share * std::max(20.0, inner_high0 - ring0);
  };
  for (size_t ci = 0; ci < coarse.size(); ++ci) {
    const Coarse cc = coarse[ci];  // (a copy: the retries below insert into `coarse`)
    const Ellipse& e0 = cc.e;
    if (std::any_of(out.begin(), out.end(),
                    [&](const RingCandidate& u) { return ellipse_distance(u.outer, e0.center) < 0; })) {
      reject(e0.center, "rings: inside a larger ring");
      continue;
    }
    const double r = 0.5 * (e0.semi_major + e0.semi_minor);
    const double width = (1.0 - ratio) * r;  // ring width, px
    // Filled blobs (most of the clutter's candidates) fail even on the coarse ellipse: a coarse
    // ellipse 10% off still has a ring's white band inside its ring band, a blob has none. (On rays
    // 2 px apart: a fifth of a landmark-free frame's time went to this test on 1 px rays.)
    if (!lighter_band_inside(e0, 0.05, true)) {
      reject(e0.center, "rings: no lighter band inside the ring (a disc or a blob)");
      continue;
    }
    // Outer edge: dark inside, search within about half the ring width.
    const double search = std::max(1.5, 0.45 * width);
    // The landmark's white margin gives the ring a clean outer edge all around.
    // (Counted among the samples in view: a close ring may run out of the image.)
    const int n_all = edge_samples(e0);
    int n_samples = n_all;
    std::vector<Eigen::Vector2d> pts =
        edge_points(gray, e0, true, search, 4.0, n_all - static_cast<int>(std::ceil(0.75 * n_all)), &n_samples);
    // A second try of this candidate about the ellipse `e`, tried right after it. It gets no second
    // try of its own, nor smaller retries (its size is measured).
    const auto try_next = [&](const Ellipse& e) {
      Coarse again = cc;
      again.e = e;
      again.recentred = true;
      again.retry = true;
      coarse.insert(coarse.begin() + static_cast<std::ptrdiff_t>(ci) + 1, again);
    };
    // A second try about the ring's own profile (Options::ring_profile_retry), for a candidate whose
    // outer edge fails below: the ellipse fitted to ring_profile_points() about the coarse ellipse,
    // tried next through the same tests when 60% of the rays in view fit that ellipse, its axes within a
    // factor 1.8 of the coarse ellipse's (the rays reach from 0.6 to 1.7 of it) and its centre within half
    // the coarse semi-minor axis. (At yaw 60-70 over clutter the coarse ellipses of a ring 15-50 px across
    // are often 20-60% too wide across the minor axis, where the thin ring breaks at the coarse levels'
    // thresholds.)
    const auto try_ring_profile = [&]() {
      if (!options.ring_profile_retry || cc.recentred) return;
      int seen = 0;
      // (Once more than (1 - 0.5 kProfileMinInView) of all the rays are missed, fewer than half of
      // those in view can find the profile: it stops there.)
      std::vector<Eigen::Vector2d> pp = ring_profile_points(
          gray, e0, ratio, 4.0, static_cast<int>((1 - 0.5 * kProfileMinInView) * n_all), &seen);
      if (seen < kProfileMinInView * n_all || pp.size() < 0.5 * seen) return;
      const auto f = fit_ellipse(pp, std::max(1.0, 0.1 * width));
      if (!f || f->points < 0.6 * seen || std::abs(std::log(f->semi_major / e0.semi_major)) > std::log(1.8) ||
          std::abs(std::log(f->semi_minor / e0.semi_minor)) > std::log(1.8) ||
          (f->center - e0.center).norm() > 0.5 * e0.semi_minor)
        return;
      try_next(*f);
    };
    if (n_samples < kMinInView * n_all || pts.size() < 0.75 * n_samples) {
      // Over clutter the coarse ellipse (a contour merged with the clutter around the ring, or the
      // circle vote's) can be a few pixels off a far ring, its outer edge then partly outside the
      // search window. The ellipse fitted to what the window did find is tried once more, next.
      if (options.recentre_rings && !cc.recentred && n_samples >= kMinInView * n_all) {
        // (The first pass stopped once a quarter of the samples were missed: all of them this time.)
        edge_points(gray, e0, true, search, 4.0, std::numeric_limits<int>::max(), &n_samples).swap(pts);
        if (pts.size() >= 0.5 * n_samples) {
          if (auto f = fit_ellipse(pts, std::max(1.0, 0.1 * width));
              f && f->points >= 0.4 * n_samples && std::abs(f->semi_major / e0.semi_major - 1) < 0.25 &&
              std::abs(f->semi_minor / e0.semi_minor - 1) < 0.25 &&
              (f->center - e0.center).norm() < 0.5 * width + 2) {
            try_next(*f);
          }
        }
      }
      if (n_samples >= kMinInView * n_all) try_ring_profile();
      // Far away over clutter the ring's 8.5 mm white margin is under a pixel and the threshold
      // often joins the ring to the frame's corners and to dark clutter around it. Its contours are
      // then no longer the ring's edges, and a hole's coarse ellipse, scaled by the standard's
      // ratio, can be too large for the outer edge's search window: try it again at smaller sizes
      // about the same centre, next (before any smaller candidate).
      if (!cc.retry && cc.hole && r >= kRetryMinRadius && r < kRetryMaxRadius) {
        std::array<Coarse, std::size(kRetryScales)> smaller;
        for (size_t i = 0; i < smaller.size(); ++i) {
          smaller[i] = cc;
          smaller[i].retry = true;
          smaller[i].e.semi_major *= kRetryScales[i];
          smaller[i].e.semi_minor *= kRetryScales[i];
        }
        coarse.insert(coarse.begin() + static_cast<std::ptrdiff_t>(ci) + 1, smaller.begin(), smaller.end());
      }
      reject(e0.center, "rings: too few outer edge points (" + std::to_string(pts.size()) + " of " +
                            std::to_string(n_samples) + " in view, " + std::to_string(n_all) +
                            " in all, about a coarse ellipse of radius " +
                            std::to_string(static_cast<int>(std::lround(r))) + " px, level " + std::to_string(cc.level) + ")");
      continue;
    }
    RingCandidate rc;
    auto outer = fit_ellipse(pts, std::max(1.0, 0.1 * width), &rc.outer_edge);
    if (!outer || outer->points < 0.65 * n_samples) {
      try_ring_profile();
      reject(e0.center, "rings: outer edge is not an ellipse");
      continue;
    }
    // A first, looser radial-profile test on this fit, before the refinement passes below: most
    // clutter that gets this far is a filled blob (the strict test on the refined ellipse follows).
    if (!lighter_band_inside(*outer, 0.15, false)) {
      try_ring_profile();
      reject(outer->center, "rings: no lighter band inside the ring (a disc or a blob)");
      continue;
    }
    // Measure again about the fitted ellipse in a narrow window: the coarse ellipse can be a few
    // pixels off (a contour from a coarse level), and a wide window then takes stray steps.
    // A window that cuts into a blurred edge's derivative peak pulls the point towards the window's
    // centre, so repeat until the ellipse stops moving (the peak is then centred in the window).
    // (The square-border test below measures in the same window first.)
    const double narrow_window = std::clamp(0.25 * width, 1.0, 2.5);
    for (int pass = 0; pass < 4; ++pass) {
      std::vector<Eigen::Vector2d> again =
          edge_points(gray, *outer, true, narrow_window, 4.0, std::numeric_limits<int>::max(), &n_samples);
      std::vector<Eigen::Vector2d> again_inliers;
      auto refit = fit_ellipse(again, std::max(0.5, 0.05 * width), &again_inliers);
      if (!refit || n_samples < kMinInView * n_all || refit->points < 0.65 * n_samples) break;
      const double moved = (refit->center - outer->center).norm() + std::abs(refit->semi_major - outer->semi_major) +
                           std::abs(refit->semi_minor - outer->semi_minor);
      outer = refit;
      rc.outer_edge = std::move(again_inliers);
      if (moved < 0.01) break;
    }
    rc.outer = *outer;
    rc.in_view = static_cast<double>(n_samples) / std::max(1, edge_samples(rc.outer));
    // A ring's outer edge is an ellipse all around; a square ring's (a QR code's finder pattern seen
    // close up, inside a landmark whose own ring is out of view) leaves residuals that swing 4 times
    // around it, which no ellipse absorbs (docs/detect.md, "Close up, the ring out of view").
    if (const double a4 = fourfold_residual(rc.outer, rc.outer_edge); a4 > std::max(kMaxFourfoldPx, kMaxFourfoldRel * 0.5 * (rc.outer.semi_major + rc.outer.semi_minor))) {
      reject(rc.outer.center, "rings: the outer edge is a rounded square (a QR finder pattern): 4-fold residual " +
                                  std::to_string(a4).substr(0, 4) + " px");
      continue;
    }
    // And a square border's corners, outside the fit's window (an AprilTag's black border, blurred,
    // is an ellipse through its rounded sides, its data cells a lighter band with a dark core).
    if (const double a4 =
            options.reject_square_borders
                ? fourfold_residual(rc.outer, corner_window_points(gray, rc.outer, narrow_window))
                : 0.0;
        a4 > std::max(kMaxCornerFourfoldPx,
                      kMaxCornerFourfoldRel * 0.5 * (rc.outer.semi_major + rc.outer.semi_minor))) {
      reject(rc.outer.center,
             "rings: the outer edge is a square's, its corners outside the ellipse (an AprilTag's "
             "border): 4-fold residual " +
                 std::to_string(a4).substr(0, 4) + " px in a wide window");
      continue;
    }
    // Radial profile: ring band dark, band inside it lighter (filled discs and blobs fail here).
    band_stats(gray, rc.outer, rc.outer.center, 0.5 * (1 + ratio) - 0.03, 0.97, vals);
    const double ring_level = percentile(vals, 0.5);
    band_stats(gray, rc.outer, rc.outer.center, 0.58, 0.72, vals);
    const double inner_level = percentile(vals, 0.5);
    const double inner_high = percentile(vals, 0.85);
    band_stats(gray, rc.outer, rc.outer.center, 1.04, 1.12, vals);
    const double outside_level = percentile(vals, 0.5);
    const double contrast = std::max(outside_level, inner_high) - ring_level;
    if (contrast < 20 || inner_level - ring_level < 0.3 * contrast) {
      reject(rc.outer.center, "rings: no lighter band inside the ring (a disc or a blob)");
      continue;
    }
    // The whole ring band is ink: its inner and outer thirds must both be dark (a thin circle is not).
    band_stats(gray, rc.outer, rc.outer.center, ratio + 0.03, ratio + 0.08, vals);
    const double ring_inner_third = percentile(vals, 0.5);
    band_stats(gray, rc.outer, rc.outer.center, 0.90, 0.96, vals);
    const double ring_outer_third = percentile(vals, 0.5);
    const double dark_limit = ring_level + 0.35 * contrast;
    if (r > 8 && (ring_inner_third > dark_limit || ring_outer_third > dark_limit)) {
      reject(rc.outer.center, "rings: the ring band is not dark across its width (a thin circle)");
      continue;
    }
    // Angle by angle, not only in the median: the ring is dark all around and the band inside it
    // lighter nearly all around (the frame's corners reach into that band at 4 narrow angles).
    // Clutter that passes the medians (text, blocks of windows) fails here.
    if (const double frac = angular_agreement(gray, rc.outer, ratio, ring_level, contrast); frac < 0.8) {
      try_ring_profile();
      reject(rc.outer.center, "rings: the ring is not dark with a lighter band inside all around (" +
                                  std::to_string(static_cast<int>(100 * frac)) + "% of the angles)");
      continue;
    }
    // The sign's inside is not blank: the frame and the QR code make the core (within 0.45 of the
    // outer radius) darker than the white band around them. A light disc in a dark surround is not.
    band_stats(gray, rc.outer, rc.outer.center, 0.05, 0.45, vals);
    const double core_level = std::accumulate(vals.begin(), vals.end(), 0.0) / std::max<std::size_t>(1, vals.size());
    if (inner_level - core_level < 0.1 * contrast) {
      reject(rc.outer.center, "rings: the inside is blank (no frame and code inside the ring)");
      continue;
    }
    rc.ink_level = ring_level;
    rc.paper_level = std::max(outside_level, inner_high);
    // Far away the white margin outside the ring is a pixel or two wide: the step from it to the
    // surroundings truncates the outer edge's derivative peak on its outer side, and the peak's
    // centroid moves inward (0.07 px head-on at 4.5 m, 0.19 px along the minor axis at 60 deg yaw),
    // more where the ring is foreshortened, which tilts the pose. There the outer edge's points for
    // the pose are the crossings of the level halfway between ink and paper, which the margin's far
    // side hardly moves (docs/detect.md, "thin bands"); the ring's tests keep the fitted ellipse.
    const double margin_major = rc.outer.semi_major * g.margin / g.ring_outer_radius;
    const double margin_minor = rc.outer.semi_minor * g.margin / g.ring_outer_radius;
    if (margin_major < kThinBandPx && margin_major >= kMinBandPx && margin_minor >= kMinForeshortenedBandPx) {
      const double halfway = 0.5 * (ring_level + inner_high);
      const int n = edge_samples(rc.outer);
      std::vector<Eigen::Vector2d> xpts, xin;
      EllipseWalk walk(rc.outer, n);
      for (int i = 0; i < n; ++i) {
        Eigen::Vector2d nrm;
        const Eigen::Vector2d p = walk.next(&nrm);
        if (auto s = level_crossing(gray, p, nrm, 0.0, 1.5, halfway)) xpts.push_back(p + *s * nrm);
      }
      if (auto xf = fit_ellipse(xpts, std::max(0.5, 0.05 * width), &xin); xf && xf->points >= 0.65 * n) {
        rc.outer_edge = std::move(xin);
      }
    }
    // Inner edge, from the standard ratio: dark outside it.
    Ellipse guess = shrink(rc.outer, ratio, rc.outer.center);
    std::vector<Eigen::Vector2d> ipts =
        edge_points(gray, guess, false, std::max(1.0, 0.3 * width), 0.15 * contrast / std::max(1.0, 0.5 * width));
    rc.center_px = rc.outer.center;
    if (ipts.size() >= 12) {
      auto inner = fit_ellipse(ipts, std::max(0.8, 0.08 * width), &rc.inner_edge);
      if (inner && inner->points >= 0.5 * ipts.size()) {
        const double ra = inner->semi_major / rc.outer.semi_major;
        const double rb = inner->semi_minor / rc.outer.semi_minor;
        const double tol = options.ring_ratio_tolerance;
        if (std::abs(ra / ratio - 1) > tol || std::abs(rb / ratio - 1) > tol ||
            (inner->center - rc.outer.center).norm() > 0.1 * r + 1.0) {
          reject(rc.outer.center, "rings: inner edge not concentric with the standard's ratio");
          continue;
        }
        rc.inner = *inner;
        // The ellipses' centres lie off the rings' centre by a perspective shift that grows as the
        // radius squared: extrapolated to radius 0 they give the centre to first order, the check on
        // the exact pole of the vanishing line (which noise in the two fits can throw off) and the
        // fallback.
        const Eigen::Vector2d first_order =
            rc.outer.center - (rc.outer.center - inner->center) / (1.0 - ratio * ratio);
        const double shift = (rc.outer.center - first_order).norm();
        const auto pole = concentric_center(ellipse_conic(rc.outer), ellipse_conic(rc.inner));
        rc.center_px = pole && (*pole - first_order).norm() < 0.5 + 0.2 * shift ? *pole : first_order;
      } else {
        rc.inner_edge.clear();
      }
    }
    if (rc.inner.points == 0 && r > 12) {
      // Large enough that the inner edge must be visible.
      reject(rc.outer.center, "rings: inner edge not found");
      continue;
    }
    rc.score = rc.outer.points * contrast;
    out.push_back(std::move(rc));
  }

  // --- one candidate per ring: the pyramid levels overlap, and landmarks do not nest, so anything
  // inside a larger ring (its QR code's finder patterns, say) is part of it
  std::sort(out.begin(), out.end(), [](const RingCandidate& a, const RingCandidate& b) {
    return a.outer.semi_major * a.outer.points > b.outer.semi_major * b.outer.points;
  });
  std::vector<RingCandidate> by_size;
  for (auto& c : out) {
    bool dup = false;
    for (const auto& u : by_size) {
      if ((u.outer.center - c.outer.center).norm() < 0.3 * u.outer.semi_major &&
          std::abs(u.outer.semi_major / c.outer.semi_major - 1) < 0.3) {
        dup = true;
        break;
      }
    }
    if (!dup) by_size.push_back(std::move(c));
  }
  std::sort(by_size.begin(), by_size.end(),
            [](const RingCandidate& a, const RingCandidate& b) { return a.outer.semi_major > b.outer.semi_major; });
  std::vector<RingCandidate> unique;
  for (auto& c : by_size) {
    bool inside = false;
    for (const auto& u : unique)
      if (ellipse_distance(u.outer, c.outer.center) < 0) inside = true;
    if (inside) {
      reject(c.outer.center, "rings: inside a larger ring");
      continue;
    }
    unique.push_back(std::move(c));
  }
  return unique;
}

}  // namespace qrl::detect::internal
