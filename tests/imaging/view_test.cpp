// view_pose conventions and the ground truth of a render.
#include <gtest/gtest.h>

#include "imaging_test_support.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

using test::kObjectPayload;

TEST(ViewPose, HeadOnMatchesTheDocumentedRotation) {
  const Eigen::Isometry3d p = view_pose(2.0, 0.0);
  Eigen::Matrix3d r0;
  r0 << 0, -1, 0, -1, 0, 0, 0, 0, -1;  // columns (0,-1,0), (-1,0,0), (0,0,-1)
  EXPECT_TRUE(p.linear().isApprox(r0, 1e-15));
  EXPECT_TRUE(p.translation().isApprox(Eigen::Vector3d(0, 0, 2), 1e-15));
  EXPECT_NEAR(p.linear().determinant(), 1.0, 1e-15);
}

TEST(ViewPose, CornersLandWhereTheStandardSays) {
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const LandmarkTruth t = ground_truth(cam, {&pattern, view_pose(1.0, 0.0)});
  // x_o = image up, y_o = image left: P1 (-s/2, -s/2) is bottom-right, P3 top-left.
  const double hx = 0.0715 * cam.fx(), hy = 0.0715 * cam.fy();
  EXPECT_LT((t.corners_px[0] - Eigen::Vector2d(319.5 + hx, 239.5 + hy)).norm(), 1e-9);  // P1 bottom-right
  EXPECT_LT((t.corners_px[1] - Eigen::Vector2d(319.5 - hx, 239.5 + hy)).norm(), 1e-9);  // P2 bottom-left
  EXPECT_LT((t.corners_px[2] - Eigen::Vector2d(319.5 - hx, 239.5 - hy)).norm(), 1e-9);  // P3 top-left
  EXPECT_LT((t.corners_px[3] - Eigen::Vector2d(319.5 + hx, 239.5 - hy)).norm(), 1e-9);  // P4 top-right
  EXPECT_LT((t.ring_center_px - Eigen::Vector2d(319.5, 239.5)).norm(), 1e-12);
  EXPECT_TRUE(t.in_front);
  EXPECT_TRUE(t.in_view);
}

TEST(ViewPose, AnglesTurnTheFaceAsDocumented) {
  // Normal of the printed face in the camera frame: -z_c head-on.
  const auto normal = [](const Eigen::Isometry3d& p) { return Eigen::Vector3d(p.linear().col(2)); };
  const double a = deg2rad(30);
  EXPECT_TRUE(
      normal(view_pose(1, a)).isApprox(Eigen::Vector3d(std::sin(a), 0, -std::cos(a)), 1e-12));  // yaw: right
  EXPECT_TRUE(normal(view_pose(1, 0, a))
                  .isApprox(Eigen::Vector3d(0, -std::sin(a), -std::cos(a)), 1e-12));  // pitch: up
  // Roll turns the print in the image plane: x_o (image up) rotates towards y_o (image left).
  const Eigen::Isometry3d r = view_pose(1, 0, 0, a);
  EXPECT_TRUE(normal(r).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  EXPECT_TRUE(
      Eigen::Vector3d(r.linear().col(0)).isApprox(Eigen::Vector3d(-std::sin(a), -std::cos(a), 0), 1e-12));
  // Yaw is about the landmark's own vertical axis: x_o is unchanged.
  EXPECT_TRUE(Eigen::Vector3d(view_pose(1, a).linear().col(0)).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
}

TEST(ViewPose, OffsetPutsTheCentreOnThatPixelAtThatRange) {
  camera::Camera cam = camera::paper_camera();
  cam.dist = {-0.2, 0.05, 0, 0, 0};
  const Eigen::Isometry3d p = view_pose(3.0, 0.2, 0.1, 0.3, {150.0, -80.0}, &cam);
  EXPECT_NEAR(p.translation().norm(), 3.0, 1e-12);
  EXPECT_LT((cam.project(p.translation()) - Eigen::Vector2d(469.5, 159.5)).norm(), 1e-8);
  EXPECT_THROW(view_pose(0.0, 0.0), Error);
}

TEST(GroundTruth, CornersAreTheDistortedProjectionsAndFlagsAreRight) {
  const marker::Pattern pattern(kObjectPayload, marker::Geometry{.scale = 0.7});
  camera::Camera cam = camera::paper_camera();
  cam.dist = {-0.25, 0.1, 0.001, -0.002, 0.0};
  const Eigen::Isometry3d pose = view_pose(0.8, 0.4, -0.2, 0.1, {-200.0, 120.0}, &cam);
  const LandmarkTruth t = ground_truth(cam, {&pattern, pose});
  const auto corners = pattern.geometry().corners();
  for (int i = 0; i < 4; ++i) EXPECT_EQ(t.corners_px[i], cam.project(pose * corners[i]));
  EXPECT_EQ(t.ring_center_px, cam.project(pose.translation()));
  EXPECT_TRUE(t.in_view);
  // Half out of the image: in front, not in view.
  const LandmarkTruth edge = ground_truth(cam, {&pattern, view_pose(0.8, 0, 0, 0, {310.0, 0.0}, &cam)});
  EXPECT_TRUE(edge.in_front);
  EXPECT_FALSE(edge.in_view);
  // Behind the camera.
  Eigen::Isometry3d behind = view_pose(1.0, 0.0);
  behind.translation().z() = -1.0;
  const LandmarkTruth b = ground_truth(cam, {&pattern, behind});
  EXPECT_FALSE(b.in_front);
  EXPECT_FALSE(b.in_view);
}

}  // namespace
}  // namespace qrl::imaging
