// The paper's extrinsic example (section 3.2, step 4): RR_c = RR_o * cR_o^T with RR_o = rot(Y, -90 deg) *
// rot(Z, 180 deg), against the printed matrix.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "qrlandmark/common.hpp"

namespace {

Eigen::Matrix3d printed_cR_o() {
  Eigen::Matrix3d R;
  R << -0.0406, 0.9960, 0.0796, 0.9797, 0.0240, 0.1992, 0.1965, 0.0860, -0.9767;
  return R;
}

Eigen::Matrix3d printed_RR_c() {
  Eigen::Matrix3d R;
  R << -0.0796, -0.1992, 0.9767, -0.9960, -0.0240, -0.0860, 0.0406, -0.9797, -0.1965;
  return R;
}

Eigen::Matrix3d RR_o() {
  return (Eigen::AngleAxisd(qrl::deg2rad(-90), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(qrl::deg2rad(180), Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

// rot(Y, -90) * rot(Z, 180) = [[0, 0, -1], [0, -1, 0], [-1, 0, 0]]: a signed permutation, so RR_c's entries
// are cR_o's, moved and negated: the printed result is exact to the printed 4 decimals.
TEST(ExtrinsicExample, AsPrinted) {
  Eigen::Matrix3d expected_RR_o;
  expected_RR_o << 0, 0, -1, 0, -1, 0, -1, 0, 0;
  EXPECT_LT((RR_o() - expected_RR_o).cwiseAbs().maxCoeff(), 1e-15);
  const Eigen::Matrix3d RR_c = RR_o() * printed_cR_o().transpose();
  EXPECT_LT((RR_c - printed_RR_c()).cwiseAbs().maxCoeff(), 0.5e-4 + 1e-12);
}

// The printed cR_o is a rotation only to its 4 decimals; re-orthogonalised (nearest rotation) it moves by
// less than 1e-3, and RR_c still matches the printed matrix at that precision.
TEST(ExtrinsicExample, ReOrthogonalised) {
  const Eigen::Matrix3d M = printed_cR_o();
  EXPECT_LT((M.transpose() * M - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_NEAR(M.determinant(), 1.0, 2e-3);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  ASSERT_GT(R.determinant(), 0);
  EXPECT_LT((R - M).cwiseAbs().maxCoeff(), 1e-3);
  const Eigen::Matrix3d RR_c = RR_o() * R.transpose();
  EXPECT_LT((RR_c - printed_RR_c()).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((RR_c.transpose() * RR_c - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // The camera looks forward: its optical axis z_c is the robot's x (0.9767 of it, the camera pitched down).
  EXPECT_GT(RR_c(0, 2), 0.97);
}

}  // namespace
