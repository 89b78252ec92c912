#include <gtest/gtest.h>

#include <cmath>

#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"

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

TEST(Detect, FarAwayOnlyRings) {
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
