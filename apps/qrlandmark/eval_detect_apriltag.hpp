// The AprilTag 3 peer of `qrlandmark eval detect` and bench/detect_bench.cpp: a tag36h11 rendered
// exactly (area-sampled through the camera like our landmark) and libapriltag's detector and pose.
//
// Header-only so that the benchmark binary renders and detects the same tags as the evaluation.
//
// Tag geometry (libapriltag's tag36h11): 10 x 10 cells, a white border of one cell, a black border of
// one cell, 6 x 6 data cells; the black square is 8 cells across (`side`, 143 mm here: the same as our
// frame) and is what estimate_tag_pose's `tagsize` means. The tag is printed upright in the landmark
// frame {o}: print "up" = x_o, print "right" = -y_o, like our landmark, and is rendered at the same
// cam_T_landmark.
//
// Frames. AprilTag's pose frame {a} (apriltag_pose.c): x = print right, y = print down, z into the
// print, the black square's corners at (+-s/2, +-s/2); det->p[0..3] are the images of (-1, 1),
// (1, 1), (1, -1), (-1, -1) in units of s/2. Hence o_R_a = [(0,-1,0) (-1,0,0) (0,0,-1)] (columns).
//
// Pixel convention: libapriltag puts pixel centres at half-integers (+0.5 px relative to OpenCV's
// convention, FIELD.md). Everything returned here is CORRECTED to OpenCV's convention: corners are
// det->p - 0.5 and the pose is estimated with the principal point cx + 0.5, cy + 0.5 (the same
// shift applied to every point and to the homography).
#pragma once

#ifdef QRL_HAVE_APRILTAG

#include <apriltag/apriltag.h>
#include <apriltag/apriltag_pose.h>
#include <apriltag/tag36h11.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::evaldetect {

// {o} <- {a}: AprilTag's pose frame in the landmark frame (see the header comment).
inline Eigen::Matrix3d o_R_apriltag() {
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(0, -1, 0);   // x_a = print right = -y_o
  r.col(1) = Eigen::Vector3d(-1, 0, 0);   // y_a = print down = -x_o
  r.col(2) = Eigen::Vector3d(0, 0, -1);   // z_a = into the print = -z_o
  return r;
}

// The tag's printed cells and its ink as an analytic function on the plane z = 0 of {o}.
class TagPattern {
 public:
  enum Ink : std::int8_t { kOutside = -1, kBlack = 0, kWhite = 1 };

  TagPattern(const apriltag_family_t* family, int id, double black_side_m) {
    if (id < 0 || id >= static_cast<int>(family->ncodes)) throw Error("TagPattern: tag id out of range");
    if (family->reversed_border) throw Error("TagPattern: families with a reversed border are not supported");
    // The cells as apriltag_to_image draws them (not called: the image_u8_destroy it needs is not
    // exported by Debian's libapriltag, see free_matd): a white outer ring, a black ring inside it,
    // the code's bits (MSB first, 1 = white) at bit_x/bit_y counted from the black border's corner.
    cells_ = family->total_width;
    white_.assign(static_cast<std::size_t>(cells_) * cells_, 0);
    for (int i = 0; i < cells_; ++i) {
      for (int k : {0, cells_ - 1}) white_[static_cast<std::size_t>(k) * cells_ + i] = white_[static_cast<std::size_t>(i) * cells_ + k] = 1;
    }
    const int border = (family->total_width - family->width_at_border) / 2;
    const std::uint64_t code = family->codes[id];
    for (std::uint32_t i = 0; i < family->nbits; ++i) {
      if (code & (std::uint64_t{1} << (family->nbits - i - 1))) {
        white_[static_cast<std::size_t>(family->bit_y[i] + border) * cells_ + family->bit_x[i] + border] = 1;
      }
    }
    cell_ = black_side_m / family->width_at_border;
    half_ = 0.5 * cell_ * cells_;
    side_ = black_side_m;
    id_ = id;
  }

  int id() const { return id_; }
  double side() const { return side_; }      // black square (m)
  double cell() const { return cell_; }      // one cell (m)
  double half_extent() const { return half_; }  // half side of the whole tag with its white border (m)

  // Ink at (x, y) of {o}, metres.
  Ink ink(double x_o, double y_o) const {
    const double right = -y_o, up = x_o;
    if (!(std::abs(right) < half_ && std::abs(up) < half_)) return kOutside;
    const int c = std::min(cells_ - 1, static_cast<int>((right + half_) / cell_));
    const int r = std::min(cells_ - 1, static_cast<int>((half_ - up) / cell_));
    return white_[static_cast<std::size_t>(r) * cells_ + c] ? kWhite : kBlack;
  }

  // The black square's corners in {o}, in the order of AprilTag's det->p[0..3].
  std::array<Eigen::Vector3d, 4> corners_o() const {
    static constexpr double kTag[4][2] = {{-1, 1}, {1, 1}, {1, -1}, {-1, -1}};
    std::array<Eigen::Vector3d, 4> out;
    for (int i = 0; i < 4; ++i) out[i] = o_R_apriltag() * Eigen::Vector3d(kTag[i][0] * side_ / 2, kTag[i][1] * side_ / 2, 0);
    return out;
  }

 private:
  int cells_ = 0, id_ = 0;
  double cell_ = 0, half_ = 0, side_ = 0;
  std::vector<std::uint8_t> white_;
};

namespace tag_detail {
// Debian's libapriltag exports only apriltag_* and tag* symbols (README.Debian), so matd_destroy is
// not linkable; in libapriltag 3.3 a matd_t is one calloc'd block (matd_create) and matd_destroy a
// plain free().
inline void free_matd(matd_t* m) { std::free(m); }

inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
}  // namespace tag_detail

// The tag composited over `background` (CV_8UC1, the camera's size): every pixel is the area average
// of the printed tag and the background. Pixels whose lattice corners disagree, or that lie within
// 2 px of such a pixel, or whose footprint on the plane exceeds a quarter cell, are supersampled with
// s x s jittered samples (s from 8 to 32 as the footprint grows); the others take one value.
// Without lens distortion the plane point is projective-linear in the pixel, so the bilinear
// interpolation of the pixel corners' homogeneous plane points is exact. Returns CV_8UC1 (rounded):
// give it to imaging::render as Background::Image so that the blur and noise are the renderer's own.
inline cv::Mat render_tag(const camera::Camera& cam, const TagPattern& tag, const Eigen::Isometry3d& cam_T_o,
                          const cv::Mat& background, double ink_level, double paper_level) {
  CV_Assert(background.type() == CV_8UC1 && background.cols == cam.width && background.rows == cam.height);
  cv::Mat out = background.clone();
  Eigen::Matrix3d g;  // plane (X, Y, 1) -> camera point
  g << cam_T_o.linear().col(0), cam_T_o.linear().col(1), cam_T_o.translation();
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(g);
  if (!lu.isInvertible()) return out;  // seen edge-on
  const Eigen::Matrix3d m = lu.inverse();

  // Pixel box of the tag's outline (the whole image when a corner is behind the camera).
  const double h = tag.half_extent();
  int x0 = 0, y0 = 0, x1 = cam.width - 1, y1 = cam.height - 1;
  {
    double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
    bool behind = false;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d q = cam_T_o * Eigen::Vector3d((i & 1) ? h : -h, (i & 2) ? h : -h, 0.0);
      if (q.z() <= 1e-6) {
        behind = true;
        break;
      }
      const Eigen::Vector2d px = cam.project(q);
      umin = std::min(umin, px.x()), umax = std::max(umax, px.x());
      vmin = std::min(vmin, px.y()), vmax = std::max(vmax, px.y());
    }
    if (!behind) {
      const double pad = 3.0 + (cam.has_distortion() ? 0.05 * std::max(umax - umin, vmax - vmin) : 0.0);
      x0 = std::max(0, static_cast<int>(std::floor(umin - pad)));
      y0 = std::max(0, static_cast<int>(std::floor(vmin - pad)));
      x1 = std::min(cam.width - 1, static_cast<int>(std::ceil(umax + pad)));
      y1 = std::min(cam.height - 1, static_cast<int>(std::ceil(vmax + pad)));
      if (x0 > x1 || y0 > y1) return out;
    }
  }
  const int bw = x1 - x0 + 1, bh = y1 - y0 + 1, ls = bw + 1;

  // Homogeneous plane points and inks of the pixel-corner lattice.
  std::vector<Eigen::Vector3d> lat(static_cast<std::size_t>(ls) * (bh + 1));
  std::vector<std::int8_t> cls(lat.size());
  for (int ly = 0; ly <= bh; ++ly) {
    for (int lx = 0; lx <= bw; ++lx) {
      const Eigen::Vector2d pix(x0 + lx - 0.5, y0 + ly - 0.5);
      Eigen::Vector2d n = cam.to_normalised(pix);
      if (cam.has_distortion()) n = cam.undistort(n).point;
      const Eigen::Vector3d hp = m * Eigen::Vector3d(n.x(), n.y(), 1.0);
      const std::size_t i = static_cast<std::size_t>(ly) * ls + lx;
      lat[i] = hp;
      cls[i] = hp.z() > 0 ? tag.ink(hp.x() / hp.z(), hp.y() / hp.z()) : TagPattern::kOutside;
    }
  }
  // Edge pixels, dilated by 2 px: a cell's vertex can poke into a pixel without covering a corner.
  cv::Mat edge(bh, bw, CV_8U, cv::Scalar(0));
  for (int y = 0; y < bh; ++y) {
    for (int x = 0; x < bw; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * ls + x;
      const auto c = cls[i];
      if (cls[i + 1] != c || cls[i + ls] != c || cls[i + ls + 1] != c) edge.at<std::uint8_t>(y, x) = 1;
    }
  }
  cv::Mat near_edge;
  cv::dilate(edge, near_edge, cv::Mat::ones(5, 5, CV_8U));

  const double cell = tag.cell();
  for (int y = 0; y < bh; ++y) {
    std::uint8_t* orow = out.ptr<std::uint8_t>(y0 + y);
    for (int x = 0; x < bw; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * ls + x;
      const Eigen::Vector3d c00 = lat[i], c10 = lat[i + 1], c01 = lat[i + ls], c11 = lat[i + ls + 1];
      const double bg = orow[x0 + x];
      double footprint = 1e300;
      if (c00.z() > 0 && c10.z() > 0 && c01.z() > 0 && c11.z() > 0) {
        const Eigen::Vector2d q[4] = {c00.head<2>() / c00.z(), c10.head<2>() / c10.z(), c01.head<2>() / c01.z(),
                                      c11.head<2>() / c11.z()};
        footprint = 0;
        for (int a = 0; a < 4; ++a)
          for (int b = a + 1; b < 4; ++b) footprint = std::max(footprint, (q[a] - q[b]).norm());
      }
      if (!near_edge.at<std::uint8_t>(y, x) && footprint < 0.25 * cell) {
        const auto c = cls[i];
        if (c != TagPattern::kOutside) orow[x0 + x] = cv::saturate_cast<std::uint8_t>(c == TagPattern::kBlack ? ink_level : paper_level);
        continue;
      }
      const int s = std::clamp(static_cast<int>(std::ceil(4.0 * std::min(footprint, 1e6) / cell)), 8, 32);
      double acc = 0;
      std::uint64_t state = tag_detail::mix64((static_cast<std::uint64_t>(y0 + y) << 32) ^ static_cast<std::uint64_t>(x0 + x));
      for (int sy = 0; sy < s; ++sy) {
        for (int sx = 0; sx < s; ++sx) {
          state = tag_detail::mix64(state);
          const double a = (sx + (state & 0xffff) / 65536.0) / s;
          const double b = (sy + ((state >> 16) & 0xffff) / 65536.0) / s;
          const Eigen::Vector3d hp = (1 - a) * (1 - b) * c00 + a * (1 - b) * c10 + (1 - a) * b * c01 + a * b * c11;
          const auto k = hp.z() > 0 ? tag.ink(hp.x() / hp.z(), hp.y() / hp.z()) : TagPattern::kOutside;
          acc += k == TagPattern::kOutside ? bg : (k == TagPattern::kBlack ? ink_level : paper_level);
        }
      }
      orow[x0 + x] = cv::saturate_cast<std::uint8_t>(acc / (s * s));
    }
  }
  return out;
}

// One AprilTag detection, corners and pose in OpenCV's pixel convention.
struct TagDetection {
  int id = -1;
  int hamming = 0;
  double decision_margin = 0;
  std::array<Eigen::Vector2d, 4> corners_px{};  // det->p[0..3] - 0.5
  std::optional<Eigen::Isometry3d> cam_T_landmark;  // estimate_tag_pose, expressed as the pose of {o}
  double pose_error = 0;                            // estimate_tag_pose's object-space error
};

// libapriltag's detector for tag36h11 with its defaults except quad_decimate and nthreads. Not
// copyable; one per thread.
class AprilTagDetector {
 public:
  explicit AprilTagDetector(float quad_decimate, int threads = 1)
      : family_(tag36h11_create(), &tag36h11_destroy), td_(apriltag_detector_create(), &apriltag_detector_destroy) {
    if (!family_ || !td_) throw Error("AprilTag: cannot create the detector");
    apriltag_detector_add_family(td_.get(), family_.get());
    td_->quad_decimate = quad_decimate;
    td_->nthreads = threads;
  }
  AprilTagDetector(const AprilTagDetector&) = delete;
  AprilTagDetector& operator=(const AprilTagDetector&) = delete;

  apriltag_family_t* family() const { return family_.get(); }

  // Every detection in `gray` (CV_8UC1). With `camera` and `tag_side_m` > 0 each also gets its pose.
  std::vector<TagDetection> detect(const cv::Mat& gray, const camera::Camera* camera = nullptr,
                                   double tag_side_m = 0) const {
    CV_Assert(gray.type() == CV_8UC1);
    image_u8_t im{gray.cols, gray.rows, static_cast<std::int32_t>(gray.step), const_cast<std::uint8_t*>(gray.data)};
    zarray_t* dets = apriltag_detector_detect(td_.get(), &im);
    std::vector<TagDetection> out;
    for (int k = 0; k < zarray_size(dets); ++k) {
      apriltag_detection_t* det = nullptr;
      zarray_get(dets, k, &det);
      TagDetection d;
      d.id = det->id;
      d.hamming = det->hamming;
      d.decision_margin = det->decision_margin;
      for (int i = 0; i < 4; ++i) d.corners_px[i] = Eigen::Vector2d(det->p[i][0] - 0.5, det->p[i][1] - 0.5);
      if (camera && tag_side_m > 0) {
        apriltag_detection_info_t info{det, tag_side_m, camera->fx(), camera->fy(), camera->cx() + 0.5, camera->cy() + 0.5};
        apriltag_pose_t pose{nullptr, nullptr};
        d.pose_error = estimate_tag_pose(&info, &pose);
        if (pose.R && pose.t) {
          Eigen::Matrix3d r;
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) r(a, b) = MATD_EL(pose.R, a, b);
          Eigen::Isometry3d cam_T_a = Eigen::Isometry3d::Identity();
          cam_T_a.linear() = r;
          cam_T_a.translation() = Eigen::Vector3d(MATD_EL(pose.t, 0, 0), MATD_EL(pose.t, 1, 0), MATD_EL(pose.t, 2, 0));
          Eigen::Isometry3d a_T_o = Eigen::Isometry3d::Identity();
          a_T_o.linear() = o_R_apriltag().transpose();
          if (std::isfinite(cam_T_a.translation().sum()) && std::isfinite(r.sum())) d.cam_T_landmark = cam_T_a * a_T_o;
        }
        tag_detail::free_matd(pose.R);
        tag_detail::free_matd(pose.t);
      }
      out.push_back(d);
    }
    apriltag_detections_destroy(dets);
    return out;
  }

 private:
  std::unique_ptr<apriltag_family_t, void (*)(apriltag_family_t*)> family_;
  std::unique_ptr<apriltag_detector_t, void (*)(apriltag_detector_t*)> td_;
};

}  // namespace qrl::evaldetect

#endif  // QRL_HAVE_APRILTAG
