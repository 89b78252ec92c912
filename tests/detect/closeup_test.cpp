// The close-up step's pieces (src/detect/closeup.cpp) on their own, under the true homography.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "../../src/detect/internal.hpp"
#include "qrlandmark/imaging.hpp"

namespace qrl::detect::internal {
namespace {

const char* kObject = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

// Signed distance (px, + outward) of a point from the printed circle of radius R, along the image
// of the plane's radial direction there.
double radial_offset_px(const Eigen::Matrix3d& H, const Eigen::Vector2d& p, double R) {
  Eigen::Vector3d x = H.inverse() * Eigen::Vector3d(p.x(), p.y(), 1);
  x /= x.z();
  const double r = std::hypot(x.x(), x.y());
  const double dr = 1e-4;
  const Eigen::Vector3d y = H * Eigen::Vector3d(x.x() * (r + dr) / r, x.y() * (r + dr) / r, 1);
  const double px_per_m = ((y.head<2>() / y.z()) - p).norm() / dr;
  return (r - R) * px_per_m;
}

// Seen at 70 deg, the 8.5 mm margin beyond the ring shrinks to 3-8 px over much of the arc in view,
// and the paper's blurred edge there pulled the outer edge points inward by 0.03-0.045 px on average
// (up to 0.15 px at some angles) in 6 of these 8 views. Points whose margin is too thin are left
// out; the rest must sit on the circle. The inner edge never had that neighbour.
TEST(CloseUp, RingEdgesUnderTheHomographyAreUnbiasedAtSteepAngles) {
  const camera::Camera cam = camera::paper_camera();
  const marker::Pattern pattern{kObject};
  const marker::Geometry& g = pattern.geometry();
  int views = 0;
  for (int i = 0; i < 8; ++i) {
    imaging::RenderOptions opt;
    opt.background = i % 2 == 0 ? imaging::Background::Clutter : imaging::Background::Flat;
    opt.clutter_seed = 900 + i;
    opt.seed = 5100 + i;
    opt.defocus_sigma_px = 1.0;
    const Eigen::Vector2d off((i * 37) % 60 - 30, (i * 53) % 60 - 30);
    const imaging::SceneLandmark lm{
        &pattern, imaging::view_pose(0.4, (i % 2 ? 1 : -1) * 70 * M_PI / 180, (i % 9 - 4) * M_PI / 180, i * 0.7, off, &cam)};
    const imaging::Rendered r = imaging::render(cam, lm, opt);
    cv::Mat gray;
    if (r.image.channels() == 3) {
      cv::cvtColor(r.image, gray, cv::COLOR_BGR2GRAY);
    } else {
      gray = r.image;
    }
    const Eigen::Matrix3d H = corner_homography(r.truth[0].corners_px, g);
    const RingEdges edges = ring_edges_from_homography(gray, H, g, 20, 230);
    for (int which = 0; which < 2; ++which) {
      const auto& pts = which == 0 ? edges.outer : edges.inner;
      const double R = which == 0 ? g.ring_outer_radius : g.ring_inner_radius;
      if (pts.size() < 20) continue;
      double mean = 0;
      for (const auto& p : pts) mean += radial_offset_px(H, p, R);
      mean /= static_cast<double>(pts.size());
      EXPECT_LT(std::abs(mean), 0.012) << (which == 0 ? "outer" : "inner") << " edge, view " << i << ", " << pts.size()
                                       << " points";
      views += which == 0;
    }
  }
  EXPECT_GE(views, 6);  // the outer edge keeps enough points in most views
}

}  // namespace
}  // namespace qrl::detect::internal
