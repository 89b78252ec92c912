// The Cramer-Rao lower bound for the frame's corners against FIELD.md's figures and the head-on closed forms.
#include <gtest/gtest.h>

#include "pose_test_support.hpp"

namespace qrl::pose {
namespace {
using namespace qrl::pose::testing;

Eigen::Matrix3d field_K() {  // FIELD.md's figures use f = 865 px for both axes
  Eigen::Matrix3d K;
  K << 865, 0, 319.5, 0, 865, 239.5, 0, 0, 1;
  return K;
}

struct Sigmas {
  double lateral_m, depth_m, tilt_rad;
};
Sigmas head_on_sigmas(double Z, double sigma) {
  const auto corners = square_corners();
  const Matrix6d C = cramer_rao_bound(view_pose(Z, 0, 0, 0, {0, 0}, field_K()), corners, field_K(), sigma);
  // Head-on both lateral axes and both tilt axes are equivalent.
  EXPECT_NEAR(C(0, 0), C(1, 1), 1e-9 * C(0, 0));
  EXPECT_NEAR(C(3, 3), C(4, 4), 1e-9 * C(3, 3));
  return {std::sqrt(C(0, 0)), std::sqrt(C(2, 2)), std::sqrt(C(3, 3))};
}

// FIELD.md: head-on at 1 m, sigma 0.5 px, f = 865: lateral 0.4 mm, depth 2.9 mm, tilt 3.2 deg; tilt 0.8 deg
// at 0.5 m and 13 deg at 2 m.
TEST(CramerRao, FieldFigures) {
  const Sigmas s = head_on_sigmas(1.0, 0.5);
  EXPECT_NEAR(s.lateral_m * 1e3, 0.4, 0.05);
  EXPECT_NEAR(s.depth_m * 1e3, 2.9, 0.1);
  EXPECT_NEAR(rad2deg(s.tilt_rad), 3.2, 0.1);
  EXPECT_NEAR(rad2deg(head_on_sigmas(0.5, 0.5).tilt_rad), 0.8, 0.05);
  EXPECT_NEAR(rad2deg(head_on_sigmas(2.0, 0.5).tilt_rad), 13.0, 0.5);
}

// The head-on closed forms sigma_Z = Z^2 sigma / (sqrt(2) f s), sigma_tilt = 2 Z^2 sigma / (f s^2).
TEST(CramerRao, HeadOnClosedForms) {
  const double f = 865, s = kPaperFrameSide;
  for (double Z : {0.3, 0.5, 1.0, 2.0, 4.0, 6.0}) {
    for (double sigma : {0.1, 0.3, 0.5}) {
      const Sigmas c = head_on_sigmas(Z, sigma);
      EXPECT_NEAR(c.depth_m, Z * Z * sigma / (std::sqrt(2.0) * f * s), 0.02 * c.depth_m) << Z;
      EXPECT_NEAR(c.tilt_rad, 2 * Z * Z * sigma / (f * s * s), 0.02 * c.tilt_rad) << Z;
    }
  }
}

// An oblique view measures the tilt better: about 0.6 deg at 30 deg yaw, 1 m (FIELD.md).
TEST(CramerRao, ObliqueTiltBetter) {
  const auto corners = square_corners();
  const Matrix6d C = cramer_rao_bound(view_pose(1.0, deg2rad(30), 0, 0, {0, 0}, field_K()), corners, field_K(), 0.5);
  // The yaw axis x_o is the camera's -y: rotation about y is the tilt that the view measures.
  EXPECT_NEAR(rad2deg(std::sqrt(C(4, 4))), 0.6, 0.1);
  EXPECT_LT(std::sqrt(C(4, 4)), head_on_sigmas(1.0, 0.5).tilt_rad / 4);
}

TEST(CramerRao, ScalesWithSigmaSquaredAndPerPointSigmas) {
  const auto corners = square_corners();
  const Eigen::Isometry3d T = view_pose(1.5, 0.4, 0.1, 0.2, {30, -20});
  const Matrix6d a = cramer_rao_bound(T, corners, paper_K(), 0.2);
  const Matrix6d b = cramer_rao_bound(T, corners, paper_K(), 0.6);
  EXPECT_LT((b - 9 * a).norm(), 1e-9 * b.norm());
  const std::vector<double> same(4, 0.2);
  EXPECT_LT((cramer_rao_bound(T, corners, paper_K(), same) - a).norm(), 1e-12 * a.norm());
  // Halving one point's noise reduces every variance (or keeps it).
  std::vector<double> better = same;
  better[2] = 0.1;
  const Matrix6d c = cramer_rao_bound(T, corners, paper_K(), better);
  for (int k = 0; k < 6; ++k) EXPECT_LE(c(k, k), a(k, k) * (1 + 1e-12));
}

// At noiseless data refine's covariance is the bound at the truth.
TEST(CramerRao, EqualsRefineCovarianceAtTheTruth) {
  const auto corners = square_corners();
  const Eigen::Isometry3d T = view_pose(2.0, 0.5, -0.2, 0.3, {-50, 40});
  const auto px = project_all(paper_K(), T, corners);
  const auto r = estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.pixel_sigma = 0.3});
  ASSERT_TRUE(r.ok());
  const Matrix6d crb = cramer_rao_bound(T, corners, paper_K(), 0.3);
  EXPECT_LT((r.covariance - crb).norm(), 1e-6 * crb.norm());
}

TEST(CramerRao, MisuseThrows) {
  const auto corners = square_corners();
  Eigen::Isometry3d behind = view_pose(1.0, 0);
  behind.translation().z() = -1;
  EXPECT_THROW(cramer_rao_bound(behind, corners, paper_K(), 0.5), Error);
  EXPECT_THROW(cramer_rao_bound(view_pose(1.0, 0), corners, paper_K(), 0.0), Error);
  const std::vector<Eigen::Vector3d> line{{0, 0, 0}, {0.01, 0, 0}, {0.02, 0, 0}, {0.03, 0, 0}};
  EXPECT_THROW(cramer_rao_bound(view_pose(1.0, 0.3), line, paper_K(), 0.5), Error);
}

}  // namespace
}  // namespace qrl::pose
