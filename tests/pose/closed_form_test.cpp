// The paper's closed form (section 2) and IPPE: exact on noiseless points, faithful to the printed
// equations, errors as values, and comparable to OpenCV on noisy points.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "pose_test_support.hpp"

namespace qrl::pose {
namespace {
using namespace qrl::pose::testing;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

class ClosedFormExact : public ::testing::TestWithParam<Normalisation> {};

TEST_P(ClosedFormExact, NoiselessCornersAtRandomPoses) {
  std::mt19937 rng(1);
  const auto corners = square_corners();
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    const auto px = project_all(paper_K(), truth, corners);
    const HomographyPose r = from_homography({.image_px = px, .landmark_points = corners, .K = paper_K()},
                                             {.normalisation = GetParam()});
    ASSERT_TRUE(r.ok()) << r.failure;
    EXPECT_LT(rotation_error(r.cam_T_landmark, truth), 1e-9) << "trial " << trial;
    EXPECT_LT(translation_error(r.cam_T_landmark, truth), 1e-9 * truth.translation().norm()) << "trial " << trial;
    EXPECT_LT(r.rms_error_px, 1e-8);
    EXPECT_LT(r.orthogonality, 1e-9);
    EXPECT_LT(r.null_residual, 1e-9);
    EXPECT_GT(r.alpha, 0);
    EXPECT_GT(r.H(2, 2), 0);  // (13): sigma = h33 > 0
  }
}

TEST_P(ClosedFormExact, NoiselessManyPlanePoints) {
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> count(5, 40);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    const auto P = random_plane_points(rng, count(rng));
    const auto px = project_all(paper_K(), truth, P);
    const HomographyPose r =
        from_homography({.image_px = px, .landmark_points = P, .K = paper_K()}, {.normalisation = GetParam()});
    ASSERT_TRUE(r.ok()) << r.failure;
    EXPECT_LT(rotation_error(r.cam_T_landmark, truth), 1e-9) << "trial " << trial;
    EXPECT_LT(translation_error(r.cam_T_landmark, truth), 1e-9 * truth.translation().norm()) << "trial " << trial;
  }
}

INSTANTIATE_TEST_SUITE_P(Both, ClosedFormExact, ::testing::Values(Normalisation::None, Normalisation::Hartley));

// The decomposition itself: for exact points H = [r1 r2 t] of the truth and its scale obeys (11).
TEST(ClosedForm, HomographyIsR1R2T) {
  const Eigen::Isometry3d truth = view_pose(1.2, deg2rad(35), deg2rad(-10), deg2rad(20), {40, -30});
  const auto corners = square_corners();
  const auto px = project_all(paper_K(), truth, corners);
  const HomographyPose r = from_homography({.image_px = px, .landmark_points = corners, .K = paper_K()});
  ASSERT_TRUE(r.ok());
  Eigen::Matrix3d expected;
  expected << truth.linear().col(0), truth.linear().col(1), truth.translation();
  EXPECT_LT((r.H - expected).norm(), 1e-10);
  // ||H'||_F = 1 so alpha = 1 / ||H||_F ... and (||a|| + ||b||) / 2 of H' = alpha (||r1|| = ||r2|| = 1).
  EXPECT_NEAR(r.alpha, 1.0 / expected.norm(), 1e-12);
  EXPECT_GT(r.condition, 1.0);
  EXPECT_TRUE(std::isfinite(r.condition));
}

// The null vector of the paper's A (equation 9, built here independently) is the reported H, up to scale.
TEST(ClosedForm, NullVectorOfPrintedA) {
  std::mt19937 rng(3);
  const Eigen::Isometry3d truth = random_view(rng);
  const auto P = random_plane_points(rng, 7);
  auto px = project_all(paper_K(), truth, P);
  add_noise(px, 0.5, rng);
  const HomographyPose r = from_homography({.image_px = px, .landmark_points = P, .K = paper_K()});
  ASSERT_TRUE(r.ok());
  Eigen::MatrixXd A(3 * P.size(), 9);
  for (std::size_t i = 0; i < P.size(); ++i) {
    const Eigen::Vector3d m = paper_K().inverse() * Eigen::Vector3d(px[i].x(), px[i].y(), 1);
    const Eigen::RowVector3d Q(P[i].x(), P[i].y(), 1);
    const double x = m.x(), y = m.y();
    A.row(3 * i) << 0, 0, 0, -Q, y * Q;
    A.row(3 * i + 1) << Q, 0, 0, 0, -x * Q;
    A.row(3 * i + 2) << -y * Q, x * Q, 0, 0, 0;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  Eigen::VectorXd h = svd.matrixV().col(8);
  if (h(8) < 0) h = -h;
  Eigen::Matrix<double, 9, 1> hr;
  hr << r.H(0, 0), r.H(0, 1), r.H(0, 2), r.H(1, 0), r.H(1, 1), r.H(1, 2), r.H(2, 0), r.H(2, 1), r.H(2, 2);
  hr.normalize();
  EXPECT_LT((hr - h).norm(), 1e-9);
  EXPECT_LT((svd.singularValues() - r.singular_values).norm(), 1e-12);
  EXPECT_GT(r.null_residual, 0);  // noisy: the smallest singular value is no longer 0
}

// Without the conditioning report, 4 points take A's null vector from a QR instead of the SVD: the same pose.
TEST(ClosedForm, QrKernelEqualsSvd) {
  std::mt19937 rng(7);
  const auto corners = square_corners();
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    auto px = project_all(paper_K(), truth, corners);
    add_noise(px, 0.5, rng);
    for (auto norm : {Normalisation::None, Normalisation::Hartley}) {
      const PlaneObservations obs{.image_px = px, .landmark_points = corners, .K = paper_K()};
      const auto svd = from_homography(obs, {.normalisation = norm});
      const auto qr = from_homography(obs, {.normalisation = norm, .report_conditioning = false});
      ASSERT_TRUE(svd.ok() && qr.ok());
      EXPECT_LT((svd.H - qr.H).norm(), 1e-9 * svd.H.norm()) << "trial " << trial;
      EXPECT_LT(rotation_error(svd.cam_T_landmark, qr.cam_T_landmark), 1e-9);
      EXPECT_EQ(qr.condition, 0);
      EXPECT_GT(svd.condition, 1);
    }
  }
}

// Hartley normalisation matters when the points are far from the origin in the units used.
TEST(ClosedForm, HartleyImprovesConditioning) {
  const Eigen::Isometry3d truth = view_pose(3.0, deg2rad(20));
  const auto corners = square_corners();
  const auto px = project_all(paper_K(), truth, corners);
  const auto plain = from_homography({.image_px = px, .landmark_points = corners, .K = paper_K()});
  const auto hartley = from_homography({.image_px = px, .landmark_points = corners, .K = paper_K()},
                                       {.normalisation = Normalisation::Hartley});
  ASSERT_TRUE(plain.ok() && hartley.ok());
  EXPECT_LT(hartley.condition, plain.condition / 10);
}

TEST(ClosedForm, NormalisedCoordinatesWithIdentityK) {
  const Eigen::Isometry3d truth = view_pose(0.8, deg2rad(50), deg2rad(5));
  const auto corners = square_corners();
  const auto m = project_all(Eigen::Matrix3d::Identity(), truth, corners);
  const auto r = from_homography({.image_px = m, .landmark_points = corners});
  ASSERT_TRUE(r.ok());
  EXPECT_LT(rotation_error(r.cam_T_landmark, truth), 1e-10);
}

TEST(ClosedForm, DegenerateInputIsAValue) {
  std::vector<Eigen::Vector3d> line{{0, 0, 0}, {0.01, 0.01, 0}, {0.02, 0.02, 0}, {0.05, 0.05, 0}};
  const Eigen::Isometry3d truth = view_pose(1.0, 0.3);
  const auto px = project_all(paper_K(), truth, line);
  for (auto norm : {Normalisation::None, Normalisation::Hartley}) {
    const auto r = from_homography({.image_px = px, .landmark_points = line, .K = paper_K()}, {.normalisation = norm});
    EXPECT_FALSE(r.ok());
    EXPECT_NE(r.failure.find("collinear"), std::string::npos) << r.failure;
  }
  const auto ip = ippe({.image_px = px, .landmark_points = line, .K = paper_K()});
  EXPECT_FALSE(ip.ok());
}

TEST(ClosedForm, MisuseThrowsNamingTheProblem) {
  const auto corners = square_corners();
  std::vector<Eigen::Vector2d> three(3, Eigen::Vector2d(1, 2));
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([&] { from_homography({.image_px = three, .landmark_points = corners, .K = paper_K()}); })
                .find("3 image points but 4 landmark points"),
            std::string::npos);
  std::vector<Eigen::Vector3d> three_P(corners.begin(), corners.begin() + 3);
  EXPECT_NE(message([&] { from_homography({.image_px = three, .landmark_points = three_P, .K = paper_K()}); })
                .find("at least 4 points"),
            std::string::npos);
  auto lifted = std::vector<Eigen::Vector3d>(corners.begin(), corners.end());
  lifted[2].z() = 0.01;
  std::vector<Eigen::Vector2d> four(4, Eigen::Vector2d(1, 2));
  EXPECT_NE(message([&] { from_homography({.image_px = four, .landmark_points = lifted, .K = paper_K()}); })
                .find("landmark_points[2] has z = 0.01"),
            std::string::npos);
  Eigen::Matrix3d badK = paper_K();
  badK(2, 2) = 2;
  EXPECT_NE(message([&] { from_homography({.image_px = four, .landmark_points = corners, .K = badK}); })
                .find("K(2,2) = 1"),
            std::string::npos);
  EXPECT_NE(message([&] {
              from_homography({.image_px = four, .landmark_points = corners, .K = paper_K()},
                              {.normalisation = static_cast<Normalisation>(7)});
            }).find("normalisation"),
            std::string::npos);
}

// For the 4 corners the homography is exact, so our IPPE and OpenCV's SOLVEPNP_IPPE_SQUARE agree to
// rounding even on noisy corners, both branches.
TEST(Ippe, MatchesOpenCvIppeSquare) {
  std::mt19937 rng(4);
  const auto corners = square_corners();
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    auto px = project_all(paper_K(), truth, corners);
    add_noise(px, 0.5, rng);
    const IppeResult ours = ippe({.image_px = px, .landmark_points = corners, .K = paper_K()});
    ASSERT_TRUE(ours.ok()) << ours.failure;
    const auto cv = opencv_ippe_square(paper_K(), px);
    ASSERT_EQ(cv.size(), 2u);
    EXPECT_LE(ours.solutions[0].rms_error_px, ours.solutions[1].rms_error_px);
    for (int k = 0; k < 2; ++k) {
      const auto& T = ours.solutions[static_cast<std::size_t>(k)].cam_T_landmark;
      EXPECT_LT(rotation_error(T, cv[static_cast<std::size_t>(k)]), 1e-7) << "trial " << trial << " branch " << k;
      EXPECT_LT(translation_error(T, cv[static_cast<std::size_t>(k)]), 1e-7 * truth.translation().norm());
    }
  }
}

TEST(Ippe, NoiselessExactWithManyPoints) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    const auto P = random_plane_points(rng, 12);
    const auto px = project_all(paper_K(), truth, P);
    const IppeResult r = ippe({.image_px = px, .landmark_points = P, .K = paper_K()});
    ASSERT_TRUE(r.ok());
    EXPECT_LT(rotation_error(r.solutions[0].cam_T_landmark, truth), 1e-8);
    EXPECT_LT(translation_error(r.solutions[0].cam_T_landmark, truth), 1e-8 * truth.translation().norm());
    // The second branch is the mirror of the first about the line of sight through the centroid.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : P) c += p / static_cast<double>(P.size());
    EXPECT_LT(rotation_error(r.solutions[1].cam_T_landmark, mirror_about_line_of_sight(truth, c)), 1e-6);
  }
}

// On noisy corners the paper's closed form is a consistent but much less efficient estimator than OpenCV's
// IPPE_SQUARE and ITERATIVE (measured here: ~6x their median rotation error, ~5x in translation: its tilt
// comes from the homography's small perspective terms, IPPE's from the well-measured foreshortening; the
// reason to refine). Checked on the medians over random views, and the errors scale with the noise.
TEST(ClosedForm, NoisyConsistentButLessAccurateThanOpenCv) {
  const auto corners = square_corners();
  struct Medians {
    double rot_paper, rot_ippe, rot_iter, tr_paper, tr_ippe, tr_iter;
  };
  auto run = [&](double sigma) {
    std::mt19937 rng(6);
    std::vector<double> rot_paper, rot_ippe, rot_iter, tr_paper, tr_ippe, tr_iter;
    for (int trial = 0; trial < 300; ++trial) {
      const Eigen::Isometry3d truth = random_view(rng, 0.4, 2.0);
      auto px = project_all(paper_K(), truth, corners);
      add_noise(px, sigma, rng);
      const auto paper = from_homography({.image_px = px, .landmark_points = corners, .K = paper_K()});
      EXPECT_TRUE(paper.ok());
      const auto cvi = opencv_ippe_square(paper_K(), px);
      cv::Mat rvec, tvec;
      cv::solvePnP(cv_points(std::span<const Eigen::Vector3d>(corners)),
                   cv_points(std::span<const Eigen::Vector2d>(px)), cv_K(paper_K()), cv::noArray(), rvec, tvec, false,
                   cv::SOLVEPNP_ITERATIVE);
      const Eigen::Isometry3d iter = from_cv(rvec, tvec);
      const double d = truth.translation().norm();
      rot_paper.push_back(rotation_error(paper.cam_T_landmark, truth));
      rot_ippe.push_back(rotation_error(cvi[0], truth));
      rot_iter.push_back(rotation_error(iter, truth));
      tr_paper.push_back(translation_error(paper.cam_T_landmark, truth) / d);
      tr_ippe.push_back(translation_error(cvi[0], truth) / d);
      tr_iter.push_back(translation_error(iter, truth) / d);
    }
    return Medians{median(rot_paper), median(rot_ippe), median(rot_iter),
                   median(tr_paper),  median(tr_ippe),  median(tr_iter)};
  };
  const Medians m = run(0.3), small = run(0.03);
  for (double ratio : {m.rot_paper / m.rot_ippe, m.rot_paper / m.rot_iter, m.tr_paper / m.tr_ippe,
                       m.tr_paper / m.tr_iter}) {
    EXPECT_GT(ratio, 1.0);
    EXPECT_LT(ratio, 10.0);
  }
  EXPECT_LT(m.rot_paper, deg2rad(4.0));
  EXPECT_LT(m.tr_paper, 0.015);
  // Ten times less noise, about ten times smaller errors.
  EXPECT_NEAR(m.rot_paper / small.rot_paper, 10.0, 3.0);
  EXPECT_NEAR(m.tr_paper / small.tr_paper, 10.0, 3.0);
  // OpenCV's two agree with each other (both near the maximum-likelihood pose).
  EXPECT_NEAR(m.rot_ippe, m.rot_iter, 0.3 * m.rot_iter);
}

}  // namespace
}  // namespace qrl::pose
