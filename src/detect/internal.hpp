// Internal steps of the detector: free functions chained by detector.cpp.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "qrlandmark/detect.hpp"

namespace qrl::detect::internal {

// Bilinear sample of an 8-bit grey image at a sub-pixel position (OpenCV convention); NaN outside.
// Inline: the edge scans call it tens of thousands of times per landmark.
inline double sample(const cv::Mat& gray, double u, double v) {
  if (!(u >= 0.0 && v >= 0.0 && u <= gray.cols - 1.0 && v <= gray.rows - 1.0)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (gray.cols < 2 || gray.rows < 2) return gray.at<uint8_t>(0, 0);
  const int x0 = std::min(static_cast<int>(u), gray.cols - 2);
  const int y0 = std::min(static_cast<int>(v), gray.rows - 2);
  const double fx = u - x0, fy = v - y0;
  const uint8_t* r0 = gray.ptr<uint8_t>(y0) + x0;
  const uint8_t* r1 = gray.ptr<uint8_t>(y0 + 1) + x0;
  const double top = r0[0] + fx * (r0[1] - r0[0]);
  const double bot = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bot - top);
}
// Whether a sub-pixel position lies inside the image (where `sample` is defined).
inline bool in_image(const cv::Mat& gray, const Eigen::Vector2d& q) {
  return q.x() >= 0 && q.y() >= 0 && q.x() <= gray.cols - 1 && q.y() <= gray.rows - 1;
}

// 255 where src is darker than the mean of its block x block neighbourhood by at least `c` grey
// levels, else 0: cv::adaptiveThreshold(src, bin, 255, ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY_INV,
// block, c), pixel for pixel, with its per-pixel table lookup replaced by two vectorised passes
// (saturating mean - src, compared with c): the lookup took a third of the threshold's time, and
// the thresholds a fifth of a landmark-free frame's detection. `mean` is scratch; c >= 1 (throws
// qrl::Error otherwise: at 0 the saturated difference cannot tell src = mean from src > mean).
void dark_against_mean(const cv::Mat& src, cv::Mat& bin, int block, int c, cv::Mat& mean);

// The convex hull of a closed contour of 8-connected pixels (cv::findContours' CHAIN_APPROX_NONE), as
// indices into it, the same as cv::convexHull(c, hull_idx, false, false): cv::convexHull on the
// contour's turning points only. A point inside a straight run (the same step into it and out of it)
// is the midpoint of its neighbours, never a hull vertex; the sort inside cv::convexHull gets about
// half the points (the hull took 15% of a landmark-free frame's detection). `runs` and `run_idx`
// are scratch.
void hull_of_contour(const std::vector<cv::Point>& c, std::vector<int>& hull_idx, std::vector<cv::Point>& runs,
                     std::vector<int>& run_idx);

// A fitted conic: points x (homogeneous) on it satisfy x^T C x = 0.
Eigen::Matrix3d ellipse_conic(const Ellipse& e);
// The direct least-squares ellipse of the points (at least 6), no outlier handling.
std::optional<Ellipse> direct_ellipse_fit(const std::vector<Eigen::Vector2d>& points);
// Ellipse from a least-squares fit of sub-pixel points (direct fit), with outlier rejection.
std::optional<Ellipse> fit_ellipse(std::vector<Eigen::Vector2d>& points, double max_residual_px,
                                   std::vector<Eigen::Vector2d>* inliers = nullptr);
// Point on the ellipse at parameter angle phi, and its outward unit normal.
Eigen::Vector2d ellipse_point(const Ellipse& e, double phi, Eigen::Vector2d* normal = nullptr);
// The points ellipse_point(e, 2 pi i / n) for i = 0, 1, ..., n - 1 in turn (and their normals),
// by a rotation recurrence instead of two sincos a point: the ring tests walk thousands of such
// points per image. (The recurrence drifts by about 1e-16 a step: 1e-13 px after 360.)
class EllipseWalk {
 public:
  EllipseWalk(const Ellipse& e, int n);
  // The next point (the first call gives i = 0).
  Eigen::Vector2d next(Eigen::Vector2d* normal = nullptr);

 private:
  Eigen::Vector2d center_, u_, w_;
  double a_, b_, cos_step_, sin_step_, c_ = 1, s_ = 0;
};
// Approximate geometric distance of p to the ellipse (px).
double ellipse_distance(const Ellipse& e, const Eigen::Vector2d& p);

// Strongest dark-to-bright transition along p + s n for s in [s0, s1] (sampled every `step` px,
// derivative over one pixel, the centroid of its peak; a peak cut off by the window's end is
// measured again in a window of the same size centred on it). `strength` is the grey-level step
// per pixel.
struct EdgeHit {
  double s = 0;
  double strength = 0;
};
std::optional<EdgeHit> find_edge(const cv::Mat& gray, const Eigen::Vector2d& p, const Eigen::Vector2d& n, double s0,
                                 double s1, double step = 0.5);

// Level crossings instead of find_edge's centroids for the edges next to a thin band (the ring's
// white margin, the frame's black stroke, both about 8 mm): where the band is under kThinBandPx wide,
// at least kMinBandPx wide unforeshortened (1 px at 7 m, 1.5 px at 4.5 m with the paper
// camera) and kMinForeshortenedBandPx across the edge itself (docs/detect.md, "thin bands").
inline constexpr double kThinBandPx = 3.0;
inline constexpr double kMinBandPx = 1.0;
inline constexpr double kMinForeshortenedBandPx = 0.7;

// The crossing of `level` from below to above along p + s n nearest s_near, within s_near +- half_width
// (sampled every 1/8 px, linear between samples); empty when there is none. Where the next edge is a
// pixel or two away (a thin stroke or margin) it truncates the derivative's peak on one side and
// moves find_edge's centroid towards the band by up to a few tenths of a pixel; the crossing of the
// level halfway between the two sides' levels stays within a few hundredths of the edge.
std::optional<double> level_crossing(const cv::Mat& gray, const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                                     double s_near, double half_width, double level);

// An edge's profile for its position by area (the step with the same integral): about the estimate s
// along p + s n, the integral over s +- half_width and the mean levels over lo_width beyond -half_width
// (the dark side, lo) and hi_width beyond +half_width (hi), sampled every 1/8 px (the widths are
// rounded to 1/8 px). Empty where a sample is outside the image.
struct AreaProfile {
  double s = 0, half_width = 0, integral = 0, lo = 0, hi = 0;
  // The step's position for the levels lo, hi (the profile's own, or levels fitted along a side):
  // exact at any pixel phase for a box-sampled, bilinearly interpolated edge whose profile is flat
  // beyond +- half_width, where find_edge's centroid has a pixel-phase error of 0.07 px rms on a sharp
  // edge (docs/detect.md, "edges by area").
  double edge(double lo_level, double hi_level) const {
    return s + (half_width * (lo_level + hi_level) - integral) / (hi_level - lo_level);
  }
};
std::optional<AreaProfile> area_profile(const cv::Mat& gray, const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                                        double s, double half_width, double lo_width, double hi_width);
// The frame's sides are placed by area where their edges are sharp, the blur estimated from the
// edge's steepest step at most kAreaEdgeMaxSigmaPx (about 0.5 px of defocus; beyond it the centroid's
// pixel-phase error is gone and the area's window only adds noise), and where the stroke across
// the side leaves room: the half-width kAreaEdgeSpreadPx + kAreaEdgeSpreadSigmas x the blur (at least
// kAreaEdgeMinHalfWidthPx), the dark level over 1 to kAreaEdgeMaxLevelWidthPx beyond it and the
// stroke's inner edge as far again beyond the level; the bright level over kAreaEdgeMaxLevelWidthPx
// (docs/detect.md, "edges by area").
inline constexpr double kAreaEdgeMaxSigmaPx = 0.8;
inline constexpr double kAreaEdgeSpreadPx = 1.5;
inline constexpr double kAreaEdgeSpreadSigmas = 2.5;
inline constexpr double kAreaEdgeMinHalfWidthPx = 2.5;
inline constexpr double kAreaEdgeMaxLevelWidthPx = 3.0;
// ... and where the error the fitted levels share along the side (noise) is at most this (px sd).
inline constexpr double kAreaEdgeMaxCommonSdPx = 0.008;

// ---- step 1: rings
struct RingCandidate {
  Ellipse outer, inner;                       // refined on the full-resolution image
  std::vector<Eigen::Vector2d> outer_edge;    // sub-pixel inlier edge points (distorted px)
  std::vector<Eigen::Vector2d> inner_edge;
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // perspective-corrected centre image
  double ink_level = 0, paper_level = 0;      // grey levels measured on the ring and next to it
  double score = 0;
  // Share of the outer edge's samples inside the image (below 1: the ring runs out of view, close
  // up; the orientation notch may then be out of view, and the frame's labels need the code's read).
  double in_view = 1.0;
};
std::vector<RingCandidate> find_rings(const cv::Mat& gray, const Options& options,
                                      std::vector<Rejected>* rejected);

// The image of the common centre of two concentric circles from their conics (the pole of the
// vanishing line, which is the double member of the conics' pencil).
std::optional<Eigen::Vector2d> concentric_center(const Eigen::Matrix3d& outer, const Eigen::Matrix3d& inner);

// ---- step 2: frame
struct FrameFit {
  std::array<Eigen::Vector2d, 4> corners_undistorted{};  // P1..P4, undistorted pixels (pinhole K)
  std::array<Eigen::Vector2d, 4> corners_px{};           // P1..P4, image pixels
  std::array<double, 4> corner_sigma_px{};               // from the line fits
  double line_rms_px = 0;
  double notch_contrast = 0;
  // The brightest arc of the ring's inner half at least 60 deg from the notch, the same measure: a
  // ring's is ink (about 0); a QR finder pattern's (a square ring, no notch) is another bright
  // diagonal, as bright as the "notch".
  double notch_second_contrast = 0;
  int edge_points = 0;
};
std::optional<FrameFit> find_frame(const cv::Mat& gray, const camera::Camera& camera, const RingCandidate& ring,
                                   const Options& options, std::string* why_not);

// Between image pixels and undistorted (pinhole) pixels under cam; the identity without distortion.
Eigen::Vector2d to_image(const camera::Camera& cam, const Eigen::Vector2d& undistorted_px);
Eigen::Vector2d to_undistorted(const camera::Camera& cam, const Eigen::Vector2d& image_px);

// The frame's sides measured about a quad q (image px, in order around the frame): sub-pixel points
// of each side's outer edge (ink inside, paper outside), robust lines in undistorted pixels, and the
// corners c[i] between sides i-1 and i (at q[i]). `predicted`: q is a prediction (a wider search).
struct Sides {
  std::array<Eigen::Vector2d, 4> c{};  // undistorted pixels
  std::array<double, 4> csig{};
  double line_rms_px = 0;
  int edge_points = 0;
};
std::optional<Sides> fit_sides(const cv::Mat& gray, const camera::Camera& camera, const std::array<Eigen::Vector2d, 4>& q,
                               bool predicted, double expected_side, double ink, double paper, const marker::Geometry& g,
                               std::string* why_not);

// ---- close up: the frame found by its outline where the ring runs out of view (closeup.cpp)
// Dark convex quadrilaterals of side min_side_px or more, fully in the image (outer boundaries of
// the dark components of a coarse pyramid level), largest first: the frame's outline candidates.
std::vector<std::array<Eigen::Vector2d, 4>> frame_outlines(const cv::Mat& gray, double min_side_px, int max_count);
// The frame measured about such an outline: corners in cyclic order with a positive shoelace area
// (P1..P4 up to a quarter turn: the labels come from the code's read), the ink and paper levels of
// the landmark from the pixels inside it.
struct OutlineFrame {
  FrameFit frame;
  double ink = 0, paper = 0;
};
std::optional<OutlineFrame> frame_from_outline(const cv::Mat& gray, const camera::Camera& camera,
                                               const std::array<Eigen::Vector2d, 4>& outline, const marker::Geometry& g,
                                               std::string* why_not);

// The ring's edges where they are in view, measured about their places under the corners'
// homography H: sub-pixel edge points of the outer edge (dark inside) and the inner edge (dark
// outside, the notch's arc left out), each kept as the inliers of a robust ellipse fit. For the
// joint pose of a landmark found close up.
struct RingEdges {
  std::vector<Eigen::Vector2d> outer, inner;
  double rms_px = 0;  // the outer fit's
};
RingEdges ring_edges_from_homography(const cv::Mat& gray, const Eigen::Matrix3d& H, const marker::Geometry& g, double ink,
                                     double paper);

// Twice the signed (shoelace) area of the quad q: positive when q runs P1 -> P4 as a front view does
// in image coordinates.
double shoelace_area2(const std::array<Eigen::Vector2d, 4>& q);

// Homography mapping {o} plane points (x, y, 1) (metres) to undistorted pixels, from the 4 corners.
Eigen::Matrix3d corner_homography(const std::array<Eigen::Vector2d, 4>& corners_undistorted,
                                  const marker::Geometry& geometry);

// ---- step 3: joint refinement of the pose on the corners and the ring's edges
struct JointInput {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  std::array<Eigen::Vector3d, 4> landmark_corners{};
  std::array<Eigen::Vector2d, 4> corners{};  // undistorted px
  std::array<double, 4> corner_sigma{};
  std::vector<Eigen::Vector2d> outer_edge, inner_edge;  // undistorted px
  double outer_radius = 0, inner_radius = 0;            // m
  double edge_sigma = 0.1;                              // px
};
struct JointResult {
  bool ok = false;
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();
  double chi2 = 0;
  double ring_rms_px = 0;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  int iterations = 0;
};
JointResult refine_joint(const JointInput& input, const Eigen::Isometry3d& initial);

// ---- step 3: photometric refinement (photometric.cpp), at every range with Options::photometric_pose.
// Both branches are refined, and the fit chooses between them, only under
// kPhotometricBranchRadiusPx (3 m and beyond with the paper's camera): nearer, the edge fit's choice
// was never wrong in the sweep (0.6-3.6 m) and only the chosen branch is refined, with a light
// gradient across the disc among the levels (docs/detect.md, "photometric pose").
inline constexpr double kPhotometricBranchRadiusPx = 40.0;
// Under this ring radius (about 6.5 m on the paper camera, a frame of under 19 px) each branch's
// photometric fit is started a second time from the other's, mirrored about the line of sight
// (detector.cpp, docs/detect.md).
inline constexpr double kPhotometricMirrorRadiusPx = 20.0;
inline constexpr double kPhotometricMirrorEvidence = 16.0;  // cost difference / noise variance: the branch settled
inline constexpr double kPhotometricMaxRadiusPx = 80.0;
inline constexpr double kPhotometricBandToBlur = 8.0;
// Under this ring radius (about 3.8 m on the paper camera, where the object payload's 2.68 mm
// modules are 0.6 px) the QR symbol is one unknown grey in the photometric model, and its pixels and
// the frame's are fitted; nearer, they are left out (docs/detect.md, "photometric pose").
inline constexpr double kPhotometricQrLevelRadiusPx = 32.0;
// The derivative along a pose step of a function of the landmark-plane point seen at `pixel`, from
// its gradient `G` in the plane (per m) at `plane_point`: the pixel held fixed, the point moves with
// the pose. The step (dt, w) is as pose::perturbed takes it (t + dt, exp(w) R); `plane_per_pixel` is
// d(plane)/d(pixel) there. (The photometric fit's Jacobian; G = (1, 0) and (0, 1) give the point's
// own derivative.)
inline Eigen::Matrix<double, 1, 6> plane_gradient_along_pose(
    const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_T_landmark, const Eigen::Vector2d& pixel,
    const Eigen::Vector2d& plane_point, const Eigen::Matrix2d& plane_per_pixel, const Eigen::RowVector2d& G) {
  // With P = R p + t the plane point's place in the camera frame, the step moves P by dP = dt + w x q,
  // q = R p, and p by dp = -J_p J_u dP for the pixel to stay, J_p = d(plane)/d(pixel) and
  // J_u = d(pixel)/dP = (K's top two rows - u K's third) / (K's third row . P). G dp is then
  // -a . dt - a . (w x q) = -a . dt + (a x q) . w, with a = J_u^T J_p^T G^T.
  const Eigen::Vector3d q = cam_T_landmark.linear().leftCols<2>() * plane_point;
  const Eigen::Vector3d P = q + cam_T_landmark.translation();
  const Eigen::RowVector2d b = G * plane_per_pixel;
  const Eigen::Vector3d a =
      ((b.x() * (K.row(0) - pixel.x() * K.row(2)) + b.y() * (K.row(1) - pixel.y() * K.row(2))) /
       K.row(2).dot(P))
          .transpose();
  Eigen::Matrix<double, 1, 6> out;
  out << -a.transpose(), a.cross(q).transpose();
  return out;
}
// The image width (px) of the pattern's thinnest band (the frame's stroke, the margin) across its
// most foreshortened direction, at the disc's centre.
double thinnest_band_px(const Eigen::Matrix3d& K, const marker::Geometry& g, const Eigen::Isometry3d& cam_T_landmark);
// A pixel's footprint across an edge, as the photometric model takes it with `pixel_box`: the
// pixel's square (uniform) and the blur's Gaussian mapped into the plane, along the edge's normal
// a U1 + b U2 + s N (U uniform on [-1/2, 1/2], N standard normal; a, b >= 0 not both 0, s > 0).
// Returns P(a U1 + b U2 + s N <= d); with `density`, also d/dd of it there, and d/ds into *d_ds.
double pixel_footprint_cdf(double d, double a, double b, double s, double* density = nullptr, double* d_ds = nullptr);
// Under this blur (the ring's estimate_blur, px) the photometric model's pixel footprint is the
// pixel's square blurred (pixel_footprint_cdf), not a Gaussian of the same variance: for a sharp
// image the square's ramp is up to 6% of the contrast off the Gaussian's, which far away tilts the
// pose (docs/detect.md, "photometric pose"); from about 0.3 px of blur on the two agree.
inline constexpr double kPhotometricPixelBoxBelowPx = 0.3;
// refine_photometric has converged when a step's decrease of the cost, predicted before it is tried
// or achieved, is under this many noise variances: the step is then under sqrt(it) standard
// deviations of the fit's own covariance, and is not tried (0: until no step decreases the cost).
inline constexpr double kPhotometricConverged = 0.01;
inline constexpr double kEdgeBandSigmas = 1.5;  // Options::photometric_max_pixels: a sample of those this near
inline constexpr int kPhotometricCoarsePixels = 1200;  // the fit's subsample before its step on all
inline constexpr double kPhotometricBeyondRimSigmas = 2.0;  // the pixels beyond the disc's rim, footprint sigmas
// The pixels the model covers under `cam_T_landmark`: inside the printed disc and beyond its rim by
// kPhotometricBeyondRimSigmas footprint sigmas (at least as many px), outside the QR symbol
// by 2.5 footprint sigmas (with `qr_level`, the symbol's too), in the image; where there are more than `max_pixels`, the max_pixels
// nearest to the pattern's edges, or a fixed random sample of those within kEdgeBandSigmas
// footprint sigmas of an edge where even these are more.
std::vector<Eigen::Vector2i> photometric_pixels(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                                const Eigen::Isometry3d& cam_T_landmark, double sigma_px, int max_pixels,
                                                bool qr_level = false);
struct PhotometricResult {
  bool ok = false;
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();
  double cost = 0;            // sum of the weighted squared residuals (grey levels^2)
  double noise_variance = 0;  // cost / (pixels - 10)
  double sigma_px = 0;        // the fitted blur
  int pixels = 0, iterations = 0;
  int tried_steps = 0;  // the steps evaluated (accepted or not): one residual evaluation each
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();  // pose, scaled by noise_variance
};
// What refine_photometric models and how long it fits.
struct PhotometricOptions {
  bool shading = false;  // a light gradient across the disc among the linear levels
  // The QR symbol as a square of one more unknown level (for pixels from
  // photometric_pixels(..., qr_level = true)).
  bool qr_level = false;
  int max_iterations = 6;
  int background_sectors = 8;  // 1..8: the surroundings' levels around the rim (1: one level for all)
  double converged = kPhotometricConverged;  // noise variances (0: until no step decreases the cost)
  // Each pixel's footprint its square blurred (pixel_footprint_cdf), not a Gaussian of the same
  // variance; the blur may then fall to 0.01 px.
  bool pixel_box = false;
};
// The pose (and blur) that best predicts the pixels of the printed disc from the known pattern
// (photometric.cpp's header), from `initial` and a blur of sigma_px; `contrast` = paper - ink (grey
// levels) sets the robust weight. Throws qrl::Error for background_sectors outside 1..8.
PhotometricResult refine_photometric(const cv::Mat& gray, const Eigen::Matrix3d& K, const marker::Geometry& g,
                                     const std::vector<Eigen::Vector2i>& pixels, double contrast,
                                     const Eigen::Isometry3d& initial, double sigma_px,
                                     const PhotometricOptions& options = {});
// The image's blur (Gaussian sigma, px) measured on the ring's outer edge (read.cpp).
double estimate_blur(const cv::Mat& gray, const Ellipse& outer);

// ---- step 4: read
struct ReadResult {
  std::string text;
  int version = 0;
  std::string error;
  int sampled_reads = 0;  // versions sampled module by module and decoded (passes 1-2)
  int joint_solves = 0;   // joint solves of the modules run (the costly pass 3)
};
// `blur`: the ring's estimate_blur, measured here on first need and kept for the caller's next use
// (the landmark's other reads and its photometric pose).
ReadResult read_qr(const cv::Mat& gray, const camera::Camera& camera, const Eigen::Matrix3d& H_undistorted,
                   const RingCandidate& ring, const Options& options, std::optional<double>& blur);

}  // namespace qrl::detect::internal
