#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <set>

#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "median.hpp"

namespace {

const char* kObject = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

struct Scene {
  qrl::camera::Camera cam = qrl::camera::paper_camera();
  qrl::marker::Pattern pattern{kObject};
  qrl::imaging::Rendered render(double dist, double yaw_deg, qrl::imaging::RenderOptions opt = {}, double pitch_deg = 0,
                                double roll_deg = 0, Eigen::Vector2d off = {0, 0}) {
    qrl::imaging::SceneLandmark lm{&pattern, qrl::imaging::view_pose(dist, yaw_deg * M_PI / 180, pitch_deg * M_PI / 180,
                                                                     roll_deg * M_PI / 180, off, &cam)};
    return qrl::imaging::render(cam, lm, opt);
  }
};

double max_corner_error(const qrl::detect::Landmark& lm, const qrl::imaging::LandmarkTruth& gt) {
  double e = 0;
  for (int i = 0; i < 4; ++i) e = std::max(e, (lm.corners_px[i] - gt.corners_px[i]).norm());
  return e;
}

// A view 30 deg off-axis, pitched 3 deg, with 2 px of defocus and noise 2 (seed: the noise's).
qrl::imaging::Rendered defocused_view(Scene& s, double dist, double roll_deg, std::uint64_t seed) {
  qrl::imaging::RenderOptions opt;
  opt.defocus_sigma_px = 2.0;
  opt.noise_sigma = 2;
  opt.seed = seed;
  return s.render(dist, 30, opt, 3.0, roll_deg);
}

using qrl::test::median_of;

// A close view over clutter, slightly defocused and noisy (the close-up tests' scenes).
qrl::imaging::RenderOptions close_view_options(std::uint64_t clutter_seed, std::uint64_t noise_seed) {
  qrl::imaging::RenderOptions opt;
  opt.background = qrl::imaging::Background::Clutter;
  opt.clutter_seed = clutter_seed;
  opt.defocus_sigma_px = 0.5;
  opt.noise_sigma = 2;
  opt.seed = noise_seed;
  return opt;
}

}  // namespace

TEST(Detect, HeadOnAtOneMetreIsDecodedWithExactCorners) {
  Scene s;
  auto r = s.render(1.0, 0);
  auto d = qrl::detect::detect(r.image, s.cam);
  ASSERT_EQ(d.landmarks.size(), 1u);
  const auto& lm = d.landmarks[0];
  EXPECT_EQ(lm.stage, qrl::detect::Stage::Decoded) << lm.read_error;
  EXPECT_EQ(lm.payload_text, kObject);
  EXPECT_LT(max_corner_error(lm, r.truth[0]), 0.1);
  EXPECT_LT((lm.ring_center_px - r.truth[0].ring_center_px).norm(), 0.2);
  ASSERT_TRUE(lm.pose.has_value());
  EXPECT_LT((lm.pose->best.cam_T_landmark.translation() - r.truth[0].cam_T_landmark.translation()).norm(), 0.005);
}

TEST(Detect, CornersLabelledAtEveryRoll) {
  Scene s;
  for (double roll : {0.0, 37.0, 90.0, 160.0, 200.0, 275.0}) {
    auto r = s.render(1.5, 20, {}, 10, roll);
    auto d = qrl::detect::detect(r.image, s.cam);
    ASSERT_EQ(d.landmarks.size(), 1u) << roll;
    ASSERT_NE(d.landmarks[0].stage, qrl::detect::Stage::Rings) << roll;
    EXPECT_LT(max_corner_error(d.landmarks[0], r.truth[0]), 0.15) << "roll " << roll;
  }
}

// Found by fuzz_detect_raw: a 1 x 225 image made cv::adaptiveThreshold throw (block size -1). Any
// valid image, however small, gives a result (nothing found), not an exception.
TEST(Detect, TinyImagesFindNothingAndDoNotThrow) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {1, 225}, {225, 1}, {2, 640}, {3, 3}, {4, 4}, {5, 7}, {9, 2}}) {
    for (const int type : {CV_8UC1, CV_8UC3}) {
      const cv::Mat img(h, w, type, cv::Scalar::all(128));
      const auto cam = qrl::camera::paper_camera().scaled(w, h);
      qrl::detect::Detections d;
      EXPECT_NO_THROW(d = qrl::detect::detect(img, cam)) << w << "x" << h;
      EXPECT_TRUE(d.landmarks.empty()) << w << "x" << h;
    }
  }
}

// A tracker's ring-size window: the pyramid levels whose ring sizes lie outside [min, max] are not
// searched. A landmark whose ring is in the window is found with the same corners as without it; a
// far one, far smaller than the window, is not (a larger ring can still be reached from a smaller
// level's contour, its frame's say, so only the small side is asserted). The window is validated.
TEST(Detect, RingSizeWindowSearchesOnlyRingsOfThatSize) {
  const qrl::camera::Camera cam = qrl::camera::paper_camera();
  const qrl::marker::Pattern near_pattern(kObject), far_pattern("xy:0500,0400w10000 0000 0500 0000000");
  const qrl::imaging::SceneLandmark scene[] = {
      {&near_pattern, qrl::imaging::view_pose(1.1, 0.35, 0.1, 0.2, {-120, 20}, &cam)},
      {&far_pattern, qrl::imaging::view_pose(6.0, -0.3, 0.0, 0.0, {220, -150}, &cam)}};
  qrl::imaging::RenderOptions opt;
  opt.noise_sigma = 2.0;
  opt.defocus_sigma_px = 0.5;
  const qrl::imaging::Rendered r = qrl::imaging::render(cam, scene, opt);
  const qrl::detect::Detections all = qrl::detect::detect(r.image, cam, {});
  ASSERT_EQ(all.landmarks.size(), 2u);
  const auto near_it = std::min_element(all.landmarks.begin(), all.landmarks.end(), [](const auto& x, const auto& y) {
    return x.range_m < y.range_m;
  });
  const double a = near_it->outer.semi_major;
  qrl::detect::Options window;
  window.min_ring_radius_px = 0.6 * a;
  window.max_ring_radius_px = 1.6 * a;
  const qrl::detect::Detections d = qrl::detect::detect(r.image, cam, window);
  ASSERT_EQ(d.landmarks.size(), 1u) << "ring of " << a << " px";
  EXPECT_EQ(d.landmarks[0].stage, near_it->stage);
  for (int k = 0; k < 4; ++k) EXPECT_LT((d.landmarks[0].corners_px[k] - near_it->corners_px[k]).norm(), 0.05);
  EXPECT_LT((d.landmarks[0].ring_center_px - r.truth[0].ring_center_px).norm(), 1.0);
  qrl::detect::Options bad;
  bad.min_ring_radius_px = 10;
  bad.max_ring_radius_px = 5;
  EXPECT_NE(bad.validate().find("max_ring_radius_px"), std::string::npos);
}

TEST(Detect, FarAwayTheRingsGiveTheCentreAndTheRange) {
  Scene s;
  qrl::imaging::RenderOptions opt;
  auto r = s.render(15.0, 0, opt);
  qrl::detect::Options o;
  o.keep_rejected = true;
  auto d = qrl::detect::detect(r.image, s.cam, o);
  ASSERT_EQ(d.landmarks.size(), 1u);
  EXPECT_LT((d.landmarks[0].ring_center_px - r.truth[0].ring_center_px).norm(), 0.5);
  EXPECT_NEAR(d.landmarks[0].range_m, 15.0, 1.5);
}

// At 17 m the frame's side is about 7.1 px, under min_frame_side_px: there the pose's branch cannot
// be told, so a frame is kept only where its pose is within max_frontal_tilt of frontal (where the
// two branches are within twice the tilt of each other). Head-on views get their corners and pose;
// views 30 deg off-axis stop at the rings, as every view does with the old limit of 8 px.
TEST(Detect, FarFramesUnderEightPixelsAreKeptOnlyFrontal) {
  Scene s;
  qrl::detect::Options o;
  o.keep_rejected = true;
  qrl::detect::Options old = o;
  old.min_frontal_frame_side_px = old.min_frame_side_px;
  int frontal = 0, frontal_old = 0, tilted = 0, tilted_rings = 0;
  for (int i = 0; i < 10; ++i) {
    qrl::imaging::RenderOptions opt;
    opt.noise_sigma = 2;
    opt.seed = 900 + i;
    const Eigen::Vector2d offset((i * 37) % 200 - 100, (i * 53) % 160 - 80);
    for (const double yaw : {0.0, 30.0}) {
      const auto r = s.render(17.0, yaw, opt, i % 7 - 3, 36.0 * i, offset);
      const auto d = qrl::detect::detect(r.image, s.cam, o);
      ASSERT_EQ(d.landmarks.size(), 1u) << "yaw " << yaw << ", view " << i;
      const auto& lm = d.landmarks[0];
      EXPECT_LT((lm.ring_center_px - r.truth[0].ring_center_px).norm(), 1.0)
          << "yaw " << yaw << ", view " << i;
      if (yaw == 0) {
        if (lm.stage == qrl::detect::Stage::Frame && lm.pose) {
          ++frontal;
          EXPECT_LT(max_corner_error(lm, r.truth[0]), 0.3) << "view " << i;
          const double t_err =
              (lm.pose->best.cam_T_landmark.translation() - r.truth[0].cam_T_landmark.translation()).norm();
          EXPECT_LT(t_err, 0.02 * 17.0) << "view " << i;
        }
        const auto d_old = qrl::detect::detect(r.image, s.cam, old);
        frontal_old += std::any_of(d_old.landmarks.begin(), d_old.landmarks.end(),
                                   [](const auto& l) { return l.stage != qrl::detect::Stage::Rings; });
      } else {
        ++tilted;
        if (lm.stage == qrl::detect::Stage::Rings) ++tilted_rings;
        EXPECT_TRUE(
            std::any_of(d.rejected.begin(), d.rejected.end(),
                        [](const auto& rj) { return rj.reason.find("from frontal") != std::string::npos; }))
            << "view " << i << ": no rejection of the tilted far frame";
      }
    }
  }
  EXPECT_GE(frontal, 9);
  EXPECT_EQ(frontal_old, 0);
  EXPECT_EQ(tilted_rings, tilted);
  qrl::detect::Options bad;
  bad.min_frontal_frame_side_px = bad.min_frame_side_px + 1;
  EXPECT_NE(bad.validate().find("min_frontal_frame_side_px"), std::string::npos);
  bad = {};
  bad.max_frontal_tilt = M_PI / 2;
  EXPECT_NE(bad.validate().find("max_frontal_tilt"), std::string::npos);
}

// Views over clutter with 1 px of blur and noise 4 (the sweep's weakest series), 20 per (yaw deg,
// distance m) pair, offset and tilted a little: how many find the landmark. No detection may land
// away from it.
int found_over_clutter(Scene& s, std::initializer_list<std::pair<double, double>> yaw_dist,
                       std::uint64_t clutter_seed, std::uint64_t noise_seed,
                       const qrl::detect::Options& options = {}) {
  int found = 0;
  for (const auto& [yaw, dist] : yaw_dist) {
    for (int i = 0; i < 20; ++i) {
      qrl::imaging::RenderOptions opt;
      opt.background = qrl::imaging::Background::Clutter;
      opt.clutter_seed = clutter_seed + i;
      opt.seed = noise_seed + i;
      opt.defocus_sigma_px = 1;
      opt.noise_sigma = 4;
      const Eigen::Vector2d offset((i * 37) % 200 - 100, (i * 53) % 160 - 80);
      const auto r = s.render(dist, yaw, opt, i % 7 - 3, i % 11 - 5, offset);
      const auto d = qrl::detect::detect(r.image, s.cam, options);
      for (const auto& l : d.landmarks) {
        EXPECT_LT((l.ring_center_px - r.truth[0].ring_center_px).norm(), 3.0)
            << dist << " m, yaw " << yaw << ", view " << i << ": a detection away from the landmark";
      }
      found += std::any_of(d.landmarks.begin(), d.landmarks.end(), [&](const auto& l) {
        return (l.ring_center_px - r.truth[0].ring_center_px).norm() < 3.0;
      });
    }
  }
  return found;
}

// 6-7 m away over clutter, with 1 px of blur and noise 4 (the sweep's weakest series), the ring's
// 8.5 mm white margin is under a pixel and the ring merges with the frame and with clutter. Level 0
// is thresholded a second time with a block sized for small rings, and a hole's coarse ellipse that
// is too large for the outer edge's search is tried again smaller (docs/detect.md). Measured on
// these 80 views: 79 found; 71 without the circle vote (next test), 67 with the retries alone, 56
// with neither.
TEST(Detect, FarRingsMergedWithClutterAreFoundAtTheirOwnSize) {
  Scene s;
  const int found = found_over_clutter(s, {{0, 6}, {0, 7}, {30, 6}, {30, 7}}, 1000, 77);
  EXPECT_GE(found, 76) << found << " of 80 found";
}

// 8-10 m away over clutter most rings missed have no contour of their own, not even a wrong-sized
// one: level 1's circle vote gives them a candidate (docs/detect.md). Measured on these 60 views:
// 54 found, 45 without the vote.
TEST(Detect, FarRingsWithNoContourOfTheirOwnAreFoundByTheCircleVote) {
  Scene s;
  const int found = found_over_clutter(s, {{0, 8}, {0, 10}, {30, 8}}, 2000, 177);
  EXPECT_GE(found, 52) << found << " of 60 found";
}

// Over clutter, off-axis, the coarse ellipse of a far ring (a contour merged with the clutter around
// it, or the circle vote's) is often a few pixels off, and the ring's outer edge partly outside its
// search window: the ellipse fitted to the edge points found is tried once more (docs/detect.md,
// "A second try about the edge found"). Views at yaw 30-70 and 3-10 m (where the detector sweep
// gained), three blocks of 20 clutter seeds each: measured 185 of 240 found, 174 without (no view in
// any of the 13 yaw-distance pairs probed lost one).
TEST(Detect, FarRingsOffTheirCoarseEllipseAreTriedAgainAboutTheEdgeFound) {
  Scene s;
  // (Measured before the ring-profile try below, which finds most of the same rings: both arms
  // without it.)
  qrl::detect::Options on, off;
  on.ring_profile_retry = off.ring_profile_retry = false;
  off.recentre_rings = false;
  const auto views = {std::pair{30.0, 10.0}, {45.0, 8.0}, {60.0, 6.3}, {70.0, 3.2}};
  int with = 0, without = 0;
  for (std::uint64_t clutter_seed : {3000, 4000, 5000}) {
    with += found_over_clutter(s, views, clutter_seed, 277, on);
    without += found_over_clutter(s, views, clutter_seed, 277, off);
  }
  EXPECT_GE(with, without + 6) << with << " of 240 found, " << without << " without the second try";
}

// At yaw 45-70 over clutter the coarse ellipses of a ring 15-50 px across are often 20-60% too wide
// across the minor axis (the thin ring breaks at the coarse levels' thresholds) and centred some
// pixels off; the outer edge's window then takes the clutter's edges, and the fit fails. The ellipse
// fitted to the ring's own profile on rays from the centre (a step up with the inner edge's step
// down at the standard's ratio) is tried once more (docs/detect.md, "A try about the ring's
// profile"). Measured on these 180 views (clutter seeds the probe that shaped it never saw): 176
// found, 165 without. (161 and 138 when level 0's small block was taken only for rings under 16 px:
// the next test's change finds most of the same rings, at yaw 60.)
TEST(Detect, OffAxisRingsOverClutterAreTriedAgainAboutTheirOwnProfile) {
  Scene s;
  qrl::detect::Options off;
  off.ring_profile_retry = false;
  const auto views = {std::pair{45.0, 7.0}, {60.0, 5.0}, {70.0, 2.8}};
  int with = 0, without = 0;
  for (std::uint64_t clutter_seed : {6000, 7000, 8000}) {
    with += found_over_clutter(s, views, clutter_seed, 377);
    without += found_over_clutter(s, views, clutter_seed, 377, off);
  }
  EXPECT_GE(with, 170) << with << " of 180 found, " << without << " without the try";
  EXPECT_GE(with, without + 8) << with << " of 180 found, " << without << " without the try";
}

// At yaw 60 over clutter, 4.5-6.3 m away, the ring (20-27 px along its major axis, a pixel thin at
// the ends of its minor axis) breaks at the 113 px block's threshold, whose mean takes in the dark
// clutter around; the 33 px block keeps it a closed ellipse. That block's contours are taken over
// the whole of level 0's size range, not only for the small rings it was sized for (docs/detect.md,
// "Far rings over clutter"). Measured on these 240 views: 226 found, 203 when its contours were
// taken only up to 16 px.
TEST(Detect, OffAxisRingsOverClutterKeepTheSmallBlocksContourAtAnySize) {
  Scene s;
  int found = 0;
  for (std::uint64_t clutter_seed : {9000, 9100, 9200})
    found += found_over_clutter(s, {{60, 4.5}, {60, 5.0}, {60, 5.6}, {60, 6.3}}, clutter_seed, 477);
  EXPECT_GE(found, 218) << found << " of 240 found";
}

// At yaw 60-70 over clutter 3.6-6.3 m away the ring is a pixel or two across the ends of its minor
// axis, and at every threshold it merges with the frame inside it and the dark clutter outside: no
// contour is its own. The black-hat of level 0 keeps it as one or two thin dark arcs, whose ellipse
// is a candidate (docs/detect.md, "Thin dark arcs"). Measured on these 240 views: 204 found, 190
// without the arcs.
TEST(Detect, OffAxisRingsOverClutterAreFoundAsThinDarkArcs) {
  Scene s;
  qrl::detect::Options off;
  off.ring_arcs = false;
  int with = 0, without = 0;
  for (std::uint64_t clutter_seed : {6000, 7000, 8000}) {
    const auto views = {std::pair{70.0, 3.6}, {70.0, 4.0}, {70.0, 4.5}, {60.0, 6.3}};
    with += found_over_clutter(s, views, clutter_seed, clutter_seed + 500);
    without += found_over_clutter(s, views, clutter_seed, clutter_seed + 500, off);
  }
  std::printf("thin dark arcs: %d of 240 found, %d without\n", with, without);
  EXPECT_GE(with, without + 8) << with << " of 240 found, " << without << " without the arcs";
}

// 4.5 m away the frame's 8 mm stroke and the ring's 8.5 mm margin are 1.5 px wide (less across the
// foreshortened sides): the edge just behind each truncates its edge's derivative peak, whose
// centroid then pulls the frame's sides outward and the ring's outer edge inward by 0.1-0.5 px, and
// the pose tilts (docs/detect.md, "thin bands"). Measured on these views (median of 6 rolls): the
// worst corner 0.015 px and the rotation 0.065 deg, against 0.086 px and 0.26 deg with the centroids
// alone. (A side aligned with the pixel grid, roll 0, keeps one phase all along and with it the
// crossing's phase error of up to ~0.1 px: 0.07 px, 0.24 deg there.)
TEST(Detect, ThinBandsFarAwayLeaveTheCornersAndThePoseUnbiased) {
  Scene s;
  std::vector<double> rotation_deg, corner_px;
  for (double roll : {0.0, 50.0, 100.0, 150.0, 200.0, 250.0}) {
    auto r = s.render(4.5, 30, {}, 2.0, roll);
    qrl::detect::Options o;
    o.decode = false;
    o.photometric_pose = false;  // the edge points' pose, which the photometric one starts from
    auto d = qrl::detect::detect(r.image, s.cam, o);
    ASSERT_EQ(d.landmarks.size(), 1u) << "roll " << roll;
    const auto& lm = d.landmarks[0];
    ASSERT_TRUE(lm.pose.has_value()) << "roll " << roll;
    corner_px.push_back(max_corner_error(lm, r.truth[0]));
    rotation_deg.push_back(qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, r.truth[0].cam_T_landmark) * 180 / M_PI);
  }
  EXPECT_LT(median_of(corner_px), 0.04);
  EXPECT_LT(median_of(rotation_deg), 0.12);
}

// 0.6-1.2 m, 30 deg, 2 px of defocus: the bands are 10-40 px wide, but the blur still pulls every
// edge locator (each edge's blurred profile is bent by the next edge's) and the edge points' pose
// tilts. The photometric fit on the pixels next to the pattern's edges models the blur instead
// (docs/detect.md, "photometric pose"; the thinnest band here, the frame's stroke across the
// foreshortened direction, is 2.5-5 footprint sigmas wide, under kPhotometricBandToBlur's 8).
// Measured on these 8 views: median 0.013 deg photometric against 0.046 deg from the edge points
// (photometric_pose = false).
TEST(Detect, NearDefocusedViewsArePosedPhotometrically) {
  Scene s;
  std::vector<double> photometric_deg, edges_deg;
  int k = 0;
  for (double dist : {0.6, 1.2}) {
    for (double roll : {20.0, 110.0, 200.0, 290.0}) {
      auto r = defocused_view(s, dist, roll, static_cast<std::uint64_t>(++k));
      for (bool photometric : {true, false}) {
        qrl::detect::Options o;
        o.decode = false;
        o.photometric_pose = photometric;
        auto d = qrl::detect::detect(r.image, s.cam, o);
        ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, roll " << roll;
        const auto& lm = d.landmarks[0];
        ASSERT_TRUE(lm.pose.has_value()) << dist << " m, roll " << roll;
        EXPECT_EQ(lm.photometric, photometric);
        const double err = qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, r.truth[0].cam_T_landmark);
        (photometric ? photometric_deg : edges_deg).push_back(err * 180 / M_PI);
      }
    }
  }
  std::printf("near defocused: rotation median %.4f deg photometric, %.4f deg edge points\n", median_of(photometric_deg),
              median_of(edges_deg));
  EXPECT_LT(median_of(photometric_deg), 0.5 * median_of(edges_deg));
  EXPECT_LT(median_of(photometric_deg), 0.025);
}

// Close and steeply tilted with 1 px of defocus and noise 4 over clutter (the sweep's cells where the
// rotation was furthest from half AprilTag's): the frame's stroke is under 8 footprint sigmas across,
// so the pose is photometric, on a disc with some 20000 pixels near its edges. The same views posed
// on 1200 of them (photometric_max_pixels, the fit's budget before this test) and on the default
// 4800 (converging on 1200, then one step on all): median 0.0060 against 0.0047 deg, worst 0.0166
// against 0.0065 deg.
TEST(Detect, NearTiltedDefocusedViewsArePosedOnManyPixels) {
  Scene s;
  std::vector<double> few_deg, many_deg;
  for (int i = 0; i < 12; ++i) {
    qrl::imaging::RenderOptions opt;
    opt.background = qrl::imaging::Background::Clutter;
    opt.clutter_seed = 900 + i;
    opt.defocus_sigma_px = 1.0;
    opt.noise_sigma = 4;
    opt.seed = 40 + i;
    const double yaw = (i % 2) ? 60.0 : -60.0;
    auto r = s.render(0.7, yaw, opt, (i % 5) - 2.0, 30.0 * i, {(i % 3) * 15.0 - 15.0, (i % 4) * 10.0 - 15.0});
    for (int budget : {1200, qrl::detect::Options{}.photometric_max_pixels}) {
      qrl::detect::Options o;
      o.decode = false;
      o.photometric_max_pixels = budget;
      auto d = qrl::detect::detect(r.image, s.cam, o);
      ASSERT_EQ(d.landmarks.size(), 1u) << "view " << i;
      const auto& lm = d.landmarks[0];
      ASSERT_TRUE(lm.pose.has_value()) << "view " << i;
      EXPECT_TRUE(lm.photometric) << "view " << i;
      (budget == 1200 ? few_deg : many_deg)
          .push_back(qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, r.truth[0].cam_T_landmark) * 180 / M_PI);
    }
  }
  const double worst_few = *std::max_element(few_deg.begin(), few_deg.end());
  const double worst_many = *std::max_element(many_deg.begin(), many_deg.end());
  std::printf("near tilted defocused (0.7 m, 60 deg): rotation median %.4f deg on 1200 pixels, %.4f deg on the "
              "default budget; worst %.4f, %.4f deg\n",
              median_of(few_deg), median_of(many_deg), worst_few, worst_many);
  EXPECT_LT(median_of(many_deg), 0.85 * median_of(few_deg));
  EXPECT_LT(worst_many, 0.6 * worst_few);
  EXPECT_LT(median_of(many_deg), 0.0075);
}

// 6-7 m, 30 deg, 2 px of defocus: the edge points are biased by as much as what tells the two
// planar branches apart (docs/detect.md, "photometric pose"); the edge points' pose
// (photometric_pose = false) takes the mirror branch in 4 of these 8 views and is 0.9-2.6 deg off in
// the other 4. The photometric refinement takes the right branch in all, 0.16-0.95 deg off.
TEST(Detect, FarDefocusedViewsTakeTheRightBranchPhotometrically) {
  Scene s;
  std::vector<double> rotation_deg;
  int wrong = 0, k = 0;
  for (double dist : {6.0, 7.0}) {
    for (double roll : {20.0, 110.0, 200.0, 290.0}) {
      auto r = defocused_view(s, dist, roll, static_cast<std::uint64_t>(++k));
      qrl::detect::Options o;
      o.decode = false;
      auto d = qrl::detect::detect(r.image, s.cam, o);
      ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, roll " << roll;
      const auto& lm = d.landmarks[0];
      ASSERT_TRUE(lm.pose.has_value()) << dist << " m, roll " << roll;
      EXPECT_TRUE(lm.photometric);
      const auto& T = lm.pose->best.cam_T_landmark;
      const auto& truth = r.truth[0].cam_T_landmark;
      const double err = qrl::pose::rotation_error(T, truth);
      wrong += qrl::pose::rotation_error(T, qrl::pose::mirror_about_line_of_sight(truth)) < err;
      rotation_deg.push_back(err * 180 / M_PI);
    }
  }
  std::sort(rotation_deg.begin(), rotation_deg.end());
  EXPECT_EQ(wrong, 0);
  EXPECT_LT(0.5 * (rotation_deg[3] + rotation_deg[4]), 1.0);
  EXPECT_LT(rotation_deg.back(), 1.5);
}

// Three far views from the detector sweep (seed 2: 8-9 m, yaw 15-60 deg, 1 px of blur, noise 4,
// clutter) where the edge fit's poses, from a frame of 12-14 px, start the right branch's
// photometric fit too far off for its iterations: without the mirror starts
// (Options::photometric_mirror_starts = false) the detector takes the mirror branch in all three
// (31, 61 and 120 deg off, two of them unflagged); started again from the other branch's fit,
// mirrored about the line of sight, it takes the right one (0.35-0.61 deg off).
TEST(Detect, FarTheMirrorOfOneBranchStartsTheOther) {
  Scene s;
  struct Case {
    const char* payload;
    std::uint64_t seed;
    double m[12];
  };
  const Case cases[] = {
      {"Ob_Mark:170sofa    031*197*193plate   ,book    ,lamp    diningrmmetal   ,white   ,white   000",
       1318741628336158165ull,
       {-0.12121698063856207, 0.23209491704928736, 0.96511056003172757, -2.0857326996465653,
        0.98781482891311645, 0.12381773688011752, 0.094292268045883448, -1.3583780678245492,
        -0.097613049251732781, 0.96478034677006674, -0.24427561299075354, 7.6029289178893613}},
      {"xy:0923,0809w00407 0738 0166 0221b10444 0106 0040 0094w20823 0526 0757 0363t30286 0153 0013 0082000",
       8548073295775358948ull,
       {-0.878248295249207, -0.42993071503138697, 0.20937887229723484, 0.45058502812080914,
        -0.41637554087593909, 0.90283402934077128, 0.10734115904244858, -1.597959163046774,
        -0.23518363219435715, 0.0070919487383491429, -0.97192508117187815, 8.8455355770958395}},
      {"xy:0666,0975w00545 0486 0018 0541d10060 0295 0090 0000000", 4370304740822301061ull,
       {0.41357495966222457, -0.62356053520807231, 0.66342144348175225, -1.8232346508566277,
        -0.78141256170473394, -0.61706669177091888, -0.092860682298479602, 0.30473893869690977,
        0.46727953213299911, -0.48000099670512797, -0.74246136735297485, 8.8081183908458893}},
  };
  for (const Case& c : cases) {
    Eigen::Isometry3d cam_T_o = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) cam_T_o.linear()(i, j) = c.m[4 * i + j];
      cam_T_o.translation()(i) = c.m[4 * i + 3];
    }
    const qrl::marker::Pattern pattern(c.payload);
    qrl::imaging::RenderOptions opt;  // as the sweep renders them (apps/qrlandmark/eval_detect.cpp)
    opt.defocus_sigma_px = 1;
    opt.noise_sigma = 4;
    opt.seed = c.seed;
    opt.background = qrl::imaging::Background::Clutter;
    opt.clutter_seed = c.seed;
    const auto r = qrl::imaging::render(s.cam, qrl::imaging::SceneLandmark{&pattern, cam_T_o}, opt);
    const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
    const Eigen::Isometry3d mirror = qrl::pose::mirror_about_line_of_sight(truth);
    for (bool mirror_starts : {true, false}) {
      qrl::detect::Options o;
      o.decode = false;
      o.photometric_mirror_starts = mirror_starts;
      const auto d = qrl::detect::detect(r.image, s.cam, o);
      ASSERT_EQ(d.landmarks.size(), 1u) << c.payload;
      const auto& lm = d.landmarks[0];
      ASSERT_TRUE(lm.pose.has_value()) << c.payload;
      const auto& T = lm.pose->best.cam_T_landmark;
      const double err = qrl::pose::rotation_error(T, truth) * 180 / M_PI;
      const double to_mirror = qrl::pose::rotation_error(T, mirror) * 180 / M_PI;
      std::printf("far, mirror starts %s: %.3f deg off (%.3f from the mirror)%s\n", mirror_starts ? "on " : "off", err,
                  to_mirror, lm.ambiguous ? ", flagged" : "");
      if (mirror_starts) {
        EXPECT_LT(err, to_mirror) << c.payload;
        EXPECT_LT(err, 1.5) << c.payload;
      }
    }
  }
}

// Sharp and far (10-14 m, yaw 15-45 deg, no blur, noise 0 and 2, 18 views across the image): the
// detector's photometric pose with each pixel its square (Options::photometric_pixel_box, taken
// where the ring's blur estimate is under 0.3 px) against the same with a Gaussian for it. Measured:
// rotation error median 0.067 deg against 0.131 deg.
TEST(Detect, FarInASharpImageEachPixelIsASquare) {
  Scene s;
  std::vector<double> err_box, err_gauss;
  int k = 0;
  for (double dist : {10.0, 12.0, 14.0})
    for (double yaw : {15.0, 30.0, 45.0})
      for (int side : {-1, 1}) {
        qrl::imaging::RenderOptions opt;
        opt.noise_sigma = 2.0 * (k % 2);
        opt.seed = static_cast<std::uint64_t>(900 + ++k);
        const auto r = s.render(dist, side * yaw, opt, 3.0 * side, 40.0 * k, Eigen::Vector2d(60.0 * side, -30.0 * side));
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        for (bool box : {true, false}) {
          qrl::detect::Options o;
          o.decode = false;
          o.photometric_pixel_box = box;
          const auto d = qrl::detect::detect(r.image, s.cam, o);
          ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, yaw " << side * yaw;
          ASSERT_TRUE(d.landmarks[0].pose.has_value()) << dist << " m, yaw " << side * yaw;
          (box ? err_box : err_gauss)
              .push_back(qrl::pose::rotation_error(d.landmarks[0].pose->best.cam_T_landmark, truth) * 180 / M_PI);
        }
      }
  std::sort(err_box.begin(), err_box.end());
  std::sort(err_gauss.begin(), err_gauss.end());
  const double med_box = err_box[err_box.size() / 2], med_gauss = err_gauss[err_gauss.size() / 2];
  std::printf("far and sharp, detector: rotation median %.3f deg with the pixel's square, %.3f deg without\n", med_box,
              med_gauss);
  EXPECT_LT(med_box, 0.7 * med_gauss);
}

TEST(Detect, NothingOnClutter) {
  Scene s;
  qrl::imaging::RenderOptions opt;
  opt.background = qrl::imaging::Background::Clutter;
  for (int seed = 1; seed <= 20; ++seed) {
    opt.clutter_seed = seed;
    auto img = qrl::imaging::make_clutter(640, 480, seed, 80, false);
    auto d = qrl::detect::detect(img, s.cam);
    EXPECT_EQ(d.landmarks.size(), 0u) << "seed " << seed;
  }
}

namespace {

// An AprilTag-like sign (a white square of 10 cells, its black border 1 cell wide inside, 6 x 6 cells
// of `bits` within) of `side_px` (the black square), turned by `angle_deg` about (cx, cy), over grey,
// drawn 4x finer and area-averaged. (The sweep draws real tag36h11 codes, eval_detect_apriltag.hpp,
// from libapriltag's family, which the tests do not link; a random 6 x 6 pattern is the same border.)
cv::Mat tag_like_background(double cx, double cy, double side_px, double angle_deg, std::uint64_t bits) {
  constexpr int k = 4, cell = 16;
  cv::Mat fine(480 * k, 640 * k, CV_8UC1, cv::Scalar(128));
  cv::Mat tag(10 * cell, 10 * cell, CV_8UC1, cv::Scalar(220));
  cv::rectangle(tag, cv::Rect(cell, cell, 8 * cell, 8 * cell), cv::Scalar(30), cv::FILLED);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c)
      if ((bits >> (6 * r + c)) & 1)
        cv::rectangle(tag, cv::Rect((c + 2) * cell, (r + 2) * cell, cell, cell), cv::Scalar(220), cv::FILLED);
  cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(5 * cell, 5 * cell), angle_deg, side_px / 8 * k / cell);
  M.at<double>(0, 2) += cx * k - 5 * cell;
  M.at<double>(1, 2) += cy * k - 5 * cell;
  cv::warpAffine(tag, fine, M, fine.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  cv::Mat out;
  cv::resize(fine, out, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  return out;
}

}  // namespace

// Blurred by 2 px, the black square border of an AprilTag 40-50 px wide passes every test of the ring
// stage now and then (its lighter inside, its dark core, an ellipse through the rounded square's
// sides), and its frame is not found. A landmark's ring of that size always has its frame found, so
// such a ring is not reported (Options::max_frameless_ring_px; docs/detect.md, "A ring without its
// frame"). The 16 scenes are those of 1000 random ones (side 40-50 px, any turn, 2 px of blur, noise 2)
// that a ring passed at the rings' stage without the rule (6 more reached the frame). Most of them
// are now rejected at the rings' stage already, by their corners (Options::reject_square_borders,
// next test): that test is off here, so that these scenes still test this rule.
TEST(Detect, AnAprilTagsBorderIsNotARingWithoutItsFrame) {
  Scene s;
  struct TagScene {
    double cx, cy, side, angle;
    std::uint64_t bits;
    int seed;
  };
  const TagScene scenes[] = {{166.7634, 244.5269, 45.0825, 18.7711, 0x72c1a6f35, 23},
                             {276.1855, 132.0043, 41.6162, 84.4841, 0xfbdaf436e, 31},
                             {305.3726, 215.0408, 42.8204, 23.5997, 0x3bade7e9a, 157},
                             {477.9577, 246.4278, 45.1033, 36.5387, 0x32c8b1fdf, 207},
                             {252.1333, 269.9588, 45.1835, 7.1307, 0x7a5b6ae82, 214},
                             {304.8047, 198.7014, 49.6978, 49.5082, 0x1ad27b9d6, 432},
                             {356.4153, 306.2040, 46.6565, 46.5944, 0xff4df3e92, 465},
                             {380.9819, 139.3152, 46.0251, 21.8505, 0xf26a49a64, 517},
                             {336.0245, 199.1950, 46.5247, 5.1452, 0x399ccbd16, 551},
                             {313.6390, 156.4022, 44.4942, 15.5271, 0x626fd3876, 567},
                             {271.4511, 331.4798, 41.2526, 22.0653, 0x7fee71f80, 578},
                             {409.5675, 317.6953, 40.7946, 23.6735, 0x33e87a4ff, 594},
                             {245.8014, 167.4672, 41.7230, 83.3636, 0x63ccf641d, 756},
                             {243.1106, 190.1097, 45.0671, 89.5779, 0x7a3a6da67, 799},
                             {254.2252, 193.5927, 44.7832, 65.4982, 0x59b961bc6, 869},
                             {181.7582, 223.5220, 41.1699, 76.8922, 0xb1d977ddc, 953}};
  int without_rule = 0;
  for (const auto& t : scenes) {
    qrl::imaging::RenderOptions opt;
    opt.background = qrl::imaging::Background::Image;
    opt.background_image = tag_like_background(t.cx, t.cy, t.side, t.angle, t.bits);
    opt.defocus_sigma_px = 2.0;
    opt.noise_sigma = 2;
    opt.seed = static_cast<std::uint64_t>(t.seed);
    const cv::Mat img =
        qrl::imaging::render(s.cam, std::span<const qrl::imaging::SceneLandmark>{}, opt).image;
    qrl::detect::Options every_ring;
    every_ring.max_frameless_ring_px = 0;
    every_ring.reject_square_borders = false;
    bool ring = false;
    for (const auto& lm : qrl::detect::detect(img, s.cam, every_ring).landmarks) {
      // (The square's ring: its centre, at the rings' stage, its semi-minor axis about half the side.)
      ring = ring || ((lm.ring_center_px - Eigen::Vector2d(t.cx, t.cy)).norm() < 3 &&
                      lm.stage == qrl::detect::Stage::Rings && lm.outer.semi_minor > 0.35 * t.side);
    }
    without_rule += ring;
    qrl::detect::Options o;
    o.keep_rejected = true;
    o.reject_square_borders = false;
    const auto d = qrl::detect::detect(img, s.cam, o);
    EXPECT_EQ(d.landmarks.size(), 0u) << "scene " << t.seed;
    if (ring) {
      EXPECT_TRUE(std::any_of(d.rejected.begin(), d.rejected.end(),
                              [](const qrl::detect::Rejected& r) {
                                return r.reason.rfind("rings: no frame inside a ring in view", 0) == 0;
                              }))
          << "scene " << t.seed;
    }
  }
  // (Measured: 15 of the 16; 12-13 with the tag moved by 0.1 px or turned by 0.05 deg.)
  EXPECT_GE(without_rule, 8) << "of 16: the scenes no longer test the rule";
  qrl::detect::Options bad;
  bad.max_frameless_ring_px = 2;
  EXPECT_NE(bad.validate().find("max_frameless_ring_px"), std::string::npos);
}

// The AprilTag borders that pass every other test of the ring stage reach the frame stage too (their
// data cells give a square inside, the border a notch). Their corners give them away: the outer edge
// measured again in a window reaching 0.35 of the radius outside the fitted ellipse swings 4 times
// about it by 0.11-0.15 of the radius (a ring's: at most 0.063 in the detector sweep's scenes). The 7
// scenes are those of 2 x 1500 random ones (side 30-50 px, any turn, 1 or 2 px of blur, noise 2) in
// which the detector found a landmark at the tag without the test (docs/detect.md, "A square border's
// corners"); with it, none of the 3000.
TEST(Detect, AnAprilTagsBorderIsRejectedByItsCorners) {
  Scene s;
  struct TagScene {
    double cx, cy, side, angle;
    std::uint64_t bits;
    int seed;
    double blur;
  };
  const TagScene scenes[] = {{276.4620, 216.0759, 32.1820, 59.1753, 0xebfa7bd5c, 593, 1.0},
                             {170.3737, 209.9464, 43.4777, 33.5661, 0x33ab70fdb, 822, 1.0},
                             {133.1683, 156.3010, 41.2151, 56.2210, 0x51e4edc5f, 830, 1.0},
                             {531.5007, 287.3370, 47.4260, 6.4670, 0xd1229744e, 99, 2.0},
                             {226.9669, 368.8896, 48.0224, 38.1944, 0x3b59e9155, 187, 2.0},
                             {225.8894, 192.2030, 30.1703, 37.9850, 0x12f9f5c9d, 547, 2.0},
                             {131.0877, 210.0347, 45.7726, 71.2220, 0x6faaeddce, 1304, 2.0}};
  int without_test = 0;
  for (const auto& t : scenes) {
    qrl::imaging::RenderOptions opt;
    opt.background = qrl::imaging::Background::Image;
    opt.background_image = tag_like_background(t.cx, t.cy, t.side, t.angle, t.bits);
    opt.defocus_sigma_px = t.blur;
    opt.noise_sigma = 2;
    opt.seed = static_cast<std::uint64_t>(t.seed);
    const cv::Mat img =
        qrl::imaging::render(s.cam, std::span<const qrl::imaging::SceneLandmark>{}, opt).image;
    const auto at_tag = [&](const qrl::detect::Landmark& lm) {
      return (lm.ring_center_px - Eigen::Vector2d(t.cx, t.cy)).norm() < 0.3 * t.side;
    };
    qrl::detect::Options off;
    off.reject_square_borders = false;
    const auto d_off = qrl::detect::detect(img, s.cam, off);
    without_test += std::any_of(d_off.landmarks.begin(), d_off.landmarks.end(), at_tag);
    qrl::detect::Options o;
    o.keep_rejected = true;
    const auto d = qrl::detect::detect(img, s.cam, o);
    EXPECT_EQ(d.landmarks.size(), 0u) << "scene " << t.seed;
    EXPECT_TRUE(std::any_of(d.rejected.begin(), d.rejected.end(),
                            [&](const qrl::detect::Rejected& r) {
                              return (r.where - Eigen::Vector2d(t.cx, t.cy)).norm() < 0.3 * t.side &&
                                     r.reason.rfind("rings: the outer edge is a square's", 0) == 0;
                            }))
        << "scene " << t.seed;
  }
  EXPECT_GE(without_test, 5) << "of 7: the scenes no longer test the corners";
}

TEST(Detect, SeveralLandmarksWithLensDistortionAndNoise) {
  Scene s;
  s.cam.dist = {-0.25, 0.08, 0.001, -0.0005, 0.0};
  qrl::marker::Pattern nav{"xy:0500,0400w10000 0000 0500 0000d10250 0000 0090 0001P10000 0200 0120 0000000"};
  qrl::imaging::RenderOptions opt;
  opt.defocus_sigma_px = 0.6;
  opt.noise_sigma = 3;
  opt.background = qrl::imaging::Background::Clutter;
  opt.seed = 5;
  std::vector<qrl::imaging::SceneLandmark> scene = {
      {&s.pattern, qrl::imaging::view_pose(1.2, 0.3, 0.05, 0.2, {-170, -60}, &s.cam)},
      {&nav, qrl::imaging::view_pose(1.0, -0.4, -0.1, -0.3, {170, 80}, &s.cam)}};
  auto r = qrl::imaging::render(s.cam, scene, opt);
  auto d = qrl::detect::detect(r.image, s.cam);
  ASSERT_EQ(d.landmarks.size(), 2u);
  int decoded = 0;
  for (const auto& lm : d.landmarks) {
    // Match to the nearest truth.
    const auto& gt = (lm.ring_center_px - r.truth[0].ring_center_px).norm() <
                             (lm.ring_center_px - r.truth[1].ring_center_px).norm()
                         ? r.truth[0]
                         : r.truth[1];
    ASSERT_NE(lm.stage, qrl::detect::Stage::Rings);
    EXPECT_LT(max_corner_error(lm, gt), 0.3);
    ASSERT_TRUE(lm.pose.has_value());
    EXPECT_LT(qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, gt.cam_T_landmark), qrl::deg2rad(2.0));
    if (lm.stage == qrl::detect::Stage::Decoded) ++decoded;
  }
  EXPECT_EQ(decoded, 2);
}

TEST(Detect, CovarianceIsPositiveDefiniteAndConsistent) {
  Scene s;
  qrl::imaging::RenderOptions opt;
  opt.noise_sigma = 2;
  auto r = s.render(2.0, 35, opt, 5, 20);
  auto d = qrl::detect::detect(r.image, s.cam);
  ASSERT_EQ(d.landmarks.size(), 1u);
  ASSERT_TRUE(d.landmarks[0].pose.has_value());
  const auto& C = d.landmarks[0].pose->covariance;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(0.5 * (C + C.transpose()));
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  // The translation error is within 5 sigma of the reported covariance.
  const Eigen::Vector3d e =
      d.landmarks[0].pose->best.cam_T_landmark.translation() - r.truth[0].cam_T_landmark.translation();
  const double m2 = e.transpose() * C.topLeftCorner<3, 3>().inverse() * e;
  EXPECT_LT(m2, 25.0);
}

TEST(Detect, WrongSizedImageIsAnError) {
  Scene s;
  cv::Mat img(100, 100, CV_8UC1, cv::Scalar(128));
  EXPECT_THROW(qrl::detect::detect(img, s.cam), qrl::Error);
  EXPECT_THROW(qrl::detect::detect(cv::Mat(), s.cam), qrl::Error);
}

TEST(Detect, FilledDiscsAndThinCirclesAreRejected) {
  Scene s;
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(128));
  cv::circle(img, {150, 150}, 40, cv::Scalar(30), cv::FILLED, cv::LINE_AA);
  cv::circle(img, {400, 200}, 50, cv::Scalar(30), 3, cv::LINE_AA);
  cv::circle(img, {300, 380}, 30, cv::Scalar(220), cv::FILLED, cv::LINE_AA);
  cv::circle(img, {300, 380}, 30, cv::Scalar(30), 2, cv::LINE_AA);
  auto d = qrl::detect::detect(img, s.cam);
  EXPECT_EQ(d.landmarks.size(), 0u);
}

// Long navigation payloads need QR versions 7-10, whose 6 alignment patterns the reader rebuilds
// before zxing-cpp decodes the sampled symbol: every version of the standard must read.
TEST(Detect, EveryQrVersionUpToTheStandardsLimitIsRead) {
  Scene s;
  std::string items;
  std::set<int> versions;
  for (int k = 0; k < 9; ++k) {
    char item[32];
    std::snprintf(item, sizeof item, "w%d%04d %04d %04d %04d", k, 10 * k, 0, 10 * k + 100, 0);
    items += item;
    if (k < 3 && k != 2) continue;
    const qrl::marker::Pattern pattern("xy:0500,0400" + items + "000");
    qrl::imaging::SceneLandmark lm{&pattern, qrl::imaging::view_pose(0.6, 0.2, 0.05, 0.1, {0, 0}, &s.cam)};
    qrl::imaging::RenderOptions opt;
    opt.noise_sigma = 2;
    auto r = qrl::imaging::render(s.cam, lm, opt);
    auto d = qrl::detect::detect(r.image, s.cam);
    ASSERT_EQ(d.landmarks.size(), 1u) << k + 1 << " items";
    EXPECT_EQ(d.landmarks[0].stage, qrl::detect::Stage::Decoded) << k + 1 << " items: " << d.landmarks[0].read_error;
    EXPECT_EQ(d.landmarks[0].payload_text, "xy:0500,0400" + items + "000");
    versions.insert(d.landmarks[0].qr_version);
  }
  EXPECT_TRUE(versions.count(10)) << "the 9-item payload is version 10";
  EXPECT_GE(versions.size(), 4u);
}

// Modules of ~1.6 px (2.2 m, the paper's camera) and 0.5 px of blur: too small to classify one by
// one; the joint solve with the blur measured on the ring reads them.
TEST(Detect, SmallBlurredModulesAreReadByTheJointSolve) {
  Scene s;
  for (int seed = 1; seed <= 3; ++seed) {
    qrl::imaging::RenderOptions opt;
    opt.defocus_sigma_px = 0.5;
    opt.noise_sigma = 3;
    opt.seed = static_cast<std::uint64_t>(seed);
    auto r = s.render(2.2, 5.0 * seed, opt, 2, 3);
    auto d = qrl::detect::detect(r.image, s.cam);
    ASSERT_EQ(d.landmarks.size(), 1u);
    EXPECT_EQ(d.landmarks[0].stage, qrl::detect::Stage::Decoded) << "seed " << seed << ": " << d.landmarks[0].read_error;
    EXPECT_EQ(d.landmarks[0].payload_text, kObject);
  }
}

// Modules of 3.7-4.3 px (0.6-0.7 m) under 2 px of defocus: each module's samples are grey and
// neither threshold reads them (none of these 4 decoded before the deconvolved pass); deconvolved by
// the blur measured on the ring, they are.
TEST(Detect, DefocusedCodeAtReadingRangeIsReadDeconvolved) {
  Scene s;
  int seed = 0;
  for (double dist : {0.6, 0.7}) {
    for (double yaw : {0.0, 20.0}) {
      qrl::imaging::RenderOptions opt;
      opt.defocus_sigma_px = 2.0;
      opt.noise_sigma = 2;
      opt.seed = static_cast<std::uint64_t>(++seed);
      auto r = s.render(dist, yaw, opt, 3, 40.0 * seed);
      auto d = qrl::detect::detect(r.image, s.cam);
      ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, yaw " << yaw;
      EXPECT_EQ(d.landmarks[0].payload_text, kObject) << dist << " m, yaw " << yaw << ": " << d.landmarks[0].read_error;
    }
  }
}

// Close up over clutter (the tour's reading range): at the coarse pyramid levels the frame's corners
// touch the ring and the clutter touches its margin, so a ring only searched there was missed: with
// rings searched up to 28 px per level (now 56), 4 of these 20 views failed (the ring missed, or a QR
// finder pattern passed as a tiny landmark). Every view must give exactly the one landmark, decoded.
TEST(Detect, CloseUpOverClutterIsFoundAndRead) {
  Scene s;
  int found = 0, views = 0;
  for (double dist : {0.6, 0.75, 0.9, 1.0})
    for (double yaw : {0.0, 10.0, 20.0, 35.0})
      for (std::uint64_t clutter : {124u, 3u}) {
        if (clutter == 3u && yaw > 10.0) continue;
        qrl::imaging::RenderOptions opt;
        opt.background = qrl::imaging::Background::Clutter;
        opt.clutter_seed = clutter;
        opt.defocus_sigma_px = 0.4;
        opt.noise_sigma = 2;
        opt.seed = 3;
        const auto r = s.render(dist, yaw, opt);
        const auto d = qrl::detect::detect(r.image, s.cam);
        ++views;
        if (d.landmarks.size() == 1 && d.landmarks[0].stage == qrl::detect::Stage::Decoded &&
            (d.landmarks[0].ring_center_px - r.truth[0].ring_center_px).norm() < 1.0)
          ++found;
        else
          ADD_FAILURE() << dist << " m, yaw " << yaw << ", clutter " << clutter << ": " << d.landmarks.size()
                        << " landmarks";
      }
  EXPECT_EQ(found, views);
}

// Closer than about 0.55 m the ring's 28 cm span no longer fits the paper camera's 480 rows: the
// ring runs out of view at the top (where its orientation notch is) and bottom, while the frame and
// the code still fit. The ring is found from its hole, the labels come from the code's read (only the
// right quarter turn decodes), and the QR code's three finder patterns (each a square ring around a
// square core) are not reported as landmarks 10x further away.
TEST(Detect, CloseUpWithTheRingOutOfViewIsReadWithTheRightLabels) {
  Scene s;
  int views = 0, decoded = 0;
  for (double dist : {0.47, 0.5, 0.53})
    for (double yaw : {0.0, 25.0, 45.0}) {
      const auto r = s.render(dist, yaw, close_view_options(11 + views, 5 + views));
      ++views;
      const auto d = qrl::detect::detect(r.image, s.cam);
      ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, yaw " << yaw;
      const auto& lm = d.landmarks[0];
      // Never a distant phantom: the one landmark is the close one.
      EXPECT_LT(std::abs(lm.range_m - dist), 0.15 * dist) << dist << " m, yaw " << yaw;
      if (lm.stage == qrl::detect::Stage::Rings) continue;
      // Corners only with the right labels.
      EXPECT_LT(max_corner_error(lm, r.truth[0]), 3.0) << dist << " m, yaw " << yaw;
      if (lm.stage == qrl::detect::Stage::Decoded) {
        ++decoded;
        EXPECT_EQ(lm.payload_text, kObject);
        ASSERT_TRUE(lm.pose.has_value());
        EXPECT_LT((lm.pose->best.cam_T_landmark.translation() - r.truth[0].cam_T_landmark.translation()).norm(), 0.01);
      }
    }
  EXPECT_GE(decoded, 7) << "of " << views;
}

// 0.5 m away at 60 deg of yaw the ring runs out of view and its fit grazes the white band: the
// ring's inner half shows a second bright arc as bright as the notch (0.99 of it). The notch then
// does not fix the labels; the read does. Trusting the notch put the corners 170-230 px off (a
// quarter turn) in these two views from the detector sweep. With decode = false the read still runs
// for the labels (before, such a caller got no pose there).
TEST(Detect, CloseTiltedRingWithASecondBrightArcIsLabelledByTheRead) {
  Scene s;
  for (const auto& [pitch, roll] : {std::pair{2.694, 56.97}, std::pair{4.892, 61.17}}) {
    auto r = s.render(0.5, 60, {}, pitch, roll);
    auto d = qrl::detect::detect(r.image, s.cam);
    ASSERT_EQ(d.landmarks.size(), 1u) << "roll " << roll;
    const auto& lm = d.landmarks[0];
    EXPECT_EQ(lm.stage, qrl::detect::Stage::Decoded) << "roll " << roll << ": " << lm.read_error;
    if (lm.stage != qrl::detect::Stage::Rings) {
      EXPECT_LT(max_corner_error(lm, r.truth[0]), 0.5) << "roll " << roll;
    }
    // A caller that does not want the text (a servo loop) still gets the labels from the read.
    qrl::detect::Options pose_only;
    pose_only.decode = false;
    auto p = qrl::detect::detect(r.image, s.cam, pose_only);
    ASSERT_EQ(p.landmarks.size(), 1u) << "roll " << roll;
    EXPECT_EQ(p.landmarks[0].stage, qrl::detect::Stage::Frame) << "roll " << roll;
    EXPECT_TRUE(p.landmarks[0].payload_text.empty());
    EXPECT_LT(max_corner_error(p.landmarks[0], r.truth[0]), 0.5) << "roll " << roll;
  }
}

// Close up and strongly tilted (0.5-0.6 m, yaw 45-70 deg, rolled so the notch sits on the
// foreshortened side), the affine circle at the notch's radius leaves the ring and finds the paper
// inside it brighter than the notch: these six views from the detector sweep (seed 2) were labelled
// a quarter or half turn off, with a confident unflagged pose 90-180 deg wrong and no read. The
// notch's place sampled through the corners' homography labels them right, and the code then reads.
TEST(Detect, CloseTiltedViewsAreLabelledByTheNotchSeenInPerspective) {
  Scene s;
  struct View {
    double dist, yaw, pitch, roll, off_u, off_v, blur, noise;
  };
  const View views[] = {{0.6, 60, -3.561, 91.9, -130.5, 12.82, 0, 0},   {0.5, 60, 4.281, 93.25, -1.426, 0, 1, 4},
                        {0.5, 70, -0.3362, 94.44, -3.796, 0, 1, 4},     {0.5, 70, 1.413, 110.3, -7.042, 0, 1, 4},
                        {0.6, 70, -0.6152, 76.85, -155.7, 6.573, 1, 4}, {0.5, 45, 4.305, 230, -3.283, 0, 0, 0}};
  int k = 0;
  for (const View& v : views) {
    qrl::imaging::RenderOptions opt;
    opt.defocus_sigma_px = v.blur;
    opt.noise_sigma = v.noise;
    opt.seed = 40 + k++;
    const auto r = s.render(v.dist, v.yaw, opt, v.pitch, v.roll, {v.off_u, v.off_v});
    const auto d = qrl::detect::detect(r.image, s.cam);
    ASSERT_EQ(d.landmarks.size(), 1u) << "roll " << v.roll;
    const auto& lm = d.landmarks[0];
    ASSERT_NE(lm.stage, qrl::detect::Stage::Rings) << "roll " << v.roll;
    EXPECT_LT(max_corner_error(lm, r.truth[0]), 1.0) << "roll " << v.roll;
    ASSERT_TRUE(lm.pose.has_value()) << "roll " << v.roll;
    EXPECT_LT(qrl::rad2deg(qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, r.truth[0].cam_T_landmark)), 0.5)
        << "roll " << v.roll;
    EXPECT_EQ(lm.stage, qrl::detect::Stage::Decoded) << "roll " << v.roll << ": " << lm.read_error;
  }
}

// Closer still (0.38-0.45 m) neither the ring nor its hole fits the 480 rows. The landmark may then go
// unreported, but nothing else may be: a finder pattern of its code has the radial profile of a ring
// along its sides and would claim a landmark 6-8 m away (it has no unique notch: a light diagonal in
// every quadrant, and its code is never read).
TEST(Detect, AtArmsLengthNoFinderPatternPassesAsALandmark) {
  Scene s;
  int views = 0, phantoms = 0;
  for (double dist : {0.38, 0.42, 0.45})
    for (double yaw : {0.0, 20.0, 40.0}) {
      const auto r = s.render(dist, yaw, close_view_options(31 + views, 9 + views));
      ++views;
      for (const auto& lm : qrl::detect::detect(r.image, s.cam).landmarks) {
        if (std::abs(lm.range_m - dist) < 0.15 * dist) continue;
        ++phantoms;
        ADD_FAILURE() << dist << " m, yaw " << yaw << ": a landmark at " << lm.range_m << " m";
      }
    }
  EXPECT_EQ(phantoms, 0) << "in " << views << " views";
}

// The same at steep angles and any roll (0.35-0.5 m, yaw 15 and 60 deg, offset in the view, blur
// 0-1 px, noise 0-4): there the finder pattern's frame step fails too, and it would be reported at
// the rings' stage, 4-8 m away. Its outer edge is a rounded square, not an ellipse: the 4-fold
// residual test drops most of them (docs/detect.md), and where the landmark is then found close up
// by its frame's outline, what lies inside its disc is dropped too. Measured on these 96 views: 2
// phantoms left, at yaw 60 and 0.35 m, where the finder pattern is a blurred trapezoid whose 4-fold
// residual (0.28-0.35 px) is a true ring's (at most 0.29 px) and a frame corner is out of view; 5 with
// the 4-fold test alone, 12 with neither. The landmark itself is found in 73 (36 without the
// close-up step: its ring is mostly out of view).
TEST(Detect, CloseUpAtSteepAnglesFinderPatternsRarelyPassAsRings) {
  Scene s;
  int phantoms = 0, found = 0;
  for (double yaw : {15.0, 60.0})
    for (double dist : {0.35, 0.4, 0.45, 0.5})
      for (int i = 0; i < 12; ++i) {
        qrl::imaging::RenderOptions opt;
        opt.seed = 3100 + i;
        opt.defocus_sigma_px = (i % 3) * 0.5;
        opt.noise_sigma = (i % 2) * 4;
        const Eigen::Vector2d offset((i * 37) % 120 - 60, (i * 53) % 100 - 50);
        const auto r = s.render(dist, yaw, opt, i % 7 - 3, (i % 11 - 5) * 20.0, offset);
        for (const auto& lm : qrl::detect::detect(r.image, s.cam).landmarks) {
          if ((lm.ring_center_px - r.truth[0].ring_center_px).norm() < 15) {
            ++found;
            continue;
          }
          ++phantoms;
          EXPECT_EQ(yaw, 60.0) << dist << " m, view " << i << ": a finder pattern at " << lm.range_m << " m";
        }
      }
  EXPECT_LE(phantoms, 3);
  EXPECT_GE(found, 70) << "the landmark itself, of 96 views";
}

// Close up (0.36-0.5 m) the ring runs out of the view while the frame and code are large and clear:
// the frame is found by its own outline, labelled by the code's read, and posed from its corners
// (docs/detect.md, "Close up"). Every view whose frame is in the image must give the landmark,
// decoded, with its corners and pose. Measured: 29 views, all found; with Options::close_up off 16
// (where the ring's hole still fits the view, by the ring step).
TEST(Detect, CloseUpTheFrameIsFoundByItsOutlineWhenTheRingIsOutOfView) {
  Scene s;
  qrl::detect::Options off;
  off.close_up = false;
  int views = 0, found = 0, found_without = 0;
  for (double dist : {0.36, 0.42, 0.48})
    for (double yaw : {0.0, 25.0, 50.0})
      for (int i = 0; i < 4; ++i) {
        qrl::imaging::RenderOptions opt = i % 2 ? close_view_options(500 + i, 60 + i) : qrl::imaging::RenderOptions{};
        opt.defocus_sigma_px = 0.4 * i;
        opt.noise_sigma = 2 * i;
        opt.seed = 60 + i;
        const auto r = s.render(dist, yaw, opt, i - 2, 40.0 * i - 60, Eigen::Vector2d(15 * i - 20, 10 - 8 * i));
        // (The ring's 0.28 m span is 500 px or more here: never all in the 480 rows.)
        bool in_view = true;
        for (const auto& c : r.truth[0].corners_px) in_view = in_view && s.cam.is_inside(c, 2);
        if (!in_view) continue;
        ++views;
        const auto d = qrl::detect::detect(r.image, s.cam);
        const auto without = qrl::detect::detect(r.image, s.cam, off);
        found_without += std::any_of(without.landmarks.begin(), without.landmarks.end(),
                                     [](const auto& l) { return l.stage != qrl::detect::Stage::Rings; });
        ASSERT_EQ(d.landmarks.size(), 1u) << dist << " m, yaw " << yaw << ", view " << i;
        const auto& lm = d.landmarks[0];
        EXPECT_EQ(lm.stage, qrl::detect::Stage::Decoded) << dist << " m, yaw " << yaw << ": " << lm.read_error;
        EXPECT_EQ(lm.payload_text, kObject);
        EXPECT_LT(max_corner_error(lm, r.truth[0]), 0.3) << dist << " m, yaw " << yaw << ", view " << i;
        ASSERT_TRUE(lm.pose.has_value());
        EXPECT_LT(qrl::rad2deg(qrl::pose::rotation_error(lm.pose->best.cam_T_landmark, r.truth[0].cam_T_landmark)), 0.2)
            << dist << " m, yaw " << yaw << ", view " << i;
        EXPECT_LT((lm.pose->best.cam_T_landmark.translation() - r.truth[0].cam_T_landmark.translation()).norm(), 0.002);
        found += lm.stage == qrl::detect::Stage::Decoded;
      }
  EXPECT_GE(views, 20);
  EXPECT_EQ(found, views);
  EXPECT_LT(found_without, views);
}

// Frame 871 of `qrlandmark eval video` (2 m, yaw 12 deg, pitch 4 deg, clutter, colour, defocus 0.6 px,
// noise 3, seed 872): the joint read handed zxing-cpp a module pattern on which it threw
// std::out_of_range (BitSource::readBits), which escaped detect() and ended `locate` on the video.
TEST(Detect, AZxingExceptionOnAJointReadIsAFailedRead) {
  Scene s;
  qrl::imaging::RenderOptions o;
  o.color = true;
  o.background = qrl::imaging::Background::Clutter;
  o.defocus_sigma_px = 0.6;
  o.noise_sigma = 3;
  o.seed = 872;
  auto r = s.render(2.0, 12, o, 4);
  qrl::detect::Detections d;
  ASSERT_NO_THROW(d = qrl::detect::detect(r.image, s.cam));
  ASSERT_EQ(d.landmarks.size(), 1u);
  ASSERT_TRUE(d.landmarks[0].pose);
  EXPECT_LT(max_corner_error(d.landmarks[0], r.truth[0]), 0.2);
}
