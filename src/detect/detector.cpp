// The detector's driver: the four steps in order, with a time profile.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::detect {
namespace {

// A ring with fewer of its outer edge samples in view than this is "partly out of view".
constexpr double kFullyInView = 0.98;
// A notch whose second-brightest arc (60 deg or more away) reaches this share of its contrast is not
// unique (true rings in a 300-scene dump: at most 0.42 below 150 px radius; QR finder patterns 0.86-1).
constexpr double kMaxSecondNotch = 0.6;
constexpr double kPhantomMinRange = 2.0;  // m, see unique_notch below

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// The remap tables of a camera (cached: a video uses one camera for every frame).
cv::Mat undistorted_image(const cv::Mat& gray, const camera::Camera& cam) {
  struct Cache {
    Eigen::Matrix3d K;
    std::array<double, 5> dist;
    int w = 0, h = 0;
    cv::Mat map_x, map_y;
  };
  static thread_local Cache cache;
  if (cache.w != cam.width || cache.h != cam.height || cache.K != cam.K || cache.dist != cam.dist) {
    cache.K = cam.K;
    cache.dist = cam.dist;
    cache.w = cam.width;
    cache.h = cam.height;
    cache.map_x.create(cam.height, cam.width, CV_32F);
    cache.map_y.create(cam.height, cam.width, CV_32F);
    for (int v = 0; v < cam.height; ++v) {
      float* mx = cache.map_x.ptr<float>(v);
      float* my = cache.map_y.ptr<float>(v);
      for (int u = 0; u < cam.width; ++u) {
        const Eigen::Vector2d src = cam.to_pixel(cam.distort(cam.to_normalised(Eigen::Vector2d(u, v))));
        mx[u] = static_cast<float>(src.x());
        my[u] = static_cast<float>(src.y());
      }
    }
  }
  cv::Mat out;
  cv::remap(gray, out, cache.map_x, cache.map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
  return out;
}

// The frame with its labels turned by k quarter turns (P1 takes P(1+k)'s corner, and so on).
internal::FrameFit turned_labels(const internal::FrameFit& f, int k) {
  internal::FrameFit turned = f;
  for (int i = 0; i < 4; ++i) {
    turned.corners_px[i] = f.corners_px[(i + k) % 4];
    turned.corners_undistorted[i] = f.corners_undistorted[(i + k) % 4];
    turned.corner_sigma_px[i] = f.corner_sigma_px[(i + k) % 4];
  }
  return turned;
}

// The angle between the landmark's normal and the line of sight to its centre (the same on both
// branches: each is the other's mirror about that line).
double tilt_from_line_of_sight(const Eigen::Isometry3d& cam_T_landmark) {
  const Eigen::Vector3d n = cam_T_landmark.linear().col(2);
  const Eigen::Vector3d d = cam_T_landmark.translation().normalized();
  return std::acos(std::min(1.0, std::abs(n.dot(d))));
}

// The frame's side in the image where it is not foreshortened: of the quadrilateral's two pairs of
// opposite sides, the longer pair's mean length (the mean, not the longest side, so that one corner's
// noise does not make a frame larger).
double unforeshortened_side(const std::array<Eigen::Vector2d, 4>& q) {
  double side[4];
  for (int i = 0; i < 4; ++i) side[i] = (q[(i + 1) % 4] - q[i]).norm();
  return 0.5 * std::max(side[0] + side[2], side[1] + side[3]);
}

// A refined branch as the pose stage's solution.
pose::Solution refined_solution(const pose::PlaneObservations& obs, const Eigen::Isometry3d& T, double chi2, int iterations) {
  pose::Solution sol;
  sol.cam_T_landmark = T;
  sol.rms_error_px = pose::rms_reprojection_error(obs, T);
  sol.chi2 = chi2;
  sol.iterations = iterations;
  sol.termination = pose::Termination::Cost;
  return sol;
}

// The winning branch as est's pose, the other as its alternative unless it converged onto the same
// pose, with its posterior probability from the chi-square difference (equal priors); `ambiguous`
// says whether that probability exceeds the limit. Returns whether the alternative was kept.
bool choose_branch(pose::PoseEstimate& est, const pose::Solution& win, const Eigen::Matrix<double, 6, 6>& covariance,
                   const std::optional<pose::Solution>& lose, double max_alternative_probability, bool& ambiguous) {
  est.best = win;
  est.covariance = covariance;
  if (lose && pose::rotation_error(lose->cam_T_landmark, win.cam_T_landmark) > 1e-3) {
    est.alternative = *lose;
    const double evidence = lose->chi2 - win.chi2;
    est.ambiguity_ratio = est.best.rms_error_px / std::max(1e-12, est.alternative->rms_error_px);
    est.alternative_probability = 1.0 / (1.0 + std::exp(0.5 * evidence));
    ambiguous = est.alternative_probability > max_alternative_probability;
    return true;
  }
  est.alternative.reset();
  est.alternative_probability = 0;
  est.ambiguity_ratio = 0;
  ambiguous = false;
  return false;
}

// The joint refinements of the two branches (jb from est's best, ja from its alternative): the lower
// chi2 as est's pose (choose_branch), with the ring's edges' rms under each branch in lm.
void choose_joint(pose::PoseEstimate& est, const pose::PlaneObservations& obs, const internal::JointResult& jb,
                  const internal::JointResult& ja, double max_alternative_probability, Landmark& lm, bool& ambiguous) {
  if (!jb.ok && !ja.ok) return;
  const bool take_alt = ja.ok && (!jb.ok || ja.chi2 < jb.chi2);
  const internal::JointResult& win = take_alt ? ja : jb;
  const internal::JointResult& lose = take_alt ? jb : ja;
  std::optional<pose::Solution> other;
  if (lose.ok) other = refined_solution(obs, lose.cam_T_landmark, lose.chi2, lose.iterations);
  lm.ring_rms_best_px = win.ring_rms_px;
  if (choose_branch(est, refined_solution(obs, win.cam_T_landmark, win.chi2, win.iterations), win.covariance, other,
                    max_alternative_probability, ambiguous)) {
    lm.ring_rms_alternative_px = lose.ring_rms_px;
  }
}

// The corners the pose projects to (step 3 reports these: the pose uses the ring's edges too).
void corners_from_pose(Landmark& lm, const camera::Camera& camera, const std::array<Eigen::Vector3d, 4>& P,
                       const Eigen::Isometry3d& cam_T_landmark) {
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d pc = cam_T_landmark * P[i];
    if (pc.z() > 0) lm.corners_px[i] = camera.project(pc);
  }
}

// A read's text and, when it parses, its payload (the landmark is then decoded).
void take_read(Landmark& lm, const internal::ReadResult& rr) {
  lm.payload_text = rr.text;
  lm.qr_version = rr.version;
  auto parsed = payload::parse(rr.text);
  if (parsed) {
    lm.fields = *parsed.value;
    lm.stage = Stage::Decoded;
  } else {
    lm.read_error = "payload: " + parsed.error.to_string();
  }
}

// Whether p lies inside the convex quad q (either orientation).
bool inside_quad(const std::array<Eigen::Vector2d, 4>& q, const Eigen::Vector2d& p) {
  int pos = 0, neg = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d a = q[i], b = q[(i + 1) % 4];
    const double c = (b - a).x() * (p - a).y() - (b - a).y() * (p - a).x();
    (c >= 0 ? pos : neg)++;
  }
  return pos == 4 || neg == 4;
}

// Close up the ring runs out of view and the ring step misses the landmark, while its frame and code
// are large and clear (from about 0.55 m down to where the frame leaves the view, ~0.35 m with the
// paper's camera). The frame is then found by its outline (closeup.cpp), its labels by the code's
// read under each quarter turn (the read samples the module grid where the labels put it: only the
// right labelling decodes), and the pose from its corners alone. Only a frame whose code reads is
// reported; what the ring step reported inside its disc at the rings' stage (its code's finder
// patterns, which look like rings 4-8 m away) is dropped.
void close_up(const cv::Mat& gray, const camera::Camera& camera, const camera::Camera& pinhole, const Options& options,
              Detections& out, std::vector<Rejected>* rejected) {
  const marker::Geometry& g = options.geometry;
  constexpr int kMaxOutlines = 3;
  auto t = Clock::now();
  const auto outlines = internal::frame_outlines(gray, options.close_up_min_side_px, kMaxOutlines);
  out.timing.frame += ms_since(t);
  Options read_options = options;
  read_options.joint_read = false;  // the modules of a frame this large are 3 px or more
  for (const auto& outline : outlines) {
    const Eigen::Vector2d centre = 0.25 * (outline[0] + outline[1] + outline[2] + outline[3]);
    const Eigen::Vector2d centre_px = camera.to_pixel(camera.distort(camera.to_normalised(centre)));
    if (std::any_of(out.landmarks.begin(), out.landmarks.end(), [&](const Landmark& l) {
          return l.stage != Stage::Rings && inside_quad(l.corners_px, centre_px);
        })) {
      continue;
    }
    t = Clock::now();
    std::string why;
    auto found = internal::frame_from_outline(gray, pinhole, outline, g, &why);
    out.timing.frame += ms_since(t);
    if (!found) {
      if (rejected) rejected->push_back({centre, why});
      continue;
    }
    // The ring as the labels' homography places it (for the read's levels and its blur estimate).
    t = Clock::now();
    internal::RingCandidate ring;
    ring.ink_level = found->ink;
    ring.paper_level = found->paper;
    {
      const Eigen::Matrix3d H = internal::corner_homography(found->frame.corners_undistorted, g);
      std::vector<Eigen::Vector2d> rim;
      int in_view = 0;
      for (int k = 0; k < 48; ++k) {
        const double a = 2 * M_PI * k / 48;
        const Eigen::Vector3d x = H * Eigen::Vector3d(g.s(g.ring_outer_radius) * std::cos(a), g.s(g.ring_outer_radius) * std::sin(a), 1);
        if (!(x.z() > 0)) continue;
        rim.push_back(x.head<2>() / x.z());
        in_view += internal::in_image(gray, rim.back());
      }
      if (auto e = internal::direct_ellipse_fit(rim)) ring.outer = *e;
      ring.outer.points = 0;
      ring.in_view = in_view / 48.0;
      const Eigen::Vector3d c = H * Eigen::Vector3d(0, 0, 1);
      ring.center_px = c.head<2>() / c.z();
    }
    std::optional<double> blur;
    std::optional<internal::ReadResult> read;
    internal::FrameFit frame = found->frame;
    for (int k = 0; k < 4 && !read; ++k) {
      const internal::FrameFit turned = turned_labels(found->frame, k);
      internal::ReadResult rr = internal::read_qr(gray, pinhole, internal::corner_homography(turned.corners_undistorted, g),
                                                  ring, read_options, blur);
      if (!rr.text.empty()) {
        read = std::move(rr);
        frame = turned;
      }
    }
    out.timing.read += ms_since(t);
    if (!read) {
      if (rejected) rejected->push_back({centre, "close up: a dark quadrilateral whose code does not read in any orientation"});
      continue;
    }
    Landmark lm;
    lm.stage = Stage::Frame;
    for (int i = 0; i < 4; ++i) lm.corners_px[i] = frame.corners_px[i];
    lm.line_fit_rms_px = frame.line_rms_px;
    t = Clock::now();
    const auto P = g.corners();
    std::array<double, 4> sig;
    for (int i = 0; i < 4; ++i)
      sig[i] = options.corner_sigma_px > 0 ? options.corner_sigma_px : std::max(0.02, frame.corner_sigma_px[i]);
    pose::PlaneObservations obs;
    obs.image_px = frame.corners_undistorted;
    obs.landmark_points = P;
    obs.K = camera.K;
    obs.sigma_px = sig;
    const pose::RefineOptions ropt;
    pose::PoseEstimate est = pose::estimate(obs, ropt);
    const Eigen::Matrix3d H = internal::corner_homography(frame.corners_undistorted, g);
    if (est.ok()) {
      // Both branches refined jointly on the corners and the ring's edges in view (as step 3 does for
      // a ring found by the ring step); the lower chi2 wins.
      const internal::RingEdges edges = internal::ring_edges_from_homography(gray, H, g, found->ink, found->paper);
      internal::JointInput jin;
      jin.K = camera.K;
      jin.landmark_corners = P;
      jin.corners = frame.corners_undistorted;
      jin.corner_sigma = sig;
      jin.outer_edge = edges.outer;
      jin.inner_edge = edges.inner;
      jin.outer_radius = g.s(g.ring_outer_radius);
      jin.inner_radius = g.s(g.ring_inner_radius);
      jin.edge_sigma = std::max(0.05, edges.rms_px);
      const internal::JointResult jb = internal::refine_joint(jin, est.best.cam_T_landmark);
      internal::JointResult ja;
      if (est.alternative) ja = internal::refine_joint(jin, est.alternative->cam_T_landmark);
      choose_joint(est, obs, jb, ja, ropt.max_alternative_probability, lm, est.ambiguous);
    }
    out.timing.pose += ms_since(t);
    const Eigen::Vector3d c = H * Eigen::Vector3d(0, 0, 1);
    Eigen::Vector2d centre_undistorted = c.head<2>() / c.z();
    if (est.ok()) {
      lm.ambiguous = est.ambiguous;
      const Eigen::Vector3d tr = est.best.cam_T_landmark.translation();
      lm.range_m = tr.norm();
      lm.bearing = tr.normalized();
      centre_undistorted = pinhole.project(tr);
      corners_from_pose(lm, camera, P, est.best.cam_T_landmark);
      lm.pose = est;
    } else {
      lm.range_m = 0;
      lm.bearing = pinhole.unproject(centre_undistorted);
    }
    lm.ring_center_px = camera.to_pixel(camera.distort(camera.to_normalised(centre_undistorted)));
    if (options.decode) take_read(lm, *read);
    // What the ring step reported inside this landmark's disc, at the rings' stage, is part of it.
    const Eigen::Matrix3d Hinv = H.inverse();
    std::erase_if(out.landmarks, [&](const Landmark& l) {
      if (l.stage != Stage::Rings) return false;
      const Eigen::Vector2d u = camera.undistort_pixel(l.ring_center_px).point;
      const Eigen::Vector3d X = Hinv * Eigen::Vector3d(u.x(), u.y(), 1);
      const bool inside = X.z() != 0 && (X.head<2>() / X.z()).norm() < g.extent_radius();
      if (inside && rejected) rejected->push_back({u, "rings: inside a landmark found close up (its code's finder pattern)"});
      return inside;
    });
    out.landmarks.push_back(std::move(lm));
  }
}

}  // namespace

const char* to_string(Stage stage) {
  switch (stage) {
    case Stage::Rings: return "rings";
    case Stage::Frame: return "frame";
    case Stage::Decoded: return "decoded";
  }
  return "?";
}

std::string Options::validate() const {
  if (std::string g = geometry.validate(); !g.empty()) return "geometry: " + g;
  if (!(min_ring_radius_px >= 1.5)) return "min_ring_radius_px must be >= 1.5";
  if (!(max_ring_radius_px == 0 || max_ring_radius_px >= min_ring_radius_px))
    return "max_ring_radius_px must be 0 (no limit) or >= min_ring_radius_px";
  if (!(ring_ratio_tolerance > 0 && ring_ratio_tolerance < 0.5)) return "ring_ratio_tolerance must be in (0, 0.5)";
  if (!(min_frame_side_px >= 4)) return "min_frame_side_px must be >= 4";
  if (!(min_frontal_frame_side_px >= 4 && min_frontal_frame_side_px <= min_frame_side_px))
    return "min_frontal_frame_side_px must be in [4, min_frame_side_px]";
  if (!(max_frontal_tilt >= 0 && max_frontal_tilt < M_PI / 2))
    return "max_frontal_tilt must be in [0, pi/2) rad";
  if (!(max_frameless_ring_px == 0 || max_frameless_ring_px >= 4))
    return "max_frameless_ring_px must be 0 (no limit) or >= 4";
  if (!(min_notch_contrast > 0 && min_notch_contrast < 1)) return "min_notch_contrast must be in (0, 1)";
  if (!(close_up_min_side_px >= 40)) return "close_up_min_side_px must be >= 40";
  if (!(corner_sigma_px >= 0)) return "corner_sigma_px must be >= 0";
  if (!(photometric_max_pixels >= 100)) return "photometric_max_pixels must be >= 100";
  return {};
}

Detections detect(const cv::Mat& image, const camera::Camera& camera, const Options& options) {
  const auto t_start = Clock::now();
  if (image.empty()) throw Error("detect: the image is empty");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    throw Error("detect: unsupported image type (need 8-bit grey, BGR or BGRA)");
  }
  if (image.cols != camera.width || image.rows != camera.height) {
    throw Error("detect: the image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                " but the camera '" + camera.name + "' is " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height));
  }
  if (std::string why = options.validate(); !why.empty()) throw Error("detect: options: " + why);
  Detections out;
  std::vector<Rejected>* rejected = options.keep_rejected ? &out.rejected : nullptr;
  const marker::Geometry& g = options.geometry;

  // step 0: grey, and with lens distortion the image the ideal pinhole camera would see (every later
  // step then deals with straight lines and true ellipses; the results are mapped back at the end)
  cv::Mat gray;
  if (image.channels() == 1) {
    gray = image;
  } else {
    cv::cvtColor(image, gray, image.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
  }
  camera::Camera pinhole = camera;
  if (camera.has_distortion()) {
    gray = undistorted_image(gray, camera);
    pinhole.dist = {};
  }
  out.timing.prepare = ms_since(t_start);

  // step 1: rings
  auto t = Clock::now();
  std::vector<internal::RingCandidate> rings = internal::find_rings(gray, options, rejected);
  out.timing.rings = ms_since(t);

  for (const auto& ring : rings) {
    Landmark lm;
    lm.stage = Stage::Rings;
    lm.outer = ring.outer;
    lm.inner = ring.inner;
    lm.ring_center_px = camera.to_pixel(camera.distort(camera.to_normalised(ring.center_px)));
    lm.bearing = pinhole.unproject(ring.center_px);
    const double r_px = ring.outer.semi_major;
    lm.range_m = camera.fx() * g.s(g.ring_outer_radius) / r_px;

    // step 2: frame
    t = Clock::now();
    std::string why;
    auto frame = internal::find_frame(gray, pinhole, ring, options, &why);
    out.timing.frame += ms_since(t);
    if (!frame) {
      if (rejected && !why.empty()) rejected->push_back({ring.center_px, why});
      // Large enough, and wholly in view, a landmark's ring has its frame inside (Options).
      if (options.max_frameless_ring_px > 0 && ring.in_view >= kFullyInView &&
          ring.outer.semi_minor >= options.max_frameless_ring_px) {
        if (rejected) {
          rejected->push_back(
              {ring.center_px, "rings: no frame inside a ring in view with a semi-minor axis of " +
                                   std::to_string(static_cast<int>(ring.outer.semi_minor)) +
                                   " px (not a landmark)"});
        }
        continue;
      }
      out.landmarks.push_back(std::move(lm));
      continue;
    }
    // A ring partly out of view may have its orientation notch out of view too, and the brightest arc
    // found instead labels the corners a quarter turn off (the pose then rotated about the normal).
    // Unless the places of the notch under the other labellings are all in view, the code's read
    // confirms the labels: it samples the module grid in the labels' orientation, with the finder
    // patterns where the labels put them, so only the right labelling decodes. Such a ring gets
    // corners and a pose only with the labelling that decodes, else it stays at the rings.
    std::optional<internal::ReadResult> early_read;
    std::optional<double> blur;  // the ring's estimate_blur, measured once on first need (reads, pose)
    const auto other_notch_places_in_view = [&] {
      // Where the notch would be under the other 3 labellings (a quarter turn each): when all three
      // are in the image (and not the brightest arc), the notch found is the only one.
      const Eigen::Matrix3d H = internal::corner_homography(frame->corners_undistorted, g);
      const double r_mid = 0.5 * (g.s(g.ring_inner_radius) + g.s(g.notch_outer_radius));
      for (int k = 1; k < 4; ++k) {
        const double a = k * M_PI / 2;
        const Eigen::Vector3d x = H * Eigen::Vector3d(r_mid * std::cos(a), r_mid * std::sin(a), 1.0);
        if (!(x.z() > 0)) return false;
        if (!internal::in_image(gray, x.head<2>() / x.z())) return false;
      }
      return true;
    };
    // A notch that is not the only bright arc of the ring's inner half (the second brightest, 60 deg
    // or more away, at least 0.6 of it) does not fix the labels either: only the code's read can.
    // Fully in view and not read in any orientation, such a "ring" is a QR code's finder pattern
    // (a square ring around a square core, with a light diagonal in every quadrant) seen close up
    // inside a landmark whose own ring is out of view: it is dropped, not reported 10x further away.
    // Dropped only when it claims 2 m or more: a finder pattern (7 modules of a 110 mm code) seen
    // from 0.3 m or more, where the frame still fits the view, claims 2.7 m or more. A large ring
    // close up with a second bright arc (its fit grazing the white band where a strongly tilted ring
    // runs out of view) is a landmark, and its labels come from the read like the others': trusting
    // its notch labelled the corners a quarter or half turn off in 21 of the 40 sweep images at 0.5 m
    // and yaw 45-70 deg, sharp (notch 1.0, second arc 0.99 of the contrast); not read, it stays at the
    // rings.
    const bool unique_notch = frame->notch_second_contrast < kMaxSecondNotch * frame->notch_contrast;
    if ((ring.in_view < kFullyInView && !other_notch_places_in_view()) || !unique_notch) {
      // (Read for the labels also when the caller does not want the text, decode = false: a pose
      // from unconfirmed labels can be a quarter turn off. The text is then not reported.)
      t = Clock::now();
      for (int k = 0; k < 4 && !early_read; ++k) {
        const internal::FrameFit turned = turned_labels(*frame, k);
        const Eigen::Matrix3d Hk = internal::corner_homography(turned.corners_undistorted, g);
        internal::ReadResult rr = internal::read_qr(gray, pinhole, Hk, ring, options, blur);
        if (!rr.text.empty()) {
          early_read = std::move(rr);
          *frame = turned;
        }
      }
      out.timing.read += ms_since(t);
      if (!early_read) {
        if (ring.in_view >= kFullyInView && !unique_notch && lm.range_m >= kPhantomMinRange) {
          if (rejected) rejected->push_back({ring.center_px, "rings: no unique orientation notch and no code read (a QR finder pattern)"});
          continue;
        }
        if (rejected) rejected->push_back({ring.center_px, "frame: ring partly out of view and the code not read in any orientation: labels unconfirmed"});
        out.landmarks.push_back(std::move(lm));
        continue;
      }
    }
    // A frame under min_frame_side_px is kept only frontal (Options): until its pose says so, the
    // landmark as the rings left it is kept aside.
    std::optional<Landmark> rings_only;
    if (unforeshortened_side(frame->corners_undistorted) < options.min_frame_side_px) rings_only = lm;
    lm.stage = Stage::Frame;
    for (int i = 0; i < 4; ++i) lm.corners_px[i] = camera.to_pixel(camera.distort(camera.to_normalised(frame->corners_px[i])));
    lm.notch_contrast = frame->notch_contrast;
    lm.line_fit_rms_px = frame->line_rms_px;

    // step 3: pose, both branches; the ring's edges choose between them
    t = Clock::now();
    const auto P = g.corners();
    std::array<double, 4> sig;
    for (int i = 0; i < 4; ++i)
      sig[i] = options.corner_sigma_px > 0 ? options.corner_sigma_px : std::max(0.02, frame->corner_sigma_px[i]);
    pose::PlaneObservations obs;
    obs.image_px = frame->corners_undistorted;
    obs.landmark_points = P;
    obs.K = camera.K;
    obs.sigma_px = sig;
    pose::RefineOptions ropt;
    pose::PoseEstimate est = pose::estimate(obs, ropt);
    if (est.ok()) {
      // Both branches refined jointly on the corners and the ring's edges; the lower chi2 wins.
      internal::JointInput jin;
      jin.K = camera.K;
      jin.landmark_corners = P;
      jin.corners = frame->corners_undistorted;
      jin.corner_sigma = sig;
      jin.outer_edge = ring.outer_edge;  // (the image is undistorted already: step 0)
      jin.inner_edge = ring.inner_edge;
      jin.outer_radius = g.s(g.ring_outer_radius);
      jin.inner_radius = g.s(g.ring_inner_radius);
      jin.edge_sigma = std::max(0.05, ring.outer.fit_rms_px);
      internal::JointResult jb = internal::refine_joint(jin, est.best.cam_T_landmark);
      internal::JointResult ja;
      if (est.alternative) ja = internal::refine_joint(jin, est.alternative->cam_T_landmark);
      choose_joint(est, obs, jb, ja, ropt.max_alternative_probability, lm, lm.ambiguous);
      // Then the pixels of the printed disc instead of its edge points (photometric.cpp): the blur
      // bends every edge's profile by the next edge's, and far away these biases are as large as
      // what tells the branches apart.
      // Where: far away (the ring under kPhotometricMaxRadiusPx, ~1.5 m), where the thinnest band
      // (the frame's stroke or the margin, foreshortened) is under kPhotometricBandToBlur footprint
      // sigmas, and where the disc runs out of the image (the ring's edge points there stop at the
      // border). Elsewhere the edge points have no neighbour within reach of the blur, and their
      // fit, on every edge pixel, is the more precise (0.003 against 0.006 deg at 0.6 m with 1 px
      // of blur) and the cheaper (0.7 against 3.6 ms).
      if (options.photometric_pose && !blur) blur = internal::estimate_blur(gray, ring.outer);
      const double blur_px = blur.value_or(0.0);
      const auto disc_cut = [&] {
        const Ellipse& e = ring.outer;
        const double k = g.extent_radius() / g.s(g.ring_outer_radius);
        const double c = std::cos(e.angle), s = std::sin(e.angle);
        const double hu = k * std::hypot(e.semi_major * c, e.semi_minor * s);
        const double hv = k * std::hypot(e.semi_major * s, e.semi_minor * c);
        return e.center.x() - hu < 0 || e.center.y() - hv < 0 || e.center.x() + hu > gray.cols - 1 ||
               e.center.y() + hv > gray.rows - 1;
      };
      if (options.photometric_pose &&
          (ring.outer.semi_major < internal::kPhotometricMaxRadiusPx ||
           internal::thinnest_band_px(camera.K, g, est.best.cam_T_landmark) <
               internal::kPhotometricBandToBlur * std::sqrt(blur_px * blur_px + 1.0 / 12) ||
           disc_cut())) {
        // Far away the QR symbol's modules are finer than a pixel and its image is nearly one grey:
        // it is then modelled as a square of its own level and its pixels, with the frame's, join
        // the fit (nearer, its modules are unknown texture and its pixels are left out).
        const bool qr_level = ring.outer.semi_major < internal::kPhotometricQrLevelRadiusPx;
        const std::vector<Eigen::Vector2i> pixels = internal::photometric_pixels(
            gray, camera.K, g, est.best.cam_T_landmark, blur_px, options.photometric_max_pixels, qr_level);
        const double contrast = std::max(1.0, ring.paper_level - ring.ink_level);
        // Nearer than kPhotometricBranchRadiusPx the edge fit's branch is kept (none was wrong at
        // 0.6-3.6 m in the sweep) and only that branch is refined: half the cost where the disc has
        // the most pixels.
        const bool both = ring.outer.semi_major < internal::kPhotometricBranchRadiusPx;
        // A light gradient across the disc is modelled where the disc is large enough for one to
        // matter and to be measured (under 40 px the 3 extra levels only add variance).
        const bool shading = !both;
        // Coarse to fine: the fit converges on an even subsample of the pixels, then takes one
        // step on all of them (where there are more than that subsample). The covariance stays the
        // subsample's: the residuals are correlated over the blur's footprint and the pose's error
        // is mostly model error that more pixels do not average away (head-on at 1.6 m with 1 px of
        // blur, 3.0 mm off against a 0.73 mm sigma from 1200 pixels; 4800 pixels give 2.7 mm and
        // would claim 0.37 mm).
        // (Decided by the budget, not by the count: a hashed sample's count scatters about it.)
        std::vector<Eigen::Vector2i> subsample;
        if (options.photometric_max_pixels > internal::kPhotometricCoarsePixels &&
            pixels.size() > static_cast<std::size_t>(internal::kPhotometricCoarsePixels)) {
          const double stride = static_cast<double>(pixels.size()) / internal::kPhotometricCoarsePixels;
          for (int i = 0; i < internal::kPhotometricCoarsePixels; ++i)
            subsample.push_back(pixels[static_cast<std::size_t>(i * stride)]);
        }
        // A sharp image's pixels are squares, not Gaussians, to the model (kPhotometricPixelBoxBelowPx).
        const bool pixel_box = options.photometric_pixel_box && blur_px < internal::kPhotometricPixelBoxBelowPx;
        const auto fit = [&](const std::vector<Eigen::Vector2i>& px, const Eigen::Isometry3d& initial,
                             double sigma0, int max_iterations) {
          return internal::refine_photometric(gray, camera.K, g, px, contrast, initial, sigma0,
                                              {.shading = shading,
                                               .qr_level = qr_level,
                                               .max_iterations = max_iterations,
                                               .pixel_box = pixel_box});
        };
        const auto refine = [&](const Eigen::Isometry3d& initial, double sigma0) {
          if (!subsample.empty()) {
            const internal::PhotometricResult c = fit(subsample, initial, sigma0, 6);
            if (c.ok) {
              internal::PhotometricResult f = fit(pixels, c.cam_T_landmark, c.sigma_px, 1);
              if (!f.ok) return c;  // (the step's pose left the plane: the subsample's fit stands)
              f.covariance = c.covariance;
              return f;
            }
          }
          return fit(pixels, initial, sigma0, 6);
        };
        internal::PhotometricResult pa = refine(est.best.cam_T_landmark, blur_px);
        internal::PhotometricResult pb;
        if (est.alternative && both) pb = refine(est.alternative->cam_T_landmark, blur_px);
        // Far away each branch is refined once more, from the other's fit mirrored about the line
        // of sight (with that fit's blur): there the edge fit's two poses, from a frame of a few
        // pixels, can start a branch so far off that its iterations stop short of its optimum, and
        // the other branch wins by a cost the right one would not have had (seen 19 noise variances
        // above the right branch's optimum at 8 m, 60 deg). Every fit has the same budget; the
        // cheapest wins, and the other branch is the cheapest of those nearer its mirror.
        // Only where the two fits leave the branch open: the other branch missing, both fits on
        // the same one, or their costs within kPhotometricMirrorEvidence noise variances (of the 9
        // seed-2 sweep views the restarts turned right, 7 were at 0.3-11 and one had no other
        // branch; the ninth, at 46, lay half-way between the branches, 15 deg from each).
        // Whether a fit lies nearer `ref`'s mirror than `ref` itself: on the other branch.
        const auto other_branch = [](const Eigen::Isometry3d& T, const Eigen::Isometry3d& ref,
                                     const Eigen::Isometry3d& ref_mirror) {
          return pose::rotation_error(T, ref_mirror) < pose::rotation_error(T, ref);
        };
        const auto branch_open = [&] {
          if (!pa.ok || !pb.ok) return true;
          if (!other_branch(pb.cam_T_landmark, pa.cam_T_landmark, pose::mirror_about_line_of_sight(pa.cam_T_landmark)))
            return true;
          const double unit = std::max(1e-12, std::min(pa.noise_variance, pb.noise_variance));
          return std::abs(pa.cost - pb.cost) / unit < internal::kPhotometricMirrorEvidence;
        };
        if (both && options.photometric_mirror_starts && ring.outer.semi_major < internal::kPhotometricMirrorRadiusPx &&
            branch_open()) {
          std::vector<internal::PhotometricResult> fits;
          for (const internal::PhotometricResult* f : {&pa, &pb})
            if (f->ok) fits.push_back(*f);
          for (std::size_t i = 0, n = fits.size(); i < n; ++i) {
            internal::PhotometricResult m =
                refine(pose::mirror_about_line_of_sight(fits[i].cam_T_landmark), fits[i].sigma_px);
            if (m.ok) fits.push_back(std::move(m));
          }
          if (!fits.empty()) {
            const auto win = std::min_element(fits.begin(), fits.end(),
                                              [](const auto& u, const auto& v) { return u.cost < v.cost; });
            const Eigen::Isometry3d mirror = pose::mirror_about_line_of_sight(win->cam_T_landmark);
            const internal::PhotometricResult* other = nullptr;
            for (const internal::PhotometricResult& f : fits) {
              if (other_branch(f.cam_T_landmark, win->cam_T_landmark, mirror) && (!other || f.cost < other->cost))
                other = &f;
            }
            pb = other ? *other : internal::PhotometricResult{};
            pa = *win;
          }
        }
        if (!both && pa.ok) {
          est.best.cam_T_landmark = pa.cam_T_landmark;
          est.best.rms_error_px = pose::rms_reprojection_error(obs, pa.cam_T_landmark);
          est.best.iterations = pa.iterations;
          est.covariance = pa.covariance;
          lm.photometric = true;
        } else if (pa.ok || pb.ok) {
          const bool take_alt = pb.ok && (!pa.ok || pb.cost < pa.cost);
          const internal::PhotometricResult& win = take_alt ? pb : pa;
          const internal::PhotometricResult& lose = take_alt ? pa : pb;
          // Both costs in units of the winner's noise variance.
          const double unit = std::max(1e-12, win.noise_variance);
          std::optional<pose::Solution> other;
          if (lose.ok) other = refined_solution(obs, lose.cam_T_landmark, lose.cost / unit, lose.iterations);
          choose_branch(est, refined_solution(obs, win.cam_T_landmark, win.cost / unit, win.iterations), win.covariance,
                        other, ropt.max_alternative_probability, lm.ambiguous);
          lm.photometric = true;
        }
      }
      est.ambiguous = lm.ambiguous;
      // Report the corners of the refined pose: they use every edge point of the landmark.
      corners_from_pose(lm, camera, P, est.best.cam_T_landmark);
      lm.ring_center_px = camera.project(est.best.cam_T_landmark.translation());
      lm.pose = est;
    }
    out.timing.pose += ms_since(t);
    if (rings_only) {
      const double tilt =
          lm.pose && lm.pose->ok() ? tilt_from_line_of_sight(lm.pose->best.cam_T_landmark) : M_PI / 2;
      if (tilt > options.max_frontal_tilt) {
        if (rejected) {
          rejected->push_back(
              {ring.center_px, "frame: a side under min_frame_side_px and " +
                                   std::to_string(static_cast<int>(std::lround(tilt * 180 / M_PI))) +
                                   " deg from frontal: the pose's branch cannot be told"});
        }
        out.landmarks.push_back(std::move(*rings_only));
        continue;
      }
    }

    // step 4: read
    if (options.decode) {
      t = Clock::now();
      const Eigen::Matrix3d H = internal::corner_homography(frame->corners_undistorted, g);
      internal::ReadResult rr = early_read ? std::move(*early_read) : internal::read_qr(gray, pinhole, H, ring, options, blur);
      if (!rr.text.empty()) {
        take_read(lm, rr);
      } else {
        lm.read_error = rr.error;
      }
      out.timing.read += ms_since(t);
    }
    out.landmarks.push_back(std::move(lm));
  }

  // close up: frames found by their outline where no landmark with corners covers them
  if (options.close_up) close_up(gray, camera, pinhole, options, out, rejected);
  out.timing.total = ms_since(t_start);
  return out;
}

cv::Mat annotate(const cv::Mat& image, const camera::Camera& camera, const Detections& detections,
                 const Options& options) {
  cv::Mat out;
  if (image.channels() == 1) {
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  } else {
    out = image.clone();
  }
  auto P = [](const Eigen::Vector2d& p) { return cv::Point2d(p.x(), p.y()); };
  const int shift = 0;
  for (const auto& lm : detections.landmarks) {
    for (const Ellipse* e : {&lm.outer, &lm.inner}) {
      if (e->points == 0) continue;
      cv::ellipse(out, cv::RotatedRect(cv::Point2f(e->center.x(), e->center.y()),
                                       cv::Size2f(2 * e->semi_major, 2 * e->semi_minor), e->angle * 180 / M_PI),
                  cv::Scalar(0, 200, 255), 1, cv::LINE_AA);
    }
    cv::drawMarker(out, P(lm.ring_center_px), cv::Scalar(0, 200, 255), cv::MARKER_CROSS, 8, 1);
    if (lm.stage == Stage::Rings) continue;
    for (int i = 0; i < 4; ++i) {
      cv::line(out, P(lm.corners_px[i]), P(lm.corners_px[(i + 1) % 4]), cv::Scalar(0, 255, 0), 1, cv::LINE_AA, shift);
      cv::putText(out, "P" + std::to_string(i + 1), P(lm.corners_px[i]) + cv::Point2d(3, -3), cv::FONT_HERSHEY_SIMPLEX,
                  0.4, cv::Scalar(0, 255, 0), 1, cv::LINE_AA);
    }
    if (lm.pose) {
      const Eigen::Isometry3d& T = lm.pose->best.cam_T_landmark;
      const double L = 0.5 * options.geometry.side();
      const Eigen::Vector3d o = T * Eigen::Vector3d::Zero();
      const Eigen::Vector3d axes[3] = {T * Eigen::Vector3d(L, 0, 0), T * Eigen::Vector3d(0, L, 0),
                                       T * Eigen::Vector3d(0, 0, L)};
      const cv::Scalar col[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
      auto po = camera.try_project(o);
      for (int k = 0; k < 3; ++k) {
        auto pa = camera.try_project(axes[k]);
        if (po && pa) cv::arrowedLine(out, P(*po), P(*pa), col[k], 2, cv::LINE_AA, 0, 0.15);
      }
    }
    std::string label = lm.stage == Stage::Decoded ? lm.payload_text.substr(0, 40) : std::string("frame");
    cv::putText(out, label, P(lm.corners_px[2]) + cv::Point2d(0, -8), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(255, 0, 255), 1, cv::LINE_AA);
  }
  return out;
}

}  // namespace qrl::detect
